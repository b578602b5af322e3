"""Tables (Markdown for REPORT.md, CSV for analysis): metric means with 95 % bootstrap CIs over seeds (with
the modes where a cell's runs form separate groups), and the claims with their margins, effects and intervals."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from repro.metrics.summary import METRICS as REGISTRY
from repro.report.claims import NO_DATA_VERDICT, CheckResult, ClaimResult, check_row, claims_frame
from repro.registry import terrains
from repro.report.data import CONTROLLERS, RunsData
from repro.report.stats import Estimate, bootstrap_ci, metric_values, modes_label

# The rows of the metric tables: a short label; unit and decimals come from the registry
# (repro.metrics.summary.METRICS, where each metric is defined).
_ROWS = (
    ("mean_forward_speed_mps", "forward speed, survivors"), ("speed_until_end_mps", "speed to the end or the fall"),
    ("survival_time_s", "survival time"), ("distance_m", "distance"),
    ("roll_rms_deg", "roll RMS"), ("roll_std_deg", "roll std"), ("pitch_rms_deg", "pitch RMS"), ("pitch_mean_deg", "pitch mean"),
    ("pitch_std_deg", "pitch std"), ("roll_max_abs_deg", "roll max abs"), ("pitch_max_abs_deg", "pitch max abs"),
    ("yaw_drift_deg", "yaw drift"), ("contact_slip_mps", "contact-point slip"),
    ("foot_centre_speed_in_stance_mps", "foot-centre speed in stance"), ("contacts_per_stance_foot", "contacts per stance foot"),
    ("touchdown_speed_mps", "touchdown speed"), ("touchdown_impact_n", "touchdown peak − stance load"),
    ("touchdown_force_rate_n_per_s", "touchdown force rate"), ("touchdown_in_stop_fraction", "touchdowns in the stop segment"),
    ("swing_tracking_rms_m", "swing tracking RMS"), ("max_abs_torque_nm", "max abs torque"),
)  # fmt: skip
METRICS: tuple[tuple[str, str, int], ...] = tuple(
    (name, f"{label} [{REGISTRY[name].unit}]", REGISTRY[name].digits) for name, label in _ROWS
) + (("fell", "fall rate [-]", 2),)
SWEEP_METRICS = ("mean_forward_speed_mps", "roll_rms_deg", "pitch_rms_deg", "contact_slip_mps", "fell")
CSV_FLOAT = "%.6g"


def write_table(df: pd.DataFrame, md: str, folder: Path, name: str) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    csv, mdp = folder / f"{name}.csv", folder / f"{name}.md"
    df.to_csv(csv, index=False, float_format=CSV_FLOAT, lineterminator="\n")
    mdp.write_text(md, encoding="utf-8")
    return [csv, mdp]


def md_table(header: list[str], rows: list[list[str]], align: list[str] | None = None) -> str:
    align = align or ["l"] + ["r"] * (len(header) - 1)
    sep = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _fmt(e: Estimate, digits: int) -> str:
    return e.fmt(digits)


def fall_count(g: pd.DataFrame) -> str:
    return f"{int(g.fell.astype(bool).sum())}/{len(g)}" if len(g) else "–"


def _terrain_groups(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """One group per ground, labelled as its config's label() names it (summary column terrain_label; older
    summaries: kind and height): flat first, then every other kind in the registry's order, a plug-in kind
    after them. Two grounds of one kind with different parameters are different groups."""
    if "terrain_kind" not in df.columns:
        return []
    if "terrain_label" in df.columns and df.terrain_label.notna().all():
        labels = df.terrain_label
    else:
        height = df.terrain_height if "terrain_height" in df.columns else pd.Series(np.nan, index=df.index)
        labels = pd.Series([k if pd.isna(h) else f"{k} {h:.2f} m" for k, h in zip(df.terrain_kind, height)], index=df.index)
    order = {k: i for i, k in enumerate(terrains.kinds())}
    height = pd.to_numeric(df.terrain_height, errors="coerce") if "terrain_height" in df.columns else None
    firsts = {}
    for i, (lab, kind) in enumerate(zip(labels, df.terrain_kind)):
        h = float(height.iloc[i]) if height is not None and pd.notna(height.iloc[i]) else -1.0
        firsts.setdefault(lab, (order.get(kind, len(order)), kind, h, lab))
    keys = sorted(firsts, key=lambda lab: firsts[lab])
    return [(lab, df[(labels == lab).to_numpy()]) for lab in keys]


def comparison_table(data: RunsData) -> tuple[pd.DataFrame, str] | None:
    """controller-comparison: per terrain a block of metrics x controllers."""
    df = data.summary("controller-comparison")
    if len(df) == 0:
        return None
    rows, md = [], []
    for terrain, g_t in _terrain_groups(df):
        ctrls = [c for c in CONTROLLERS if (g_t.controller == c).any()]
        body = []
        for metric, label, digits in METRICS:
            cells = [label]
            for c in ctrls:
                g = g_t[g_t.controller == c]
                v = metric_values(g, metric)
                e = bootstrap_ci(v)
                split = "" if metric == "fell" else modes_label(v)
                rows.append({"terrain": terrain, "controller": c, "metric": metric, "mean": e.mean, "ci_lo": e.lo,
                             "ci_hi": e.hi, "n": e.n, "modes": split})
                cells.append(_fmt(e, digits) + (f"; {split}" if split else ""))
            body.append(cells)
        body.append(["falls / runs"] + [fall_count(g_t[g_t.controller == c]) for c in ctrls])
        md.append(f"**{terrain}** (mean [95 % CI] over seeds; where the runs form separate groups, the modes: "
                  "repro.report.stats.modes)\n\n" + md_table(["metric"] + [CONTROLLERS[c] for c in ctrls], body))
    return pd.DataFrame(rows), "\n".join(md)


def sweep_table(data: RunsData) -> tuple[pd.DataFrame, str] | None:
    """terrain-sweep: per metric a block of heights x controllers."""
    df = data.summary("terrain-sweep")
    if len(df) == 0:
        return None
    heights = sorted(df.terrain_height.dropna().unique())
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    labels = {m: (lab, d) for m, lab, d in METRICS}
    rows, md = [], []
    for metric in SWEEP_METRICS:
        lab, digits = labels[metric]
        body = []
        for h in heights:
            cells = [f"{h:.2f}"]
            for c in ctrls:
                g = df[(df.controller == c) & ((df.terrain_height - h).abs() < 1e-9)]
                e = bootstrap_ci(metric_values(g, metric))
                rows.append({"terrain_height_m": h, "controller": c, "metric": metric, "mean": e.mean,
                             "ci_lo": e.lo, "ci_hi": e.hi, "n": e.n})
                cells.append(_fmt(e, digits) + (f" ({fall_count(g)})" if metric == "fell" else ""))
            body.append(cells)
        md.append(f"**{lab}**\n\n" + md_table(["terrain z [m]"] + [CONTROLLERS[c] for c in ctrls], body))
    return pd.DataFrame(rows), "\n".join(md)


STOP_TIME_METRICS = ("touchdown_in_stop_fraction", "touchdown_speed_mps", "touchdown_peak_n", "touchdown_impact_n",
                     "touchdown_force_rate_n_per_s", "mean_forward_speed_mps", "fell")  # fmt: skip
STANCE_SWITCH = "axis_gait.stance_on_contact"


def stop_time_table(data: RunsData) -> tuple[pd.DataFrame, str] | None:
    """stop-time: rows (gait: timed / stance on contact) x mu, columns metrics (proposed, flat ground)."""
    df = data.summary("stop-time")
    col = "axis_swing.mu"
    if len(df) == 0 or col not in df.columns:
        return None
    labels = {m: (lab, d) for m, lab, d in METRICS}
    labels["touchdown_peak_n"] = (f"touchdown peak [{REGISTRY['touchdown_peak_n'].unit}]", 0)
    switch = df[STANCE_SWITCH].astype(bool) if STANCE_SWITCH in df.columns else pd.Series(False, index=df.index)
    rows, body = [], []
    for on in sorted(switch.unique()):
        for mu in sorted(pd.to_numeric(df[col]).unique()):
            g = df[switch.eq(on).to_numpy() & ((pd.to_numeric(df[col]) - mu).abs() < 1e-12).to_numpy()]
            if not len(g):
                continue
            cells = ["stance on contact" if on else "timed (paper)", f"{mu:g}", f"{len(g)}"]
            for m in STOP_TIME_METRICS:
                e = bootstrap_ci(metric_values(g, m))
                rows.append({"stance_on_contact": bool(on), "mu": mu, "metric": m, "mean": e.mean, "ci_lo": e.lo,
                             "ci_hi": e.hi, "n": e.n})  # fmt: skip
                cells.append(_fmt(e, labels[m][1]))
            body.append(cells)
    md = md_table(["gait", "μ", "runs"] + [labels[m][0] for m in STOP_TIME_METRICS], body)
    return pd.DataFrame(rows), md


def _effect_cell(ch: CheckResult) -> str:
    if ch.effect is None or ch.verdict == NO_DATA_VERDICT or ch.effect.n == 0:
        return "–"
    what = "mean(a)" if ch.kind in ("at_most", "at_least") else "a − b"
    e = ch.effect
    cell = f"{what} = {e.fmt(3)} ({e.method})"
    if ch.b is not None and ch.b.n:
        cell += f"; a = {ch.a.fmt(3)}, b = {ch.b.fmt(3)}"
    return cell


def _check_what(ch: CheckResult) -> str:
    what = f"`{ch.experiment}`, {ch.where_label}: `{ch.metric}` {ch.kind.replace('_', ' ')}, a = {ch.a_label}"
    if ch.kind in ("greater", "less", "similar"):
        return what + f"; b = {ch.b_label}"
    return what + f"; mean(a) {'≤' if ch.kind == 'at_most' else '≥'} {ch.b_label}"


def claims_table(results: list[ClaimResult]) -> tuple[pd.DataFrame, str]:
    """One row per check: the claim and its verdict, the check, its margin with the reason, the effect
    with its 95 % interval, n (pairs or runs per group), and the check's verdict with why."""
    body = []
    for r in results:
        for i, ch in enumerate(r.checks):
            claim = (f"**{r.id}** — {r.source}: “{r.quote}”" + (f" ({r.note})" if r.note else "")) if i == 0 else ""
            body.append([
                claim, f"**{r.verdict}**" if i == 0 else "", _check_what(ch),
                f"{ch.margin_label} — {ch.margin_reason}" if ch.margin_reason else ch.margin_label,
                _effect_cell(ch), ch.n_label, f"{ch.verdict}; {ch.detail}",
            ])  # fmt: skip
    md = md_table(["claim", "verdict", "check", "margin (reason)", "effect [95 % interval]", "n", "check verdict"], body,
             ["l"] * 7)
    return claims_frame(results), md


def claims_by_foot_table(by_width: list[tuple[float, list[ClaimResult]]]) -> tuple[pd.DataFrame, str]:
    """The headline claims evaluated on the foot-shape runs: one row per claim, one column per half-width
    (verdict, then each check's effect, interval and n)."""
    return claims_by_case_table(by_width, "half_width_m", lambda w: f"half-width {w:g} m")


def claims_by_case_table(by_case: list[tuple[Any, list[ClaimResult]]], key: str,
                         column: Callable[[Any], str] = str) -> tuple[pd.DataFrame, str]:  # fmt: skip
    """Claims evaluated per case (a foot width, a push): one row per claim, one column per case."""
    by_width = by_case
    rows: list[dict] = []
    ids: list[str] = []
    cells: dict[tuple[str, float], str] = {}
    for w, results in by_width:
        for r in results:
            if r.id not in ids:
                ids.append(r.id)
            parts = []
            for i, ch in enumerate(r.checks):
                rows.append({key: w, "claim": r.id, "claim_verdict": r.verdict, "check": i + 1,
                             **check_row(ch)})
                e = ch.effect
                if e is None or e.n == 0 or ch.verdict == NO_DATA_VERDICT:
                    num = "–" if ch.verdict == NO_DATA_VERDICT else ch.detail  # e.g. every run of b fell
                else:
                    num = f"{e.fmt(3)}, n {ch.n_label}"
                parts.append(num if len(r.checks) == 1 else f"{i + 1}: {ch.verdict}, {num}")
            cells[(r.id, w)] = f"**{r.verdict}** ({'; '.join(parts)})"
    widths = [w for w, _ in by_width]
    body = [[f"**{cid}**"] + [cells.get((cid, w), "–") for w in widths] for cid in ids]
    md = md_table(["claim"] + [column(w) for w in widths], body, ["l"] * (1 + len(widths)))
    return pd.DataFrame(rows), md
