"""The physics-sensitivity evaluation: cases picked from one-at-a-time axes (lists too), the reference alone,
and the robust / setting-dependent rule, on cases whose answer is known."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from repro.report.claims import REFERENCE, case_completeness, one_at_a_time_cases, robustness


def _runs() -> pd.DataFrame:
    rows = []
    for setting in ("ref", "soft", "elliptic"):
        for seed in range(3):
            rows.append({"seed": seed, "axis_physics.solref": [0.04, 1.0] if setting == "soft" else [0.02, 1.0],
                         "axis_physics.cone": "elliptic" if setting == "elliptic" else "pyramidal", "tag": setting})
    return pd.DataFrame(rows)


def test_cases_are_the_reference_then_each_value():
    varied = {"physics.solref": [[0.04, 1.0]], "physics.cone": ["elliptic"]}
    base = {"physics.solref": [0.02, 1.0], "physics.cone": "pyramidal"}
    cases = one_at_a_time_cases(_runs(), varied, base)
    assert [name for name, _ in cases] == [REFERENCE, "solref [0.04, 1.0]", "cone elliptic"]
    assert [set(g.tag) for _, g in cases] == [{"ref"}, {"soft"}, {"elliptic"}]
    assert all(len(g) == 3 for _, g in cases)
    # numpy arrays (as parquet gives lists back) compare element by element
    df = _runs().assign(**{"axis_physics.solref": lambda d: d["axis_physics.solref"].map(np.array)})
    assert [len(g) for _, g in one_at_a_time_cases(df, varied, base)] == [3, 3, 3]
    df = _runs().assign(**{"axis_physics.solref": lambda d: d["axis_physics.solref"].map(str)})  # JSON text
    assert [len(g) for _, g in one_at_a_time_cases(df, varied, base)] == [3, 3, 3]


def test_robust_means_one_decided_verdict_in_every_case():
    r = lambda cid, v: SimpleNamespace(id=cid, verdict=v)  # noqa: E731
    by_case = [("reference", [r("a", "supported"), r("b", "refuted"), r("c", "inconclusive"), r("d", "inconclusive")]),
               ("x", [r("a", "supported"), r("b", "inconclusive"), r("c", "no data"), r("d", "inconclusive")]),
               ("y", [r("a", "supported"), r("b", "refuted"), r("c", "inconclusive"), r("d", "inconclusive")])]
    assert robustness(by_case) == {"a": "robust", "b": "setting-dependent", "c": "incomplete", "d": "untestable"}
    # a case that lacks some of the reference's runs makes every claim incomplete
    assert set(robustness(by_case, {"reference": True, "x": False, "y": True}).values()) == {"incomplete"}


def test_a_case_is_complete_when_it_holds_every_run_of_the_reference():
    ref = pd.DataFrame({"controller": ["p", "p", "t"], "terrain_kind": ["flat"] * 3, "seed": [0, 1, 0]})
    short = ref.iloc[:2]  # (t, flat, 0) diverged or is missing there
    cases = [("reference", ref), ("same", ref.copy()), ("short", short), ("empty", ref.iloc[0:0])]
    assert case_completeness(cases) == {"reference": True, "same": True, "short": False, "empty": False}
