"""One episode as a Rerun recording (.rrd): the robot and terrain in 3D, the time series as plots.

Everything is sent column-wise after the episode (`send_columns`, one call per entity over all
control steps): per-frame `log` calls would cost ~0.1 ms each, more than the whole recording.
The robot is not re-simulated: the recorded state (trunk pose + 8 joint angles) of every row is
replayed through `mj_kinematics`, which gives each geom's world pose exactly as MuJoCo had it.

The recording is a pure function of the run: its recording_id is derived from the run_id, it has no
start-time property, and machine timings are left out of the properties, so recording a run twice
gives data that `rerun rrd compare` finds equal.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from repro.control.gait import LEG_NAMES
from repro.model.robot import hip_offsets
from repro.model.scene import ROBOT_PREFIX
from repro.model.terrain import GROUND_RGBA, TerrainSurface
from repro.sim.episode import EpisodeResult, make_physics
from repro.sim.timeseries import joint_cols, leg_cols

APPLICATION_ID = "repro"
TIMELINE = "sim_time"  # simulation time t_s [s], one row per control step

# Entity paths.
WORLD = "world"
TERRAIN = "world/terrain"
ROBOT = "world/robot"  # + "/<geom>" (trunk, LF_thigh, LF_shin, LF_foot, ...)
FEET_PLANNED = "world/feet/planned"  # the cycloid swing target of each swinging leg, per step
FEET_MEASURED = "world/feet/measured"  # the foot sites, per step
FEET_PLANNED_PATH = "world/feet/planned_path"  # static: every planned swing, one strip each
FEET_MEASURED_PATH = "world/feet/measured_path"  # static: the whole foot path, one strip per leg
CONTACT_FORCES = "world/forces/contact"
VMC_FORCE = "world/forces/vmc_force"
VMC_TORQUE = "world/forces/vmc_torque"
PLOTS = "plots"  # + "/<timeseries column>" (and roll_deg, pitch_deg, yaw_deg)

# Arrow scales: contact forces of a 91 kg robot are ~450 N per stance foot -> ~0.45 m arrows.
FORCE_SCALE_M_PER_N = 0.001
TORQUE_SCALE_M_PER_NM = 0.01
CHECKER_TILE_M = 0.5  # ground tiles (motion cue on flat ground)
GROUND_MARGIN_M = 3.0  # ground drawn this far around the trunk's path

# Summary keys that depend on the machine, not on the run: kept out so recordings are reproducible.
TIMING_KEYS = ("wall_time_s", "physics_wall_time_s", "real_time_factor")
PROVENANCE_KEYS = ("code_version", "repro", "mujoco", "dm_control", "numpy", "python", "git_commit")

DEG_COLUMNS = {"roll_deg": "roll_rad", "pitch_deg": "pitch_rad", "yaw_deg": "yaw_rad"}
PLOT_COLUMNS = (
    ["roll_rad", "pitch_rad", "yaw_rad", "vel_heading_x_mps", "target_speed_mps", "trunk_height_m"]
    + joint_cols("q") + joint_cols("tau")
    + leg_cols("phase") + leg_cols("contact")
    + ["vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]
)  # fmt: skip

_LEG_RGB = {"LF": (230, 80, 60), "RF": (60, 160, 230), "LH": (240, 180, 40), "RH": (120, 200, 90)}


def plot_path(column: str) -> str:
    return f"{PLOTS}/{column}"


def default_blueprint(path_min: tuple[float, float] = (0.0, 0.0), path_max: tuple[float, float] = (1.0, 0.0)) -> rrb.Blueprint:
    """3D view beside the Fig. 6 quantities (attitude, forward velocity), joints and gait in tabs.

    The 3D eye looks at the trunk's path (x, y bounds) from the right side and above, far enough to
    see all of it (a tracking eye would zoom onto the trunk's bounding box and lose the terrain).
    """

    def series(name: str, columns: list[str]) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, contents=[plot_path(c) for c in columns])

    (x0, y0), (x1, y1) = path_min, path_max
    span = max(x1 - x0, y1 - y0, 1.0)
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.3)
    eye = (centre[0] - 0.15 * span, centre[1] - 0.8 * span - 1.5, 0.35 * span + 1.0)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="robot", origin=WORLD, eye_controls=rrb.EyeControls3D(position=eye, look_target=centre)
            ),
            rrb.Vertical(
                series("Fig. 6: roll, pitch, yaw [deg]", list(DEG_COLUMNS)),
                series("Fig. 6: forward velocity [m/s]", ["vel_heading_x_mps", "target_speed_mps"]),
                rrb.Tabs(
                    series("joint angles [rad]", joint_cols("q")),
                    series("joint torques [N m]", joint_cols("tau")),
                    series("gait phase", leg_cols("phase")),
                    series("contact", leg_cols("contact")),
                    series("trunk height [m]", ["trunk_height_m"]),
                    series("virtual wrench (eq. 23)", ["vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]),
                    name="joints and gait",
                ),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=True,
    )


def write_recording(result: EpisodeResult, summary: dict, path: Path) -> None:
    """Write the episode as an .rrd file at `path` (no viewer, no global stream)."""
    cfg = result.config
    ts = result.timeseries
    run_id = str(summary["run_id"])
    rec = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/{run_id}"),
        send_properties=False,  # the automatic properties hold the wall-clock start time
    )
    xy = ts[["trunk_x_m", "trunk_y_m"]].to_numpy()
    rec.save(path, default_blueprint=default_blueprint(tuple(xy.min(axis=0)), tuple(xy.max(axis=0))))
    times = rr.TimeColumn(TIMELINE, duration=ts["t_s"].to_numpy())
    physics, terrain = make_physics(cfg)

    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_properties(rec, result, summary)
    _log_terrain(rec, terrain, ts)
    _log_robot(rec, physics, ts, times)
    _log_feet(rec, cfg, ts, times)
    _log_forces(rec, ts, times)
    _log_plots(rec, ts, times)
    rec.disconnect()  # flushes, closes the file sink and writes the footer


# --- properties ---------------------------------------------------------------------------------


def _log_properties(rec: rr.RecordingStream, result: EpisodeResult, summary: dict) -> None:
    cfg = result.config.model_dump(mode="json")
    name = f"{summary.get('experiment', '?')}/{result.config.controller.name}/{result.config.terrain.kind}/seed{result.config.seed}"
    rec.send_recording_name(name)
    rec.send_property("config", _any_values(cfg))
    rec.send_property("summary", _any_values({k: v for k, v in summary.items() if k not in TIMING_KEYS}))
    from repro.store.runstore import now, provenance  # late: keeps the store out of this module's imports

    prov = provenance(now())
    rec.send_property("provenance", _any_values({k: prov.get(k) for k in PROVENANCE_KEYS} | {"rerun": rr.__version__}))


def _any_values(data: dict[str, Any]) -> rr.AnyValues:
    """A nested dict as dotted scalar keys, plus the whole dict as JSON (the exact round trip)."""
    flat: dict[str, Any] = {}

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                visit(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, (list, tuple)):
            flat[prefix] = json.dumps(value)
        elif value is not None:
            flat[prefix] = value

    visit("", data)
    return rr.AnyValues(json=json.dumps(data, sort_keys=True), **flat)


# --- 3D -----------------------------------------------------------------------------------------


def _log_terrain(rec: rr.RecordingStream, terrain: TerrainSurface, ts: pd.DataFrame) -> None:
    """Static ground: a checkered plane around the path, and the uneven patch as a height mesh."""
    x, y = ts["trunk_x_m"].to_numpy(), ts["trunk_y_m"].to_numpy()
    lo = np.floor((np.array([x.min(), y.min()]) - GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    hi = np.ceil((np.array([x.max(), y.max()]) + GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    if terrain.heights is None:
        rec.log(f"{TERRAIN}/ground", _checker_mesh(lo, hi, terrain.plane_height), static=True)
        return
    rec.log(f"{TERRAIN}/hfield", _height_mesh(terrain), static=True)
    inside = (np.abs(np.r_[lo, hi]) <= 0.5 * np.r_[terrain.size_x, terrain.size_y, terrain.size_x, terrain.size_y]).all()
    if not inside:  # the robot reaches the plane around the patch
        rec.log(f"{TERRAIN}/ground", _checker_mesh(lo, hi, terrain.plane_height - 1e-3), static=True)


def _checker_mesh(lo: np.ndarray, hi: np.ndarray, z: float) -> rr.Mesh3D:
    nx, ny = np.round((hi - lo) / CHECKER_TILE_M).astype(int)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    xy = lo + CHECKER_TILE_M * (np.stack([i, j], axis=1)[:, None, :] + corners[None])  # (tiles, 4, 2)
    verts = np.concatenate([xy, np.full((*xy.shape[:2], 1), z)], axis=2).reshape(-1, 3)
    base = 4 * np.arange(len(i))[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    dark = ((i + j) % 2 == 0)[:, None].repeat(4, axis=1).ravel()
    colors = np.where(dark[:, None], [95, 90, 82], [130, 124, 114]).astype(np.uint8)
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colors,
                     vertex_normals=np.tile([0.0, 0.0, 1.0], (len(verts), 1)))  # fmt: skip


def _height_mesh(terrain: TerrainSurface) -> rr.Mesh3D:
    """The hfield's triangles (rows along y, row 0 at y = -size), split like MuJoCo's collider."""
    h = terrain.heights
    nrow, ncol = h.shape
    xx, yy = np.meshgrid(terrain.xs, terrain.ys)
    verts = np.stack([xx, yy, h], axis=-1).reshape(-1, 3)
    r, c = np.meshgrid(np.arange(nrow - 1), np.arange(ncol - 1), indexing="ij")
    v00 = (r * ncol + c).ravel()
    v10, v01, v11 = v00 + 1, v00 + ncol, v00 + ncol + 1  # +1 along x (column), +ncol along y (row)
    tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    dhdy, dhdx = np.gradient(h, terrain.ys, terrain.xs)
    normals = np.stack([-dhdx, -dhdy, np.ones_like(h)], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # Shade by height (darker low, lighter high) so the relief reads without a texture.
    span = max(float(h.max() - h.min()), 1e-9)
    shade = 0.75 + 0.4 * ((h - h.min()) / span).reshape(-1, 1)
    colors = np.clip(np.array(GROUND_RGBA[:3]) * 255 * shade, 0, 255).astype(np.uint8)
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_normals=normals, vertex_colors=colors)


def _log_robot(rec: rr.RecordingStream, physics, ts: pd.DataFrame, times: rr.TimeColumn) -> None:
    """Static shape per geom, plus one Transform3D column per geom from the replayed kinematics."""
    m, d = physics.model.ptr, physics.data.ptr
    geoms = [g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(ROBOT_PREFIX)]
    bodies = m.geom_bodyid[geoms]
    qpos_idx = physics.ids.qpos
    # One qpos row per control step; the loop only copies arrays (it runs 4000 times for 20 s).
    qpos = np.tile(d.qpos, (len(ts), 1))
    qpos[:, 0:7] = ts[["trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]]
    qpos[:, qpos_idx] = ts[joint_cols("q")]  # JOINT_NAMES order, the order of ids.qpos
    pos = np.empty((len(ts), m.ngeom, 3))
    body_quat = np.empty((len(ts), m.nbody, 4))
    for k in range(len(ts)):
        d.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        pos[k] = d.geom_xpos
        body_quat[k] = d.xquat
    pos, body_quat = pos[:, geoms], body_quat[:, bodies]
    quat = _quat_mul(body_quat, m.geom_quat[geoms][None])  # world orientation of each geom (wxyz)

    for gi, g in enumerate(geoms):
        entity = f"{ROBOT}/{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g).removeprefix(ROBOT_PREFIX)}"
        rec.log(entity, _geom_shape(m, g), static=True)
        rec.send_columns(
            entity,
            indexes=[times],
            columns=rr.Transform3D.columns(translation=pos[:, gi], quaternion=quat[:, gi][:, [1, 2, 3, 0]]),  # xyzw
        )


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions, broadcast over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _geom_shape(m: mujoco.MjModel, g: int):
    """The geom in its own frame (MuJoCo: centred, capsule/cylinder axis along local z)."""
    size = m.geom_size[g]
    rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
    color = (np.asarray(rgba) * 255).astype(np.uint8)
    kind = m.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # Rerun's capsule runs from its origin along +z: shift it back by the half length.
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[color],
                             fill_mode="solid")  # fmt: skip
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} has no Rerun shape here")


def _hip_to_world(ts: pd.DataFrame, hips: np.ndarray, leg: int, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Hip-frame (x, z) of one leg -> world points: p = trunk + R (hip + [x, 0, z]) (pitch-only legs)."""
    quat = ts[["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]].to_numpy()
    local = hips[leg] + np.stack([x, np.zeros_like(x), z], axis=1)
    return ts[["trunk_x_m", "trunk_y_m", "trunk_z_m"]].to_numpy() + _rotate(quat, local)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (n, 3) by wxyz quaternions q (n, 4)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _log_feet(rec: rr.RecordingStream, cfg, ts: pd.DataFrame, times: rr.TimeColumn) -> None:
    """Planned (cycloid) and measured feet: the current points per step, the whole paths as static strips.

    One entity per kind holding the four legs (colored per leg), not one per leg: every entity costs
    a send call and a row-id column, and the feet are always looked at together.
    """
    hips = hip_offsets(cfg.robot)
    planned = np.stack(
        [_hip_to_world(ts, hips, i, ts[f"plan_{l}_x_m"].to_numpy(), ts[f"plan_{l}_z_m"].to_numpy())
         for i, l in enumerate(LEG_NAMES)], axis=1,
    )  # fmt: skip  # (n, 4, 3); NaN where a leg has no plan (VMC stance)
    measured = np.stack([ts[[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"]].to_numpy() for l in LEG_NAMES], 1)
    has_plan = np.isfinite(planned).all(axis=2)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    pale = (0.5 * colors + 127).astype(np.uint8)

    rec.log(FEET_MEASURED, rr.Points3D.from_fields(colors=colors, radii=[0.02]), static=True)
    rec.send_columns(
        FEET_MEASURED, indexes=[times],
        columns=rr.Points3D.columns(positions=measured.reshape(-1, 3)).partition([4] * len(ts)),
    )  # fmt: skip
    # Rows list only the legs with a plan, so per-instance colors would shift: color by class id (leg).
    rec.log(FEET_PLANNED, rr.AnnotationContext([(i, l, tuple(pale[i])) for i, l in enumerate(LEG_NAMES)]), static=True)
    rec.log(FEET_PLANNED, rr.Points3D.from_fields(radii=[0.02]), static=True)
    legs = np.broadcast_to(np.arange(4), has_plan.shape)
    rec.send_columns(
        FEET_PLANNED, indexes=[times],
        columns=rr.Points3D.columns(positions=planned[has_plan], class_ids=legs[has_plan]).partition(has_plan.sum(1)),
    )  # fmt: skip

    strips, strip_colors = [], []
    for i in range(4):
        for s in _runs(has_plan[:, i]):
            if s.stop - s.start > 1:
                strips.append(planned[s, i])
                strip_colors.append(pale[i])
    if strips:
        rec.log(FEET_PLANNED_PATH, rr.LineStrips3D(strips, colors=strip_colors, radii=[0.004]), static=True)
    rec.log(FEET_MEASURED_PATH, rr.LineStrips3D(list(np.swapaxes(measured, 0, 1)), colors=colors, radii=[0.003]), static=True)


def _runs(mask: np.ndarray) -> list[slice]:
    """Maximal runs of True in a boolean array, as slices."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


def _log_forces(rec: rr.RecordingStream, ts: pd.DataFrame, times: rr.TimeColumn) -> None:
    """Ground forces at the feet and the virtual wrench of eq. 23 at the trunk, as arrows."""
    n = len(ts)
    feet = np.stack([ts[[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"]].to_numpy() for l in LEG_NAMES], 1)
    force = np.stack([ts[[f"force_{l}_x_n", f"force_{l}_y_n", f"force_{l}_z_n"]].to_numpy() for l in LEG_NAMES], 1)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    rec.log(CONTACT_FORCES, rr.Arrows3D.from_fields(colors=colors, radii=[0.008]), static=True)
    rec.send_columns(
        CONTACT_FORCES, indexes=[times],
        columns=rr.Arrows3D.columns(
            origins=feet.reshape(-1, 3), vectors=FORCE_SCALE_M_PER_N * force.reshape(-1, 3)
        ).partition([4] * n),
    )  # fmt: skip

    # The wrench is in the trunk frame (x forward, z up); NaN for the trajectory controller -> no arrow.
    quat = ts[["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]].to_numpy()
    trunk = ts[["trunk_x_m", "trunk_y_m", "trunk_z_m"]].to_numpy()
    f_body = np.stack([ts["vmc_fx_n"], np.zeros(n), ts["vmc_fz_n"]], axis=1)
    t_body = ts[["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]].to_numpy()
    for entity, body, scale, rgb in (
        (VMC_FORCE, f_body, FORCE_SCALE_M_PER_N, (250, 250, 250)),
        (VMC_TORQUE, t_body, TORQUE_SCALE_M_PER_NM, (200, 80, 220)),
    ):
        ok = np.isfinite(body).all(axis=1)
        rec.log(entity, rr.Arrows3D.from_fields(colors=[rgb], radii=[0.012]), static=True)
        rec.send_columns(
            entity, indexes=[times],
            columns=rr.Arrows3D.columns(origins=trunk[ok], vectors=scale * _rotate(quat[ok], body[ok])).partition(ok.astype(int)),
        )  # fmt: skip


# --- plots --------------------------------------------------------------------------------------


def _log_plots(rec: rr.RecordingStream, ts: pd.DataFrame, times: rr.TimeColumn) -> None:
    """One scalar entity per timeseries column (same name), plus roll/pitch/yaw in degrees."""
    series = {c: ts[c].to_numpy(dtype=np.float64) for c in PLOT_COLUMNS}
    series |= {deg: np.degrees(ts[rad].to_numpy()) for deg, rad in DEG_COLUMNS.items()}
    for name, values in series.items():
        rec.log(plot_path(name), rr.SeriesLines(names=name, widths=1.5), static=True)
        rec.send_columns(plot_path(name), indexes=[times], columns=rr.Scalars.columns(scalars=values))
