"""The study's results as committed data: the best parameters as an overlay experiments include
(`overlays: [tuned-<spec>]`, repro.config.files.apply_overlays), and the trials and importances as CSV
next to it, so the report never reopens the study database."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
import yaml

from repro.config.files import GAINS_DIR
from repro.config.schema import RunConfig
from repro.tune.spec import TuneSpec, get_path, set_path
from repro.tune.study import importances, study_path, trials_frame

_DEFAULTS = RunConfig().model_dump(mode="json")


def overlay_data(params: dict[str, Any]) -> dict[str, Any]:
    """The nested mapping that sets these dotted parameters (a list item writes its whole list)."""
    out: dict[str, Any] = {}
    full = copy.deepcopy(_DEFAULTS)
    for path, value in params.items():
        set_path(full, path, value)
    for path in sorted(params):
        keys = path.split(".")
        head = keys[: next((i for i, k in enumerate(keys) if k.isdigit()), len(keys))]
        node = out
        for k in head[:-1]:
            node = node.setdefault(k, {})
        node[head[-1]] = get_path(full, ".".join(head))
    return out


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


@dataclass
class Written:
    overlay: Path
    trials: Path
    importance: Path


def write_results(spec: TuneSpec, study: optuna.Study, study_dir: Path, gains_dir: Path = GAINS_DIR,
                  hand_picked: float | None = None) -> Written:
    gains_dir = Path(gains_dir)
    gains_dir.mkdir(parents=True, exist_ok=True)
    name = f"tuned-{spec.name}"
    best = study.best_trial
    df = trials_frame(study, hand_picked)
    header = [
        f"# Tuned by `repro tune {spec.name}` (experiments/tune/{spec.name}.yaml): controller {spec.controller},",
        f"# the best of {len(df)} completed trials (TPE, sampler seed {spec.sampler_seed}), trial {best.number},",
        f"# objective {best.value:.6g} on {spec.runs_per_trial} training runs per trial (seeds "
        f"{min(spec.training.seeds)}-{max(spec.training.seeds)}); the hand-picked gains score "
        f"{'?' if hand_picked is None else f'{hand_picked:.6g}'} on the same runs.",
        f"# Study database: {_shown(study_path(study_dir, spec))}; trials: {name}.trials.csv; importances: {name}.importance.csv.",
        "# Applied over an experiment's base by `overlays: [" + name + "]`. Written by the tool: do not edit.",
    ]
    overlay = gains_dir / f"{name}.yaml"
    data = overlay_data(best.params)
    data.setdefault("controller", {})["name"] = spec.controller  # the overlay is for this controller only
    body = yaml.safe_dump(data, sort_keys=True, default_flow_style=False)
    overlay.write_text("\n".join(header) + "\n" + body, encoding="utf-8")
    trials = gains_dir / f"{name}.trials.csv"
    df.to_csv(trials, index=False)
    imp = importances(study)
    importance = gains_dir / f"{name}.importance.csv"
    import pandas as pd

    pd.DataFrame({"param": list(imp), "importance": list(imp.values())}).to_csv(importance, index=False)
    return Written(overlay, trials, importance)
