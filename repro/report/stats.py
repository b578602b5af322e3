"""Statistics over seeds, deterministic: descriptive bootstrap CIs, and the claims' small-n intervals.

Two families. (1) `bootstrap_ci` / `bootstrap_diff` / `group_estimates`: means with 95 % percentile-
bootstrap CIs, used by the descriptive tables and figures (and the sensitivity sections). Every estimate
resamples with a fresh generator seeded with `SEED`, from the values sorted, so the numbers do not depend
on run order, on what else the report computed before, or on the machine. (2) The claims' intervals
(issue 14, below `t_interval`): Student-t, paired t, Welch t, and score intervals for rates; why these
and not the bootstrap is explained there, and their coverage is measured in tests/test_stats.py.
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


# --- Intervals for the claims (issue 14): valid at small n, paired by seed where the runs allow --------
#
# Method. The claims' intervals are Student-t intervals of a mean: mean ± t(0.975, n-1) s/√n, on the
# per-run values (thresholds), on the paired differences (two groups seen under the same seeds), or
# Welch's interval (unequal variances, Welch-Satterthwaite degrees of freedom) when the groups cannot
# be paired. Why t and not a bootstrap: at the n of this project (5-10 seeds per cell) the percentile
# bootstrap's interval is too narrow (it uses the divisor n and the sample's own tails: measured 85 %
# coverage for normal data at n = 5, 90 % at n = 10, 93 % at n = 30), BCa is no better at that n, and the studentized bootstrap is
# exact-ish in theory but its interval is erratic at n = 5 (a resampled SD near zero sends its
# quantiles to infinity). The t interval is exact for normal data at every n >= 2 and, by the CLT, close
# for other data as n grows; how close at n = 5/10/30 is measured in tests/test_stats.py, for normal and
# for strongly bimodal data (the shape of baseline (i)'s roll RMS on flat ground). Measured coverage of the
# 95 % t interval at n = 5 / 10 / 30: normal 94.8 / 95.0 / 95.2 %; bimodal 60/40 90.9 / 95.0 / 94.0 %;
# bimodal 80/20 (a rare mode) 65.6 / 89.1 / 94.4 %. The last is a limit of the sample, not of the method:
# at n = 5 a 20 % mode is absent from 33 % of samples. So the report also draws every run and counts modes.
#
# Binary metrics (`fell`): a t interval of 0/5 falls is [0, 0], which claims certainty that 5 runs cannot
# give. Rates get score intervals instead: Wilson's interval for one rate, Newcombe's hybrid score
# interval (method 10, 1998) for a difference of two independent rates, and Newcombe's method 10 for
# paired rates (with the phi correlation) when the runs pair one to one. 0/5 falls gives [0, 0.43].
#
# Deterministic: no resampling, so nothing here depends on a random generator.

Z95 = 1.959963984540054


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the regularized incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < eps:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """Student-t distribution function (df > 0, not necessarily an integer)."""
    x = df / (df + t * t)
    tail = 0.5 * _betainc(df / 2.0, 0.5, x)
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, df: float) -> float:
    """Inverse of t_cdf by bisection (to 1e-12), for 0.5 < p < 1; symmetric below."""
    if not 0.0 < p < 1.0 or not df > 0:
        raise ValueError(f"t_quantile needs 0 < p < 1 and df > 0 (got p={p}, df={df})")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    lo, hi = 0.0, 1.0
    while t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Effect(Estimate):
    """An interval for a claim: a mean (one group, or a difference a - b) with its 95 % interval.

    `method` names the interval; `paired` says whether it came from paired differences; n is the number of
    values the interval stands on (pairs when paired), n_a / n_b the runs of each group."""

    method: str = ""
    paired: bool = False
    n_a: int = 0
    n_b: int = 0

    def fmt(self, digits: int = 3) -> str:
        if self.n == 0 or not math.isfinite(self.mean):
            return "–"
        if not self.has_ci:
            return f"{self.mean:.{digits}g} (n={self.n}, no interval)"
        return f"{self.mean:.{digits}g} [{self.lo:.{digits}g}, {self.hi:.{digits}g}]"

    def n_label(self) -> str:
        if self.paired:
            return f"{self.n} pairs"
        return f"{self.n_a} vs {self.n_b}" if self.n_b else f"{self.n_a}"


NO_EFFECT = Effect(float("nan"), float("nan"), float("nan"), 0, "none")


def t_interval(values: Iterable[float], level: float = LEVEL) -> Effect:
    """Mean and Student-t interval of the mean (NaN/None dropped); fewer than 2 values: no interval."""
    v = _clean(values)
    if v.size == 0:
        return NO_EFFECT
    mean = float(v.mean())
    if v.size < 2:
        return Effect(mean, float("nan"), float("nan"), 1, "t", n_a=1)
    half = t_quantile(0.5 + level / 2.0, v.size - 1) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return Effect(mean, mean - half, mean + half, int(v.size), "t", n_a=int(v.size))


def welch_interval(a: Iterable[float], b: Iterable[float], level: float = LEVEL) -> Effect:
    """mean(a) - mean(b) with Welch's t interval (unequal variances, Welch-Satterthwaite df)."""
    va, vb = _clean(a), _clean(b)
    if va.size == 0 or vb.size == 0:
        return NO_EFFECT
    d = float(va.mean() - vb.mean())
    n = int(min(va.size, vb.size))
    if va.size < 2 or vb.size < 2:
        return Effect(d, float("nan"), float("nan"), n, "Welch t", n_a=int(va.size), n_b=int(vb.size))
    sa, sb = float(va.var(ddof=1)) / va.size, float(vb.var(ddof=1)) / vb.size
    se = math.sqrt(sa + sb)
    if se == 0.0:
        lo = hi = d
    else:
        df = (sa + sb) ** 2 / (sa**2 / (va.size - 1) + sb**2 / (vb.size - 1))
        half = t_quantile(0.5 + level / 2.0, df) * se
        lo, hi = d - half, d + half
    return Effect(d, lo, hi, n, "Welch t", n_a=int(va.size), n_b=int(vb.size))


def paired_interval(a: Sequence[float], b: Sequence[float], level: float = LEVEL) -> Effect:
    """Mean of the paired differences a[i] - b[i] with its t interval (pairs with a NaN dropped)."""
    va, vb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(va) & np.isfinite(vb)
    e = t_interval(va[ok] - vb[ok], level)
    return Effect(e.mean, e.lo, e.hi, e.n, "paired t", True, e.n, e.n)


def wilson_interval(values: Iterable[float], level: float = LEVEL) -> Effect:
    """A rate (mean of 0/1 values) with Wilson's score interval."""
    v = _clean(values)
    if v.size == 0:
        return NO_EFFECT
    k, n = float(v.sum()), int(v.size)
    lo, hi = _wilson(k, n, _z(level))
    return Effect(k / n, lo, hi, n, "Wilson", n_a=n)


def _z(level: float) -> float:
    return Z95 if level == LEVEL else _norm_quantile(0.5 + level / 2.0)


def _norm_quantile(p: float) -> float:
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(-mid / math.sqrt(2.0)) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _wilson(k: float, n: int, z: float) -> tuple[float, float]:
    if k <= 0:  # the closed form's end points, without floating-point dust
        return 0.0, (z * z / n) / (1.0 + z * z / n)
    if k >= n:
        return 1.0 / (1.0 + z * z / n), 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe_interval(a: Iterable[float], b: Iterable[float], level: float = LEVEL) -> Effect:
    """Difference of two independent rates, Newcombe's hybrid score interval (method 10)."""
    va, vb = _clean(a), _clean(b)
    if va.size == 0 or vb.size == 0:
        return NO_EFFECT
    z = _z(level)
    p1, p2 = float(va.mean()), float(vb.mean())
    l1, u1 = _wilson(float(va.sum()), int(va.size), z)
    l2, u2 = _wilson(float(vb.sum()), int(vb.size), z)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return Effect(d, lo, hi, int(min(va.size, vb.size)), "Newcombe", n_a=int(va.size), n_b=int(vb.size))


def newcombe_paired_interval(a: Sequence[float], b: Sequence[float], level: float = LEVEL) -> Effect:
    """Difference of two paired rates (0/1 per pair), Newcombe's method 10 with the phi correlation."""
    va, vb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(va) & np.isfinite(vb)
    va, vb = va[ok] > 0.5, vb[ok] > 0.5
    n = int(va.size)
    if n == 0:
        return NO_EFFECT
    z = _z(level)
    e11, e10 = int(np.sum(va & vb)), int(np.sum(va & ~vb))
    e01, e00 = int(np.sum(~va & vb)), int(np.sum(~va & ~vb))
    p1, p2 = (e11 + e10) / n, (e11 + e01) / n
    l1, u1 = _wilson(e11 + e10, n, z)
    l2, u2 = _wilson(e11 + e01, n, z)
    margins = (e11 + e10) * (e01 + e00) * (e11 + e01) * (e10 + e00)
    phi = 0.0 if margins == 0 else (e11 * e00 - e10 * e01) / math.sqrt(margins)
    d = p1 - p2
    lo = d - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    hi = d + math.sqrt(max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2))
    return Effect(d, max(-1.0, lo), min(1.0, hi), n, "Newcombe paired", True, n, n)


# --- Modes: how many clusters the runs of one cell form (the comparison table prints them) -----------

def modes(values: Iterable[float], rel_floor: float = 0.05) -> list[tuple[int, float]]:
    """Split a cell's values into modes; returns [(count, mean), ...] in ascending order.

    Rule (applied recursively to each side): sort the values and take the largest gap between neighbours.
    It splits the values in two when it is larger than half their range, larger than 4 x the range of
    either side, and larger than `rel_floor` (5 %) of the largest |value| (no modes in numerical dust).
    Five normal values are split by this rule in about 3 % of samples (tests/test_stats.py)."""
    v = _clean(values)
    if v.size == 0:
        return []
    return _split(v, rel_floor)


def _split(v: np.ndarray, rel_floor: float) -> list[tuple[int, float]]:
    if v.size < 2:
        return [(int(v.size), float(v.mean()))]
    gaps = np.diff(v)
    i = int(np.argmax(gaps))
    g, rng = float(gaps[i]), float(v[-1] - v[0])
    left, right = v[: i + 1], v[i + 1 :]
    within = max(float(left[-1] - left[0]), float(right[-1] - right[0]))
    if g > 0.5 * rng and g > 4.0 * within and g > rel_floor * float(np.max(np.abs(v))):
        return _split(left, rel_floor) + _split(right, rel_floor)
    return [(int(v.size), float(v.mean()))]


def modes_label(values: Iterable[float]) -> str:
    """'' for one mode, else e.g. '2 modes: 2 runs ≈0.2, 3 runs ≈5.7'."""
    m = modes(values)
    if len(m) < 2:
        return ""
    return f"{len(m)} modes: " + ", ".join(f"{k} run{'s' if k != 1 else ''} ≈{x:.2g}" for k, x in m)
