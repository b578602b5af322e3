"""Shared parts of the sensitivity sections: the experiments each section reads, the Section record and
the helpers for fall counts, estimates over the runs that did not fall, number formatting and error bars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from repro.config.schema import ExperimentConfig, RunConfig
from repro.report import figures as F
from repro.report.data import Missing, RunsData
from repro.report.stats import Estimate, bootstrap_ci, metric_values

# Section -> the experiment whose `repro run` makes all its runs, and the experiments it reads.
SECTIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "foot-shape": ("foot-shape", ("foot-shape", "foot-shape-sphere")),
    "stop-time": ("stop-time", ("stop-time",)),
    "roll-gains": ("roll-gains", ("roll-gains",)),
    "mass-model": ("mass-model", ("mass-model",)),
    "terrain-scale": ("terrain-scale", ("terrain-scale",)),
    "gain-sensitivity": ("gain-sensitivity", ("gain-sensitivity",)),
    "robustness-map": ("robustness-map", ("robustness-map",)),
    "pace-gait": ("pace-gait", ("pace-gait",)),
    "push-recovery": ("push-recovery", ("push-recovery",)),
    "contact-model": ("contact-model", ("contact-model",)),
    "latency": ("latency", ("latency",)),
    "physics-sensitivity": ("physics-sensitivity", ("physics-sensitivity",)),
    "engine": ("engine-comparison", ("engine-comparison", "controller-comparison")),
    "tuning": ("tuned-comparison", ("tuned-proposed", "tuned-trajectory", "tuned-vmc_fixed_swing")),
}
EXPERIMENTS: dict[str, str] = {exp: f"the {sec} section" for sec, (_, exps) in SECTIONS.items() for exp in exps}


def terrains(df: pd.DataFrame) -> tuple[tuple[str, str], ...]:
    """(terrain kind, label) of the flat and uneven runs of a section, the uneven label with the terrain
    heights of its runs (read from the runs, not written here)."""
    heights: list[float] = []
    if len(df) and "terrain_height" in df.columns and "terrain_kind" in df.columns:
        col = pd.to_numeric(df.terrain_height[df.terrain_kind == "uneven"], errors="coerce").dropna()
        heights = sorted({round(float(h), 6) for h in col})
    return (("flat", "flat"), ("uneven", "uneven " + "/".join(f"{h:.2f}" for h in heights) + " m" if heights
                               else "uneven"))


def or_words(items: list[str]) -> str:
    """'0, 1 or 2'."""
    return ", ".join(items[:-1]) + " or " + items[-1] if len(items) > 1 else "".join(items)


def durations_words(df: pd.DataFrame) -> str:
    """'20' (the run durations of a section's runs, in seconds, for captions)."""
    col = pd.to_numeric(df.duration_s, errors="coerce").dropna() if "duration_s" in df.columns else []
    return "/".join(f"{d:g}" for d in sorted(set(col))) or "?"


def patch_words(df: pd.DataFrame) -> str:
    """'50 m patch, the Webots default': the uneven patch extents of a section's runs."""
    from repro.config.schema import UnevenTerrain

    has = {"terrain_size_x", "terrain_kind"} <= set(df.columns)
    col = df.terrain_size_x[df.terrain_kind == "uneven"] if has else []
    sizes = sorted({float(x) for x in pd.to_numeric(col, errors="coerce").dropna()}, reverse=True)
    if not sizes:
        return "patch"
    default = UnevenTerrain.model_fields["size_x"].default
    return "/".join(f"{x:g}" for x in sizes) + " m patch" + (", the Webots default" if sizes == [default] else "")


def ground_words(df: pd.DataFrame) -> str:
    """'flat ground' / 'uneven ground' / 'flat and uneven ground': the terrain kinds of a section's runs."""
    kinds = list(dict.fromkeys(df.terrain_kind.dropna())) if len(df) and "terrain_kind" in df.columns else []
    return " and ".join(kinds) + " ground" if kinds else "ground"


def push_words(experiment: str) -> str:
    """'a constant force for 0.1 s starting at a random time in 5-6 s': the push of an experiment's base run."""
    exp = experiment_config(experiment)
    spec = exp.base.randomize.push if exp is not None and exp.base.randomize is not None else None
    if spec is None:
        return "one push"
    t = spec.time_s
    when = f"at a random time in {t.low:g}-{t.high:g} s" if t.low != t.high else f"at {t.low:g} s"
    return f"a constant force for {spec.duration_s:g} s starting {when}"


def controllers_of(df: pd.DataFrame) -> str:
    """'proposed controller' (the controller names of a section's runs, for captions)."""
    names = list(dict.fromkeys(df.controller)) if len(df) and "controller" in df.columns else []
    return (" and ".join(names) + (" controller" if len(names) == 1 else " controllers")) if names else "controller"


def experiment_config(name: str) -> ExperimentConfig | None:
    """The experiment file a section's runs come from (None if it does not load): what the section
    varies, and the base run's values (the schema's defaults where the file sets none)."""
    from repro.config.experiment import load_experiment
    from repro.config.files import ConfigError

    try:
        return load_experiment(name)
    except ConfigError:
        return None


def base_value(exp: ExperimentConfig | RunConfig, dotted: str) -> Any:
    """A value of the base run at a dotted path (an ExperimentConfig's base, or a RunConfig)."""
    node: Any = exp.base if isinstance(exp, ExperimentConfig) else exp
    for key in dotted.split("."):
        node = getattr(node, key)
    return node


@dataclass
class Section:
    key: str
    title: str
    experiment: str  # `repro run <experiment>` makes every run of the section
    figure: F.FigureResult | None = None
    table: tuple[pd.DataFrame, str] | None = None
    finding: str = ""
    numbers: dict[str, float] = field(default_factory=dict)  # the numbers in the finding, for tests
    missing: list[str] = field(default_factory=list)  # experiments without runs
    notes: list[str] = field(default_factory=list)

    @property
    def has_data(self) -> bool:
        return self.table is not None


@dataclass
class SensitivityResult:
    sections: list[Section]
    data: RunsData
    commands: dict[str, str]
    missing: list[Missing] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)

    @property
    def summaries(self) -> dict[str, pd.DataFrame]:
        return self.data.summaries


# ---------------------------------------------------------------- helpers


def fell_mask(df: pd.DataFrame) -> np.ndarray:
    return metric_values(df, "fell") > 0.5 if len(df) else np.array([], dtype=bool)


def alive_runs(df: pd.DataFrame) -> pd.DataFrame:
    return df[~fell_mask(df)] if len(df) else df


def fall_count(df: pd.DataFrame) -> tuple[int, int]:
    return int(fell_mask(df).sum()), len(df)


def falls_of(df: pd.DataFrame) -> str:
    k, n = fall_count(df)
    return f"{k}/{n}"


def estimate_of(df: pd.DataFrame, metric: str, alive: bool = True) -> Estimate:
    return bootstrap_ci(metric_values(alive_runs(df) if alive else df, metric))


def fmt_num(x: float, digits: int) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def fmt_ci(e: Estimate, digits: int) -> str:
    """'0.389 [0.385, 0.392]' for the finding text; '–' without data."""
    return e.fmt(digits)


def is_close(col: pd.Series, x: float) -> np.ndarray:
    return (pd.to_numeric(col, errors="coerce") - x).abs().to_numpy() < 1e-9


def errorbar(ax, x, ests: Sequence[Estimate], color: str, marker: str, label: str | None, **kw) -> None:
    y = np.array([e.mean for e in ests], dtype=float)
    lo = np.array([e.lo if e.has_ci else e.mean for e in ests], dtype=float)
    hi = np.array([e.hi if e.has_ci else e.mean for e in ests], dtype=float)
    ok = np.isfinite(y)
    try:  # plain tick labels: no "1e-5 + 0.3766" offsets
        ax.ticklabel_format(axis="y", useOffset=False)
    except AttributeError:  # not a scalar axis
        pass
    if not ok.any():
        return
    x = np.asarray(x, dtype=float)
    ax.errorbar(x[ok], y[ok], yerr=[y[ok] - lo[ok], hi[ok] - y[ok]], color=color, marker=marker, ms=4, lw=1.2,
                capsize=2.5, label=label, **kw)


def fall_rate(df: pd.DataFrame) -> Estimate:
    return bootstrap_ci(metric_values(df, "fell"))


def fallers(df: pd.DataFrame) -> pd.DataFrame:
    return df[fell_mask(df)] if len(df) else df
