"""Sensitivity sections on the gait: the stop time μ of the swing (Sec. 3.3) and the pace gait (Q
singular, least squares)."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import pandas as pd

from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.report.sensitivity.common import Section, _alive_not, _ci, _close, _errorbar, _est, _falls, _kn, _rate
from repro.report.stats import bootstrap_ci, bootstrap_diff, metric_values
from repro.report.tables import _md


# ---------------------------------------------------------------- 2. stop time


def stop_time(data: RunsData) -> Section:
    sec = Section("stop-time", "Stop time μ of the swing (Sec. 3.3)", "stop-time")
    df = data.summary("stop-time")
    col = "axis_swing.mu"
    if len(df) == 0 or col not in df.columns:
        return sec
    df = df.assign(mu=pd.to_numeric(df[col]))
    mus = sorted(df.mu.unique())
    metrics = (("peak_touchdown_force_n", "peak touchdown force [N]", 0), ("stance_slip_mps", "stance slip [m/s]", 4),
               ("roll_rms_deg", "roll RMS [deg]", 3))
    est = {(mu, m): _est(df[_close(df.mu, mu)], m, alive=False) for mu in mus for m, _, _ in metrics}
    rows = [{"mu": mu, "metric": m, "mean": e.mean, "ci_lo": e.lo, "ci_hi": e.hi, "n": e.n}
            for (mu, m), e in est.items()]
    body = [[f"{mu:g}", _kn(df[_close(df.mu, mu)])] + [_ci(est[mu, m], d) for m, _, d in metrics] for mu in mus]
    sec.table = (pd.DataFrame(rows), _md(["μ", "falls/runs"] + [lab for _, lab, _ in metrics], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(7.2, 2.6), layout="constrained")
        for ax, (m, lab, _), letter in zip(axes, metrics, "abc"):
            _errorbar(ax, mus, [est[mu, m] for mu in mus], F.COLORS["proposed"], "o", CONTROLLERS["proposed"])
            ax.axvline(0.05, color="#777777", lw=0.8, ls=":", label="paper's μ = 1/20")
            ax.set(xlabel="stop-time scale μ [-]", ylabel=lab, title=f"({letter}) {lab.split(' [')[0]}")
            ax.set_xticks(mus)
        F._figure_legend(fig, axes)
    n = df.groupby("mu").size()
    sec.figure = F.FigureResult(
        "fig_sens_stop_time", "Stop time", fig,
        f"Stop time T_p = μT_y (eq. 3): peak touchdown force, stance-foot slip and roll RMS against μ, proposed "
        f"controller on flat ground, mean and 95 % bootstrap CI over seeds (n = {n.min()}-{n.max()}); μ = 0 is the "
        "composite cycloid of ref. [12].")
    if 0.0 in mus and any(abs(m - 0.05) < 1e-9 for m in mus):
        m05 = next(m for m in mus if abs(m - 0.05) < 1e-9)
        f0, f5 = est[0.0, "peak_touchdown_force_n"], est[m05, "peak_touchdown_force_n"]
        d = bootstrap_diff(metric_values(df[_close(df.mu, m05)], "peak_touchdown_force_n"),
                           metric_values(df[_close(df.mu, 0.0)], "peak_touchdown_force_n"))
        fmin = min(mus, key=lambda mu: est[mu, "peak_touchdown_force_n"].mean)
        s0, s5 = est[0.0, "stance_slip_mps"], est[m05, "stance_slip_mps"]
        r0, r5 = est[0.0, "roll_rms_deg"], est[m05, "roll_rms_deg"]
        sec.numbers.update(force_mu0=f0.mean, force_mu005=f5.mean, force_diff=d.mean, slip_mu0=s0.mean,
                           slip_mu005=s5.mean)
        sec.finding = (f"Peak touchdown force is {_ci(f5, 0)} N with the paper's μ = 1/20 against {_ci(f0, 0)} N "
                       f"with μ = 0 (difference {_ci(d, 0)} N); over μ = {', '.join(f'{m:g}' for m in mus)} it is "
                       f"lowest at μ = {fmin:g} ({est[fmin, 'peak_touchdown_force_n'].mean:.0f} N). Stance slip "
                       f"{_ci(s5, 4)} vs {_ci(s0, 4)} m/s, roll RMS {_ci(r5, 3)} vs {_ci(r0, 3)} deg (μ = 1/20 vs 0).")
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
        e = {"fell": _rate(x), "mean_forward_speed_mps": _est(x, "mean_forward_speed_mps"),
             "roll_rms_deg": _est(x, "roll_rms_deg"), "distance_m": _est(x, "distance_m", alive=False),
             "fall_time_s": bootstrap_ci(pd.to_numeric(_alive_not(x).fall_time_s, errors="coerce").dropna())}
        est[g] = (e, x)
        rows += [{"gait": g, "metric": m, "mean": v.mean, "ci_lo": v.lo, "ci_hi": v.hi, "n": v.n} for m, v in e.items()]
        body.append([g, "Q⁻¹" if g == "trot" else "least squares", _kn(x), _ci(e["fall_time_s"], 2),
                     _ci(e["mean_forward_speed_mps"], 3), _ci(e["roll_rms_deg"], 2), _ci(e["distance_m"], 2)])
    sec.table = (pd.DataFrame(rows), _md(["gait", "force solve", "falls/runs", "fall time [s]",
                                          "forward speed [m/s]", "roll RMS [deg]", "distance [m]"], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 4, figsize=(7.2, 2.5), layout="constrained")
        for ax, (m, lab, _), letter in zip(axes, metrics, "abcd"):
            for i, g in enumerate(gaits):
                _errorbar(ax, [i], [est[g][0][m]], "#1f5fbf" if g == "trot" else "#b2182b", "o",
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
        "Trot against pace, proposed controller on flat ground: fall rate, forward speed and roll RMS (runs that "
        "did not fall) and distance walked, mean and 95 % bootstrap CI over seeds. Pace makes Q of eqs. 16-20 "
        "singular; its forces are solved by least squares.")
    words = []
    for g in gaits:
        e, x = est[g]
        sec.numbers[f"fall_rate_{g}"] = e["fell"].mean
        txt = f"{g} fell in {_kn(x)} runs"
        if _falls(x)[0]:
            txt += f" (mean fall time {e['fall_time_s'].mean:.1f} s)"
        if e["mean_forward_speed_mps"].n:
            txt += (f", survivors walked {_ci(e['mean_forward_speed_mps'], 3)} m/s with roll RMS "
                    f"{_ci(e['roll_rms_deg'], 2)} deg")
        txt += f", distance {_ci(e['distance_m'], 2)} m"
        words.append(txt)
    sec.finding = "With the least-squares force solve, " + "; ".join(words) + "."
    return sec
