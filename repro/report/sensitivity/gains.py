"""Sensitivity sections on the controller's parameters: roll gains (A-roll), the mass M of eq. 21
(A-mass) and the one-at-a-time gain sensitivity (A-vmc-gains, A-swing-pd)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.config.schema import ExperimentConfig, RunConfig
from repro.report.sensitivity.common import (
    Section, alive_runs, fmt_ci, is_close, errorbar, estimate_of, fall_count, falls_of, fmt_num, fall_rate, base_value, controllers_of,
    experiment_config, or_words, terrains,
)
from repro.report.stats import NO_DATA, Estimate, bootstrap_diff, metric_values
from repro.report.tables import md_table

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
    exp = experiment_config("roll-gains")
    default = tuple(float(base_value(exp or RunConfig(), p.removeprefix("axis_"))) for p in (cp, cw))
    dflt = f"{default[0]:g} / {default[1]:g}"
    ters = terrains(df)
    rows, body = [], []
    est = {}
    for terrain, tlabel in ters:
        t = df[df.terrain_kind == terrain]
        ref = t[is_close(t.kp, default[0]) & is_close(t.kw, default[1])]
        for kp in kps:
            for kw in kws:
                g = t[is_close(t.kp, kp) & is_close(t.kw, kw)]
                e = {m: estimate_of(g, m) for m in ("roll_rms_deg", "mean_forward_speed_mps")}
                d = bootstrap_diff(metric_values(alive_runs(g), "roll_rms_deg"), metric_values(alive_runs(ref), "roll_rms_deg"))
                paired = g.merge(ref[["seed", "roll_rms_deg"]], on="seed", suffixes=("", "_ref"))
                pmax = float((paired.roll_rms_deg - paired.roll_rms_deg_ref).abs().max()) if len(paired) else np.nan
                est[terrain, kp, kw] = (e, d, pmax, g)
                rows.append({"terrain": terrain, "k_phi_x": kp, "k_omega_x": kw, "runs": len(g), "falls": fall_count(g)[0],
                             "roll_rms_mean": e["roll_rms_deg"].mean, "roll_rms_lo": e["roll_rms_deg"].lo,
                             "roll_rms_hi": e["roll_rms_deg"].hi, "speed_mean": e["mean_forward_speed_mps"].mean,
                             "d_roll_vs_default": d.mean, "d_roll_lo": d.lo, "d_roll_hi": d.hi,
                             "max_abs_paired_d_roll": pmax})
                body.append([tlabel, f"{kp:g}", f"{kw:g}", falls_of(g), fmt_ci(e["roll_rms_deg"], 4),
                             fmt_num(e["mean_forward_speed_mps"].mean, 4), fmt_ci(d, 4), fmt_num(pmax, 5)])
    sec.table = (pd.DataFrame(rows), md_table(
        ["terrain", "K_phi_x", "K_omega_x", "falls/runs", "roll RMS [deg]", "speed [m/s]",
         f"Δ roll RMS vs {dflt.replace(' ', '')} [deg]", "max per-seed |Δ| [deg]"], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.0), layout="constrained")
        shades = ["#9ecae1", "#4292c6", "#08306b"]
        for ax, (terrain, tlabel), letter in zip(axes, ters, "ab"):
            for j, kw in enumerate(kws):
                ests = [est[terrain, kp, kw][0]["roll_rms_deg"] for kp in kps]
                errorbar(ax, np.arange(len(kps)) + (j - 1) * 0.12, ests, shades[j % 3], "os^"[j % 3],
                          f"K_omega_x = {kw:g} N m s/rad", ls="none")
            ref_key = (terrain, default[0], default[1])
            ref_mean = est[ref_key][0]["roll_rms_deg"].mean if ref_key in est else np.nan
            if math.isfinite(ref_mean):  # the no-effect band: the scale at which a change would count
                ax.axhspan(ref_mean - ROLL_TOL_DEG, ref_mean + ROLL_TOL_DEG, color="#999999", alpha=0.18, lw=0,
                           label=f"default {dflt} ± {ROLL_TOL_DEG} deg (no-effect tolerance)")
                ax.set_ylim(max(0.0, ref_mean - 2 * ROLL_TOL_DEG) if ref_mean - 2 * ROLL_TOL_DEG > 0 else -0.005,
                            ref_mean + 2 * ROLL_TOL_DEG)
            ax.set_xticks(range(len(kps)), [f"{kp:g}" for kp in kps])
            ax.set(xlabel="K_phi_x [N m/rad]", ylabel="roll RMS [deg]", title=f"({letter}) {tlabel}")
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_roll_gains", "Roll gains", fig,
        f"Roll gains of eq. 23: roll RMS (mean and 95 % bootstrap CI over seeds) of the {controllers_of(df)} on the "
        f"{len(kps)} x {len(kws)} grid K_phi_x x K_omega_x (default {dflt}); a roll controller that acts would move "
        "these points.")
    words = []
    for terrain, tlabel in ters:
        cells = [v for k, v in est.items() if k[0] == terrain]
        means = [v[0]["roll_rms_deg"].mean for v in cells]
        dmax = max((abs(v[1].mean) for v in cells if math.isfinite(v[1].mean)), default=float("nan"))
        pmax = max((v[2] for v in cells if math.isfinite(v[2])), default=float("nan"))
        sec.numbers[f"roll_min_{terrain}"], sec.numbers[f"roll_max_{terrain}"] = min(means), max(means)
        sec.numbers[f"max_abs_d_{terrain}"], sec.numbers[f"max_paired_{terrain}"] = dmax, pmax
        words.append(f"{tlabel}: roll RMS {min(means):.3f}-{max(means):.3f} deg over the grid, largest change of the "
                     f"mean against the default {dmax:.4f} deg, largest per-seed change {pmax:.5f} deg")
    falls = sum(fall_count(v[3])[0] for v in est.values())
    sec.numbers["falls"] = falls
    worst = max(sec.numbers[f"max_abs_d_{t}"] for t, _ in ters)
    paired = max(sec.numbers[f"max_paired_{t}"] for t, _ in ters)
    sec.numbers["max_abs_d"], sec.numbers["max_paired"] = worst, paired
    verdict = "within" if paired <= ROLL_TOL_DEG else "outside"
    span = f"{min(kps) / default[0]:g} to {max(kps) / default[0]:g}x" if default[0] else f"{min(kps):g} to {max(kps):g}"
    sec.finding = (f"Roll gains from {span} the default change the roll RMS of a run by at most {paired:.4f} deg "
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
    from repro.model.robot import total_mass

    models = [m for m in ("whole_robot", "trunk") if (df[col] == m).any()]
    robot = base_value(experiment_config("mass-model") or RunConfig(), "robot")  # M of each model, as the runs used it
    mlabel = {"whole_robot": f"whole robot ({total_mass(robot):g} kg)", "trunk": f"trunk ({robot.trunk_mass:g} kg)"}
    ters = terrains(df)
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    metrics = (("fell", "fall rate [-]", 2), ("mean_forward_speed_mps", "forward speed [m/s]", 3),
               ("roll_rms_deg", "roll RMS [deg]", 2), ("pitch_rms_deg", "pitch RMS [deg]", 2))
    rows, body, est = [], [], {}
    for terrain, tlabel in ters:
        for c in ctrls:
            for mm in models:
                g = df[(df.terrain_kind == terrain) & (df.controller == c) & (df[col] == mm)]
                e = {m: (fall_rate(g) if m == "fell" else estimate_of(g, m)) for m, _, _ in metrics}
                est[terrain, c, mm] = (e, g)
                rows += [{"terrain": terrain, "controller": c, "mass_model": mm, "metric": m, "mean": x.mean,
                          "ci_lo": x.lo, "ci_hi": x.hi, "n": x.n} for m, x in e.items()]
                body.append([tlabel, CONTROLLERS[c], mlabel[mm], falls_of(g)] + [fmt_ci(e[m], d) for m, _, d in metrics[1:]])
    sec.table = (pd.DataFrame(rows), md_table(["terrain", "controller", "M", "falls/runs"] + [lab for _, lab, _ in metrics[1:]],
                                         body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 4, figsize=(7.2, 4.6), sharex=True, layout="constrained")
        xs = np.arange(len(models))
        for r, (terrain, tlabel) in enumerate(ters):
            for k, c in enumerate(ctrls):
                for col_i, (m, lab, _) in enumerate(metrics):
                    errorbar(axes[r, col_i], xs + (k - 0.5) * 0.12, [est[terrain, c, mm][0][m] for mm in models],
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
    for terrain, tlabel in ters:
        if ("proposed" in ctrls) and len(models) == 2:
            (ew, gw), (et, gt) = est[terrain, "proposed", "whole_robot"], est[terrain, "proposed", "trunk"]
            v = bootstrap_diff(metric_values(alive_runs(gt), "mean_forward_speed_mps"),
                               metric_values(alive_runs(gw), "mean_forward_speed_mps"))
            sec.numbers[f"speed_whole_{terrain}"] = ew["mean_forward_speed_mps"].mean
            sec.numbers[f"speed_trunk_{terrain}"] = et["mean_forward_speed_mps"].mean
            words.append(f"{tlabel}: {fmt_ci(et['mean_forward_speed_mps'], 3)} m/s with the trunk mass against "
                         f"{fmt_ci(ew['mean_forward_speed_mps'], 3)} m/s with the whole robot (Δ {fmt_ci(v, 3)} m/s), roll "
                         f"RMS {fmt_ci(et['roll_rms_deg'], 2)} vs {fmt_ci(ew['roll_rms_deg'], 2)} deg, falls {falls_of(gt)} vs "
                         f"{falls_of(gw)}")
    if "vmc_fixed_swing" in ctrls and len(models) == 2:
        words.append("baseline (ii) falls, trunk vs whole robot: " + ", ".join(
            f"{tl} {falls_of(est[t, 'vmc_fixed_swing', 'trunk'][1])} vs {falls_of(est[t, 'vmc_fixed_swing', 'whole_robot'][1])}"
            for t, tl in ters))
    sec.finding = "Proposed controller — " + "; ".join(words) + "." if words else ""
    return sec


# ---------------------------------------------------------------- 6. gain sensitivity


# Display names of the gains in tables and figures (path -> (key in the table, label)); values, defaults and
# which gains are varied come from experiments/gain-sensitivity.yaml and the schema.
GAIN_NAMES: dict[str, tuple[str, str]] = {
    "controller.vmc.k_vx": ("k_vx", "K_vx"),
    "controller.vmc.k_h": ("k_h", "K_h"),
    "controller.vmc.k_vz": ("k_vz", "K_vz"),
    "controller.vmc.k_psi_y": ("k_psi_y", "K_psi_y"),
    "controller.vmc.k_omega_y": ("k_omega_y", "K_omega_y"),
    "controller.vmc.k_omega_z": ("k_omega_z", "K_omega_z"),
    "controller.swing_pd.kp": ("swing_kp", "swing kp"),
    "controller.swing_pd.kd": ("swing_kd", "swing kd"),
}


@dataclass(frozen=True)
class Gain:
    key: str  # in the table: "k_vx"
    path: str  # dotted RunConfig path, the summary's axis column without "axis_"
    label: str
    default: float  # the base run's value: the schema default where the experiment sets none
    values: tuple[float, ...]  # the one-at-a-time values of the experiment file

    def factor(self, value: float) -> float:
        return value / self.default if self.default else math.nan


def gains(exp: ExperimentConfig | None = None) -> dict[str, Gain]:
    """The gains the gain-sensitivity experiment varies one at a time, in its file's order."""
    from repro.config.experiment import one_at_a_time_values

    exp = exp or experiment_config("gain-sensitivity")
    if exp is None:
        return {}
    out = {}
    for path, values in one_at_a_time_values(exp).items():
        key, label = GAIN_NAMES.get(path, (path.removeprefix("controller.").replace(".", "_"), path.rsplit(".", 1)[-1]))
        out[key] = Gain(key, path, label, float(base_value(exp, path)), tuple(float(v) for v in values))
    return out


def _times(factors: list[float]) -> str:
    """'halved or doubled' in figures' words: 'multiplied by 0.5 or 2'."""
    return "multiplied by " + or_words([f"{f:g}" for f in factors])


def gain_sensitivity(data: RunsData, exp: ExperimentConfig | None = None) -> Section:
    """One-at-a-time gain changes against the reference run at the base values (exp: the experiment file,
    read from experiments/ by default)."""
    sec = Section("gain-sensitivity", "Gain sensitivity (A-vmc-gains, A-swing-pd)", "gain-sensitivity")
    df = data.summary("gain-sensitivity")
    named = gains(exp)
    present = {g: v for g, v in named.items() if f"axis_{v.path}" in df.columns}
    if len(df) == 0 or not present:
        return sec
    at_default = np.ones(len(df), dtype=bool)  # the reference: every varied gain at its base value
    for v in present.values():
        at_default &= is_close(df[f"axis_{v.path}"], v.default)
    ref = df[at_default]
    ters = terrains(df)
    factors = sorted({round(v.factor(x), 9) for v in present.values() for x in v.values})
    metrics = (("mean_forward_speed_mps", "Δ forward speed [m/s]", 3), ("roll_rms_deg", "Δ roll RMS [deg]", 3),
               ("fell", "Δ fall rate [-]", 2))
    rows, body = [], []
    delta: dict[tuple, Estimate] = {}
    for terrain, tlabel in ters:
        r = ref[ref.terrain_kind == terrain]
        for g, gain in present.items():
            for value in gain.values:
                factor = round(gain.factor(value), 9)
                v = df[(df.terrain_kind == terrain) & is_close(df[f"axis_{gain.path}"], value)]
                cells = [tlabel, f"{gain.label} x{factor:g} ({value:g})", falls_of(v)]
                row = {"terrain": terrain, "gain": g, "factor": factor, "value": value, "runs": len(v),
                       "falls": fall_count(v)[0]}
                for m, mlab, dig in metrics:
                    alive = m != "fell"
                    e = bootstrap_diff(metric_values(alive_runs(v) if alive else v, m), metric_values(alive_runs(r) if alive else r, m))
                    delta[terrain, g, factor, m] = e
                    row.update({f"d_{m}_mean": e.mean, f"d_{m}_lo": e.lo, f"d_{m}_hi": e.hi})
                    cells.append(fmt_ci(e, dig))
                rows.append(row)
                body.append(cells)
        body.append([tlabel, "reference (defaults)", falls_of(r), fmt_ci(estimate_of(r, "mean_forward_speed_mps"), 3) + " m/s",
                     fmt_ci(estimate_of(r, "roll_rms_deg"), 3) + " deg", fmt_ci(fall_rate(r), 2)])
    sec.table = (pd.DataFrame(rows), "Changes against the reference at the defaults (its absolute values in the "
                 "reference rows); mean [95 % CI] of the difference over seeds.\n\n"
                 + md_table(["terrain", "gain", "falls/runs"] + [lab for _, lab, _ in metrics], body))

    def impact(g: str) -> float:  # ordering: the largest standardised change of any metric, either terrain
        vals = []
        for m, scale in (("mean_forward_speed_mps", 0.05), ("roll_rms_deg", 0.5), ("fell", 0.2)):
            for t, _ in ters:
                for f in factors:
                    e = delta.get((t, g, f, m), NO_DATA)
                    if math.isfinite(e.mean):
                        vals.append(abs(e.mean) / scale)
        return max(vals, default=0.0)

    order = sorted(present, key=impact)  # bottom to top: most influential at the top
    palette = ("#6baed6", "#b2182b", "#41ab5d", "#fdae6b")  # below the default: blue; above: red
    width = 0.68 / max(1, len(factors))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(7.2, 5.6), sharey=True, layout="constrained")
        y = np.arange(len(order))
        for r_i, (terrain, tlabel) in enumerate(ters):
            for c_i, (m, mlab, _) in enumerate(metrics):
                ax = axes[r_i, c_i]
                for k, factor in enumerate(factors):
                    off, color = (k - (len(factors) - 1) / 2) * width, palette[k % len(palette)]
                    es = [delta.get((terrain, g, factor, m), NO_DATA) for g in order]
                    mean = np.array([e.mean if math.isfinite(e.mean) else 0.0 for e in es])
                    lo = np.array([e.lo if e.has_ci else e.mean for e in es], dtype=float)
                    hi = np.array([e.hi if e.has_ci else e.mean for e in es], dtype=float)
                    err = np.nan_to_num(np.vstack([mean - lo, hi - mean]), nan=0.0).clip(min=0)
                    ax.barh(y + off, mean, height=width, color=color, xerr=err, error_kw={"lw": 0.8, "capsize": 1.5},
                            label=f"gain x{factor:g}")
                    for yi, e in zip(y, es):
                        if not math.isfinite(e.mean):
                            ax.text(0.02, yi + off, "all fell", fontsize=6.5, va="center", ha="left",
                                    transform=ax.get_yaxis_transform(), color=color)
                ax.axvline(0, color="k", lw=0.8)
                ax.set_title(f"({'abcdef'[3 * r_i + c_i]}) {mlab.split(' [')[0]}, {tlabel}", fontsize=8)
                ax.set_xlabel(mlab)
            axes[r_i, 0].set_yticks(y, [f"{named[g].label} ({named[g].default:g})" for g in order])
        F._figure_legend(fig, axes.flat)
    sec.figure = F.FigureResult(
        "fig_sens_gain_tornado", "Gain sensitivity", fig,
        "Tornado chart: change of forward speed and roll RMS (runs that did not fall) and of the fall rate when "
        f"one gain is {_times(factors)}, against the reference at the defaults (in brackets), {controllers_of(df)}; "
        f"mean difference and 95 % bootstrap CI over {ref.seed.nunique() if 'seed' in ref else 0} seeds. Gains "
        "sorted by their largest change, most influential at the top.")
    top = order[::-1]
    keys = [(t, g, f) for t, _ in ters for g in present for f in factors if (t, g, f, metrics[0][0]) in delta]

    def biggest(m: str) -> tuple[str, str, float, float]:
        best = max(keys, key=lambda k: abs(delta[k[0], k[1], k[2], m].mean) if math.isfinite(delta[k[0], k[1], k[2], m].mean) else -1)
        return best[1], best[0], best[2], delta[best[0], best[1], best[2], m].mean

    gv, tv, fv, dv = biggest("mean_forward_speed_mps")
    gr, tr, fr, dr = biggest("roll_rms_deg")
    fall_rows = [rw for rw in rows if rw["falls"] > 0]
    sec.numbers.update(max_d_speed=dv, max_d_roll=dr, n_variants_with_falls=len(fall_rows))
    ref_falls = fall_count(ref)
    sec.finding = (
        f"Ranked by their largest change: {', '.join(named[g].label for g in top[:3])} matter most. The largest speed "
        f"change is {dv:+.3f} m/s ({named[gv].label} x{fv:g}, {tv}), the largest roll-RMS change {dr:+.3f} deg "
        f"({named[gr].label} x{fr:g}, {tr}); "
        + (("variants that fell: " + ", ".join(f"{named[rw['gain']].label} x{rw['factor']:g} {rw['terrain']} "
                                             f"{rw['falls']}/{rw['runs']}" for rw in fall_rows))
           if fall_rows else "no variant fell")
        + f" (reference: {ref_falls[0]}/{ref_falls[1]} fell).")
    return sec
