"""The report's figures, each a function of the loaded runs that returns a matplotlib Figure.

Nothing here simulates. A figure whose runs are missing is not drawn (the function returns None and
says why); a figure whose optional overlay is missing is drawn without it and says so in its notes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from repro.control.swing import sample_trajectory, stop_time  # noqa: E402
from repro.registry import controllers as registry  # noqa: E402
from repro.report.data import CONTROLLERS, RunsData  # noqa: E402
from repro.report.stats import bootstrap_ci, group_estimates, metric_values  # noqa: E402

class _Style(Mapping[str, str]):
    """A controller's colour or marker from its registry entry (repro.registry.controllers)."""

    def __init__(self, field: str, fallback: str):
        self.field, self.fallback = field, fallback

    def __getitem__(self, name: str) -> str:
        spec = registry.find(name)
        return getattr(spec, self.field) if spec is not None else self.fallback

    def __iter__(self) -> Iterator[str]:
        return iter(CONTROLLERS)

    def __len__(self) -> int:
        return len(CONTROLLERS)


COLORS, MARKERS = _Style("color", "#555555"), _Style("marker", "x")
STYLE = {
    "font.size": 9, "axes.titlesize": 9.5, "axes.labelsize": 9, "legend.fontsize": 8,
    "xtick.labelsize": 8, "ytick.labelsize": 8, "axes.grid": True, "grid.alpha": 0.3,
    "svg.hashsalt": "repro-report", "svg.fonttype": "path", "figure.dpi": 100,
}  # fmt: skip
SWEEP_METRICS = (
    ("mean_forward_speed_mps", "forward speed [m/s]"),
    ("roll_rms_deg", "roll RMS [deg]"),
    ("contact_slip_mps", "contact-point slip [m/s]"),
    ("fell", "fall rate [-]"),
)


@dataclass
class FigureResult:
    name: str
    title: str
    fig: plt.Figure
    caption: str
    notes: list[str] = field(default_factory=list)


def save(fig: plt.Figure, folder: Path, name: str) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png, dpi=200, bbox_inches="tight", metadata={"Software": None})
    with plt.rc_context({"svg.hashsalt": STYLE["svg.hashsalt"], "svg.fonttype": STYLE["svg.fonttype"]}):
        fig.savefig(svg, bbox_inches="tight", metadata={"Date": None, "Creator": None})  # ids from the salt
    return [png, svg]


def _swing_segments(ts: pd.DataFrame, leg: str, start: float) -> list[pd.DataFrame]:
    """Complete swing phases of one leg that begin at or after `start`."""
    sw = ts[f"swing_{leg}"].to_numpy().astype(bool)
    edges = np.flatnonzero(np.diff(sw.astype(int)))
    starts = [i + 1 for i in edges if sw[i + 1]]
    ends = [i + 1 for i in edges if not sw[i + 1]]
    segs = []
    for s in starts:
        e = next((e for e in ends if e > s), None)
        if e is not None and ts.t_s.iloc[s] >= start:
            segs.append(ts.iloc[s:e])
    return segs


def _to_foot_frame(seg: pd.DataFrame, leg: str) -> dict[str, np.ndarray]:
    """Measured and planned foot of one swing in the foot frame O_F: rotate by the trunk pitch, and
    shift by h, the depth of the foot frame below the hip, taken from the plan at lift-off (z_F = 0)."""
    c, s = np.cos(seg.pitch_rad.to_numpy()), np.sin(seg.pitch_rad.to_numpy())

    def rotate(x: pd.Series, z: pd.Series) -> tuple[np.ndarray, np.ndarray]:  # = kinematics.foot_frame_from_body
        x, z = x.to_numpy(dtype=float), z.to_numpy(dtype=float)
        return c * x + s * z, -s * x + c * z

    px, pz = rotate(seg[f"plan_{leg}_x_m"], seg[f"plan_{leg}_z_m"])
    fx, fz = rotate(seg[f"foot_{leg}_x_m"], seg[f"foot_{leg}_z_m"])
    h = -pz[0]
    return {"t": seg.t_s.to_numpy() - seg.t_s.iloc[0], "plan_x": px, "plan_z": pz + h, "x": fx, "z": fz + h}


def fig4_swing(data: RunsData, leg: str = "LF") -> FigureResult:
    """Eqs. 3-5 for mu = 1/20 and mu = 0, with a stored run's planned and measured swings overlaid."""
    from repro.config.schema import GaitConfig, SwingConfig

    row = data.find_run("controller-comparison", controller="proposed", terrain_kind="flat")
    cfg = data.config("controller-comparison", row.run_id) if row is not None else None
    sw, gait = (cfg.swing, cfg.gait) if cfg is not None else (SwingConfig(), GaitConfig())
    S, H, T = sw.step_length, sw.step_height, gait.swing_period
    mus = [(1 / 20, "μ = 1/20 (eqs. 3-5)", "-", "#b2182b"), (0.0, "μ = 0 (composite cycloid [12])", "--", "#444444")]
    curves = {mu: {k: np.asarray(v) for k, v in sample_trajectory(S, H, T, mu, n=1001).items()} for mu, *_ in mus}
    for c in curves.values():  # close the curves at t = T_y (sample_trajectory covers [0, T_y))
        for k, v in zip(("t", "x", "dx", "ddx", "z", "dz", "ddz"), (T, S / 2, 0.0, 0.0, 0.0, 0.0, 0.0)):
            c[k] = np.append(c[k], v)

    notes, segs = [], []
    if row is not None:
        ts = data.timeseries("controller-comparison", row.run_id)
        segs = [_to_foot_frame(s, leg) for s in _swing_segments(ts, leg, cfg.stats_start)]
        if not segs:
            notes.append(f"run {row.run_id[:8]} has no complete swing of {leg} after {cfg.stats_start:g} s: "
                         "measured overlay not drawn")
        run_label = f"run {row.run_id[:8]} (proposed, flat, seed {int(row.seed)}, μ = {sw.mu:g})"
    else:
        notes.append("no stored run of `controller-comparison` (proposed, flat): measured overlay not drawn")
        run_label = ""

    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(7.2, 8.6), layout="constrained")
        gs = fig.add_gridspec(4, 2, height_ratios=[1.15, 1, 1, 1])
        ax_path = fig.add_subplot(gs[0, :])
        axes = {(r, c): fig.add_subplot(gs[r + 1, c]) for r in range(3) for c in range(2)}
        for i, s in enumerate(segs):
            lab = (f"measured foot, {len(segs)} swings of {leg}", "plan in the run (lift-off blend)") if i == 0 else (None, None)
            ax_path.plot(s["x"], s["z"], color="#1f5fbf", lw=0.7, alpha=0.45, label=lab[0])
            ax_path.plot(s["plan_x"], s["plan_z"], color="#7fb3e6", lw=0.7, ls=":", label=lab[1])
            axes[0, 0].plot(s["t"], s["x"], color="#1f5fbf", lw=0.7, alpha=0.45, label=lab[0])
            axes[0, 1].plot(s["t"], s["z"], color="#1f5fbf", lw=0.7, alpha=0.45, label=lab[0])
        for mu, lab, ls, col in mus:
            c = curves[mu]
            ax_path.plot(c["x"], c["z"], ls=ls, color=col, lw=1.6, label=lab)
            for r, key in enumerate(("", "d", "dd")):
                axes[r, 0].plot(c["t"], c[key + "x"], ls=ls, color=col, lw=1.4, label=lab)
                axes[r, 1].plot(c["t"], c[key + "z"], ls=ls, color=col, lw=1.4, label=lab)
        tp = stop_time(1 / 20, T)
        for r in range(3):
            for span in ((0.0, tp), (T - tp, T)):
                axes[r, 0].axvspan(*span, color="#b2182b", alpha=0.12, lw=0,
                                   label="ẋ = ẍ = 0 (stop time T_p, μ = 1/20)" if span[0] == 0 and r == 1 else None)
            for t0 in (0.0, T / 2, T):
                axes[r, 1].axvline(t0, color="#555555", lw=0.8, ls=":",
                                   label="ż = z̈ = 0" if t0 == 0 and r == 1 else None)
        ax_path.set(xlabel="x_F [m]", ylabel="z_F [m]", title=f"(a) foot path of leg {leg} in the foot frame O_F")
        ax_path.set_aspect("equal", adjustable="datalim")
        ax_path.legend(loc="lower center", ncols=2, fontsize=7.5)
        names = (("x [m]", "z [m]"), ("dx/dt [m/s]", "dz/dt [m/s]"), ("d²x/dt² [m/s²]", "d²z/dt² [m/s²]"))
        letters = "bcdefg"
        for r in range(3):
            for c in range(2):
                ax = axes[r, c]
                what = ("position", "velocity", "acceleration")[r]
                ax.set(ylabel=names[r][c], title=f"({letters[2 * r + c]}) {'xz'[c]} {what}")
                ax.set_xlim(-0.01, T + 0.01)
                if r == 2:
                    ax.set_xlabel("time since lift-off t [s]")
        axes[1, 0].legend(loc="upper left", fontsize=7)
        axes[1, 1].legend(loc="upper right", fontsize=7)
        axes[0, 0].legend(loc="lower right", fontsize=7)
    caption = (f"Fig. 4: swing foot trajectory (eqs. 3-5), S_o = {S:g} m, H_o = {H:g} m, T_y = {T:g} s. "
               "Shaded: the stop time T_p = μT_y in which the horizontal velocity and acceleration are zero; "
               "dotted: the instants where the vertical velocity is zero."
               + (f" Blue: the measured foot (hip frame rotated by the trunk pitch and shifted by the stance "
                  f"depth h) and the run's own plan, {run_label}." if segs else ""))
    return FigureResult("fig4_swing_trajectory", "Fig. 4 — swing foot trajectory", fig, caption, notes)


def _figure_legend(fig: plt.Figure, axes) -> None:
    """One legend above all panels, with every distinct label of the panels (first occurrence)."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen), loc="outside upper center", ncols=2 if len(seen) == 4 else min(3, len(seen)), fontsize=8,
               frameon=False)


def _comparison_row(data: RunsData, controller: str, terrain: str, seed: int) -> pd.Series | None:
    return data.find_run("controller-comparison", controller=controller, terrain_kind=terrain, seed=seed)


def fig6_orientation(data: RunsData, seed: int = 0) -> FigureResult | None:
    """Roll, pitch, yaw and forward velocity against time, three controllers, (a) flat and (b) uneven."""
    if not data.has("controller-comparison"):
        return None
    rows = [("roll_rad", "roll [deg]", True), ("pitch_rad", "pitch [deg]", True), ("yaw_rad", "yaw [deg]", True),
            ("vel_heading_x_mps", "forward velocity [m/s]", False)]  # fmt: skip
    notes, stats_start = [], None
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(4, 3, figsize=(10.4, 8.4), sharex="col", layout="constrained",
                                 gridspec_kw={"width_ratios": [1, 1, 0.75]})
        _every_run(data, axes[:, 2])
        for col, (terrain, title) in enumerate((("flat", "(a) flat terrain"), ("uneven", "(b) uneven terrain"))):
            heights = set()
            for ctrl, name in CONTROLLERS.items():
                r = _comparison_row(data, ctrl, terrain, seed)
                if r is None:
                    notes.append(f"no {terrain} run of {ctrl} with seed {seed}")
                    continue
                stats_start = data.config("controller-comparison", r.run_id).stats_start
                if terrain == "uneven":
                    heights.add(float(r.terrain_height))
                ts = data.timeseries("controller-comparison", r.run_id)
                t = ts.t_s.to_numpy()
                for i, (colname, ylabel, deg) in enumerate(rows):
                    y = ts[colname].to_numpy()
                    y = np.degrees(np.unwrap(y) if colname == "yaw_rad" else y) if deg else y
                    axes[i, col].plot(t, y, color=COLORS[ctrl], lw=0.9, label=name)
                    if bool(r.fell):
                        axes[i, col].plot(t[-1], y[-1], "x", color=COLORS[ctrl], ms=7, mew=1.8,
                                          label="fall (episode ends)" if i == 0 else None)
            h = f" ({', '.join(f'{x:.2f}' for x in sorted(heights))} m)" if heights else ""
            axes[0, col].set_title(f"{title}{h}, seed {seed}")
            for i, (_, ylabel, _) in enumerate(rows):
                axes[i, col].set_ylabel(ylabel)
            axes[-1, col].set_xlabel("time [s]")
            for ax in axes[:, col]:
                ax.set_xlim(left=0)
                if stats_start:
                    ax.axvspan(0, stats_start, color="#888888", alpha=0.12, lw=0,
                               label=f"before {stats_start:g} s: not in the statistics")
        target = None
        r0 = _comparison_row(data, "proposed", "flat", seed)
        if r0 is not None:
            target = float(data.timeseries("controller-comparison", r0.run_id).target_speed_mps.iloc[0])
            for ax in axes[-1]:
                ax.axhline(target, color="k", lw=0.8, ls="--", label=f"target {target:.2f} m/s")
        _figure_legend(fig, axes.flat)
    caption = (f"Fig. 6: body orientation and forward velocity (heading frame) of the three controllers, "
               f"seed {seed} (on uneven ground the seed is also the terrain seed). (c): every run of the "
               "comparison, one dot per seed (x: the run fell; forward speed is over survivors only), beside "
               "the mean and its 95 % bootstrap CI.")
    return FigureResult("fig6_orientation_velocity", "Fig. 6 — body orientation and forward velocity", fig,
                        caption, notes)


EVERY_RUN_ROWS = (("roll_rms_deg", "roll RMS [deg]"), ("pitch_rms_deg", "pitch RMS [deg]"),
                  ("yaw_drift_deg", "yaw drift [deg]"), ("mean_forward_speed_mps", "forward speed [m/s]"))


def _dots(ax, x: float, values: np.ndarray, fell: np.ndarray, color: str, width: float = 0.5) -> None:
    """One dot per run at x (spread sideways in value order, deterministic); runs that fell as x."""
    order = np.argsort(values, kind="stable")
    n = len(values)
    offsets = np.zeros(n)
    offsets[order] = (np.arange(n) - (n - 1) / 2) * (width / max(n, 1))
    ok = np.isfinite(values)
    for mask, marker in ((ok & ~fell, "o"), (ok & fell, "x")):
        if mask.any():
            ax.scatter(x + offsets[mask], values[mask], s=12, marker=marker, color=color, alpha=0.7, lw=1.0,
                       zorder=3, label="_run")


def _mean_ci(ax, x: float, values: np.ndarray, color: str, marker: str, label: str | None) -> None:
    e = bootstrap_ci(values)
    if e.n == 0:
        return
    lo, hi = (e.lo, e.hi) if e.has_ci else (e.mean, e.mean)
    ax.errorbar([x], [e.mean], yerr=[[e.mean - lo], [hi - e.mean]], color=color, marker=marker, ms=5, lw=1.4,
                capsize=3, mfc="white", zorder=4, label=label or "_mean")


def _every_run(data: RunsData, axes) -> None:
    """Column (c) of Fig. 6: every run's summary value per terrain and controller, with the mean and CI."""
    df = data.summary("controller-comparison")
    terrains = [t for t in ("flat", "uneven") if (df.terrain_kind == t).any()]
    ctrls = list(CONTROLLERS)
    for row, (ax, (metric, ylabel)) in enumerate(zip(axes, EVERY_RUN_ROWS)):
        for ti, terrain in enumerate(terrains):
            for k, ctrl in enumerate(ctrls):
                g = df[(df.terrain_kind == terrain) & (df.controller == ctrl)]
                if not len(g) or metric not in g.columns:
                    continue
                x = ti * (len(ctrls) + 1) + k
                v = metric_values(g, metric)
                fell = g.fell.astype(bool).to_numpy() if "fell" in g.columns else np.zeros(len(g), bool)
                _dots(ax, x - 0.12, v, fell, COLORS[ctrl], width=0.4)
                _mean_ci(ax, x + 0.3, v, COLORS[ctrl], MARKERS[ctrl], None)
        ax.set_ylabel(ylabel)
        ax.set_xticks([ti * (len(ctrls) + 1) + (len(ctrls) - 1) / 2 for ti in range(len(terrains))], terrains)
        ax.set_xlim(-0.7, len(terrains) * (len(ctrls) + 1) - 1.3)
        if row == 0:
            ax.set_title("(c) every run, mean, 95 % CI")


def sweep_estimates(data: RunsData) -> pd.DataFrame:
    df = data.summary("terrain-sweep")
    return group_estimates(df, ["controller", "terrain_height"], [m for m, _ in SWEEP_METRICS]) if len(df) else df


def fig_sweep(data: RunsData) -> FigureResult | None:
    """Speed, roll RMS, slip and fall rate against terrain height: every run, and the mean and 95 % CI over seeds."""
    est = sweep_estimates(data)
    if len(est) == 0:
        return None
    df = data.summary("terrain-sweep")
    heights = sorted(est.terrain_height.unique())
    step = min(np.diff(heights)) if len(heights) > 1 else 0.02
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 2, figsize=(7.2, 5.6), sharex=True, layout="constrained")
        for k, (ctrl, name) in enumerate(CONTROLLERS.items()):
            g = est[est.controller == ctrl].sort_values("terrain_height")
            if len(g) == 0:
                continue
            x = g.terrain_height.to_numpy() + (k - 1) * 0.22 * step  # offsets keep the controllers apart
            runs = df[df.controller == ctrl]
            for ax, (m, ylabel) in zip(axes.flat, SWEEP_METRICS):
                for h, xh in zip(g.terrain_height, x):  # every run, left of its controller's mean
                    cell = runs[(runs.terrain_height - h).abs() < 1e-9]
                    fell = cell.fell.astype(bool).to_numpy() if "fell" in cell.columns else np.zeros(len(cell), bool)
                    _dots(ax, xh - 0.07 * step, metric_values(cell, m), fell,
                          COLORS[ctrl], width=0.1 * step)
                y, lo, hi = g[f"{m}_mean"].to_numpy(), g[f"{m}_lo"].to_numpy(), g[f"{m}_hi"].to_numpy()
                lo, hi = np.where(np.isfinite(lo), lo, y), np.where(np.isfinite(hi), hi, y)
                ax.errorbar(x + 0.04 * step, y, yerr=[y - lo, hi - y], color=COLORS[ctrl], marker=MARKERS[ctrl],
                            ms=4, lw=1.2, capsize=2.5, label=name)
                ax.set_ylabel(ylabel)
        for ax, letter in zip(axes.flat, "abcd"):
            ax.set_title(f"({letter}) {ax.get_ylabel().split(' [')[0]}")
            ax.axvline(0.24, color="#777777", lw=0.8, ls=":")
        for ax in axes[-1]:
            ax.set_xlabel("terrain z dimension [m]")
            ax.set_xticks(heights)
        axes[1, 1].set_ylim(-0.05, 1.05)
        _figure_legend(fig, axes.flat)
    n = est.n_runs.min(), est.n_runs.max()
    caption = (f"Terrain-height sweep: mean over terrain seeds (n = {n[0]}" + (f"-{n[1]}" if n[1] != n[0] else "")
               + " per point) with 95 % bootstrap CIs, and every run as a dot to the left of its mean (x: a run that fell; "
               "the speed is over survivors only); dotted: 0.24 m, above which the paper reports easier slip.")
    return FigureResult("fig_terrain_sweep", "Terrain-height sweep", fig, caption)


def _set_state(physics, ts_row: pd.Series) -> None:
    import mujoco

    from repro.sim.timeseries import joint_cols

    d = physics.data
    d.qpos[0:3] = [ts_row.trunk_x_m, ts_row.trunk_y_m, ts_row.trunk_z_m]
    d.qpos[3:7] = [ts_row.trunk_qw, ts_row.trunk_qx, ts_row.trunk_qy, ts_row.trunk_qz]
    d.qpos[physics.ids.qpos] = ts_row[joint_cols("q")].to_numpy(dtype=float)
    d.qvel[:] = 0.0
    mujoco.mj_forward(physics.model.ptr, d.ptr)


def fig5_snapshots(data: RunsData, seed: int = 0, fraction: float = 0.8) -> FigureResult | None:
    """The proposed controller on flat and uneven ground, a stored state rendered offscreen.

    The uneven ground is drawn so its shape reads: the plane's checker texture on the height field
    (0.5 m tiles), its contour lines around the robot (as in the recordings), a low camera and a low light."""
    if not data.has("controller-comparison"):
        return None
    from repro.sim.episode import make_physics

    images, notes, steps = [], [], []
    for terrain in ("flat", "uneven"):
        r = _comparison_row(data, "proposed", terrain, seed)
        if r is None:
            notes.append(f"no {terrain} run of the proposed controller with seed {seed}")
            continue
        ts = data.timeseries("controller-comparison", r.run_id)
        i = int(fraction * (len(ts) - 1))
        physics, surface = make_physics(data.config("controller-comparison", r.run_id), textures=True)
        _set_state(physics, ts.iloc[i])
        try:
            img, step = _snapshot(physics, surface, ts.iloc[i])
        except Exception as exc:  # no EGL/OSMesa/GLFW: skip the figure, say so once
            return FigureResult("fig5_snapshots", "Fig. 5 — snapshots", None, "",  # type: ignore[arg-type]
                                [f"Fig. 5 not rendered: no OpenGL context ({type(exc).__name__}: {exc})"])
        label = "flat terrain" if terrain == "flat" else f"uneven terrain ({float(r.terrain_height):.2f} m)"
        steps += [step] if step else []
        images.append((img, f"{label}, t = {ts.t_s.iloc[i]:.2f} s"))
    if not images:
        return None
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(images), figsize=(3.6 * len(images), 2.7), layout="constrained",
                                 squeeze=False)
        for ax, (img, title), letter in zip(axes[0], images, "ab"):
            ax.imshow(img)
            ax.set_title(f"({letter}) {title}")
            ax.set_axis_off()
    contours = (f"; on uneven ground 0.5 m tiles follow the surface and dark lines are contours every "
                f"{1000 * steps[0]:g} mm (its relief around the robot is ~1 cm)") if steps else ""
    caption = (f"Fig. 5: the proposed controller trotting (seed {seed}), stored state at {fraction:.0%} of the "
               f"run restored into MuJoCo and rendered offscreen (low camera beside the robot{contours}).")
    return FigureResult("fig5_snapshots", "Fig. 5 — snapshots", fig, caption, notes)


def _snapshot(physics, surface, ts_row: pd.Series) -> tuple[np.ndarray, float | None]:
    """A 720x480 image from a low camera beside the trunk; on a height field, its texture and contour lines.
    Returns the image and the contour step [m] (None on flat ground)."""
    import mujoco
    from dm_control.mujoco.engine import MovableCamera

    from repro.record.scene import contour_lines

    m = physics.model.ptr
    lines: list[np.ndarray] = []
    step = None
    trunk = np.array([ts_row.trunk_x_m, ts_row.trunk_y_m, ts_row.trunk_z_m])
    if surface.heights is not None:
        tex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXTURE, "ground_tex")
        mat = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "terrain_mat")
        if tex >= 0 and mat >= 0:  # the checker on the height field, 0.5 m tiles (set before the first render)
            m.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex
            m.mat_texrepeat[mat] = [surface.size_x / 1.0, surface.size_y / 1.0]
            m.mat_rgba[mat] = [1.0, 0.93, 0.8, 1.0]
        lo, hi = (trunk[0] - 3.0, trunk[1] - 3.0), (trunk[0] + 5.0, trunk[1] + 3.0)
        step, lines = contour_lines(surface, lo, hi)
    if m.nlight:  # a low light from the front left: slopes shade
        m.light_dir[0] = np.array([0.5, 0.6, -0.45]) / np.linalg.norm([0.5, 0.6, -0.45])

    def add_contours(_physics, scene: mujoco.MjvScene) -> None:
        for line in lines:
            for p0, p1 in zip(line[:-1] + [0, 0, 0.004], line[1:] + [0, 0, 0.004]):
                if scene.ngeom >= scene.maxgeom:
                    return
                scene.ngeom += 1  # (scene.geoms lists the first ngeom)
                g = scene.geoms[scene.ngeom - 1]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9),
                                    np.array([0.12, 0.08, 0.04, 1.0], np.float32))  # fmt: skip
                mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.006, p0, p1)

    n_segments = sum(len(line) - 1 for line in lines)
    camera = MovableCamera(physics, height=480, width=720, max_geom=m.ngeom + n_segments + 100,
                           scene_callback=add_contours)  # fmt: skip
    camera.set_pose(trunk - [0.0, 0.0, 0.15], distance=3.0, azimuth=70.0, elevation=-14.0)
    return camera.render(), step
