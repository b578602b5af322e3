"""Sensitivity sections on the feet: foot shape (A-foot) and the robustness map (terrain height x foot
half-width)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.config.schema import FootConfig
from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import (
    Section, fallers, fmt_ci, is_close, errorbar, estimate_of, fall_count, falls_of, fmt_num, fall_rate, durations_words,
    experiment_config, patch_words, terrains,
)
from repro.report.stats import Estimate
from repro.report.tables import md_table


# ---------------------------------------------------------------- 1. foot shape


def _foot_frame(data: RunsData) -> pd.DataFrame:
    parts = []
    cyl = data.summary("foot-shape")
    if len(cyl) and "axis_robot.foot.half_width" in cyl.columns:
        cyl = cyl.assign(foot_w=pd.to_numeric(cyl["axis_robot.foot.half_width"]))
        parts.append(cyl)
    sph = data.summary("foot-shape-sphere")
    if len(sph):
        parts.append(sph.assign(foot_w=0.0))  # 0 = sphere (point-like foot)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _foot_radius(experiment: str) -> str:
    """The foot radius of an experiment's base run, '?' if its file does not load."""
    exp = experiment_config(experiment)
    return f"{exp.base.robot.foot.radius:g}" if exp is not None else "?"


def _foot_label(w: float) -> str:
    return "sphere" if w == 0 else f"{w:.2f}"


def foot_shape(data: RunsData) -> Section:
    sec = Section("foot-shape", "Foot shape (A-foot)", "foot-shape")
    df = _foot_frame(data)
    if len(df) == 0:
        return sec
    feet = sorted(df.foot_w.unique())
    ters = terrains(df)
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    metrics = (("fell", "fall rate [-]", False), ("mean_forward_speed_mps", "forward speed [m/s]", True),
               ("roll_rms_deg", "roll RMS [deg]", True))
    rows, body = [], []
    for terrain, tlabel in ters:
        for w in feet:
            cells = [tlabel, _foot_label(w)]
            for c in ctrls:
                g = df[(df.terrain_kind == terrain) & is_close(df.foot_w, w) & (df.controller == c)]
                ests = {m: (fall_rate(g) if m == "fell" else estimate_of(g, m)) for m, _, _ in metrics}
                rows.append({"terrain": terrain, "foot": _foot_label(w), "half_width_m": w or np.nan,
                             "controller": c, "runs": len(g), "falls": fall_count(g)[0],
                             **{f"{m}_{k}": getattr(e, a) for m, e in ests.items()
                                for k, a in (("mean", "mean"), ("lo", "lo"), ("hi", "hi"))}})
                cells.append(f"{falls_of(g)}; {fmt_num(ests['mean_forward_speed_mps'].mean, 3)} m/s; "
                             f"{fmt_num(ests['roll_rms_deg'].mean, 2)}°")
            body.append(cells)
    tdf = pd.DataFrame(rows)
    radius = {name: _foot_radius(name) for name in ("foot-shape-sphere", "foot-shape")}
    md = ("Cells: falls/runs; forward speed; roll RMS (means over the runs that did not fall). Foot: sphere "
          f"(radius {radius['foot-shape-sphere']} m) or cylinder across the body (radius {radius['foot-shape']} m) "
          "of the given half-width [m].\n\n"
          + md_table(["terrain", "foot"] + [CONTROLLERS[c] for c in ctrls], body))
    sec.table = (tdf, md)

    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(7.2, 5.4), sharex=True, layout="constrained")
        xs = np.arange(len(feet))
        for r, (terrain, tlabel) in enumerate(ters):
            for k, c in enumerate(ctrls):
                t = tdf[(tdf.terrain == terrain) & (tdf.controller == c)]
                for col, (m, ylabel, _) in enumerate(metrics):
                    ests = [Estimate(*(float(t[t.foot == _foot_label(w)][f"{m}_{s}"].iloc[0])
                                       if (t.foot == _foot_label(w)).any() else np.nan for s in ("mean", "lo", "hi")),
                                     n=2) for w in feet]
                    errorbar(axes[r, col], xs + (k - 1) * 0.1, ests, F.COLORS[c], F.MARKERS[c], CONTROLLERS[c])
                    axes[r, col].set_ylabel(ylabel)
            for col, (m, ylabel, _) in enumerate(metrics):
                axes[r, col].set_title(f"({'abcdef'[3 * r + col]}) {ylabel.split(' [')[0]}, {tlabel}")
            axes[r, 0].set_ylim(-0.05, 1.05)
        for ax in axes[-1]:
            ax.set_xticks(xs, [_foot_label(w) for w in feet], rotation=30)
        fig.supxlabel("foot: sphere, or cylinder of half-width [m]", fontsize=9)
        F._figure_legend(fig, axes.flat)
    n = df.groupby(["foot_w", "controller", "terrain_kind"]).size()
    sec.figure = F.FigureResult(
        "fig_sens_foot_shape", "Foot shape", fig,
        f"Foot shape: fall rate (all runs), forward speed and roll RMS (runs that did not fall) against the foot, "
        f"mean and 95 % bootstrap CI over seeds (n = {n.min()}-{n.max()} runs per point).")

    # finding
    def cell(c: str, terrain: str, w: float) -> pd.DataFrame:
        return df[(df.controller == c) & (df.terrain_kind == terrain) & is_close(df.foot_w, w)]

    words = []
    if 0.0 in feet:
        p = [cell("proposed", t, 0.0) for t, _ in ters]
        sec.numbers.update(sphere_fall_flat=fall_rate(p[0]).mean, sphere_fall_uneven=fall_rate(p[1]).mean)
        words.append(f"With sphere (point-like) feet the proposed controller fell in {falls_of(p[0])} runs on flat "
                     f"ground and {falls_of(p[1])} on uneven ground"
                     + (f" (mean fall time {np.nanmean(pd.to_numeric(fallers(p[0]).fall_time_s)):.1f} s on flat)"
                        if fall_count(p[0])[0] else "")
                     + "; baseline (i) fell in "
                     + f"{falls_of(cell('trajectory', 'flat', 0.0))} (flat) and {falls_of(cell('trajectory', 'uneven', 0.0))} "
                     "(uneven).")
    widths = [w for w in feet if w > 0]
    if widths:
        safe = [w for w in widths if all(fall_count(cell("proposed", t, w))[0] == 0 and len(cell("proposed", t, w))
                                          for t, _ in ters)]
        smallest = min(safe) if safe else float("nan")
        sec.numbers["proposed_smallest_safe_width"] = smallest
        words.append("With cylinder feet the smallest half-width at which the proposed controller fell in none of "
                     "its flat and uneven runs is "
                     + (f"{smallest:.2f} m" if safe else "none of those tested") + " (falls by half-width, flat / "
                     "uneven: " + "; ".join(f"{w:.2f} m {falls_of(cell('proposed', 'flat', w))} / "
                                             f"{falls_of(cell('proposed', 'uneven', w))}" for w in widths) + ").")
        default_w = FootConfig().half_width  # the schema's foot, that of every other experiment
        if round(default_w, 9) in [round(w, 9) for w in widths]:
            g = cell("proposed", "flat", default_w)
            v, r = estimate_of(g, "mean_forward_speed_mps"), estimate_of(g, "roll_rms_deg")
            sec.numbers.update(default_speed_flat=v.mean, default_roll_flat=r.mean)
            words.append(f"At the default {default_w:.2f} m on flat ground it walks {fmt_ci(v, 3)} m/s with roll RMS "
                         f"{fmt_ci(r, 2)} deg.")
    sec.finding = " ".join(words)
    return sec


# ---------------------------------------------------------------- 7. robustness map


def robustness_map(data: RunsData) -> Section:
    sec = Section("robustness-map", "Robustness map: terrain height x foot half-width", "robustness-map")
    df = data.summary("robustness-map")
    ch, cw = "terrain_height", "axis_robot.foot.half_width"
    if len(df) == 0 or cw not in df.columns:
        return sec
    df = df.assign(w=pd.to_numeric(df[cw]), h=pd.to_numeric(df[ch]))
    hs, ws = sorted(df.h.unique()), sorted(df.w.unique())
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    run_s = durations_words(df)
    grid: dict[str, np.ndarray] = {}
    rows, body = [], []
    for c in ctrls:
        m = np.full((len(ws), len(hs)), np.nan)
        for i, w in enumerate(ws):
            for j, h in enumerate(hs):
                g = df[(df.controller == c) & is_close(df.w, w) & is_close(df.h, h)]
                if len(g):
                    k, n = fall_count(g)
                    m[i, j] = 1 - k / n
                    rows.append({"controller": c, "half_width_m": w, "terrain_height_m": h, "runs": n,
                                 "successes": n - k, "success_rate": 1 - k / n})
        grid[c] = m
    for i, w in enumerate(ws):
        for j, h in enumerate(hs):
            cells = [f"{w:.2f}", f"{h:.2f}"]
            for c in ctrls:
                g = df[(df.controller == c) & is_close(df.w, w) & is_close(df.h, h)]
                k, n = fall_count(g)
                cells.append(f"{n - k}/{n}" if n else "–")
            body.append(cells)
    sec.table = (pd.DataFrame(rows), "Cells: runs without a fall / runs.\n\n"
                 + md_table(["foot half-width [m]", "terrain z [m]"] + [CONTROLLERS[c] for c in ctrls], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, len(ctrls), figsize=(7.2, 2.9), sharey=True, layout="constrained", squeeze=False)
        for ax, c, letter in zip(axes[0], ctrls, "abc"):
            im = ax.imshow(grid[c], origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
            for i, w in enumerate(ws):
                for j, h in enumerate(hs):
                    g = df[(df.controller == c) & is_close(df.w, w) & is_close(df.h, h)]
                    if len(g):
                        k, n = fall_count(g)
                        ax.text(j, i, f"{n - k}/{n}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(hs)), [f"{h:.2f}" for h in hs], rotation=45)
            ax.set_xlabel("terrain z dimension [m]")
            ax.set_title(f"({letter}) {CONTROLLERS[c]}", fontsize=8)
            ax.grid(False)
        axes[0, 0].set_yticks(range(len(ws)), [f"{w:.2f}" for w in ws])
        axes[0, 0].set_ylabel("foot half-width [m]")
        fig.colorbar(im, ax=axes[0].tolist(), label=f"success rate (no fall in {run_s} s) [-]", shrink=0.9)
    sec.figure = F.FigureResult(
        "fig_sens_robustness_map", "Robustness map", fig,
        f"Success rate (no fall in the {run_s} s run) over terrain z dimension x cylinder-foot half-width, one map per "
        f"controller (uneven terrain, {patch_words(df)}); cells: successes / runs.")
    words = []
    for c in ctrls:
        g = df[df.controller == c]
        k, n = fall_count(g)
        full = [w for i, w in enumerate(ws) if np.all(grid[c][i] == 1.0)]
        sec.numbers[f"success_{c}"] = 1 - k / n
        by_w = []
        for w in ws:
            gw = g[is_close(g.w, w)]
            kw, nw = fall_count(gw)
            by_w.append(f"{w:.2f} m {nw - kw}/{nw}")
        words.append(f"{CONTROLLERS[c]} succeeded in {n - k}/{n} runs ("
                     + (f"in every run from half-width {min(full):.2f} m up" if full else "no half-width in every run")
                     + "; by half-width over all heights: " + ", ".join(by_w) + ")")
    sec.finding = "; ".join(words) + "."
    return sec
