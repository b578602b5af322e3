"""Sensitivity sections on the controller's parameters: roll gains (A-roll), the mass M of eq. 21
(A-mass) and the one-at-a-time gain sensitivity (A-vmc-gains, A-swing-pd)."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import (
    GAINS, TERRAINS, Section, _alive, _ci, _close, _errorbar, _est, _falls, _kn, _num, _rate,
)
from repro.report.stats import NO_DATA, Estimate, bootstrap_diff, metric_values
from repro.report.tables import _md

ROLL_TOL_DEG = 0.05  # the a-priori "no effect" tolerance of the roll-gains claim (reports/claims.yaml)


# ---------------------------------------------------------------- 3. roll gains


def roll_gains(data: RunsData) -> Section:
    sec = Section("roll-gains", "Roll gains K_phi_x, K_omega_x (A-roll)", "roll-gains")
    df = data.summary("roll-gains")
    cp, cw = "axis_controller.vmc.k_phi_x", "axis_controller.vmc.k_omega_x"
    if len(df) == 0 or cp not in df.columns or cw not in df.columns:
        return sec
    df = df.assign(kp=pd.to_numeric(df[cp]), kw=pd.to_numeric(df[cw]))
    kps, kws = sorted(df.kp.unique()), sorted(df.kw.unique())
    default = (600.0, 60.0)
    rows, body = [], []
    est = {}
    for terrain, tlabel in TERRAINS:
        t = df[df.terrain_kind == terrain]
        ref = t[_close(t.kp, default[0]) & _close(t.kw, default[1])]
        for kp in kps:
            for kw in kws:
                g = t[_close(t.kp, kp) & _close(t.kw, kw)]
                e = {m: _est(g, m) for m in ("roll_rms_deg", "mean_forward_speed_mps")}
                d = bootstrap_diff(metric_values(_alive(g), "roll_rms_deg"), metric_values(_alive(ref), "roll_rms_deg"))
                paired = g.merge(ref[["seed", "roll_rms_deg"]], on="seed", suffixes=("", "_ref"))
                pmax = float((paired.roll_rms_deg - paired.roll_rms_deg_ref).abs().max()) if len(paired) else np.nan
                est[terrain, kp, kw] = (e, d, pmax, g)
                rows.append({"terrain": terrain, "k_phi_x": kp, "k_omega_x": kw, "runs": len(g), "falls": _falls(g)[0],
                             "roll_rms_mean": e["roll_rms_deg"].mean, "roll_rms_lo": e["roll_rms_deg"].lo,
                             "roll_rms_hi": e["roll_rms_deg"].hi, "speed_mean": e["mean_forward_speed_mps"].mean,
                             "d_roll_vs_default": d.mean, "d_roll_lo": d.lo, "d_roll_hi": d.hi,
                             "max_abs_paired_d_roll": pmax})
                body.append([tlabel, f"{kp:g}", f"{kw:g}", _kn(g), _ci(e["roll_rms_deg"], 4),
                             _num(e["mean_forward_speed_mps"].mean, 4), _ci(d, 4), _num(pmax, 5)])
    sec.table = (pd.DataFrame(rows), _md(
        ["terrain", "K_phi_x", "K_omega_x", "falls/runs", "roll RMS [deg]", "speed [m/s]",
         "Δ roll RMS vs 600/60 [deg]", "max per-seed |Δ| [deg]"], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.0), layout="constrained")
        shades = ["#9ecae1", "#4292c6", "#08306b"]
        for ax, (terrain, tlabel), letter in zip(axes, TERRAINS, "ab"):
            for j, kw in enumerate(kws):
                ests = [est[terrain, kp, kw][0]["roll_rms_deg"] for kp in kps]
                _errorbar(ax, np.arange(len(kps)) + (j - 1) * 0.12, ests, shades[j % 3], "os^"[j % 3],
                          f"K_omega_x = {kw:g} N m s/rad", ls="none")
            ref_key = (terrain, default[0], default[1])
            ref_mean = est[ref_key][0]["roll_rms_deg"].mean if ref_key in est else np.nan
            if math.isfinite(ref_mean):  # the no-effect band: the scale at which a change would count
                ax.axhspan(ref_mean - ROLL_TOL_DEG, ref_mean + ROLL_TOL_DEG, color="#999999", alpha=0.18, lw=0,
                           label=f"default 600 / 60 ± {ROLL_TOL_DEG} deg (no-effect tolerance)")
                ax.set_ylim(max(0.0, ref_mean - 2 * ROLL_TOL_DEG) if ref_mean - 2 * ROLL_TOL_DEG > 0 else -0.005,
                            ref_mean + 2 * ROLL_TOL_DEG)
            ax.set_xticks(range(len(kps)), [f"{kp:g}" for kp in kps])
            ax.set(xlabel="K_phi_x [N m/rad]", ylabel="roll RMS [deg]", title=f"({letter}) {tlabel}")
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_roll_gains", "Roll gains", fig,
        "Roll gains of eq. 23: roll RMS (mean and 95 % bootstrap CI over seeds) of the proposed controller on the "
        "3 x 3 grid K_phi_x x K_omega_x (default 600 / 60); a roll controller that acts would move these points.")
    words = []
    for terrain, tlabel in TERRAINS:
        cells = [v for k, v in est.items() if k[0] == terrain]
        means = [v[0]["roll_rms_deg"].mean for v in cells]
        dmax = max((abs(v[1].mean) for v in cells if math.isfinite(v[1].mean)), default=float("nan"))
        pmax = max((v[2] for v in cells if math.isfinite(v[2])), default=float("nan"))
        sec.numbers[f"roll_min_{terrain}"], sec.numbers[f"roll_max_{terrain}"] = min(means), max(means)
        sec.numbers[f"max_abs_d_{terrain}"], sec.numbers[f"max_paired_{terrain}"] = dmax, pmax
        words.append(f"{tlabel}: roll RMS {min(means):.3f}-{max(means):.3f} deg over the grid, largest change of the "
                     f"mean against the default {dmax:.4f} deg, largest per-seed change {pmax:.5f} deg")
    falls = sum(_falls(v[3])[0] for v in est.values())
    sec.numbers["falls"] = falls
    worst = max(sec.numbers[f"max_abs_d_{t}"] for t, _ in TERRAINS)
    paired = max(sec.numbers[f"max_paired_{t}"] for t, _ in TERRAINS)
    sec.numbers["max_abs_d"], sec.numbers["max_paired"] = worst, paired
    verdict = "within" if paired <= ROLL_TOL_DEG else "outside"
    sec.finding = (f"Roll gains from 0 to 3x the default change the roll RMS of a run by at most {paired:.4f} deg "
                   f"against the same seed at the default (the mean over seeds by at most {worst:.4f} deg), {verdict} "
                   f"the ±{ROLL_TOL_DEG} deg no-effect tolerance: " + "; ".join(words)
                   + f"; {falls} of {len(df)} runs fell. (The roll terms of eq. 23 act through lateral foot forces, "
                   "which legs with pitch joints alone cannot exert: A-roll.)")
    return sec


# ---------------------------------------------------------------- 4. mass model


def mass_model(data: RunsData) -> Section:
    sec = Section("mass-model", "M in eq. 21: whole robot or trunk (A-mass)", "mass-model")
    df = data.summary("mass-model")
    col = "axis_controller.vmc.mass_model"
    if len(df) == 0 or col not in df.columns:
        return sec
    models = [m for m in ("whole_robot", "trunk") if (df[col] == m).any()]
    mlabel = {"whole_robot": "whole robot (91 kg)", "trunk": "trunk (55 kg)"}
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    metrics = (("fell", "fall rate [-]", 2), ("mean_forward_speed_mps", "forward speed [m/s]", 3),
               ("roll_rms_deg", "roll RMS [deg]", 2), ("pitch_rms_deg", "pitch RMS [deg]", 2))
    rows, body, est = [], [], {}
    for terrain, tlabel in TERRAINS:
        for c in ctrls:
            for mm in models:
                g = df[(df.terrain_kind == terrain) & (df.controller == c) & (df[col] == mm)]
                e = {m: (_rate(g) if m == "fell" else _est(g, m)) for m, _, _ in metrics}
                est[terrain, c, mm] = (e, g)
                rows += [{"terrain": terrain, "controller": c, "mass_model": mm, "metric": m, "mean": x.mean,
                          "ci_lo": x.lo, "ci_hi": x.hi, "n": x.n} for m, x in e.items()]
                body.append([tlabel, CONTROLLERS[c], mlabel[mm], _kn(g)] + [_ci(e[m], d) for m, _, d in metrics[1:]])
    sec.table = (pd.DataFrame(rows), _md(["terrain", "controller", "M", "falls/runs"] + [lab for _, lab, _ in metrics[1:]],
                                         body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 4, figsize=(7.2, 4.6), sharex=True, layout="constrained")
        xs = np.arange(len(models))
        for r, (terrain, tlabel) in enumerate(TERRAINS):
            for k, c in enumerate(ctrls):
                for col_i, (m, lab, _) in enumerate(metrics):
                    _errorbar(axes[r, col_i], xs + (k - 0.5) * 0.12, [est[terrain, c, mm][0][m] for mm in models],
                              F.COLORS[c], F.MARKERS[c], CONTROLLERS[c])
            for col_i, (m, lab, _) in enumerate(metrics):
                axes[r, col_i].set_ylabel(lab)
                axes[r, col_i].set_title(f"({'abcdefgh'[4 * r + col_i]}) {lab.split(' [')[0]}, {tlabel}", fontsize=8)
                axes[r, col_i].set_xlim(-0.5, len(models) - 0.5)
            axes[r, 0].set_ylim(-0.05, 1.05)
        for ax in axes[-1]:
            ax.set_xticks(xs, [mlabel[m].replace(" (", "\n(") for m in models])
            ax.set_xlabel("M in eq. 21")
        F._figure_legend(fig, axes.flat)
    sec.figure = F.FigureResult(
        "fig_sens_mass_model", "Mass model", fig,
        "M in eq. 21 (the gravity term of the virtual force): whole robot against trunk only; mean and 95 % "
        "bootstrap CI over seeds (speed, roll, pitch over the runs that did not fall).")
    words = []
    for terrain, tlabel in TERRAINS:
        if ("proposed" in ctrls) and len(models) == 2:
            (ew, gw), (et, gt) = est[terrain, "proposed", "whole_robot"], est[terrain, "proposed", "trunk"]
            v = bootstrap_diff(metric_values(_alive(gt), "mean_forward_speed_mps"),
                               metric_values(_alive(gw), "mean_forward_speed_mps"))
            sec.numbers[f"speed_whole_{terrain}"] = ew["mean_forward_speed_mps"].mean
            sec.numbers[f"speed_trunk_{terrain}"] = et["mean_forward_speed_mps"].mean
            words.append(f"{tlabel}: {_ci(et['mean_forward_speed_mps'], 3)} m/s with the trunk mass against "
                         f"{_ci(ew['mean_forward_speed_mps'], 3)} m/s with the whole robot (Δ {_ci(v, 3)} m/s), roll "
                         f"RMS {_ci(et['roll_rms_deg'], 2)} vs {_ci(ew['roll_rms_deg'], 2)} deg, falls {_kn(gt)} vs "
                         f"{_kn(gw)}")
    if "vmc_fixed_swing" in ctrls and len(models) == 2:
        words.append("baseline (ii) falls, trunk vs whole robot: " + ", ".join(
            f"{tl} {_kn(est[t, 'vmc_fixed_swing', 'trunk'][1])} vs {_kn(est[t, 'vmc_fixed_swing', 'whole_robot'][1])}"
            for t, tl in TERRAINS))
    sec.finding = "Proposed controller — " + "; ".join(words) + "." if words else ""
    return sec


# ---------------------------------------------------------------- 6. gain sensitivity


def gain_sensitivity(data: RunsData) -> Section:
    sec = Section("gain-sensitivity", "Gain sensitivity (A-vmc-gains, A-swing-pd)", "gain-sensitivity")
    ref = data.summary("gain-sensitivity")
    if len(ref) == 0:
        return sec
    present = {g: data.summary(f"gain-sensitivity-{g}") for g in GAINS}
    present = {g: d for g, d in present.items() if len(d) and f"axis_{GAINS[g][0]}" in d.columns}
    if not present:
        return sec
    metrics = (("mean_forward_speed_mps", "Δ forward speed [m/s]", 3), ("roll_rms_deg", "Δ roll RMS [deg]", 3),
               ("fell", "Δ fall rate [-]", 2))
    rows, body = [], []
    delta: dict[tuple, Estimate] = {}
    for terrain, tlabel in TERRAINS:
        r = ref[ref.terrain_kind == terrain]
        for g, d in present.items():
            path, lab, default = GAINS[g]
            for factor in (0.5, 2.0):
                v = d[(d.terrain_kind == terrain) & _close(d[f"axis_{path}"], default * factor)]
                cells = [tlabel, f"{lab} x{factor:g} ({default * factor:g})", _kn(v)]
                row = {"terrain": terrain, "gain": g, "factor": factor, "value": default * factor, "runs": len(v),
                       "falls": _falls(v)[0]}
                for m, mlab, dig in metrics:
                    alive = m != "fell"
                    e = bootstrap_diff(metric_values(_alive(v) if alive else v, m), metric_values(_alive(r) if alive else r, m))
                    delta[terrain, g, factor, m] = e
                    row.update({f"d_{m}_mean": e.mean, f"d_{m}_lo": e.lo, f"d_{m}_hi": e.hi})
                    cells.append(_ci(e, dig))
                rows.append(row)
                body.append(cells)
        body.append([tlabel, "reference (defaults)", _kn(r), _ci(_est(r, "mean_forward_speed_mps"), 3) + " m/s",
                     _ci(_est(r, "roll_rms_deg"), 3) + " deg", _ci(_rate(r), 2)])
    sec.table = (pd.DataFrame(rows), "Changes against the reference at the defaults (its absolute values in the "
                 "reference rows); mean [95 % CI] of the difference over seeds.\n\n"
                 + _md(["terrain", "gain", "falls/runs"] + [lab for _, lab, _ in metrics], body))

    def impact(g: str) -> float:  # ordering: the largest standardised change of any metric, either terrain
        vals = []
        for m, scale in (("mean_forward_speed_mps", 0.05), ("roll_rms_deg", 0.5), ("fell", 0.2)):
            for t, _ in TERRAINS:
                for f in (0.5, 2.0):
                    e = delta.get((t, g, f, m), NO_DATA)
                    if math.isfinite(e.mean):
                        vals.append(abs(e.mean) / scale)
        return max(vals, default=0.0)

    order = sorted(present, key=impact)  # bottom to top: most influential at the top
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(7.2, 5.6), sharey=True, layout="constrained")
        y = np.arange(len(order))
        for r_i, (terrain, tlabel) in enumerate(TERRAINS):
            for c_i, (m, mlab, _) in enumerate(metrics):
                ax = axes[r_i, c_i]
                for factor, off, color in ((0.5, -0.18, "#6baed6"), (2.0, 0.18, "#b2182b")):
                    es = [delta[terrain, g, factor, m] for g in order]
                    mean = np.array([e.mean if math.isfinite(e.mean) else 0.0 for e in es])
                    lo = np.array([e.lo if e.has_ci else e.mean for e in es], dtype=float)
                    hi = np.array([e.hi if e.has_ci else e.mean for e in es], dtype=float)
                    err = np.nan_to_num(np.vstack([mean - lo, hi - mean]), nan=0.0).clip(min=0)
                    ax.barh(y + off, mean, height=0.34, color=color, xerr=err, error_kw={"lw": 0.8, "capsize": 1.5},
                            label=f"gain x{factor:g}")
                    for yi, e in zip(y, es):
                        if not math.isfinite(e.mean):
                            ax.text(0.02, yi + off, "all fell", fontsize=6.5, va="center", ha="left",
                                    transform=ax.get_yaxis_transform(), color=color)
                ax.axvline(0, color="k", lw=0.8)
                ax.set_title(f"({'abcdef'[3 * r_i + c_i]}) {mlab.split(' [')[0]}, {tlabel}", fontsize=8)
                ax.set_xlabel(mlab)
            axes[r_i, 0].set_yticks(y, [f"{GAINS[g][1]} ({GAINS[g][2]:g})" for g in order])
        F._figure_legend(fig, axes.flat)
    sec.figure = F.FigureResult(
        "fig_sens_gain_tornado", "Gain sensitivity", fig,
        "Tornado chart: change of forward speed and roll RMS (runs that did not fall) and of the fall rate when "
        "one gain is halved or doubled, against the reference at the defaults (in brackets), proposed controller; "
        "mean difference and 95 % bootstrap CI over seeds. Gains sorted by their largest change, most influential "
        "at the top.")
    top = order[::-1]

    def biggest(m: str) -> tuple[str, str, float, float]:
        best = max(((t, g, f) for t, _ in TERRAINS for g in present for f in (0.5, 2.0)),
                   key=lambda k: abs(delta[k[0], k[1], k[2], m].mean) if math.isfinite(delta[k[0], k[1], k[2], m].mean) else -1)
        return best[1], best[0], best[2], delta[best[0], best[1], best[2], m].mean

    gv, tv, fv, dv = biggest("mean_forward_speed_mps")
    gr, tr, fr, dr = biggest("roll_rms_deg")
    fall_rows = [rw for rw in rows if rw["falls"] > 0]
    sec.numbers.update(max_d_speed=dv, max_d_roll=dr, n_variants_with_falls=len(fall_rows))
    ref_falls = _falls(ref)
    sec.finding = (
        f"Ranked by their largest change: {', '.join(GAINS[g][1] for g in top[:3])} matter most. The largest speed "
        f"change is {dv:+.3f} m/s ({GAINS[gv][1]} x{fv:g}, {tv}), the largest roll-RMS change {dr:+.3f} deg "
        f"({GAINS[gr][1]} x{fr:g}, {tr}); "
        + (("variants that fell: " + ", ".join(f"{GAINS[rw['gain']][1]} x{rw['factor']:g} {rw['terrain']} "
                                             f"{rw['falls']}/{rw['runs']}" for rw in fall_rows))
           if fall_rows else "no variant fell")
        + f" (reference: {ref_falls[0]}/{ref_falls[1]} fell).")
    return sec
