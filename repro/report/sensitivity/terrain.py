"""Sensitivity section on the terrain: the extent of the uneven patch (A-terrain)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.report import figures as F
from repro.config.schema import UnevenTerrain
from repro.report.data import RunsData
from repro.report.sensitivity.common import (
    SECTIONS, Section, fmt_ci, is_close, errorbar, estimate_of, fell_mask, fall_count, falls_of, fall_rate, controllers_of,
)
from repro.report.stats import bootstrap_ci, bootstrap_diff, metric_values
from repro.report.tables import md_table


# ---------------------------------------------------------------- 5. terrain scale


def _patch_info(data: RunsData, exp: str, row: pd.Series) -> dict[str, float]:
    """Did a foot leave the patch, when, and the contact-point slip while all feet were still on it."""
    from repro.control.gait import LEG_NAMES
    from repro.metrics.summary import METRICS, RunData

    sx, sy = float(row.terrain_size_x), float(row.terrain_size_y)
    ts = data.timeseries(exp, row.run_id)
    if ts is None:
        return {"left_patch": float(row.distance_m) > 0.5 * sx - 0.5, "t_leave_s": np.nan, "slip_on_patch_mps": np.nan,
                "max_x_m": np.nan}
    cfg = data.config(exp, row.run_id)
    t = ts.t_s.to_numpy()
    off = np.zeros(len(ts), dtype=bool)
    for leg in LEG_NAMES:
        off |= (np.abs(ts[f"footw_{leg}_x_m"].to_numpy()) > 0.5 * sx) | (np.abs(ts[f"footw_{leg}_y_m"].to_numpy()) > 0.5 * sy)
    left = bool(off.any())
    t_leave = float(t[np.argmax(off)]) if left else np.nan
    start = cfg.stats_start if cfg is not None else 1.0
    contacts = data.contacts(exp, row.run_id)
    slip = np.nan
    if cfg is not None and contacts is not None:
        before = ts[(t < t_leave) if left else np.ones(len(t), dtype=bool)]
        on_patch = contacts[(contacts.t_s < t_leave) if left else np.ones(len(contacts), dtype=bool)]
        if len(before) > 2 and before.t_s.iloc[-1] > start:
            slip = METRICS["contact_slip_mps"].compute(RunData(before, on_patch, cfg, None))
    return {"left_patch": left, "t_leave_s": t_leave, "slip_on_patch_mps": slip, "max_x_m": float(ts.trunk_x_m.max())}


def terrain_scale(data: RunsData) -> Section:
    sec = Section("terrain-scale", "Terrain extent (A-terrain)", "terrain-scale")
    parts = []
    for exp in SECTIONS["terrain-scale"][1]:  # one experiment since its patch sizes are a zip axis
        df = data.summary(exp)
        if len(df):
            info = pd.DataFrame([_patch_info(data, exp, r) for _, r in df.iterrows()], index=df.index)
            parts.append(pd.concat([df, info], axis=1))
    if not parts:
        return sec
    df = pd.concat(parts, ignore_index=True)
    df["fell_on_patch"] = fell_mask(df) & (~df.left_patch.astype(bool) | (pd.to_numeric(df.fall_time_s) < df.t_leave_s))
    sizes = sorted(df.terrain_size_x.unique(), reverse=True)
    heights = sorted(df.terrain_height.unique())
    rows, body, est = [], [], {}
    for s in sizes:
        for h in heights:
            g = df[is_close(df.terrain_size_x, s) & is_close(df.terrain_height, h)]
            e = {"fell": fall_rate(g), "contact_slip_mps": estimate_of(g, "contact_slip_mps", alive=False),
                 "slip_on_patch_mps": estimate_of(g, "slip_on_patch_mps", alive=False),
                 "distance_m": estimate_of(g, "distance_m", alive=False)}
            est[s, h] = (e, g)
            nl = int(g.left_patch.astype(bool).sum())
            rows.append({"size_m": s, "height_m": h, "runs": len(g), "falls": fall_count(g)[0],
                         "falls_on_patch": int(g.fell_on_patch.sum()), "left_patch": nl,
                         **{f"{m}_{k}": getattr(x, k) for m, x in e.items()
                            for k in ("mean", "lo", "hi")}})
            body.append([f"{s:g}", f"{h:.2f}", falls_of(g), f"{int(g.fell_on_patch.sum())}", f"{nl}/{len(g)}",
                         fmt_ci(e["distance_m"], 2), fmt_ci(e["contact_slip_mps"], 4), fmt_ci(e["slip_on_patch_mps"], 4)])
    sec.table = (pd.DataFrame(rows), md_table(
        ["patch [m]", "terrain z [m]", "falls/runs", "falls on the patch", "left the patch", "distance [m]",
         "contact-point slip [m/s]", "contact-point slip on the patch [m/s]"], body))
    palette = ("#1f5fbf", "#2a9d3c", "#e07b00", "#b2182b", "#6a3d9a")  # largest patch first
    walk = float(pd.to_numeric(df.distance_m, errors="coerce").max())
    durations = sorted({float(d) for d in df.duration_s.dropna()}) if "duration_s" in df.columns else []
    default_size = UnevenTerrain.model_fields["size_x"].default
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(7.2, 2.9), sharex=True, layout="constrained")
        step = min(np.diff(heights)) if len(heights) > 1 else 0.02
        for k, s in enumerate(sizes):
            x = np.asarray(heights) + (k - 1.5) * 0.1 * step
            c, lab = palette[k % len(palette)], f"{s:g} m x {s:g} m patch"
            for ax, m in zip(axes, ("fell", "slip_on_patch_mps", "distance_m")):
                errorbar(ax, x, [est[s, h][0][m] for h in heights], c, "osd^v"[k % 5], lab)
            if 0.5 * s < walk:  # the walk reaches this patch's edge
                axes[2].axhline(0.5 * s, color=c, lw=0.8, ls=":")
        axes[0].set(ylabel="fall rate [-]", title="(a) fall rate", ylim=(-0.05, 1.05))
        axes[1].set(ylabel="contact-point slip on the patch [m/s]", title="(b) slip while on the patch")
        axes[2].set(ylabel="distance walked [m]", title="(c) distance (dotted: patch edge)")
        for ax in axes:
            ax.set_xlabel("terrain z dimension [m]")
            ax.set_xticks(heights, [f"{h:.2f}" for h in heights], rotation=45)
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_terrain_scale", "Terrain extent", fig,
        f"Extent of the uneven patch (square, Webots default {default_size:g} m): fall rate, contact-point slip while "
        f"every foot is on the patch, and distance walked in {'/'.join(f'{d:g}' for d in durations) or '?'} s against "
        f"the terrain z dimension ({controllers_of(df)}); mean and 95 % bootstrap CI over {df.seed.nunique()} "
        "terrain seeds. The noise spans one base cell whatever the extent, so a smaller patch is steeper; the "
        "dotted lines mark the edge of patches shorter than the walk, beyond which the ground is a plane at the "
        "patch's minimum height.")
    words = []
    for s in sizes:
        g = df[is_close(df.terrain_size_x, s)]
        nl = int(g.left_patch.astype(bool).sum())
        slip = bootstrap_ci(metric_values(g, "slip_on_patch_mps"))
        sec.numbers[f"fall_rate_{s:g}"] = fall_rate(g).mean
        sec.numbers[f"left_{s:g}"] = nl
        txt = (f"{s:g} m: falls {falls_of(g)} ({int(g.fell_on_patch.sum())} on the patch), slip on the patch "
               f"{fmt_ci(slip, 4)} m/s")
        if nl:
            tl = pd.to_numeric(g.t_leave_s, errors="coerce").dropna()
            txt += (f", a foot left the patch in {nl}/{len(g)} runs"
                    + (f" after {tl.min():.1f}-{tl.max():.1f} s" if len(tl) else ""))
        words.append(txt)
    lo = [h for h in heights if h <= 0.24 + 1e-9]
    hi = [h for h in heights if h > 0.24 + 1e-9]
    if lo and hi:
        for s in sizes:
            g = df[is_close(df.terrain_size_x, s)]
            a = metric_values(g[g.terrain_height > 0.24 + 1e-9], "slip_on_patch_mps")
            b = metric_values(g[g.terrain_height <= 0.24 + 1e-9], "slip_on_patch_mps")
            d = bootstrap_diff(a, b)
            sec.numbers[f"slip_diff_{s:g}"] = d.mean
        ds = ", ".join(f"{s:g} m {sec.numbers[f'slip_diff_{s:g}']:+.4f}" for s in sizes)
        words.append(f"slip above minus at-or-below 0.24 m (on the patch): {ds} m/s")
    sec.finding = "Proposed controller by patch extent — " + "; ".join(words) + "."
    return sec
