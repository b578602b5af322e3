"""The verdict rule, the pairing by seed, the claims file and the verdict by foot half-width, on synthetic
summaries whose verdicts are known."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from repro.report.build import DEFAULT_CLAIMS
from repro.report.claims import (
    FOOT_AXIS, INCONCLUSIVE, NO_DATA_VERDICT, REFUTED, SUPPORTED, ClaimError, evaluate_by_foot, evaluate_claims,
    evaluate_under_pushes, headline_claims, load_claims, pair_keys, retarget, verdict,
)  # fmt: skip
from repro.report.tables import claims_by_case_table, claims_by_foot_table, claims_table

S, R, I = SUPPORTED, REFUTED, INCONCLUSIVE


@pytest.mark.parametrize(
    "kind, lo, hi, boundary, expected",
    [
        # greater, margin 0.1: beyond +0.1 / short of +0.1 (opposite, equivalence, or too small) / straddles
        ("greater", 0.15, 0.3, 0.1, S), ("greater", -0.3, -0.2, 0.1, R), ("greater", -0.05, 0.05, 0.1, R),
        ("greater", -0.3, 0.05, 0.1, R), ("greater", 0.05, 0.3, 0.1, I), ("greater", 0.05, 0.3, 0.0, S),
        # less: the mirror, boundary -0.1
        ("less", -0.3, -0.15, 0.1, S), ("less", 0.2, 0.3, 0.1, R), ("less", -0.05, 0.05, 0.1, R),
        ("less", -0.3, -0.05, 0.1, I),
        # similar, band +-0.1: inside / entirely outside / straddling
        ("similar", -0.05, 0.08, 0.1, S), ("similar", 0.12, 0.3, 0.1, R), ("similar", -0.4, -0.11, 0.1, R),
        ("similar", 0.05, 0.2, 0.1, I), ("similar", -0.2, 0.2, 0.1, I),
        # thresholds: the value is the boundary (inclusive on the claimed side)
        ("at_most", 0.0, 0.4, 0.5, S), ("at_most", 0.0, 0.5, 0.5, S), ("at_most", 0.6, 0.9, 0.5, R),
        ("at_most", 0.3, 0.7, 0.5, I), ("at_least", 0.5, 0.9, 0.5, S), ("at_least", 0.1, 0.4, 0.5, R),
        ("at_least", 0.4, 0.6, 0.5, I), ("greater", float("nan"), float("nan"), 0.1, I),
    ],
)  # fmt: skip
def test_one_rule_for_every_kind(kind, lo, hi, boundary, expected):
    assert verdict(kind, lo, hi, boundary) == expected


def _cmp(seed_noise: float = 1.0, offset: float = 0.2) -> pd.DataFrame:
    """Two controllers, 6 seeds; a per-seed condition effect (common random numbers) much larger than the
    controllers' difference, which is `offset` at every seed up to +-0.01."""
    rows = []
    rng = np.random.default_rng(3)
    cond = seed_noise * rng.normal(size=6)
    for s in range(6):
        rows.append({"controller": "p", "seed": s, "axis_controller.name": "p", "axis_terrain": "flat",
                     "terrain_kind": "flat", "x": 5.0 + cond[s] + offset + 0.01 * (-1) ** s, "fell": False})
        rows.append({"controller": "q", "seed": s, "axis_controller.name": "q", "axis_terrain": "flat",
                     "terrain_kind": "flat", "x": 5.0 + cond[s], "fell": s < 4})
    return pd.DataFrame(rows)


def _check(kind="greater", metric="x", margin=0.1, **extra):
    ch = {"experiment": "e", "metric": metric, "kind": kind, "a": {"controller": "p"}, "b": {"controller": "q"},
          "margin": margin, "margin_reason": "test", **extra}
    return {"id": "c", "checks": [ch]}


def test_paired_by_seed_resolves_what_unpaired_cannot():
    df = _cmp()
    assert pair_keys(df[df.controller == "p"], df[df.controller == "q"]) == ["seed", "axis_terrain"]
    [r] = evaluate_claims([_check()], {"e": df})
    ch = r.checks[0]
    assert ch.verdict == S and ch.effect.paired and ch.effect.method == "paired t" and ch.n_label == "6 pairs"
    assert ch.effect.mean == pytest.approx(0.2) and 0.18 < ch.effect.lo < ch.effect.hi < 0.22
    # without seeds the same runs give Welch's interval, which the per-seed condition noise swamps
    [r] = evaluate_claims([_check()], {"e": df.drop(columns="seed")})
    ch = r.checks[0]
    assert ch.verdict == I and not ch.effect.paired and ch.effect.method == "Welch t" and ch.n_label == "6 vs 6"
    # different seeds in a and b: nothing to pair, Welch
    shifted = df.assign(seed=np.where(df.controller == "q", df.seed + 100, df.seed))
    [r] = evaluate_claims([_check()], {"e": shifted})
    assert r.checks[0].effect.method == "Welch t"


def test_survivors_only_metric_pairs_the_seeds_that_have_it():
    df = _cmp()
    df.loc[(df.controller == "q") & (df.seed < 2), "x"] = np.nan  # two runs without a value
    [r] = evaluate_claims([_check()], {"e": df})
    ch = r.checks[0]
    assert ch.n_label == "4 pairs" and ch.verdict == S and "2 run(s) without a partner left out" in ch.detail
    none = df.assign(x=np.where(df.controller == "q", np.nan, df.x))
    [r] = evaluate_claims([_check()], {"e": none})
    assert r.verdict == I and "have no `x`" in r.checks[0].detail


def test_pooled_cells_are_averaged_per_seed():
    # heights 1, 2 vs 3, 4: the height is compared (different values in a and b), so runs pair by seed,
    # averaged over the heights of each side; the seed effect is shared by every height
    rows = [{"seed": s, "axis_terrain.height": h, "h": h, "y": s * 1.0 + (0.5 if h > 2 else 0.0) + 0.001 * h}
            for s, h in itertools.product(range(4), (1, 2, 3, 4))]
    df = pd.DataFrame(rows)
    check = {"id": "p", "checks": [{"experiment": "e", "metric": "y", "kind": "greater", "a": {"h": {"gt": 2}},
                                    "b": {"h": {"le": 2}}, "margin": 0.1, "margin_reason": "t"}]}
    [r] = evaluate_claims([check], {"e": df})
    ch = r.checks[0]
    assert ch.effect.paired and ch.effect.n == 4 and ch.effect.mean == pytest.approx(0.502)
    assert ch.verdict == S and "averaged per seed" in ch.detail


def test_fall_rates_use_score_intervals():
    df = _cmp()  # q falls at seeds 0-3 (4/6), p never
    [r] = evaluate_claims([_check(metric="fell", a={"controller": "q"}, b={"controller": "p"}, margin=0.05)], {"e": df})
    ch = r.checks[0]
    assert ch.effect.method == "Newcombe paired" and ch.effect.mean == pytest.approx(4 / 6) and ch.verdict == S
    zero = {"id": "z", "checks": [{"experiment": "e", "metric": "fell", "kind": "at_most", "value": 0.0,
                                   "a": {"controller": "p"}, "margin_reason": "t"}]}
    [r] = evaluate_claims([zero], {"e": df})
    # 0/6 falls: Wilson [0, 0.39]: a zero fall rate is never shown by a finite number of runs
    assert r.verdict == I and r.checks[0].effect.method == "Wilson" and r.checks[0].effect.hi == pytest.approx(0.390, abs=1e-3)
    zero["checks"][0]["value"] = 0.5
    [r] = evaluate_claims([zero], {"e": df})
    assert r.verdict == S


def test_claims_file_has_a_margin_and_reason_for_every_check():
    claims = load_claims(DEFAULT_CLAIMS)
    assert len(claims) >= 19 and {"flat-roll-vs-i", "stop-time-impact", "pace-keeps-balance"} <= {c["id"] for c in claims}
    for c in claims:
        for ch in c["checks"]:
            assert len(ch["margin_reason"]) > 20, c["id"]
            if ch["kind"] in ("at_most", "at_least"):
                assert "value" in ch and "margin" not in ch
            else:
                assert ("margin" in ch) != ("margin_rel" in ch)
    text = DEFAULT_CLAIMS.read_text()
    assert "WRITTEN BEFORE THE RUNS OF THE NEW PROTOCOL" in text


@pytest.mark.parametrize(
    "check, message",
    [
        ("{experiment: e, metric: m, kind: greater, a: {}, b: {}, min_rel_effect: 0.05}", "now `margin_rel`"),
        ("{experiment: e, metric: m, kind: similar, a: {}, b: {}, abs_tol: 0.5}", "now `margin`"),
        ("{experiment: e, metric: m, kind: greater, a: {}, b: {}, margin: 0.1}", "margin_reason"),
        ("{experiment: e, metric: m, kind: greater, a: {}, b: {}, margin_reason: x}", "exactly one of"),
        ("{experiment: e, metric: m, kind: at_most, value: 0, a: {}, margin: 0.1, margin_reason: x}", "no margin"),
        ("{experiment: e, metric: m, kind: similar, a: {}, b: {}, margin: -1, margin_reason: x}", ">= 0"),
    ],
)
def test_claims_file_rejects(tmp_path, check, message):
    path = tmp_path / "c.yaml"
    path.write_text(f"claims:\n  - id: x\n    checks:\n      - {check}\n")
    with pytest.raises(ClaimError, match=message):
        load_claims(path)


def test_claims_table_columns():
    [r] = evaluate_claims([_check()], {"e": _cmp()})
    df, md = claims_table([r])
    header = md.splitlines()[0]
    for col in ("claim", "verdict", "margin (reason)", "effect [95 % interval]", "n", "check verdict"):
        assert f"| {col} |" in header or header.startswith(f"| {col} |")
    assert "0.1 — test" in md and "6 pairs" in md and "paired t" in md
    row = df.iloc[0]
    assert row.check_verdict == S and row.paired and row.n == 6 and row.margin == 0.1 and row.margin_reason == "test"


def _foot_store() -> dict[str, pd.DataFrame]:
    """foot-shape runs where the proposed controller is faster than (i) at 0.08 m, equal at 0.12 m and
    slower at 0.20 m, on flat ground; the condition noise is common to both controllers per seed."""
    rows = []
    diff = {0.08: 0.05, 0.12: 0.0, 0.20: -0.05}
    for w, c, s in itertools.product((0.03, 0.08, 0.12, 0.20), ("proposed", "trajectory"), range(4)):
        speed = 0.3 + 0.02 * s + (diff.get(w, 0.0) if c == "proposed" else 0.0) + 0.0005 * (-1) ** s
        rows.append({"controller": c, "seed": s, "terrain_kind": "flat", "axis_terrain": "flat", "fell": False,
                     "axis_controller.name": c, FOOT_AXIS: w, "mean_forward_speed_mps": speed})
    for w, c, s in itertools.product((0.08, 0.12, 0.20), ("proposed", "vmc_fixed_swing"), range(4)):
        fell = c == "vmc_fixed_swing"  # (ii) falls on uneven ground at every width: no survivors' speed
        rows.append({"controller": c, "seed": s, "terrain_kind": "uneven", "axis_terrain": "uneven", "fell": fell,
                     "axis_controller.name": c, FOOT_AXIS: w, "mean_forward_speed_mps": np.nan if fell else 0.3})
    return {"foot-shape": pd.DataFrame(rows)}


def test_verdict_by_foot_half_width():
    claims = load_claims(DEFAULT_CLAIMS)
    heads = headline_claims(claims)
    assert {c["id"] for c in heads} >= {"flat-speed-vs-i", "flat-roll-vs-i", "uneven-balance-vs-ii"}
    assert all(ch["experiment"] == "controller-comparison" for c in heads for ch in c["checks"])
    moved = retarget(next(c for c in heads if c["id"] == "flat-speed-vs-i"), 0.12)
    assert moved["checks"][0]["experiment"] == "foot-shape" and moved["checks"][0]["where"][FOOT_AXIS] == 0.12
    assert moved["checks"][0]["where"]["terrain_kind"] == "flat"

    by = evaluate_by_foot(claims, _foot_store())
    assert [w for w, _ in by] == [0.08, 0.12, 0.20]
    verdicts = {w: {r.id: r.verdict for r in res} for w, res in by}
    # 5 % margin of (i)'s ~0.33 m/s = 0.0165: +0.05 supported, 0 and -0.05 refuted
    assert [verdicts[w]["flat-speed-vs-i"] for w in (0.08, 0.12, 0.20)] == [S, R, R]
    assert verdicts[0.08]["flat-roll-vs-i"] == NO_DATA_VERDICT  # no roll column in these runs
    assert verdicts[0.08]["uneven-speed-vs-i"] == NO_DATA_VERDICT  # no uneven runs
    effect = next(r for r in by[0][1] if r.id == "flat-speed-vs-i").checks[0].effect
    assert effect.paired and effect.n == 4 and effect.mean == pytest.approx(0.05)
    df, md = claims_by_foot_table(by)
    assert "| claim | half-width 0.08 m | half-width 0.12 m | half-width 0.2 m |" in md
    line = next(ln for ln in md.splitlines() if "flat-speed-vs-i" in ln)
    assert line.count("**supported**") == 1 and line.count("**refuted**") == 2 and "4 pairs" in line
    assert set(df.half_width_m) == {0.08, 0.12, 0.20} and "effect_lo" in df.columns
    assert verdicts[0.12]["uneven-speed-vs-ii"] == INCONCLUSIVE
    line = next(ln for ln in md.splitlines() if "uneven-speed-vs-ii" in ln)
    assert "b's 4 runs have no `mean_forward_speed_mps` (4 of them fell" in line
    # 4/4 falls of (ii) against 0/4: paired Newcombe [0.31, 1] beyond 0.05; 0/4: Wilson [0, 0.49] below 0.5
    assert all(verdicts[w]["uneven-balance-vs-ii"] == S for w in (0.08, 0.12, 0.20))


def test_flat_headline_claims_under_pushes():
    """push-recovery runs where the proposed controller is faster than (i) without a push and slower under an
    80 N s sagittal push: the speed claim is supported at 0 N s and refuted at 80 N s; uneven claims left out."""
    rows = []
    for d, j, c, s in itertools.product(("sagittal", "lateral"), (0.0, 40.0, 80.0), ("proposed", "trajectory"),
                                        range(4)):  # fmt: skip
        gain = {0.0: 0.05, 40.0: 0.0, 80.0: -0.05}[j] if c == "proposed" else 0.0
        rows.append({"controller": c, "seed": s, "terrain_kind": "flat", "fell": False,
                     "axis_randomize.push.direction": d, "cond_push_impulse_ns": j + 1e-12,
                     "axis_controller.name": c, "mean_forward_speed_mps": 0.3 + 0.02 * s + gain})
    by = evaluate_under_pushes(load_claims(DEFAULT_CLAIMS), {"push-recovery": pd.DataFrame(rows)})
    assert [label for label, _ in by] == [f"{d} {j} N s" for d in ("sagittal", "lateral") for j in (0, 40, 80)]
    ids = {r.id for r in by[0][1]}
    assert "flat-speed-vs-i" in ids and not any(i.startswith("uneven") for i in ids)
    verdict = {label: {r.id: r.verdict for r in res}["flat-speed-vs-i"] for label, res in by}
    assert verdict["sagittal 0 N s"] == S and verdict["sagittal 80 N s"] == R and verdict["lateral 40 N s"] == R
    df, md = claims_by_case_table(by, "push")
    assert "| claim | sagittal 0 N s | sagittal 40 N s |" in md and set(df.push) == {label for label, _ in by}
