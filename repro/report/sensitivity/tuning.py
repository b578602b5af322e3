"""Section "Hand-picked vs tuned gains" (issue 15): every claim on the controller comparison evaluated by
repro.report.claims at the hand-picked gains (`controller-comparison`) and at the gains `repro tune` found
for each controller with the same budget (`tuned-comparison`: the same 30 held-out seeds, conditions and
terrains), side by side; the tuning curves and the parameter importances, read from the trial tables
committed next to the overlays (experiments/gains/), so the report never opens a study database."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.config.files import GAINS_DIR, PROJECT_ROOT
from repro.report import figures as F
from repro.report.claims import ClaimResult, evaluate_claims, headline_claims, load_claims, retarget_to
from repro.report.data import CONTROLLERS, RunsData, load_runs
from repro.report.sensitivity.common import Section, alive_runs, estimate_of, falls_of, fmt_num
from repro.report.tables import md_table

CLAIMS_FILE = PROJECT_ROOT / "reports" / "claims.yaml"
HAND = "controller-comparison"
TUNED = "tuned-comparison"
SHORT = {"proposed": "proposed", "trajectory": "(i)", "vmc_fixed_swing": "(ii)"}
TUNED_PARTS = tuple(f"tuned-{c}" for c in CONTROLLERS)


def tuned_summary(data: RunsData) -> pd.DataFrame:
    """The three tuned experiments' runs as one comparison table (what the claims read)."""
    parts = [data.summary(e) for e in TUNED_PARTS if data.has(e)]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def trial_tables(gains_dir: Path = GAINS_DIR) -> dict[str, tuple[pd.DataFrame, pd.DataFrame]]:
    """controller -> (its trials, its importances) as committed by `repro tune` ({} for a missing one)."""
    out = {}
    for c in CONTROLLERS:
        trials, imp = gains_dir / f"tuned-{c}.trials.csv", gains_dir / f"tuned-{c}.importance.csv"
        if trials.is_file() and imp.is_file():
            out[c] = (pd.read_csv(trials), pd.read_csv(imp))
    return out


def _effects(r: ClaimResult) -> str:
    parts = []
    for ch in r.checks:
        e = ch.effect
        if e is None or not math.isfinite(e.mean):
            parts.append("–")
        elif e.has_ci:
            parts.append(f"{e.mean:.3g} [{e.lo:.3g}, {e.hi:.3g}]")
        else:
            parts.append(f"{e.mean:.3g}")
    return "; ".join(parts)


def compare_verdicts(hand_df: pd.DataFrame, tuned_df: pd.DataFrame,
                     claims_file: Path = CLAIMS_FILE) -> list[tuple[ClaimResult, ClaimResult]]:
    """(hand-picked, tuned) results of every claim with a check on the controller comparison."""
    heads = headline_claims(load_claims(claims_file))
    hand = evaluate_claims(heads, {HAND: hand_df})
    tuned = evaluate_claims([retarget_to(c, TUNED, {}) for c in heads], {TUNED: tuned_df})
    return list(zip(hand, tuned))


def tuning(data: RunsData) -> Section:
    sec = Section("tuning", "Hand-picked vs tuned gains (equal tuning budget)", "tuned-comparison")
    tuned_df = tuned_summary(data)
    hand_df = load_runs(data.runs_dir, {HAND: "the hand-picked side of the tuning section"}).summary(HAND)
    tables = trial_tables()
    if len(tuned_df) == 0 or len(hand_df) == 0:
        if len(hand_df) == 0:
            sec.notes.append(f"no runs of `{HAND}`: `repro run {HAND}`")
        return sec
    pairs = compare_verdicts(hand_df, tuned_df)
    rows, body = [], []
    for h, t in pairs:
        rows.append({"claim": h.id, "source": h.source, "verdict_hand_picked": h.verdict, "effect_hand_picked": _effects(h),
                     "verdict_tuned": t.verdict, "effect_tuned": _effects(t), "changed": h.verdict != t.verdict})
        body.append([h.id, h.verdict, _effects(h), f"**{t.verdict}**" if h.verdict != t.verdict else t.verdict,
                     _effects(t)])
    # falls and survivor speed per controller and terrain: what the verdicts rest on
    body2 = []
    for c, name in CONTROLLERS.items():
        cells = [name]
        for kind in ("flat", "uneven"):
            for df in (hand_df, tuned_df):
                g = df[(df.controller == c).to_numpy() & (df.terrain_kind == kind).to_numpy()]
                speed = estimate_of(g, "mean_forward_speed_mps") if len(alive_runs(g)) else None
                cells.append(f"{falls_of(g)}, {fmt_num(speed.mean, 3) if speed else '–'}")
                rows.append({"claim": f"falls/{c}/{kind}/{'hand' if df is hand_df else 'tuned'}", "falls": falls_of(g),
                             "speed_mps": speed.mean if speed else np.nan})
        body2.append(cells)
    md = md_table(["claim", "hand-picked", "effect [95 % CI]", "tuned", "effect [95 % CI]"], body, ["l"] * 5)
    md += "\n" + md_table(["controller", "flat, hand-picked: falls, speed", "flat, tuned", "uneven 0.20 m, hand-picked",
                      "uneven 0.20 m, tuned"], body2)
    sec.table = (pd.DataFrame(rows), md)
    sec.figure = _figure(tables) if tables else None
    changed = [h.id for h, t in pairs if h.verdict != t.verdict]
    kept = [h.id for h, t in pairs if h.verdict == t.verdict]
    sec.numbers = {"claims": float(len(pairs)), "changed": float(len(changed))}
    budget = ""
    if tables:
        n = {c: len(tr) for c, (tr, _) in tables.items()}
        budget = f" ({', '.join(f'{SHORT[c]} {k}' for c, k in n.items())} completed trials)"
    sec.finding = (f"With every controller tuned with the same budget{budget}, {len(kept)} of {len(pairs)} verdicts on the "
                   f"controller comparison are unchanged ({', '.join(kept) or 'none'}); changed: "
                   + (", ".join(f"{h.id} {h.verdict} -> {t.verdict}" for h, t in pairs if h.verdict != t.verdict) or "none")
                   + ".")
    if not tables:
        sec.notes.append("no trial tables in experiments/gains/ (written by `repro tune`): no tuning curves")
    return sec


def _figure(tables: dict[str, tuple[pd.DataFrame, pd.DataFrame]]) -> F.FigureResult:
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 1 + len(tables), figsize=(2.6 * (1 + len(tables)) + 0.6, 3.0), layout="constrained")
        ax = axes[0]
        for c, (tr, _) in tables.items():
            ax.plot(np.arange(1, len(tr) + 1), tr.best_so_far, color=F.COLORS[c], lw=1.4, label=CONTROLLERS[c])
            ax.plot(np.arange(1, len(tr) + 1), tr.value, color=F.COLORS[c], marker=F.MARKERS[c], ms=2.5, lw=0, alpha=0.4)
            if "hand_picked_value" in tr.columns and tr.hand_picked_value.notna().any():
                ax.axhline(float(tr.hand_picked_value.iloc[0]), color=F.COLORS[c], ls="--", lw=0.9)
        floor = [float(tr.best_so_far.min()) for tr, _ in tables.values()]  # early failed trials may lie far below
        floor += [float(tr.hand_picked_value.min()) for tr, _ in tables.values()
                  if "hand_picked_value" in tr.columns and tr.hand_picked_value.notna().any()]
        ax.set_ylim(bottom=min(floor) - 0.5)
        ax.set(xlabel="completed trial", ylabel="objective (training runs)", title="(a) best objective so far")
        for k, (ax, (c, (_, imp))) in enumerate(zip(axes[1:], tables.items())):
            imp = imp.sort_values("importance")
            labels = [p.removeprefix("controller.") for p in imp.param]
            ax.barh(np.arange(len(imp)), imp.importance, color=F.COLORS[c])
            ax.set_yticks(np.arange(len(imp)), labels, fontsize=6.5)
            ax.set(xlabel="importance (PED-ANOVA)", title=f"({'bcd'[k]}) {SHORT[c]}")
        F._figure_legend(fig, axes[:1])
    return F.FigureResult(
        "fig_sens_tuning", "Tuning curves and parameter importances", fig,
        "(a) The objective of each completed trial (dots), the best so far (line) and the hand-picked gains' "
        "objective (dashed), per controller, on the training runs (seeds 10000+, flat and uneven 0.20-0.30 m, nominal randomized conditions, 10 s); the same number of "
        "trials and runs per trial for every controller. (b-d) Each parameter's importance for the objective over "
        "the trials (Optuna's PED-ANOVA evaluator).")
