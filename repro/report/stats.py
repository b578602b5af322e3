"""Means with 95 % percentile-bootstrap confidence intervals over seeds; deterministic.

Every estimate resamples with a fresh generator seeded with `SEED`, from the values sorted, so the
numbers do not depend on run order, on what else the report computed before, or on the machine.
Fewer than two values give no interval (lo = hi = NaN): one seed says nothing about the spread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

SEED = 20240611
N_BOOT = 10_000
LEVEL = 0.95


@dataclass(frozen=True)
class Estimate:
    mean: float
    lo: float
    hi: float
    n: int

    @property
    def has_ci(self) -> bool:
        return math.isfinite(self.lo) and math.isfinite(self.hi)

    def fmt(self, digits: int = 3) -> str:
        if self.n == 0 or not math.isfinite(self.mean):
            return "–"
        if not self.has_ci:
            return f"{self.mean:.{digits}f} (n={self.n})"
        return f"{self.mean:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


NO_DATA = Estimate(float("nan"), float("nan"), float("nan"), 0)


def _clean(values: Iterable[float]) -> np.ndarray:
    v = np.asarray([float(x) for x in values if x is not None], dtype=float)
    return np.sort(v[np.isfinite(v)])


def _boot_means(v: np.ndarray, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    idx = rng.integers(0, v.size, size=(n_boot, v.size))
    return v[idx].mean(axis=1)


def bootstrap_ci(values: Iterable[float], n_boot: int = N_BOOT, level: float = LEVEL, seed: int = SEED) -> Estimate:
    """Mean and percentile-bootstrap CI of the mean (NaN/None dropped)."""
    v = _clean(values)
    if v.size == 0:
        return NO_DATA
    mean = float(v.mean())
    if v.size < 2:
        return Estimate(mean, float("nan"), float("nan"), 1)
    means = _boot_means(v, np.random.default_rng(seed), n_boot)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    # A constant sample gives a zero-width interval; keep it exactly at the mean (no float dust).
    if np.all(v == v[0]):
        lo = hi = mean
    return Estimate(mean, float(lo), float(hi), int(v.size))


def bootstrap_diff(
    a: Iterable[float], b: Iterable[float], n_boot: int = N_BOOT, level: float = LEVEL, seed: int = SEED
) -> Estimate:
    """mean(a) - mean(b) with a CI from resampling both groups independently; n = min(n_a, n_b)."""
    va, vb = _clean(a), _clean(b)
    if va.size == 0 or vb.size == 0:
        return NO_DATA
    diff = float(va.mean() - vb.mean())
    if va.size < 2 or vb.size < 2:
        return Estimate(diff, float("nan"), float("nan"), int(min(va.size, vb.size)))
    rng = np.random.default_rng(seed)
    d = _boot_means(va, rng, n_boot) - _boot_means(vb, rng, n_boot)
    q = (1.0 - level) / 2.0
    lo, hi = np.quantile(d, [q, 1.0 - q])
    if np.all(va == va[0]) and np.all(vb == vb[0]):
        lo = hi = diff
    return Estimate(diff, float(lo), float(hi), int(min(va.size, vb.size)))


def metric_values(df: pd.DataFrame, metric: str) -> np.ndarray:
    """A metric column as floats (booleans such as `fell` become 0/1: their mean is a rate)."""
    if metric not in df.columns:
        return np.array([], dtype=float)
    col = df[metric]
    if col.dtype == bool or col.dtype == object:
        col = col.map(lambda x: np.nan if x is None else float(x))
    return pd.to_numeric(col, errors="coerce").to_numpy(dtype=float)


def group_estimates(df: pd.DataFrame, by: Sequence[str], metrics: Sequence[str]) -> pd.DataFrame:
    """One row per group: the group keys, n_runs, and <metric>_mean/_lo/_hi/_n; groups sorted."""
    rows = []
    if len(df) == 0:
        return pd.DataFrame(columns=[*by, "n_runs"])
    for keys, g in df.groupby(list(by), sort=True, dropna=False):
        keys = keys if isinstance(keys, tuple) else (keys,)
        row = dict(zip(by, keys))
        row["n_runs"] = len(g)
        for m in metrics:
            e = bootstrap_ci(metric_values(g, m))
            row.update({f"{m}_mean": e.mean, f"{m}_lo": e.lo, f"{m}_hi": e.hi, f"{m}_n": e.n})
        rows.append(row)
    return pd.DataFrame(rows)
