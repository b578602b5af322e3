"""Sensitivity sections of the report (issue 7): what the paper leaves unstated, and a robustness map.

One small function per section. Each reads its experiments' summaries from the run store, computes
means with 95 % bootstrap CIs (repro.report.stats), draws one figure, writes one table and fills a
finding template with numbers computed from the runs (the words are fixed here, the numbers are not).
A section whose runs are missing is not drawn: it names the command that makes them.

Speed and roll RMS are averaged over the runs that did not fall (a fallen run's statistics window
ends at the fall); fall rates over all runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from repro.report import figures as F  # noqa: E402
from repro.report.data import CONTROLLERS, Missing, RunsData, load_runs  # noqa: E402
from repro.report.stats import NO_DATA, Estimate, bootstrap_ci, bootstrap_diff, metric_values  # noqa: E402
from repro.report.tables import _md, write_table  # noqa: E402

# Section -> the experiment whose `repro run` makes all its runs, and the experiments it reads.
GAINS: dict[str, tuple[str, str, float]] = {  # name -> (dotted path, label, default)
    "k_vx": ("controller.vmc.k_vx", "K_vx", 300.0),
    "k_h": ("controller.vmc.k_h", "K_h", 4000.0),
    "k_vz": ("controller.vmc.k_vz", "K_vz", 400.0),
    "k_psi_y": ("controller.vmc.k_psi_y", "K_psi_y", 1500.0),
    "k_omega_y": ("controller.vmc.k_omega_y", "K_omega_y", 150.0),
    "k_omega_z": ("controller.vmc.k_omega_z", "K_omega_z", 60.0),
    "swing_kp": ("controller.swing_pd.kp", "swing kp", 800.0),
    "swing_kd": ("controller.swing_pd.kd", "swing kd", 16.0),
}
SCALE_SIZES = (50.0, 20.0, 10.0, 5.0)
SECTIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "foot-shape": ("foot-shape", ("foot-shape", "foot-shape-sphere")),
    "stop-time": ("stop-time", ("stop-time",)),
    "roll-gains": ("roll-gains", ("roll-gains",)),
    "mass-model": ("mass-model", ("mass-model",)),
    "terrain-scale": ("terrain-scale", ("terrain-scale", "terrain-scale-20", "terrain-scale-10", "terrain-scale-5")),
    "gain-sensitivity": ("gain-sensitivity", ("gain-sensitivity", *(f"gain-sensitivity-{g}" for g in GAINS))),
    "robustness-map": ("robustness-map", ("robustness-map",)),
    "pace-gait": ("pace-gait", ("pace-gait",)),
}
EXPERIMENTS: dict[str, str] = {exp: f"the {sec} section" for sec, (_, exps) in SECTIONS.items() for exp in exps}
TERRAINS = (("flat", "flat"), ("uneven", "uneven 0.20 m"))
ROLL_TOL_DEG = 0.05  # the a-priori "no effect" tolerance of the roll-gains claim (reports/claims.yaml)


@dataclass
class Section:
    key: str
    title: str
    experiment: str  # `repro run <experiment>` makes every run of the section
    figure: F.FigureResult | None = None
    table: tuple[pd.DataFrame, str] | None = None
    finding: str = ""
    numbers: dict[str, float] = field(default_factory=dict)  # the numbers in the finding, for tests
    missing: list[str] = field(default_factory=list)  # experiments without runs
    notes: list[str] = field(default_factory=list)

    @property
    def has_data(self) -> bool:
        return self.table is not None


@dataclass
class SensitivityResult:
    sections: list[Section]
    data: RunsData
    commands: dict[str, str]
    missing: list[Missing] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)

    @property
    def summaries(self) -> dict[str, pd.DataFrame]:
        return self.data.summaries


# ---------------------------------------------------------------- helpers


def _fell(df: pd.DataFrame) -> np.ndarray:
    return metric_values(df, "fell") > 0.5 if len(df) else np.array([], dtype=bool)


def _alive(df: pd.DataFrame) -> pd.DataFrame:
    return df[~_fell(df)] if len(df) else df


def _falls(df: pd.DataFrame) -> tuple[int, int]:
    return int(_fell(df).sum()), len(df)


def _kn(df: pd.DataFrame) -> str:
    k, n = _falls(df)
    return f"{k}/{n}"


def _est(df: pd.DataFrame, metric: str, alive: bool = True) -> Estimate:
    return bootstrap_ci(metric_values(_alive(df) if alive else df, metric))


def _num(x: float, digits: int) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _ci(e: Estimate, digits: int) -> str:
    """'0.389 [0.385, 0.392]' for the finding text; '–' without data."""
    return e.fmt(digits)


def _close(col: pd.Series, x: float) -> np.ndarray:
    return (pd.to_numeric(col, errors="coerce") - x).abs().to_numpy() < 1e-9


def _errorbar(ax, x, ests: Sequence[Estimate], color: str, marker: str, label: str | None, **kw) -> None:
    y = np.array([e.mean for e in ests], dtype=float)
    lo = np.array([e.lo if e.has_ci else e.mean for e in ests], dtype=float)
    hi = np.array([e.hi if e.has_ci else e.mean for e in ests], dtype=float)
    ok = np.isfinite(y)
    try:  # plain tick labels: no "1e-5 + 0.3766" offsets
        ax.ticklabel_format(axis="y", useOffset=False)
    except AttributeError:  # not a scalar axis
        pass
    if not ok.any():
        return
    x = np.asarray(x, dtype=float)
    ax.errorbar(x[ok], y[ok], yerr=[y[ok] - lo[ok], hi[ok] - y[ok]], color=color, marker=marker, ms=4, lw=1.2,
                capsize=2.5, label=label, **kw)


def _rate(df: pd.DataFrame) -> Estimate:
    return bootstrap_ci(metric_values(df, "fell"))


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


def _foot_label(w: float) -> str:
    return "sphere" if w == 0 else f"{w:.2f}"


def foot_shape(data: RunsData) -> Section:
    sec = Section("foot-shape", "Foot shape (A-foot)", "foot-shape")
    df = _foot_frame(data)
    if len(df) == 0:
        return sec
    feet = sorted(df.foot_w.unique())
    ctrls = [c for c in CONTROLLERS if (df.controller == c).any()]
    metrics = (("fell", "fall rate [-]", False), ("mean_forward_speed_mps", "forward speed [m/s]", True),
               ("roll_rms_deg", "roll RMS [deg]", True))
    rows, body = [], []
    for terrain, tlabel in TERRAINS:
        for w in feet:
            cells = [tlabel, _foot_label(w)]
            for c in ctrls:
                g = df[(df.terrain_kind == terrain) & _close(df.foot_w, w) & (df.controller == c)]
                ests = {m: (_rate(g) if m == "fell" else _est(g, m)) for m, _, _ in metrics}
                rows.append({"terrain": terrain, "foot": _foot_label(w), "half_width_m": w or np.nan,
                             "controller": c, "runs": len(g), "falls": _falls(g)[0],
                             **{f"{m}_{k}": getattr(e, a) for m, e in ests.items()
                                for k, a in (("mean", "mean"), ("lo", "lo"), ("hi", "hi"))}})
                cells.append(f"{_kn(g)}; {_num(ests['mean_forward_speed_mps'].mean, 3)} m/s; "
                             f"{_num(ests['roll_rms_deg'].mean, 2)}°")
            body.append(cells)
    tdf = pd.DataFrame(rows)
    md = ("Cells: falls/runs; forward speed; roll RMS (means over the runs that did not fall). Foot: sphere "
          "(radius 0.03 m) or cylinder across the body (radius 0.03 m) of the given half-width [m].\n\n"
          + _md(["terrain", "foot"] + [CONTROLLERS[c] for c in ctrls], body))
    sec.table = (tdf, md)

    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(7.2, 5.4), sharex=True, layout="constrained")
        xs = np.arange(len(feet))
        for r, (terrain, tlabel) in enumerate(TERRAINS):
            for k, c in enumerate(ctrls):
                t = tdf[(tdf.terrain == terrain) & (tdf.controller == c)]
                for col, (m, ylabel, _) in enumerate(metrics):
                    ests = [Estimate(*(float(t[t.foot == _foot_label(w)][f"{m}_{s}"].iloc[0])
                                       if (t.foot == _foot_label(w)).any() else np.nan for s in ("mean", "lo", "hi")),
                                     n=2) for w in feet]
                    _errorbar(axes[r, col], xs + (k - 1) * 0.1, ests, F.COLORS[c], F.MARKERS[c], CONTROLLERS[c])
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
        return df[(df.controller == c) & (df.terrain_kind == terrain) & _close(df.foot_w, w)]

    words = []
    if 0.0 in feet:
        p = [cell("proposed", t, 0.0) for t, _ in TERRAINS]
        sec.numbers.update(sphere_fall_flat=_rate(p[0]).mean, sphere_fall_uneven=_rate(p[1]).mean)
        words.append(f"With sphere (point-like) feet the proposed controller fell in {_kn(p[0])} runs on flat "
                     f"ground and {_kn(p[1])} on uneven ground"
                     + (f" (mean fall time {np.nanmean(pd.to_numeric(_alive_not(p[0]).fall_time_s)):.1f} s on flat)"
                        if _falls(p[0])[0] else "")
                     + "; baseline (i) fell in "
                     + f"{_kn(cell('trajectory', 'flat', 0.0))} (flat) and {_kn(cell('trajectory', 'uneven', 0.0))} "
                     "(uneven).")
    widths = [w for w in feet if w > 0]
    if widths:
        safe = [w for w in widths if all(_falls(cell("proposed", t, w))[0] == 0 and len(cell("proposed", t, w))
                                          for t, _ in TERRAINS)]
        smallest = min(safe) if safe else float("nan")
        sec.numbers["proposed_smallest_safe_width"] = smallest
        words.append("With cylinder feet the smallest half-width at which the proposed controller fell in none of "
                     "its flat and uneven runs is "
                     + (f"{smallest:.2f} m" if safe else "none of those tested") + " (falls by half-width, flat / "
                     "uneven: " + "; ".join(f"{w:.2f} m {_kn(cell('proposed', 'flat', w))} / "
                                             f"{_kn(cell('proposed', 'uneven', w))}" for w in widths) + ").")
        if 0.08 in [round(w, 9) for w in widths]:
            g = cell("proposed", "flat", 0.08)
            v, r = _est(g, "mean_forward_speed_mps"), _est(g, "roll_rms_deg")
            sec.numbers.update(default_speed_flat=v.mean, default_roll_flat=r.mean)
            words.append(f"At the default 0.08 m on flat ground it walks {_ci(v, 3)} m/s with roll RMS {_ci(r, 2)} deg.")
    sec.finding = " ".join(words)
    return sec


def _alive_not(df: pd.DataFrame) -> pd.DataFrame:
    return df[_fell(df)] if len(df) else df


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


# ---------------------------------------------------------------- 5. terrain scale


def _patch_info(data: RunsData, exp: str, row: pd.Series) -> dict[str, float]:
    """Did a foot leave the patch, when, and the stance slip while all feet were still on it."""
    from repro.control.gait import LEG_NAMES
    from repro.sim.metrics import _stance_slip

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
    w = ts[(t >= start) & ((t < t_leave) if left else True)]
    dt = float(t[1] - t[0]) if len(t) > 1 else np.nan
    slip = _stance_slip(w, dt) if len(w) > 2 else np.nan
    return {"left_patch": left, "t_leave_s": t_leave, "slip_on_patch_mps": slip, "max_x_m": float(ts.trunk_x_m.max())}


def terrain_scale(data: RunsData) -> Section:
    sec = Section("terrain-scale", "Terrain extent (A-terrain)", "terrain-scale")
    parts = []
    for exp in SECTIONS["terrain-scale"][1]:
        df = data.summary(exp)
        if len(df):
            info = pd.DataFrame([_patch_info(data, exp, r) for _, r in df.iterrows()], index=df.index)
            parts.append(pd.concat([df, info], axis=1))
    if not parts:
        return sec
    df = pd.concat(parts, ignore_index=True)
    df["fell_on_patch"] = _fell(df) & (~df.left_patch.astype(bool) | (pd.to_numeric(df.fall_time_s) < df.t_leave_s))
    sizes = sorted(df.terrain_size_x.unique(), reverse=True)
    heights = sorted(df.terrain_height.unique())
    rows, body, est = [], [], {}
    for s in sizes:
        for h in heights:
            g = df[_close(df.terrain_size_x, s) & _close(df.terrain_height, h)]
            e = {"fell": _rate(g), "stance_slip_mps": _est(g, "stance_slip_mps", alive=False),
                 "slip_on_patch_mps": _est(g, "slip_on_patch_mps", alive=False),
                 "distance_m": _est(g, "distance_m", alive=False)}
            est[s, h] = (e, g)
            nl = int(g.left_patch.astype(bool).sum())
            rows.append({"size_m": s, "height_m": h, "runs": len(g), "falls": _falls(g)[0],
                         "falls_on_patch": int(g.fell_on_patch.sum()), "left_patch": nl,
                         **{f"{m}_{k}": getattr(x, k) for m, x in e.items()
                            for k in ("mean", "lo", "hi")}})
            body.append([f"{s:g}", f"{h:.2f}", _kn(g), f"{int(g.fell_on_patch.sum())}", f"{nl}/{len(g)}",
                         _ci(e["distance_m"], 2), _ci(e["stance_slip_mps"], 4), _ci(e["slip_on_patch_mps"], 4)])
    sec.table = (pd.DataFrame(rows), _md(
        ["patch [m]", "terrain z [m]", "falls/runs", "falls on the patch", "left the patch", "distance [m]",
         "stance slip [m/s]", "slip on the patch [m/s]"], body))
    colors = {50.0: "#1f5fbf", 20.0: "#2a9d3c", 10.0: "#e07b00", 5.0: "#b2182b"}
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(7.2, 2.9), sharex=True, layout="constrained")
        step = min(np.diff(heights)) if len(heights) > 1 else 0.02
        for k, s in enumerate(sizes):
            x = np.asarray(heights) + (k - 1.5) * 0.1 * step
            c, lab = colors.get(s, "#444444"), f"{s:g} m x {s:g} m patch"
            for ax, m in zip(axes, ("fell", "slip_on_patch_mps", "distance_m")):
                _errorbar(ax, x, [est[s, h][0][m] for h in heights], c, "osd^v"[k % 5], lab)
            if 0.5 * s < 12:
                axes[2].axhline(0.5 * s, color=c, lw=0.8, ls=":")
        axes[0].set(ylabel="fall rate [-]", title="(a) fall rate", ylim=(-0.05, 1.05))
        axes[1].set(ylabel="stance slip on the patch [m/s]", title="(b) slip while on the patch")
        axes[2].set(ylabel="distance walked [m]", title="(c) distance (dotted: patch edge)")
        for ax in axes:
            ax.set_xlabel("terrain z dimension [m]")
            ax.set_xticks(heights, [f"{h:.2f}" for h in heights], rotation=45)
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_terrain_scale", "Terrain extent", fig,
        "Extent of the uneven patch (square, Webots default 50 m): fall rate, stance slip while every foot is on "
        "the patch, and distance walked in 20 s against the terrain z dimension; mean and 95 % bootstrap CI over "
        "terrain seeds. The noise spans one base cell whatever the extent, so a smaller patch is steeper; the "
        "dotted lines mark the edge of patches shorter than the walk, beyond which the ground is a plane at the "
        "patch's minimum height.")
    words = []
    for s in sizes:
        g = df[_close(df.terrain_size_x, s)]
        nl = int(g.left_patch.astype(bool).sum())
        slip = bootstrap_ci(metric_values(g, "slip_on_patch_mps"))
        sec.numbers[f"fall_rate_{s:g}"] = _rate(g).mean
        sec.numbers[f"left_{s:g}"] = nl
        txt = (f"{s:g} m: falls {_kn(g)} ({int(g.fell_on_patch.sum())} on the patch), slip on the patch "
               f"{_ci(slip, 4)} m/s")
        if nl:
            tl = pd.to_numeric(g.t_leave_s, errors="coerce").dropna()
            txt += (f", a foot left the patch in {nl}/{len(g)} runs"
                    + (f" after {tl.min():.1f}-{tl.max():.1f} s" if len(tl) else ""))
        words.append(txt)
    lo = [h for h in heights if h <= 0.24 + 1e-9]
    hi = [h for h in heights if h > 0.24 + 1e-9]
    if lo and hi:
        for s in sizes:
            g = df[_close(df.terrain_size_x, s)]
            a = metric_values(g[g.terrain_height > 0.24 + 1e-9], "slip_on_patch_mps")
            b = metric_values(g[g.terrain_height <= 0.24 + 1e-9], "slip_on_patch_mps")
            d = bootstrap_diff(a, b)
            sec.numbers[f"slip_diff_{s:g}"] = d.mean
        ds = ", ".join(f"{s:g} m {sec.numbers[f'slip_diff_{s:g}']:+.4f}" for s in sizes)
        words.append(f"slip above minus at-or-below 0.24 m (on the patch): {ds} m/s")
    sec.finding = "Proposed controller by patch extent — " + "; ".join(words) + "."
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
    grid: dict[str, np.ndarray] = {}
    rows, body = [], []
    for c in ctrls:
        m = np.full((len(ws), len(hs)), np.nan)
        for i, w in enumerate(ws):
            for j, h in enumerate(hs):
                g = df[(df.controller == c) & _close(df.w, w) & _close(df.h, h)]
                if len(g):
                    k, n = _falls(g)
                    m[i, j] = 1 - k / n
                    rows.append({"controller": c, "half_width_m": w, "terrain_height_m": h, "runs": n,
                                 "successes": n - k, "success_rate": 1 - k / n})
        grid[c] = m
    for i, w in enumerate(ws):
        for j, h in enumerate(hs):
            cells = [f"{w:.2f}", f"{h:.2f}"]
            for c in ctrls:
                g = df[(df.controller == c) & _close(df.w, w) & _close(df.h, h)]
                k, n = _falls(g)
                cells.append(f"{n - k}/{n}" if n else "–")
            body.append(cells)
    sec.table = (pd.DataFrame(rows), "Cells: runs without a fall / runs.\n\n"
                 + _md(["foot half-width [m]", "terrain z [m]"] + [CONTROLLERS[c] for c in ctrls], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, len(ctrls), figsize=(7.2, 2.9), sharey=True, layout="constrained", squeeze=False)
        for ax, c, letter in zip(axes[0], ctrls, "abc"):
            im = ax.imshow(grid[c], origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
            for i, w in enumerate(ws):
                for j, h in enumerate(hs):
                    g = df[(df.controller == c) & _close(df.w, w) & _close(df.h, h)]
                    if len(g):
                        k, n = _falls(g)
                        ax.text(j, i, f"{n - k}/{n}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(hs)), [f"{h:.2f}" for h in hs], rotation=45)
            ax.set_xlabel("terrain z dimension [m]")
            ax.set_title(f"({letter}) {CONTROLLERS[c]}", fontsize=8)
            ax.grid(False)
        axes[0, 0].set_yticks(range(len(ws)), [f"{w:.2f}" for w in ws])
        axes[0, 0].set_ylabel("foot half-width [m]")
        fig.colorbar(im, ax=axes[0].tolist(), label="success rate (no fall in 20 s) [-]", shrink=0.9)
    sec.figure = F.FigureResult(
        "fig_sens_robustness_map", "Robustness map", fig,
        "Success rate (no fall in the 20 s run) over terrain z dimension x cylinder-foot half-width, one map per "
        "controller (uneven terrain, 50 m Webots patch); cells: successes / runs.")
    words = []
    for c in ctrls:
        g = df[df.controller == c]
        k, n = _falls(g)
        full = [w for i, w in enumerate(ws) if np.all(grid[c][i] == 1.0)]
        sec.numbers[f"success_{c}"] = 1 - k / n
        by_w = []
        for w in ws:
            gw = g[_close(g.w, w)]
            kw, nw = _falls(gw)
            by_w.append(f"{w:.2f} m {nw - kw}/{nw}")
        words.append(f"{CONTROLLERS[c]} succeeded in {n - k}/{n} runs ("
                     + (f"in every run from half-width {min(full):.2f} m up" if full else "no half-width in every run")
                     + "; by half-width over all heights: " + ", ".join(by_w) + ")")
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


# ---------------------------------------------------------------- assembly

BUILDERS: tuple[Callable[[RunsData], Section], ...] = (
    foot_shape, stop_time, roll_gains, mass_model, terrain_scale, gain_sensitivity, robustness_map, pace_gait,
)


def _command(exp: str, runs_dir: Path) -> str:
    return f"repro run {exp} --out {runs_dir}"


def build_sensitivity(runs_dir: Path, fig_dir: Path, tab_dir: Path) -> SensitivityResult:
    """Load the sensitivity experiments, build every section, save figures and tables."""
    runs_dir = Path(runs_dir)
    data = load_runs(runs_dir, EXPERIMENTS)
    commands = {exp: _command(SECTIONS[sec][0], runs_dir) for sec, (_, exps) in SECTIONS.items() for exp in exps}
    res = SensitivityResult([], data, commands)
    have = set(data.summaries)
    for build in BUILDERS:
        sec = build(data)
        _, exps = SECTIONS[sec.key]
        sec.missing = [e for e in exps if e not in have]
        cmd = _command(sec.experiment, runs_dir)
        if sec.missing:
            res.missing.append(Missing(f"no runs of {', '.join(f'`{e}`' for e in sec.missing)} in {runs_dir}",
                                       f"the {sec.key} section", cmd))
        name = f"sens_{sec.key.replace('-', '_')}"
        fr = sec.figure
        fname = fr.name if fr is not None else f"fig_sens_{sec.key.replace('-', '_')}"
        if fr is not None and fr.fig is not None:
            res.written += F.save(fr.fig, fig_dir, fname)
            res.figures.append(fname)
            plt.close(fr.fig)
        else:
            for ext in ("png", "svg"):
                (Path(fig_dir) / f"{fname}.{ext}").unlink(missing_ok=True)
        if sec.table is not None:
            res.written += write_table(sec.table[0], sec.table[1], Path(tab_dir), name)
        else:
            for ext in ("csv", "md"):
                (Path(tab_dir) / f"{name}.{ext}").unlink(missing_ok=True)
        res.sections.append(sec)
    # only the sensitivity-specific missing lines; stop-time is also one of the report's own experiments
    return res


def _anchor(sec: Section) -> str:
    return sec.key


def findings_markdown(res: SensitivityResult) -> tuple[pd.DataFrame, str]:
    """One row per section: what the result depends on, with the numbers from the runs."""
    rows, body = [], []
    for i, sec in enumerate(res.sections, 1):
        cmd = res.commands.get(sec.experiment, f"repro run {sec.experiment}")
        text = sec.finding if sec.has_data and sec.finding else f"no data: `{cmd}`"
        if sec.has_data and sec.missing:
            text += f" (incomplete: no runs of {', '.join(sec.missing)}; `{cmd}`)"
        rows.append({"item": i, "section": sec.key, "experiment": sec.experiment, "finding": text,
                     **{f"n_{k}": v for k, v in sec.numbers.items()}})
        body.append([str(i), f"[{sec.title}](#{_anchor(sec)})", f"`{sec.experiment}`", text])
    return pd.DataFrame(rows), _md(["#", "what the paper leaves unstated", "experiment", "finding (from the runs)"],
                                   body, ["l"] * 4)


def sections_markdown(res: SensitivityResult) -> str:
    md = ["## Sensitivity: what the results depend on\n",
          "Experiments on what the paper leaves unstated (issue 7); all of them: `repro run sensitivity`. Speed and "
          "roll RMS are means over the runs that did not fall; fall rates over all runs; 95 % bootstrap CIs over "
          "seeds.\n"]
    for sec in res.sections:
        cmd = res.commands.get(sec.experiment, f"repro run {sec.experiment}")
        md.append(f'<a id="{_anchor(sec)}"></a>\n\n### {sec.title}\n')
        n = sum(len(res.data.summary(e)) for e in SECTIONS[sec.key][1])
        md.append(f"Experiment `{sec.experiment}` ({n} usable runs; `{cmd}`).\n")
        if not sec.has_data:
            md.append(f"_not built: no runs of {', '.join(f'`{m}`' for m in sec.missing) or f'`{sec.experiment}`'}; "
                      f"make them with `{cmd}`_\n")
            continue
        if sec.missing:
            md.append(f"_incomplete: no runs of {', '.join(f'`{m}`' for m in sec.missing)} (`{cmd}`)_\n")
        md.append(f"**Finding.** {sec.finding}\n")
        fr = sec.figure
        if fr is not None and fr.fig is not None:
            md.append(f"![{fr.title}](figures/{fr.name}.png)\n\n{fr.caption} ([SVG](figures/{fr.name}.svg))\n")
        name = f"sens_{sec.key.replace('-', '_')}"
        md.append(sec.table[1])
        md.append(f"CSV: [tables/{name}.csv](tables/{name}.csv)\n")
        md += [f"- note: {x}" for x in sec.notes]
    return "\n".join(md) + "\n"
