"""Sections on the protocol (issue 14): push recovery, the contact model (plane vs heightfield) and the
control latency of the randomized conditions. Fall rates are over all runs, with every run's outcome
visible in the tables as falls/runs."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from repro.report import figures as F
from repro.report.data import CONTROLLERS, RunsData
from repro.config.schema import RunConfig
from repro.report.sensitivity.common import (
    Section, fmt_ci, is_close, errorbar, estimate_of, falls_of, fall_rate, durations_words, experiment_config, ground_words, or_words,
    push_words,
)
from repro.report.tables import md_table

DIRECTIONS = (("sagittal", "(a) sagittal push (±x)"), ("lateral", "(b) lateral push (±y)"))


def _controllers(df: pd.DataFrame) -> list[str]:
    return [c for c in CONTROLLERS if (df.controller == c).any()]


# ---------------------------------------------------------------- push recovery


def push_recovery(data: RunsData) -> Section:
    sec = Section("push-recovery", "Push recovery", "push-recovery")
    df = data.summary("push-recovery")
    col = "axis_randomize.push.direction"
    if len(df) == 0 or col not in df.columns or "cond_push_impulse_ns" not in df.columns:
        return sec
    df = df.assign(impulse=pd.to_numeric(df.cond_push_impulse_ns).round(6), direction=df[col])
    impulses = sorted(df.impulse.unique())
    ctrls = _controllers(df)
    rows, body = [], []
    survival = {}
    for d, _ in DIRECTIONS:
        for c in ctrls:
            cells = [d, CONTROLLERS[c]]
            for j in impulses:
                g = df[(df.direction == d).to_numpy() & (df.controller == c).to_numpy() & is_close(df.impulse, j)]
                e = fall_rate(g)
                surv = 1.0 - e.mean if e.n else np.nan
                survival[d, c, j] = (surv, 1.0 - e.hi if e.has_ci else surv, 1.0 - e.lo if e.has_ci else surv, g)
                rows.append({"direction": d, "controller": c, "impulse_ns": j, "runs": len(g),
                             "falls": int(g.fell.astype(bool).sum()), "survival": surv})
                cells.append(f"{len(g) - int(g.fell.astype(bool).sum())}/{len(g)}")
            body.append(cells)
    sec.table = (pd.DataFrame(rows), md_table(["push", "controller"] + [f"{j:g} N s" for j in impulses], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.2, 2.8), sharey=True, layout="constrained")
        for ax, (d, title) in zip(axes, DIRECTIONS):
            for k, c in enumerate(ctrls):
                x = np.array(impulses) + (k - 1) * 0.8
                s, lo, hi = (np.array([survival[d, c, j][i] for j in impulses]) for i in range(3))
                ax.errorbar(x, s, yerr=[s - lo, hi - s], color=F.COLORS[c], marker=F.MARKERS[c], ms=4, lw=1.2,
                            capsize=2.5, label=CONTROLLERS[c])
            ax.set(xlabel="push impulse [N s]", title=title, ylim=(-0.05, 1.05))
            ax.set_xticks(impulses)
        axes[0].set_ylabel(f"survival ({durations_words(df)} s, no fall) [-]")
        F._figure_legend(fig, axes)
    n = df.groupby(["direction", "controller", "impulse"]).size()
    sec.figure = F.FigureResult(
        "fig_sens_push_recovery", "Push recovery", fig,
        f"Survival against the impulse of one push on the trunk ({push_words('push-recovery')}, the same per seed "
        f"at every impulse and for every controller), {ground_words(df)}, nominal "
        f"randomized conditions; the fraction of runs that did not fall, with its 95 % bootstrap CI "
        f"(n = {n.min()}-{n.max()} seeds per point).")
    words = []
    for d, _ in DIRECTIONS:
        parts = []
        for c in ctrls:
            ok = [j for j in impulses if survival[d, c, j][0] >= 0.9 - 1e-9]
            best = max(ok) if ok else None
            sec.numbers[f"max_90_{d}_{c}"] = float(best) if best is not None else float("nan")
            parts.append(f"{CONTROLLERS[c]} {'none' if best is None else f'{best:g} N s'}")
        words.append(f"{d}: the largest impulse survived in at least 90 % of runs is " + ", ".join(parts))
    sec.finding = "; ".join(words) + "."
    return sec


# ---------------------------------------------------------------- contact model


def contact_model(data: RunsData) -> Section:
    sec = Section("contact-model", "Contact model: MuJoCo plane vs zero-amplitude heightfield (A-contact)",
                  "contact-model")
    df = data.summary("contact-model")
    if len(df) == 0 or "terrain_kind" not in df.columns:
        return sec
    kinds = [k for k in ("plane", "flat") if (df.terrain_kind == k).any()]
    ctrls = _controllers(df)
    metrics = (("contacts_per_stance_foot", "contacts per stance foot [-]", 2, False),
               ("roll_rms_deg", "roll RMS [deg]", 2, True), ("mean_forward_speed_mps", "speed, survivors [m/s]", 3, True))
    rows, body, est = [], [], {}
    for c in ctrls:
        for k in kinds:
            g = df[(df.controller == c).to_numpy() & (df.terrain_kind == k).to_numpy()]
            e = {m: estimate_of(g, m, alive=alive) for m, _, _, alive in metrics}
            e["fell"] = fall_rate(g)
            est[c, k] = e
            rows.append({"controller": c, "terrain": k, "runs": len(g), **{f"{m}_mean": x.mean for m, x in e.items()},
                         **{f"{m}_lo": x.lo for m, x in e.items()}, **{f"{m}_hi": x.hi for m, x in e.items()}})
            body.append([CONTROLLERS[c], "plane" if k == "plane" else "heightfield (flat)", falls_of(g)]
                        + [fmt_ci(e[m], dig) for m, _, dig, _ in metrics])
    sec.table = (pd.DataFrame(rows), md_table(["controller", "ground", "falls/runs"] + [lab for _, lab, _, _ in metrics], body))
    with plt.rc_context(F.STYLE):
        fig, axes = plt.subplots(1, 4, figsize=(9.6, 2.6), layout="constrained")
        panels = [("fell", "fall rate [-]")] + [(m, lab) for m, lab, _, _ in metrics]
        for ax, (m, lab), letter in zip(axes, panels, "abcd"):
            for i, c in enumerate(ctrls):
                x = np.arange(len(kinds)) + (i - 1) * 0.08
                errorbar(ax, x, [est[c, k][m] for k in kinds], F.COLORS[c], F.MARKERS[c], CONTROLLERS[c])
            ax.set_xticks(range(len(kinds)), ["plane" if k == "plane" else "heightfield" for k in kinds])
            ax.set(title=f"({letter}) {lab.split(' [')[0]}", ylabel=lab)
        F._figure_legend(fig, axes)
    sec.figure = F.FigureResult(
        "fig_sens_contact_model", "Contact model", fig,
        "Flat ground as MuJoCo's plane and as the zero-amplitude heightfield every other experiment uses (the "
        "uneven terrain's contact model): fall rate, contact points per stance foot, roll RMS and speed (survivors), "
        "mean and 95 % bootstrap CI over seeds of the nominal randomized conditions.")
    words = []
    for c in ctrls:
        if len(kinds) == 2:
            p, h = est[c, "plane"], est[c, "flat"]
            sec.numbers[f"contacts_plane_{c}"] = p["contacts_per_stance_foot"].mean
            sec.numbers[f"contacts_hfield_{c}"] = h["contacts_per_stance_foot"].mean
            words.append(f"{CONTROLLERS[c]}: falls {fmt_ci(p['fell'], 2)} on the plane vs {fmt_ci(h['fell'], 2)} on the "
                         f"heightfield, {p['contacts_per_stance_foot'].mean:.2f} vs "
                         f"{h['contacts_per_stance_foot'].mean:.2f} contacts per stance foot")
    sec.finding = "; ".join(words) + "." if words else ""
    return sec


# ---------------------------------------------------------------- latency


def latency(data: RunsData) -> Section:
    sec = Section("latency", "Control latency (A-dispersion)", "latency")
    df = data.summary("latency")
    if len(df) == 0 or "cond_latency_s" not in df.columns:
        return sec
    df = df.assign(lat_ms=(1000 * pd.to_numeric(df.cond_latency_s)).round(6))
    lats = sorted(df.lat_ms.unique())
    ctrls = _controllers(df)
    rows, body, est = [], [], {}
    for c in ctrls:
        cells = [CONTROLLERS[c]]
        for lat in lats:
            g = df[(df.controller == c).to_numpy() & is_close(df.lat_ms, lat)]
            est[c, lat] = fall_rate(g)
            rows.append({"controller": c, "latency_ms": lat, "runs": len(g), "falls": int(g.fell.astype(bool).sum())})
            cells.append(falls_of(g))
        body.append(cells)
    sec.table = (pd.DataFrame(rows), md_table(["controller"] + [f"{lat:g} ms: falls/runs" for lat in lats], body))
    with plt.rc_context(F.STYLE):
        fig, ax = plt.subplots(figsize=(3.6, 2.6), layout="constrained")
        for i, c in enumerate(ctrls):
            errorbar(ax, np.array(lats) + (i - 1) * 0.08, [est[c, lat] for lat in lats], F.COLORS[c], F.MARKERS[c],
                      CONTROLLERS[c])
        ax.set(xlabel="control latency [ms]", ylabel="fall rate [-]", ylim=(-0.05, 1.05))
        ax.set_xticks(lats)
        ax.legend(loc="upper left", frameon=False)
    exp = experiment_config("latency")
    physics = (exp.base if exp is not None else RunConfig()).physics  # latencies in steps of its timestep
    steps = or_words([f"{lat / (1e3 * physics.timestep):g}" for lat in lats])
    sec.figure = F.FigureResult(
        "fig_sens_latency", "Control latency", fig,
        f"Fall rate against a fixed control latency ({steps} physics steps of {1e3 * physics.timestep:g} ms; "
        f"{1e3 / physics.control_hz:g} ms is a whole {physics.control_hz:g} Hz control period), {ground_words(df)}, "
        "nominal randomized conditions otherwise, mean and 95 % bootstrap CI over seeds.")
    sec.numbers.update({f"falls_{c}_{lat:g}ms": est[c, lat].mean for c in ctrls for lat in lats})
    sec.finding = "; ".join(
        f"{CONTROLLERS[c]}: fall rate " + ", ".join(f"{est[c, lat].mean:.2f} at {lat:g} ms" for lat in lats)
        for c in ctrls) + "."  # fmt: skip
    return sec
