"""Sensitivity sections on the gait: the stop time μ of the swing (Sec. 3.3) and the pace gait (Q
singular, least squares)."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.metrics.events import IMPACT_WINDOW_S
from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import (
    Section, fallers, fmt_ci, is_close, errorbar, estimate_of, fall_count, falls_of, fall_rate, controllers_of, ground_words,
)
from repro.report.stats import bootstrap_ci, bootstrap_diff, metric_values
from repro.report.tables import md_table


# ---------------------------------------------------------------- 2. stop time


def stop_time(data: RunsData) -> Section:
    sec = Section("stop-time", "Stop time μ of the swing (Sec. 3.3)", "stop-time")
    df = data.summary("stop-time")
    col, switch_col = "axis_swing.mu", "axis_gait.stance_on_contact"
    if len(df) == 0 or col not in df.columns:
        return sec
    on = df[switch_col].astype(bool) if switch_col in df.columns else pd.Series(False, index=df.index)
    df = df.assign(mu=pd.to_numeric(df[col]), on_contact=on.to_numpy())
    mus = sorted(df.mu.unique())
    gaits = [(False, "timed gait (paper)", F.COLORS["proposed"], "o"), (True, "stance on contact", "#b2182b", "s")]
    gaits = [g for g in gaits if (df.on_contact == g[0]).any()]
    metrics = (("touchdown_in_stop_fraction", "touchdowns in the stop segment [-]", 2),
               ("touchdown_speed_mps", "touchdown speed [m/s]", 3),
               ("touchdown_impact_n", "touchdown peak − stance load [N]", 0),
               ("touchdown_force_rate_n_per_s", "touchdown force rate [N/s]", 0))  # fmt: skip

    def cell(sw: bool, mu: float) -> pd.DataFrame:
        return df[(df.on_contact == sw).to_numpy() & np.asarray(is_close(df.mu, mu))]

    est = {(sw, mu, m): estimate_of(cell(sw, mu), m, alive=False) for sw, *_ in gaits for mu in mus for m, _, _ in metrics}
    rows = [{"stance_on_contact": sw, "mu": mu, "metric": m, "mean": e.mean, "ci_lo": e.lo, "ci_hi": e.hi, "n": e.n}
            for (sw, mu, m), e in est.items()]  # fmt: skip
    body = [[lab, f"{mu:g}", falls_of(cell(sw, mu))] + [fmt_ci(est[sw, mu, m], d) for m, _, d in metrics]
            for sw, lab, _, _ in gaits for mu in mus]  # fmt: skip
    sec.table = (pd.DataFrame(rows), md_table(["gait", "μ", "falls/runs"] + [lab for _, lab, _ in metrics], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 4, figsize=(9.6, 2.7), layout="constrained")
        for ax, (m, lab, _), letter in zip(axes, metrics, "abcd"):
            for k, (sw, glab, color, marker) in enumerate(gaits):
                dx = 0.004 * (k - 0.5)
                for mu in mus:  # every run, beside its cell's mean and CI
                    y = pd.to_numeric(cell(sw, mu)[m], errors="coerce").dropna()
                    ax.plot(np.full(len(y), mu + 3 * dx), y, ".", color=color, alpha=0.35, ms=3)
                errorbar(ax, [mu + dx for mu in mus], [est[sw, mu, m] for mu in mus], color, marker, glab)
            ax.axvline(0.05, color="#777777", lw=0.8, ls=":", label="paper's μ = 1/20")
            ax.set(xlabel="stop-time scale μ [-]", title=f"({letter}) {lab.split(' [')[0]}")
            ax.set_ylabel(lab)
            ax.set_xticks(mus)
        F._figure_legend(fig, axes)
    n = df.groupby(["on_contact", "mu"]).size()
    sec.figure = F.FigureResult(
        "fig_sens_stop_time", "Stop time", fig,
        f"Stop time T_p = μT_y (eq. 3), {controllers_of(df)} on {ground_words(df)}, with the paper's timed gait and "
        f"with stance on contact: (a) the fraction of touchdowns after the stop segment has begun (where it can act), "
        f"(b) the foot's vertical speed at the first physics step of contact, (c) the touchdown force peak "
        f"({IMPACT_WINDOW_S * 1e3:g} ms window) minus the leg's steady stance load, (d) the peak force rate; every run "
        f"(dots) and the mean with its 95 % bootstrap CI (n = {n.min()}-{n.max()} seeds); μ = 0 is the composite cycloid of ref. [12].")
    m05 = next((m for m in mus if abs(m - 0.05) < 1e-9), None)
    if 0.0 in mus and m05 is not None:
        words = []
        for sw, glab, _, _ in gaits:
            i0, i5 = est[sw, 0.0, "touchdown_impact_n"], est[sw, m05, "touchdown_impact_n"]
            v0, v5 = est[sw, 0.0, "touchdown_speed_mps"], est[sw, m05, "touchdown_speed_mps"]
            f5 = est[sw, m05, "touchdown_in_stop_fraction"]
            d = bootstrap_diff(metric_values(cell(sw, m05), "touchdown_impact_n"),
                               metric_values(cell(sw, 0.0), "touchdown_impact_n"))
            key = "contact" if sw else "timed"
            sec.numbers.update({f"impact_mu0_{key}": i0.mean, f"impact_mu005_{key}": i5.mean,
                                f"in_stop_mu005_{key}": f5.mean})
            words.append(f"{glab}: at μ = 1/20, {fmt_ci(f5, 2)} of touchdowns come after the stop segment has begun; "
                         f"touchdown speed {fmt_ci(v5, 3)} vs {fmt_ci(v0, 3)} m/s and peak − stance load {fmt_ci(i5, 0)} vs "
                         f"{fmt_ci(i0, 0)} N (difference {fmt_ci(d, 0)} N) at μ = 1/20 vs 0")
        sec.finding = "; ".join(words) + "."
    return sec


# ---------------------------------------------------------------- 8. pace gait


def pace_gait(data: RunsData) -> Section:
    sec = Section("pace-gait", "Pace gait (Q singular, least squares)", "pace-gait")
    df = data.summary("pace-gait")
    if len(df) == 0:
        return sec
    gaits = [g for g in ("trot", "pace") if (df.gait == g).any()]
    metrics = (("fell", "fall rate [-]", 2), ("mean_forward_speed_mps", "forward speed [m/s]", 3),
               ("roll_rms_deg", "roll RMS [deg]", 2), ("distance_m", "distance [m]", 2))
    est = {}
    rows, body = [], []
    for g in gaits:
        x = df[df.gait == g]
        e = {"fell": fall_rate(x), "mean_forward_speed_mps": estimate_of(x, "mean_forward_speed_mps"),
             "roll_rms_deg": estimate_of(x, "roll_rms_deg"), "distance_m": estimate_of(x, "distance_m", alive=False),
             "fall_time_s": bootstrap_ci(pd.to_numeric(fallers(x).fall_time_s, errors="coerce").dropna())}
        est[g] = (e, x)
        rows += [{"gait": g, "metric": m, "mean": v.mean, "ci_lo": v.lo, "ci_hi": v.hi, "n": v.n} for m, v in e.items()]
        body.append([g, "Q⁻¹" if g == "trot" else "least squares", falls_of(x), fmt_ci(e["fall_time_s"], 2),
                     fmt_ci(e["mean_forward_speed_mps"], 3), fmt_ci(e["roll_rms_deg"], 2), fmt_ci(e["distance_m"], 2)])
    sec.table = (pd.DataFrame(rows), md_table(["gait", "force solve", "falls/runs", "fall time [s]",
                                          "forward speed [m/s]", "roll RMS [deg]", "distance [m]"], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 4, figsize=(7.2, 2.5), layout="constrained")
        for ax, (m, lab, _), letter in zip(axes, metrics, "abcd"):
            for i, g in enumerate(gaits):
                errorbar(ax, [i], [est[g][0][m]], "#1f5fbf" if g == "trot" else "#b2182b", "o",
                          {"trot": "trot (Q⁻¹)", "pace": "pace (least squares)"}[g], ls="none")
            for i, g in enumerate(gaits):
                if not math.isfinite(est[g][0][m].mean):
                    ax.text(i, 0.5, "all fell", transform=ax.get_xaxis_transform(), ha="center", fontsize=7.5,
                            color="#b2182b")
            ax.set_xticks(range(len(gaits)), gaits)
            ax.set_xlim(-0.5, len(gaits) - 0.5)
            ax.set(ylabel=lab, title=f"({letter}) {lab.split(' [')[0]}", xlabel="gait")
        axes[0].set_ylim(-0.05, 1.05)
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_pace_gait", "Pace gait", fig,
        f"Trot against pace, {controllers_of(df)} on {ground_words(df)}: fall rate, forward speed and roll RMS (runs that "
        "did not fall) and distance walked, mean and 95 % bootstrap CI over seeds. Pace makes Q of eqs. 16-20 "
        "singular; its forces are solved by least squares.")
    words = []
    for g in gaits:
        e, x = est[g]
        sec.numbers[f"fall_rate_{g}"] = e["fell"].mean
        txt = f"{g} fell in {falls_of(x)} runs"
        if fall_count(x)[0]:
            txt += f" (mean fall time {e['fall_time_s'].mean:.1f} s)"
        if e["mean_forward_speed_mps"].n:
            txt += (f", survivors walked {fmt_ci(e['mean_forward_speed_mps'], 3)} m/s with roll RMS "
                    f"{fmt_ci(e['roll_rms_deg'], 2)} deg")
        txt += f", distance {fmt_ci(e['distance_m'], 2)} m"
        words.append(txt)
    sec.finding = "With the least-squares force solve, " + "; ".join(words) + "."
    return sec
