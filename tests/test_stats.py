"""The claims' intervals (repro.report.stats): known answers, and the coverage of the 95 % interval of a
mean measured on synthetic data of known mean at n = 5, 10, 30.

Measured by these tests (fixed seeds, 4000 replicates per cell, t interval of the mean):

| data                                         | n = 5  | n = 10 | n = 30 |
| normal                                       | 94.8 % | 95.0 % | 95.2 % |
| bimodal 60 / 40 (modes at 0.2 and 5.7)       | 90.9 % | 95.0 % | 94.0 % |
| bimodal 80 / 20 (a rare mode)                | 65.6 % | 89.1 % | 94.4 % |

The rare-mode row is the honest limit of any interval built from the sample alone: at n = 5 no run
falls in the rare mode in 0.8^5 = 33 % of samples, and then nothing in the sample says the mode exists;
coverage cannot exceed 1 - 0.8^5 = 67 %. For comparison, the percentile bootstrap the descriptive tables
use covers normal data 85 % at n = 5 and 90 % at n = 10.
"""

from __future__ import annotations

import numpy as np
import pytest

from repro.report import stats as S

R = 4000
SEED = 14


def _coverage(sample, mu: float, n: int, rng: np.random.Generator) -> float:
    x = sample(rng, (R, n))
    m, s = x.mean(axis=1), x.std(axis=1, ddof=1)
    half = S.t_quantile(0.975, n - 1) * s / np.sqrt(n)
    return float(np.mean((m - half <= mu) & (mu <= m + half)))


def _normal(rng, shape):
    return rng.normal(1.0, 2.0, shape)


def _bimodal(p_high: float):
    def sample(rng, shape):  # the shape of baseline (i)'s flat roll RMS: seeds at ~0.2 deg and ~5.7 deg
        high = rng.random(shape) < p_high
        return np.where(high, rng.normal(5.7, 0.05, shape), rng.normal(0.2, 0.07, shape))

    return sample, (1 - p_high) * 0.2 + p_high * 5.7


def test_t_quantile_known_values():
    # tables of Student's t, 97.5 % point
    for df, q in ((1, 12.7062047), (2, 4.3026527), (4, 2.7764451), (9, 2.2621572), (29, 2.0452296), (1e6, 1.959966)):
        assert S.t_quantile(0.975, df) == pytest.approx(q, abs=2e-6)
    assert S.t_quantile(0.025, 4) == pytest.approx(-2.7764451, abs=1e-6)
    assert S.t_cdf(0.0, 3.3) == pytest.approx(0.5)


def test_coverage_normal_within_92_to_97_percent():
    rng = np.random.default_rng(SEED)
    for n in (5, 10, 30):
        c = _coverage(_normal, 1.0, n, rng)
        assert 0.92 <= c <= 0.97, (n, c)


def test_coverage_bimodal_as_measured():
    rng = np.random.default_rng(SEED + 1)
    sample, mu = _bimodal(0.4)
    for n, floor in ((5, 0.89), (10, 0.92), (30, 0.92)):  # measured 90.9 / 95.0 / 94.0 %
        c = _coverage(sample, mu, n, rng)
        assert floor <= c <= 0.97, (n, c)
    rare, mu = _bimodal(0.2)
    c5 = _coverage(rare, mu, 5, rng)
    # no interval from the sample can cover when no run fell in the rare mode (33 % of samples)
    assert 0.62 <= c5 <= 1 - 0.8**5 + 0.01, c5
    assert _coverage(rare, mu, 10, rng) >= 0.85 and _coverage(rare, mu, 30, rng) >= 0.92


def test_t_interval_known_answer():
    e = S.t_interval([1.0, 2.0, 3.0, 4.0, 5.0])  # mean 3, s = 1.5811, t(4) = 2.7764
    assert e.mean == 3.0 and e.n == 5
    assert e.lo == pytest.approx(3 - 2.7764451 * 1.5811388 / np.sqrt(5), abs=1e-6)
    assert e.hi == pytest.approx(3 + 2.7764451 * 1.5811388 / np.sqrt(5), abs=1e-6)
    assert not S.t_interval([1.0]).has_ci and S.t_interval([]).n == 0
    c = S.t_interval([2.0, 2.0, 2.0])
    assert c.lo == c.hi == 2.0


def test_paired_beats_unpaired_when_seeds_share_the_noise():
    seed_effect = np.array([-1.0, 0.5, 2.0, -0.3, 1.1])  # shared by both controllers
    a, b = 10.0 + seed_effect + np.array([0.01, -0.01, 0.0, 0.02, -0.02]), 9.0 + seed_effect
    p = S.paired_interval(a, b)
    w = S.welch_interval(a, b)
    assert p.paired and p.n == 5 and p.mean == pytest.approx(1.0)
    assert p.lo > 0.95 and p.hi < 1.05  # the seed effect cancels
    assert not w.paired and w.lo < 0.0 < w.hi  # unpaired, it drowns the difference
    assert w.mean == pytest.approx(1.0) and w.n_a == 5 and w.n_b == 5


def test_welch_known_answer():
    a, b = [1.0, 2.0, 3.0], [2.0, 4.0, 6.0, 8.0]
    e = S.welch_interval(a, b)
    va, vb = 1.0 / 3, (20 / 3) / 4  # variances of the means
    df = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 3)
    half = S.t_quantile(0.975, df) * np.sqrt(va + vb)
    assert e.mean == pytest.approx(-3.0) and e.lo == pytest.approx(-3 - half) and e.hi == pytest.approx(-3 + half)


def test_rate_intervals_known_answers():
    w = S.wilson_interval([0, 0, 0, 0, 0])
    assert w.lo == 0.0 and w.hi == pytest.approx(0.4345, abs=1e-4)  # 0/5 is not a certain zero
    w = S.wilson_interval([1, 0, 0, 0, 0, 0, 0, 0, 0, 0])  # 1/10: Wilson [0.0179, 0.4042]
    assert w.lo == pytest.approx(0.0179, abs=1e-4) and w.hi == pytest.approx(0.4042, abs=1e-4)
    d = S.newcombe_interval([1] * 5, [0] * 5)
    assert d.mean == 1.0 and d.lo == pytest.approx(1 - np.hypot(1 - 0.5655, 0.4345), abs=1e-3) and d.hi == 1.0
    # Newcombe (1998) example: 56/70 vs 48/80 -> 0.2 [0.0524, 0.3339]
    d = S.newcombe_interval([1] * 56 + [0] * 14, [1] * 48 + [0] * 32)
    assert d.lo == pytest.approx(0.0524, abs=1e-3) and d.hi == pytest.approx(0.3339, abs=1e-3)
    p = S.newcombe_paired_interval([1, 1, 0, 0, 1], [1, 0, 0, 0, 0])
    assert p.paired and p.n == 5 and p.mean == pytest.approx(0.4) and p.lo < 0.0 < 0.4 < p.hi <= 1.0


def test_rate_interval_coverage():
    """Measured here (2000 replicates): Wilson at p = 0.2: 94.0 / 97.2 / 97.1 % (n = 5 / 10 / 30); Newcombe
    unpaired, 0.5 vs 0.2: 95.9 / 95.1 / 95.0 %; Newcombe paired, 0.3 vs 0.15 sharing 60 % of their
    randomness: 91.9 / 94.6 / 93.7 %."""
    rng = np.random.default_rng(SEED)

    def cover(n: int, make) -> float:
        return float(np.mean([make(n) for _ in range(2000)]))

    def wilson(n):
        e = S.wilson_interval((rng.random(n) < 0.2).astype(float))
        return e.lo <= 0.2 <= e.hi

    def unpaired(n):
        e = S.newcombe_interval((rng.random(n) < 0.5).astype(float), (rng.random(n) < 0.2).astype(float))
        return e.lo <= 0.3 <= e.hi

    def paired(n):
        u = rng.random(n)
        v = np.where(rng.random(n) < 0.6, u, rng.random(n))
        e = S.newcombe_paired_interval((u < 0.3).astype(float), (v < 0.15).astype(float))
        return e.lo <= 0.15 <= e.hi

    for n in (5, 10, 30):
        assert cover(n, wilson) >= 0.93 and cover(n, unpaired) >= 0.93, n
        assert cover(n, paired) >= (0.88 if n == 5 else 0.92), n


def test_modes_rule():
    roll_i = [0.14, 0.2, 0.33, 5.6, 5.75]  # baseline (i), flat roll RMS over 5 seeds
    assert S.modes(roll_i) == [(3, pytest.approx(0.2233, abs=1e-3)), (2, pytest.approx(5.675))]
    assert S.modes_label(roll_i) == "2 modes: 3 runs ≈0.22, 2 runs ≈5.7"
    assert S.modes_label([0.2, 0.21, 0.19, 0.2, 0.22]) == ""
    assert S.modes_label([1.0, 1.0001, 1.0002, 1.0010]) == ""  # a gap, but within 5 % of the values
    assert S.modes_label([0.2, 0.21, 0.19, 0.2, 5.7]) == "2 modes: 4 runs ≈0.2, 1 run ≈5.7"
    assert S.modes_label([0.0, 0.1, 5.0, 5.1, 10.0, 10.1]) == ""  # evenly spaced clusters: no gap dominates
    # false splits of normal data at n = 5: about 3 %
    rng = np.random.default_rng(SEED)
    fp = np.mean([len(S.modes(rng.normal(1.0, 0.1, 5))) > 1 for _ in range(1000)])
    assert fp < 0.06
