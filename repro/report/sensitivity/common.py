"""Shared parts of the sensitivity sections: the experiments each section reads, the Section record and
the helpers for fall counts, estimates over the runs that did not fall, number formatting and error bars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from repro.report import figures as F
from repro.report.data import Missing, RunsData
from repro.report.stats import Estimate, bootstrap_ci, metric_values

# Section -> the experiment whose `repro run` makes all its runs, and the experiments it reads.
GAINS: dict[str, tuple[str, str, float]] = {  # name -> (dotted path, label, default)
    "k_vx": ("controller.vmc.k_vx", "K_vx", 300.0),
    "k_h": ("controller.vmc.k_h", "K_h", 4000.0),
    "k_vz": ("controller.vmc.k_vz", "K_vz", 400.0),
    "k_psi_y": ("controller.vmc.k_psi_y", "K_psi_y", 1500.0),
    "k_omega_y": ("controller.vmc.k_omega_y", "K_omega_y", 150.0),
    "k_omega_z": ("controller.vmc.k_omega_z", "K_omega_z", 60.0),
    "swing_kp": ("controller.swing_pd.kp", "swing kp", 800.0),
    "swing_kd": ("controller.swing_pd.kd", "swing kd", 16.0),
}
SCALE_SIZES = (50.0, 20.0, 10.0, 5.0)
SECTIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "foot-shape": ("foot-shape", ("foot-shape", "foot-shape-sphere")),
    "stop-time": ("stop-time", ("stop-time",)),
    "roll-gains": ("roll-gains", ("roll-gains",)),
    "mass-model": ("mass-model", ("mass-model",)),
    "terrain-scale": ("terrain-scale", ("terrain-scale", "terrain-scale-20", "terrain-scale-10", "terrain-scale-5")),
    "gain-sensitivity": ("gain-sensitivity", ("gain-sensitivity", *(f"gain-sensitivity-{g}" for g in GAINS))),
    "robustness-map": ("robustness-map", ("robustness-map",)),
    "pace-gait": ("pace-gait", ("pace-gait",)),
    "push-recovery": ("push-recovery", ("push-recovery",)),
    "contact-model": ("contact-model", ("contact-model",)),
    "latency": ("latency", ("latency",)),
    "tuning": ("tuned-comparison", ("tuned-proposed", "tuned-trajectory", "tuned-vmc_fixed_swing")),
}
EXPERIMENTS: dict[str, str] = {exp: f"the {sec} section" for sec, (_, exps) in SECTIONS.items() for exp in exps}
TERRAINS = (("flat", "flat"), ("uneven", "uneven 0.20 m"))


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


def _fell(df: pd.DataFrame) -> np.ndarray:
    return metric_values(df, "fell") > 0.5 if len(df) else np.array([], dtype=bool)


def _alive(df: pd.DataFrame) -> pd.DataFrame:
    return df[~_fell(df)] if len(df) else df


def _falls(df: pd.DataFrame) -> tuple[int, int]:
    return int(_fell(df).sum()), len(df)


def _kn(df: pd.DataFrame) -> str:
    k, n = _falls(df)
    return f"{k}/{n}"


def _est(df: pd.DataFrame, metric: str, alive: bool = True) -> Estimate:
    return bootstrap_ci(metric_values(_alive(df) if alive else df, metric))


def _num(x: float, digits: int) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _ci(e: Estimate, digits: int) -> str:
    """'0.389 [0.385, 0.392]' for the finding text; '–' without data."""
    return e.fmt(digits)


def _close(col: pd.Series, x: float) -> np.ndarray:
    return (pd.to_numeric(col, errors="coerce") - x).abs().to_numpy() < 1e-9


def _errorbar(ax, x, ests: Sequence[Estimate], color: str, marker: str, label: str | None, **kw) -> None:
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


def _rate(df: pd.DataFrame) -> Estimate:
    return bootstrap_ci(metric_values(df, "fell"))


def _alive_not(df: pd.DataFrame) -> pd.DataFrame:
    return df[_fell(df)] if len(df) else df
