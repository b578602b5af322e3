"""Section "Does it hold on another engine? (PyBullet)" (issue 16): the headline claims evaluated by the one rule
of repro.report.claims on the controller comparison as run on MuJoCo (the claims table's runs) and as run on
PyBullet (`engine-comparison`: the same configs, seeds and drawn conditions, `physics.engine: bullet`, A-bullet);
each claim marked robust (the same decided verdict on both engines), engine-dependent, untestable or incomplete;
and the headline metrics of every run on both engines."""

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
ENGINES = (("MuJoCo", HEADLINE_EXPERIMENT), ("PyBullet", ENGINE_EXPERIMENT))


def engine_cases(data: RunsData) -> list[tuple[str, str, pd.DataFrame]]:
    """(engine, experiment, its runs), MuJoCo first (each experiment's base names its engine)."""
    return [(name, exp, data.summary(exp)) for name, exp in ENGINES]


def engine_comparison(data: RunsData) -> Section:
    sec = Section("engine", "Does it hold on another engine? (PyBullet)", ENGINE_EXPERIMENT)
    cases3 = engine_cases(data)
    if any(len(df) == 0 for _, _, df in cases3):
        return sec
    claims = load_claims(CLAIMS_FILE)
    by_case = [evaluate_by_case(claims, [(name, df)], data.summaries, experiment=exp)[0] for name, exp, df in cases3]
    cases = [(name, df) for name, _, df in cases3]
    complete = case_completeness(cases)
    robust = robustness(by_case, complete)
    ids = [r.id for r in by_case[0][1]]
    verdict: dict[tuple[str, str], ClaimResult] = {(name, r.id): r for name, results in by_case for r in results}
    word = {SETTING_DEPENDENT: "engine-dependent"}
    rows = [{"engine": name, "claim": cid, "claim_verdict": verdict[name, cid].verdict,
             "across_engines": word.get(robust.get(cid, INCOMPLETE), robust.get(cid, INCOMPLETE)), "runs": len(df),
             "complete": complete[name], "check": i + 1, **check_row(ch)}
            for name, df in cases for cid in ids for i, ch in enumerate(verdict[name, cid].checks)]  # fmt: skip
    body = [[cid] + [SHORT_VERDICT.get(verdict[n, cid].verdict, verdict[n, cid].verdict) for n, _ in cases]
            + [f"**{word.get(robust.get(cid, INCOMPLETE), robust.get(cid, INCOMPLETE))}**"] for cid in ids]  # fmt: skip
    runs = [f"{n} ({len(df)} runs{'' if complete[n] else ', incomplete'})" for n, df in cases]
    sec.table = (pd.DataFrame(rows), md_table(["claim", *runs, "across engines"], body, ["l", "c", "c", "c"]))
    sec.figure = metrics_figure(cases, "fig_sens_engine", "Headline metrics on MuJoCo and PyBullet",
                                "Headline metrics of the controller comparison on MuJoCo (shaded, the claims table's runs) "
                                "and on PyBullet (the same configs and seeds)")  # fmt: skip
    by = {k: [c for c in ids if robust.get(c) == k] for k in (ROBUST, SETTING_DEPENDENT, UNTESTABLE, INCOMPLETE)}
    changed = [f"{c} ({verdict['MuJoCo', c].verdict} on MuJoCo, {verdict['PyBullet', c].verdict} on PyBullet)"
               for c in by[SETTING_DEPENDENT]]  # fmt: skip
    falls = "; ".join(f"{n}: " + ", ".join(f"{CONTROLLERS[c]} {falls_of(df[df.controller == c])}" for c in CONTROLLERS
                                           if (df.controller == c).any()) for n, df in cases)  # fmt: skip
    sec.numbers = {"claims": float(len(ids)), "robust": float(len(by[ROBUST])),
                   "engine_dependent": float(len(by[SETTING_DEPENDENT])), "untestable": float(len(by[UNTESTABLE])),
                   "incomplete": float(len(by[INCOMPLETE]))}  # fmt: skip
    sec.finding = (f"Of {len(ids)} headline claims, {len(by[ROBUST])} {'has' if len(by[ROBUST]) == 1 else 'have'} the same "
                   f"decided verdict on MuJoCo and on PyBullet ({', '.join(by[ROBUST]) or 'none'}); engine-dependent: "
                   f"{'; '.join(changed) or 'none'}; untestable (inconclusive on both): {', '.join(by[UNTESTABLE]) or 'none'}; "
                   f"incomplete: {', '.join(by[INCOMPLETE]) or 'none'}. Falls: {falls}. Both engines run the same configs, "
                   "seeds, drawn conditions and gains; PyBullet at its own contact defaults, nothing tuned for it (A-bullet).")
    sec.notes.append("S supported, R refuted, I inconclusive, – no data; each check's effect, interval and n per engine in the CSV")
    return sec
