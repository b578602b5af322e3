"""Section "Does it hold on another engine? (PyBullet)" (issue 16): the headline claims evaluated by the one rule
of repro.report.claims on the controller comparison three times: the claims table's runs (MuJoCo, armature 0.01),
and `engine-comparison`'s on MuJoCo and on PyBullet, both without armature (Bullet has none: A-bullet), so the
two engines simulate the same model. Each claim is marked robust (the same decided verdict on both engines),
engine-dependent, untestable or incomplete; the armature's own effect is marked beside it; and the headline
metrics of every run in the three cases."""

from __future__ import annotations

import pandas as pd

from repro.report.claims import (
    HEADLINE_EXPERIMENT, INCOMPLETE, ROBUST, SETTING_DEPENDENT, UNTESTABLE, ClaimResult, case_completeness, check_row,
    evaluate_by_case, load_claims, robustness,
)  # fmt: skip
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import Section, falls_of
from repro.report.sensitivity.physics import SHORT_VERDICT, metrics_figure
from repro.report.sensitivity.tuning import CLAIMS_FILE
from repro.report.tables import md_table

ENGINE_EXPERIMENT = "engine-comparison"
ENGINE_AXIS = "axis_physics.engine"
CLAIMS_TABLE = "MuJoCo, armature 0.01 (claims table)"
MUJOCO, BULLET = "MuJoCo, armature 0", "PyBullet, armature 0"


def engine_cases(data: RunsData) -> list[tuple[str, str, pd.DataFrame]]:
    """(case, experiment, its runs): the claims table's runs, then engine-comparison's per engine (both at
    armature 0, which is all Bullet can simulate: A-bullet)."""
    df = data.summary(ENGINE_EXPERIMENT)
    on = (lambda e: df[df[ENGINE_AXIS] == e]) if ENGINE_AXIS in df.columns else (lambda e: df.iloc[0:0])
    return [(CLAIMS_TABLE, HEADLINE_EXPERIMENT, data.summary(HEADLINE_EXPERIMENT)),
            (MUJOCO, ENGINE_EXPERIMENT, on("mujoco")), (BULLET, ENGINE_EXPERIMENT, on("bullet"))]


def _marks(by_case: list[tuple[str, list[ClaimResult]]], cases: list[tuple[str, pd.DataFrame]], word: str) -> dict[str, str]:
    """robust / `word` (setting-dependent renamed) / untestable / incomplete, per claim, over these cases."""
    marks = robustness(by_case, case_completeness(cases))
    return {cid: (word if m == SETTING_DEPENDENT else m) for cid, m in marks.items()}


def engine_comparison(data: RunsData) -> Section:
    sec = Section("engine", "Does it hold on another engine? (PyBullet)", ENGINE_EXPERIMENT)
    cases3 = engine_cases(data)
    if any(len(df) == 0 for _, _, df in cases3):
        return sec
    claims = load_claims(CLAIMS_FILE)
    by_case = [evaluate_by_case(claims, [(name, df)], data.summaries, experiment=exp)[0] for name, exp, df in cases3]
    cases = [(name, df) for name, _, df in cases3]
    engines = _marks(by_case[1:], cases[1:], "engine-dependent")  # the same model on both engines
    armature = _marks(by_case[:2], cases[:2], "armature-dependent")  # MuJoCo, with and without armature
    complete = case_completeness(cases)
    ids = [r.id for r in by_case[0][1]]
    verdict: dict[tuple[str, str], ClaimResult] = {(name, r.id): r for name, results in by_case for r in results}
    rows = [{"case": name, "claim": cid, "claim_verdict": verdict[name, cid].verdict,
             "across_engines": engines.get(cid, INCOMPLETE), "with_armature": armature.get(cid, INCOMPLETE),
             "runs": len(df), "complete": complete[name], "check": i + 1, **check_row(ch)}
            for name, df in cases for cid in ids for i, ch in enumerate(verdict[name, cid].checks)]  # fmt: skip
    body = [[cid] + [SHORT_VERDICT.get(verdict[n, cid].verdict, verdict[n, cid].verdict) for n, _ in cases]
            + [f"**{engines.get(cid, INCOMPLETE)}**", armature.get(cid, INCOMPLETE)] for cid in ids]  # fmt: skip
    heads = [f"{n} ({len(df)} runs{'' if complete[n] else ', incomplete'})" for n, df in cases]
    sec.table = (pd.DataFrame(rows), md_table(["claim", *heads, "MuJoCo vs PyBullet", "armature 0.01 vs 0 (MuJoCo)"],
                                              body, ["l", "c", "c", "c", "c", "c"]))  # fmt: skip
    sec.figure = metrics_figure(cases, "fig_sens_engine", "Headline metrics on MuJoCo and PyBullet",
                                "Headline metrics of the controller comparison (the same configs and seeds): the claims "
                                "table's runs (shaded, MuJoCo with armature), MuJoCo and PyBullet without armature")  # fmt: skip
    by = {k: [c for c in ids if engines.get(c) == k] for k in (ROBUST, "engine-dependent", UNTESTABLE, INCOMPLETE)}
    changed = [f"{c} ({verdict[MUJOCO, c].verdict} on MuJoCo, {verdict[BULLET, c].verdict} on PyBullet)"
               for c in by["engine-dependent"]]  # fmt: skip
    moved = [f"{c} ({verdict[CLAIMS_TABLE, c].verdict} -> {verdict[MUJOCO, c].verdict})" for c in ids
             if armature.get(c) == "armature-dependent"]  # fmt: skip
    falls = "; ".join(f"{n}: " + ", ".join(f"{CONTROLLERS[c]} {falls_of(df[df.controller == c])}" for c in CONTROLLERS
                                           if (df.controller == c).any()) for n, df in cases)  # fmt: skip
    sec.numbers = {"claims": float(len(ids)), "robust": float(len(by[ROBUST])),
                   "engine_dependent": float(len(by["engine-dependent"])), "untestable": float(len(by[UNTESTABLE])),
                   "incomplete": float(len(by[INCOMPLETE])), "armature_dependent": float(len(moved))}  # fmt: skip
    sec.finding = (f"Of {len(ids)} headline claims, {len(by[ROBUST])} {'has' if len(by[ROBUST]) == 1 else 'have'} the same "
                   f"decided verdict on MuJoCo and on PyBullet, the same model on both (no armature): "
                   f"{', '.join(by[ROBUST]) or 'none'}; engine-dependent: {'; '.join(changed) or 'none'}; untestable "
                   f"(inconclusive on both): {', '.join(by[UNTESTABLE]) or 'none'}; incomplete: "
                   f"{', '.join(by[INCOMPLETE]) or 'none'}. Removing the armature alone (MuJoCo) changes: "
                   f"{'; '.join(moved) or 'nothing'}. Falls: {falls}. Same configs, seeds, drawn conditions and gains "
                   "everywhere; PyBullet at its own contact defaults, nothing tuned for it (A-bullet).")
    sec.notes.append("S supported, R refuted, I inconclusive, – no data; each check's effect, interval and n per case in the CSV")
    return sec
