"""Section "Does it hold on another contact model?" (issue 16): the headline claims evaluated by the one rule of
repro.report.claims on the `physics-sensitivity` runs, at the reference (MuJoCo's defaults, A-contact-settings)
and under each one-at-a-time change of the contact and solver settings, the integrator, the timestep and the
foot's geometry; each claim marked robust (the same verdict at every setting) or setting-dependent; and the
headline metrics of every controller across the settings."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.config.experiment import one_at_a_time_values
from repro.report import figures as F
from repro.report.claims import (
    INCOMPLETE, PHYSICS_EXPERIMENT, REFERENCE, ROBUST, SETTING_DEPENDENT, UNTESTABLE, ClaimResult, case_completeness,
    check_row, evaluate_by_case, load_claims, one_at_a_time_cases, robustness,
)  # fmt: skip
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import (
    Section, alive_runs, base_value, errorbar, estimate_of, experiment_config, fall_rate, falls_of, terrains,
)  # fmt: skip
from repro.report.sensitivity.tuning import CLAIMS_FILE
from repro.report.tables import md_table

SHORT_VERDICT = {"supported": "S", "refuted": "R", "inconclusive": "I", "no data": "–"}
METRICS = (("fell", "fall rate [-]", False), ("mean_forward_speed_mps", "speed, no fall [m/s]", True),
           ("roll_rms_deg", "roll RMS, no fall [deg]", True))  # fmt: skip


def physics_cases(data: RunsData) -> list[tuple[str, pd.DataFrame]]:
    """(setting, its runs): the reference first, then each one-at-a-time value of the experiment file."""
    df = data.summary(PHYSICS_EXPERIMENT)
    exp = experiment_config(PHYSICS_EXPERIMENT)
    if len(df) == 0 or exp is None:
        return []
    varied = one_at_a_time_values(exp)
    base = {path: _json(base_value(exp, path)) for path in varied}
    return one_at_a_time_cases(df, varied, base)


def _json(v):
    return list(v) if isinstance(v, tuple) else v


def physics_sensitivity(data: RunsData) -> Section:
    sec = Section("physics-sensitivity", "Does it hold on another contact model? (MuJoCo contact and solver settings)",
                  PHYSICS_EXPERIMENT)
    cases = physics_cases(data)
    if not cases or len(cases[0][1]) == 0:
        return sec
    by_case = evaluate_by_case(load_claims(CLAIMS_FILE), cases, data.summaries)
    complete = case_completeness(cases)
    robust = robustness(by_case, complete)
    names = [name for name, _ in cases]
    ids = [r.id for r in by_case[0][1]]
    verdict: dict[tuple[str, str], ClaimResult] = {(name, r.id): r for name, results in by_case for r in results}
    rows = [{"setting": name, "claim": cid, "claim_verdict": verdict[name, cid].verdict,
             "robustness": robust.get(cid, INCOMPLETE), "runs": len(runs), "complete": complete[name],
             "check": i + 1, **check_row(ch)}
            for name, runs in cases for cid in ids for i, ch in enumerate(verdict[name, cid].checks)]  # fmt: skip
    # One row per setting (the reference first), one column per claim; the last row: robust or not.
    body = [[name, str(len(runs)) + ("" if complete[name] else " (incomplete)")]
            + [SHORT_VERDICT.get(verdict[name, c].verdict, verdict[name, c].verdict) for c in ids]
            for name, runs in cases]  # fmt: skip
    body.append(["**across settings**", ""] + [f"**{robust.get(c, INCOMPLETE)}**" for c in ids])
    n_ref = len(cases[0][1])
    md = md_table(["setting", "runs"] + ids, body, ["l", "r"] + ["c"] * len(ids))
    sec.table = (pd.DataFrame(rows), md)
    sec.figure = metrics_figure(cases, "fig_sens_physics_sensitivity", "Headline metrics across MuJoCo settings",
                                "Headline metrics per MuJoCo setting (shaded: the reference at the defaults; each other "
                                "column changes one setting)")  # fmt: skip
    by = {k: [c for c in ids if robust.get(c) == k] for k in (ROBUST, SETTING_DEPENDENT, UNTESTABLE, INCOMPLETE)}
    ref_v = {r.id: r.verdict for r in by_case[0][1]}
    detail = []
    for cid in by[SETTING_DEPENDENT]:
        others = sorted({(verdict[n, cid].verdict) for n in names[1:]} - {ref_v[cid]})
        where = [n for n in names[1:] if verdict[n, cid].verdict != ref_v[cid]]
        detail.append(f"{cid} ({ref_v[cid]} at the reference; {'/'.join(others)} at {', '.join(where)})")
    n_set, ctrls = len(names) - 1, sorted(set(cases[0][1].controller))
    grounds = sorted({lab for lab in cases[0][1].get("terrain_label", cases[0][1].terrain_kind)})
    sec.numbers = {"claims": float(len(ids)), "robust": float(len(by[ROBUST])), "settings": float(n_set),
                   "untestable": float(len(by[UNTESTABLE])), "incomplete": float(len(by[INCOMPLETE]))}
    sec.finding = (f"Of {len(ids)} headline claims, {len(by[ROBUST])} {'keeps' if len(by[ROBUST]) == 1 else 'keep'} a decided verdict at the reference and under "
                   f"all {n_set} one-at-a-time changes of MuJoCo's contact and solver settings, integrator, timestep and "
                   f"foot geometry and armature ({', '.join(by[ROBUST]) or 'none'}); untestable (inconclusive at every setting): "
                   f"{', '.join(by[UNTESTABLE]) or 'none'}; incomplete (a setting without all the reference's runs): "
                   f"{', '.join(by[INCOMPLETE]) or 'none'}; setting-dependent: " + ("; ".join(detail) or "none")
                   + f". Reference: {n_ref} runs ({len(ctrls)} controllers, {', '.join(grounds)}, "
                   f"{cases[0][1].seed.nunique()} seeds, nominal randomized conditions; with fewer seeds than the "
                   "controller comparison, a verdict at the reference can differ from the claims table's).")
    sec.notes.append("S supported, R refuted, I inconclusive, – no data; each check's effect, interval and n per setting in the CSV")
    return sec


def metrics_figure(cases: list[tuple[str, pd.DataFrame]], name: str, title: str, lead: str) -> F.FigureResult:
    """The headline metrics per case (the first shaded: the reference), per controller and terrain, every run
    as a dot; `lead` opens the caption."""
    ctrls = [c for c in CONTROLLERS if any((g.controller == c).any() for _, g in cases)]
    kinds = [k for k in ("flat", "uneven") if any((g.terrain_kind == k).any() for _, g in cases)]
    x = np.arange(len(cases))
    labels = dict(terrains(cases[0][1]))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(len(METRICS), len(kinds), figsize=(3.9 * len(kinds), 2.0 * len(METRICS) + 0.9),
                                 sharex=True, layout="constrained", squeeze=False)
        for col, kind in enumerate(kinds):
            for row, (metric, ylabel, alive) in enumerate(METRICS):
                ax = axes[row, col]
                for k, c in enumerate(ctrls):
                    groups = [g[(g.controller == c).to_numpy() & (g.terrain_kind == kind).to_numpy()] for _, g in cases]
                    ests = [fall_rate(g) if metric == "fell" else estimate_of(g, metric) for g in groups]
                    errorbar(ax, x + (k - 1) * 0.22, ests, F.COLORS[c], F.MARKERS[c],
                              CONTROLLERS[c] if (row, col) == (0, 0) else None)
                    for xi, g in zip(x, groups):  # every run that the mean rests on, as a dot
                        v = pd.to_numeric((alive_runs(g) if alive else g)[metric], errors="coerce").dropna().to_numpy(float)
                        ax.plot(np.full(len(v), xi + (k - 1) * 0.22 + 0.08), v, ".", color=F.COLORS[c], ms=2, alpha=0.35)
                ax.axvspan(-0.5, 0.5, color="0.9", zorder=0)
                ax.set_ylabel(ylabel)
                if row == 0:
                    ax.set_title(f"({'ab'[col]}) {labels.get(kind, kind)}")
            axes[-1, col].set_xticks(x, [name for name, _ in cases], rotation=70, ha="right", fontsize=7)
        fig.legend(loc="outside upper center", ncol=len(ctrls), frameon=False)
    caption = (lead + ": fall rate with its 95 % interval, and over the runs that did not fall the forward speed and "
               "roll RMS (mean, 95 % bootstrap CI, every run as a dot). Per controller: "
               + ", ".join(f"{CONTROLLERS[c]} {falls_of(cases[0][1][cases[0][1].controller == c])} falls at the reference"
                           for c in ctrls) + ".")
    return F.FigureResult(name, title, fig, caption)
