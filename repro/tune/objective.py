"""A trial's runs (ordinary PlannedRuns of the store experiment `tune-<spec>`) and its objective value."""

from __future__ import annotations

import copy
import math
from typing import Any

from repro.config.experiment import PlannedRun
from repro.config.randomize import with_drawn_conditions
from repro.config.schema import RunConfig
from repro.tune.spec import Objective, TuneSpec, set_path


def store_experiment(spec: TuneSpec) -> str:
    """The run-store folder of the study's training runs."""
    return f"tune-{spec.name}"


def terrain_label(t: str | dict[str, Any]) -> str:
    if isinstance(t, str):
        return t
    height = t.get("height")
    return str(t.get("kind")) if height is None else f"{t.get('kind')} {height:g} m"


def trial_runs(spec: TuneSpec, params: dict[str, Any]) -> list[PlannedRun]:
    """Every (terrain, seed) of the training conditions at these parameters, conditions drawn per seed."""
    base = spec.base_config()
    for path, value in params.items():
        set_path(base, path, value)
    runs = []
    for t in spec.training.terrains:
        for seed in spec.training.seeds:
            data = copy.deepcopy(base)
            data.update(terrain=copy.deepcopy(t), seed=seed)
            cfg = with_drawn_conditions(RunConfig.model_validate(data))
            runs.append(PlannedRun(store_experiment(spec), cfg, {"terrain": terrain_label(t), "seed": seed}))
    return runs


def run_score(summary: dict[str, Any], objective: Objective) -> float:
    """The sum of the weighted terms for one run (a diverged run counts as a fall)."""
    total = 0.0
    for term in objective.terms:
        if term.metric == "fell":
            x: Any = float(bool(summary.get("fell")) or summary.get("status") == "diverged")
        else:
            x = summary.get(term.metric)
        if x is None or not isinstance(x, (int, float)) or not math.isfinite(x):
            x = term.missing
        total += term.weight * float(x)
    return total


class TrialFailed(RuntimeError):
    pass


def trial_value(summaries: list[dict[str, Any]], objective: Objective, expected: int) -> float:
    """The mean run score; a run that errored (a bug, not a bad gain) fails the trial."""
    errors = [s for s in summaries if s.get("status") == "error"]
    if errors:
        raise TrialFailed(f"run {errors[0]['run_id']} failed: {errors[0].get('error')}")
    if len(summaries) != expected:
        raise TrialFailed(f"{len(summaries)} of {expected} runs finished")
    return sum(run_score(s, objective) for s in summaries) / len(summaries)
