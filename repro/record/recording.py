"""One episode as a Rerun recording (.rrd): the robot and terrain in 3D, the time series as plots.

Everything is sent column-wise after the episode: per-frame `log` calls would cost ~0.1 ms each,
more than the whole recording. The per-step columns of all entities go out as one Arrow record
batch (`_TemporalBatch`, one send; Rerun splits it into one chunk per entity). Every entity still
costs a chunk with its own time and row-id columns, so related plot series share one entity: a
multi-valued `Scalars` column whose series are named (`SeriesLines.names`) after their
timeseries.parquet columns.

The robot is not re-simulated: the recorded state (trunk pose + 8 joint angles) of every row goes
through a vectorised forward kinematics over the compiled robot model (`geom_poses`, the same
computation as `mj_kinematics` for a free joint and hinges), which gives each geom's world pose as
MuJoCo had it. The robot-only model is compiled once per robot configuration and cached.

The recording is a pure function of the run: its recording_id is derived from the run_id, it has no
start-time property, and machine timings are left out of the properties, so recording a run twice
gives data that `rerun rrd compare` finds equal.
"""

from __future__ import annotations

import functools
import json
import uuid
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pandas as pd
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from dm_control import mjcf

from repro.config.schema import RobotConfig, RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.robot import JOINT_NAMES, build_robot, hip_offsets
from repro.model.scene import ROBOT_PREFIX
from repro.model.terrain import GROUND_RGBA, TerrainSurface, add_terrain
from repro.sim.episode import EpisodeResult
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
PLOTS = "plots"  # + "/<group>" (PLOT_GROUPS): one multi-series Scalars entity per group

# Arrow scales: contact forces of a 91 kg robot are ~450 N per stance foot -> ~0.45 m arrows.
FORCE_SCALE_M_PER_N = 0.001
TORQUE_SCALE_M_PER_NM = 0.01
CHECKER_TILE_M = 0.5  # ground tiles (motion cue on flat ground)
GROUND_MARGIN_M = 3.0  # ground drawn this far around the trunk's path

# Summary keys that depend on the machine, not on the run: kept out so recordings are reproducible.
TIMING_KEYS = ("wall_time_s", "physics_wall_time_s", "real_time_factor")
PROVENANCE_KEYS = ("code_version", "repro", "mujoco", "dm_control", "numpy", "python", "git_commit")

DEG_COLUMNS = {"roll_deg": "roll_rad", "pitch_deg": "pitch_rad", "yaw_deg": "yaw_rad"}
# Plot entity (under PLOTS) -> its series, each named after its timeseries column (the *_deg series
# are the *_rad columns in degrees). One entity per group: the series of a group are plotted together.
PLOT_GROUPS: dict[str, list[str]] = {
    "attitude": list(DEG_COLUMNS),  # Fig. 6
    "attitude_rad": list(DEG_COLUMNS.values()),
    "velocity": ["vel_heading_x_mps", "target_speed_mps"],  # Fig. 6
    "trunk_height": ["trunk_height_m"],
    "joints/q": joint_cols("q"),
    "joints/tau": joint_cols("tau"),
    "legs/phase": leg_cols("phase"),
    "legs/contact": leg_cols("contact"),
    "vmc_wrench": ["vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"],  # eq. 23
}
PLOT_COLUMNS = [c for cols in PLOT_GROUPS.values() for c in cols if c not in DEG_COLUMNS]  # as in timeseries

_QUAT_ID = np.array([1.0, 0.0, 0.0, 0.0])
_LEG_RGB = {"LF": (230, 80, 60), "RF": (60, 160, 230), "LH": (240, 180, 40), "RH": (120, 200, 90)}
_XYZ_RGB = [(230, 70, 70), (70, 190, 70), (70, 110, 230)]
_SERIES_RGB = {
    "attitude": _XYZ_RGB,
    "attitude_rad": _XYZ_RGB,
    "velocity": [(60, 160, 230), (150, 150, 150)],
    "trunk_height": [(200, 200, 200)],
    # Per leg: hip in the leg's color, knee paler.
    "joints/q": [c for leg in LEG_NAMES for c in (_LEG_RGB[leg], tuple(int(0.5 * v + 127) for v in _LEG_RGB[leg]))],
    "legs/phase": [_LEG_RGB[leg] for leg in LEG_NAMES],
    "vmc_wrench": [(250, 250, 250), (160, 160, 160)] + _XYZ_RGB,
}
_SERIES_RGB["joints/tau"] = _SERIES_RGB["joints/q"]
_SERIES_RGB["legs/contact"] = _SERIES_RGB["legs/phase"]


def plot_path(group: str) -> str:
    """Entity path of a plot group (a key of PLOT_GROUPS)."""
    return f"{PLOTS}/{group}"


def plot_series(column: str) -> tuple[str, int]:
    """(entity path, series index) of a timeseries column (or *_deg series) in the recording."""
    for group, cols in PLOT_GROUPS.items():
        if column in cols:
            return plot_path(group), cols.index(column)
    raise KeyError(column)


def default_blueprint(path_min: tuple[float, float] = (0.0, 0.0), path_max: tuple[float, float] = (1.0, 0.0)) -> rrb.Blueprint:
    """3D view beside the Fig. 6 quantities (attitude, forward velocity), joints and gait in tabs.

    The 3D eye looks at the trunk's path (x, y bounds) from the right side and above, far enough to
    see all of it (a tracking eye would zoom onto the trunk's bounding box and lose the terrain).
    """

    def series(name: str, *groups: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, contents=[plot_path(g) for g in groups])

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
                series("Fig. 6: roll, pitch, yaw [deg]", "attitude"),
                series("Fig. 6: forward velocity [m/s]", "velocity"),
                rrb.Tabs(
                    series("joint angles [rad]", "joints/q"),
                    series("joint torques [N m]", "joints/tau"),
                    series("gait phase", "legs/phase"),
                    series("contact", "legs/contact"),
                    series("trunk height [m]", "trunk_height"),
                    series("virtual wrench (eq. 23)", "vmc_wrench"),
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
    ts = _Columns(result.timeseries)
    run_id = str(summary["run_id"])
    rec = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/{run_id}"),
        send_properties=False,  # the automatic properties hold the wall-clock start time
    )
    xy = ts["trunk_x_m", "trunk_y_m"]
    rec.save(path, default_blueprint=default_blueprint(tuple(xy.min(axis=0)), tuple(xy.max(axis=0))))
    times = _TemporalBatch(ts["t_s"])

    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_properties(rec, result, summary)
    _log_terrain(rec, _terrain_surface(cfg), ts)
    _log_robot(rec, robot_replay(cfg.robot), ts, times)
    _log_feet(rec, cfg, ts, times)
    _log_forces(rec, ts, times)
    _log_plots(rec, ts, times)
    times.send(rec)
    rec.disconnect()  # flushes, closes the file sink and writes the footer


_ARCHETYPES = {"Transform3D": rr.Transform3D, "Points3D": rr.Points3D, "Arrows3D": rr.Arrows3D, "Scalars": rr.Scalars}
_SAMPLES = {"translation": [[0.0, 0.0, 0.0]], "quaternion": [[0.0, 0.0, 0.0, 1.0]], "positions": [[0.0, 0.0, 0.0]],
            "origins": [[0.0, 0.0, 0.0]], "vectors": [[0.0, 0.0, 0.0]], "class_ids": [0], "scalars": [0.0]}  # fmt: skip


@functools.cache
def _component(archetype: str, field: str) -> tuple[dict[str, str], pa.DataType]:
    """Rerun's column metadata and Arrow type of one archetype field, from its `columns()` on one row."""
    (col,) = _ARCHETYPES[archetype].columns(**{field: _SAMPLES[field]})
    d = col.component_descriptor()
    meta = {"rerun:kind": "data", "rerun:component": d.component}
    meta |= {"rerun:archetype": d.archetype} if d.archetype else {}
    meta |= {"rerun:component_type": d.component_type} if d.component_type else {}
    return meta, col.as_arrow_array().type


class _TemporalBatch:
    """The per-step columns of all entities as one Arrow record batch on the sim_time index.

    One `send_record_batch` at the end, which Rerun splits into one chunk per entity: the same
    chunks as a `send_columns` per entity, without the Python cost of an archetype `columns()` and a
    send per entity (~0.5 ms each). Each column is a list array (one list of instances per row),
    typed and described exactly as the archetype's `columns()` would make it.
    """

    def __init__(self, t_s: np.ndarray) -> None:
        self.n = len(t_s)
        t_ns = np.round(np.asarray(t_s) * 1e9).astype(np.int64)
        self.fields = [pa.field(TIMELINE, pa.duration("ns"), nullable=False,
                                metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})]  # fmt: skip
        self.arrays = [pa.array(t_ns, pa.duration("ns"))]
        self._unit = np.arange(self.n + 1, dtype=np.int32)

    def add(self, entity: str, archetype: str, field: str, values: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """values: all instances of all rows, (m, k) or (m,); lengths: instances per row (default 1)."""
        meta, list_type = _component(archetype, field)
        inner = list_type.value_type
        if pa.types.is_fixed_size_list(inner):
            flat = np.ascontiguousarray(values, dtype=inner.value_type.to_pandas_dtype()).ravel()
            items = pa.FixedSizeListArray.from_arrays(pa.array(flat), type=inner)
        else:
            items = pa.array(np.ascontiguousarray(values, dtype=inner.to_pandas_dtype()).ravel(), type=inner)
        if lengths is None:
            assert len(items) % self.n == 0, (entity, field)
            offsets = self._unit * (len(items) // self.n)
        else:
            offsets = np.zeros(self.n + 1, dtype=np.int32)
            np.cumsum(lengths, out=offsets[1:])
        col = pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), items, type=list_type)
        self.fields.append(pa.field(f"{entity}:{meta['rerun:component']}", list_type, metadata=meta | {"rerun:entity_path": entity}))
        self.arrays.append(col)

    def send(self, rec: rr.RecordingStream) -> None:
        rec.send_record_batch(pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields)), index=TIMELINE)


class _Columns:
    """The timeseries as numpy: `ts["a"]` is one column, `ts["a", "b", ...]` the (n, k) stack."""

    def __init__(self, df: pd.DataFrame) -> None:
        self._df, self._cache = df, {}
        self.n = len(df)

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key: str | tuple[str, ...]) -> np.ndarray:
        if isinstance(key, tuple):
            return np.stack([self[k] for k in key], axis=1)
        if key not in self._cache:
            self._cache[key] = self._df[key].to_numpy(dtype=np.float64)
        return self._cache[key]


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


_TERRAINS: OrderedDict[str, TerrainSurface] = OrderedDict()  # the last few grounds (sweeps repeat them)


def _terrain_surface(cfg: RunConfig) -> TerrainSurface:
    """The episode's ground, as the scene builds it (into a throwaway MJCF root: nothing is compiled)."""
    seed = 0 if cfg.terrain.kind == "flat" else cfg.terrain_seed  # flat ground has no seed
    key = f"{cfg.terrain.model_dump_json()}/{seed}"
    if key not in _TERRAINS:
        _TERRAINS[key] = add_terrain(mjcf.RootElement(), cfg.terrain, cfg.terrain_seed, cfg.physics.friction)
        while len(_TERRAINS) > 4:
            _TERRAINS.popitem(last=False)
    _TERRAINS.move_to_end(key)
    return _TERRAINS[key]


def _log_terrain(rec: rr.RecordingStream, terrain: TerrainSurface, ts: _Columns) -> None:
    """Static ground: a checkered plane around the path, and the uneven patch as a height mesh."""
    x, y = ts["trunk_x_m"], ts["trunk_y_m"]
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


@dataclass(frozen=True, eq=False)
class RobotReplay:
    """The robot alone (no terrain) compiled, with what the recording needs of it, per robot config."""

    model: mujoco.MjModel
    geoms: np.ndarray  # ids of the robot's geoms
    entities: tuple[str, ...]  # entity path of each geom (ROBOT + "/" + geom name)
    shapes: tuple[Any, ...]  # static Rerun shape of each geom, in its own frame
    free_qpos: int  # qpos address of the trunk's free joint
    joint_qpos: np.ndarray  # qpos address of each joint, JOINT_NAMES order

    def qpos(self, ts: _Columns | pd.DataFrame) -> np.ndarray:
        """(n, nq) qpos from the recorded state of every row: trunk free joint + 8 joint angles."""
        if isinstance(ts, pd.DataFrame):
            ts = _Columns(ts)
        qpos = np.tile(self.model.qpos0, (len(ts), 1))
        a = self.free_qpos
        qpos[:, a : a + 7] = ts["trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]
        qpos[:, self.joint_qpos] = ts[tuple(joint_cols("q"))]
        return qpos


@functools.lru_cache(maxsize=8)
def _robot_replay(robot_json: str) -> RobotReplay:
    arena = mjcf.RootElement(model="arena")
    frame = arena.attach(build_robot(RobotConfig.model_validate_json(robot_json)))
    frame.add("freejoint", name="root")  # as in build_scene: the robot's bodies, joints and geoms
    m = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
    geoms = np.array([g for g in range(m.ngeom) if names[g].startswith(ROBOT_PREFIX)])
    (free,) = m.jnt_qposadr[m.jnt_type == mujoco.mjtJoint.mjJNT_FREE]  # the trunk's (the only one)
    joints = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + j)] for j in JOINT_NAMES]
    return RobotReplay(
        model=m,
        geoms=geoms,
        entities=tuple(f"{ROBOT}/{names[g].removeprefix(ROBOT_PREFIX)}" for g in geoms),
        shapes=tuple(_geom_shape(m, g) for g in geoms),
        free_qpos=int(free),
        joint_qpos=np.array(joints),
    )


def robot_replay(robot: RobotConfig) -> RobotReplay:
    """The compiled robot of a configuration; built once per configuration (a few ms), then cached."""
    return _robot_replay(robot.model_dump_json())


def geom_poses(m: mujoco.MjModel, qpos: np.ndarray, geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of `geoms` for every qpos row: positions (n, g, 3) and wxyz quaternions (n, g, 4).

    `mj_kinematics` vectorised over the rows, for trees of free and hinge joints (what the robot has):
    per body, the parent's frame times the body offset, then each joint's rotation about its anchor.
    Vectors are held component-first ((3, n), (4, n)) so that every operation runs on contiguous rows.
    """
    n = len(qpos)
    xpos = [np.zeros((3, n))] + [None] * (m.nbody - 1)
    xquat = [np.broadcast_to(_QUAT_ID[:, None], (4, n))] + [None] * (m.nbody - 1)
    for b in range(1, m.nbody):  # parents come before their children
        parent = m.body_parentid[b]
        pos, quat = xpos[parent], xquat[parent]
        if m.body_pos[b].any():
            pos = pos + _rot_c(quat, m.body_pos[b][:, None])
        if not np.array_equal(m.body_quat[b], _QUAT_ID):
            quat = _qmul_c(quat, m.body_quat[b][:, None])
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            adr = m.jnt_qposadr[j]
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                pos = np.ascontiguousarray(qpos[:, adr : adr + 3].T)
                quat = np.ascontiguousarray(qpos[:, adr + 3 : adr + 7].T)
                quat = quat / np.sqrt(np.einsum("ij,ij->j", quat, quat))
            elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                anchor = pos + _rot_c(quat, m.jnt_pos[j][:, None]) if m.jnt_pos[j].any() else pos
                half = 0.5 * (qpos[:, adr] - m.qpos0[adr])
                quat = _qmul_c(quat, np.concatenate([np.cos(half)[None], np.sin(half)[None] * m.jnt_axis[j][:, None]]))
                pos = anchor - _rot_c(quat, m.jnt_pos[j][:, None]) if m.jnt_pos[j].any() else anchor
            else:
                raise ValueError(f"joint type {mujoco.mjtJoint(m.jnt_type[j]).name} is not replayed here")
        xpos[b], xquat[b] = pos, quat
    gpos, gquat = [], []
    for g in geoms:
        b = m.geom_bodyid[g]
        gpos.append(xpos[b] + _rot_c(xquat[b], m.geom_pos[g][:, None]) if m.geom_pos[g].any() else xpos[b])
        gquat.append(xquat[b] if np.array_equal(m.geom_quat[g], _QUAT_ID) else _qmul_c(xquat[b], m.geom_quat[g][:, None]))
    return np.transpose(gpos, (2, 0, 1)), np.transpose(gquat, (2, 0, 1))


def _qmul_c(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of component-first wxyz quaternions (4, ...), broadcast."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _rot_c(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate component-first vectors v (3, ...) by wxyz quaternions q (4, ...), broadcast."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 u x v;  v' = v + w t + u x t  (u = (x, y, z)); np.cross is slow on many short vectors.
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return np.array([vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz, vz + w * tz + x * ty - y * tx])


def _log_robot(rec: rr.RecordingStream, robot: RobotReplay, ts: _Columns, times: _TemporalBatch) -> None:
    """Static shape per geom, plus one Transform3D column per geom from the replayed kinematics."""
    pos, quat = geom_poses(robot.model, robot.qpos(ts), robot.geoms)
    pos = pos.astype(np.float32)  # Rerun stores translations and quaternions as float32
    quat = quat[..., [1, 2, 3, 0]].astype(np.float32)  # xyzw
    for gi, (entity, shape) in enumerate(zip(robot.entities, robot.shapes)):
        rec.log(entity, shape, static=True)
        times.add(entity, "Transform3D", "translation", pos[:, gi])
        times.add(entity, "Transform3D", "quaternion", quat[:, gi])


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


def _hip_to_world(ts: _Columns, hips: np.ndarray, leg: int, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Hip-frame (x, z) of one leg -> world points: p = trunk + R (hip + [x, 0, z]) (pitch-only legs)."""
    local = hips[leg] + np.stack([x, np.zeros_like(x), z], axis=1)
    return ts["trunk_x_m", "trunk_y_m", "trunk_z_m"] + _rotate(ts["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"], local)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4), broadcast over leading axes."""
    return np.moveaxis(_rot_c(np.moveaxis(q, -1, 0), np.moveaxis(v, -1, 0)), 0, -1)


def _log_feet(rec: rr.RecordingStream, cfg, ts: _Columns, times: _TemporalBatch) -> None:
    """Planned (cycloid) and measured feet: the current points per step, the whole paths as static strips.

    One entity per kind holding the four legs (colored per leg), not one per leg: every entity costs
    a send call and a row-id column, and the feet are always looked at together.
    """
    hips = hip_offsets(cfg.robot)
    planned = np.stack(
        [_hip_to_world(ts, hips, i, ts[f"plan_{l}_x_m"], ts[f"plan_{l}_z_m"]) for i, l in enumerate(LEG_NAMES)], axis=1
    )  # (n, 4, 3); NaN where a leg has no plan (VMC stance)
    measured = _feet(ts)
    has_plan = np.isfinite(planned).all(axis=2)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    pale = (0.5 * colors + 127).astype(np.uint8)

    rec.log(FEET_MEASURED, rr.Points3D.from_fields(colors=colors, radii=[0.02]), static=True)
    times.add(FEET_MEASURED, "Points3D", "positions", measured.reshape(-1, 3))
    # Rows list only the legs with a plan, so per-instance colors would shift: color by class id (leg).
    rec.log(FEET_PLANNED, rr.AnnotationContext([(i, l, tuple(pale[i])) for i, l in enumerate(LEG_NAMES)]), static=True)
    rec.log(FEET_PLANNED, rr.Points3D.from_fields(radii=[0.02]), static=True)
    legs = np.broadcast_to(np.arange(4, dtype=np.uint16), has_plan.shape)
    times.add(FEET_PLANNED, "Points3D", "positions", planned[has_plan], has_plan.sum(1))
    times.add(FEET_PLANNED, "Points3D", "class_ids", legs[has_plan], has_plan.sum(1))

    strips, strip_colors = [], []
    for i in range(4):
        for s in _runs(has_plan[:, i]):
            if s.stop - s.start > 1:
                strips.append(planned[s, i].astype(np.float32))
                strip_colors.append(pale[i])
    if strips:
        rec.log(FEET_PLANNED_PATH, rr.LineStrips3D(strips, colors=strip_colors, radii=[0.004]), static=True)
    rec.log(FEET_MEASURED_PATH, rr.LineStrips3D(list(np.swapaxes(measured, 0, 1).astype(np.float32)), colors=colors,
                                                radii=[0.003]), static=True)  # fmt: skip


def _feet(ts: _Columns) -> np.ndarray:
    """(n, 4, 3) measured world positions of the foot sites."""
    return np.stack([ts[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"] for l in LEG_NAMES], axis=1)


def _runs(mask: np.ndarray) -> list[slice]:
    """Maximal runs of True in a boolean array, as slices."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


def _log_forces(rec: rr.RecordingStream, ts: _Columns, times: _TemporalBatch) -> None:
    """Ground forces at the feet and the virtual wrench of eq. 23 at the trunk, as arrows."""
    n = len(ts)
    feet = _feet(ts)
    force = np.stack([ts[f"force_{l}_x_n", f"force_{l}_y_n", f"force_{l}_z_n"] for l in LEG_NAMES], axis=1)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    rec.log(CONTACT_FORCES, rr.Arrows3D.from_fields(colors=colors, radii=[0.008]), static=True)
    times.add(CONTACT_FORCES, "Arrows3D", "origins", feet.reshape(-1, 3))
    times.add(CONTACT_FORCES, "Arrows3D", "vectors", FORCE_SCALE_M_PER_N * force.reshape(-1, 3))

    # The wrench is in the trunk frame (x forward, z up); NaN for the trajectory controller -> no arrow.
    quat = ts["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]
    trunk = ts["trunk_x_m", "trunk_y_m", "trunk_z_m"]
    f_body = np.stack([ts["vmc_fx_n"], np.zeros(n), ts["vmc_fz_n"]], axis=1)
    t_body = ts["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]
    for entity, body, scale, rgb in (
        (VMC_FORCE, f_body, FORCE_SCALE_M_PER_N, (250, 250, 250)),
        (VMC_TORQUE, t_body, TORQUE_SCALE_M_PER_NM, (200, 80, 220)),
    ):
        ok = np.isfinite(body).all(axis=1)
        rec.log(entity, rr.Arrows3D.from_fields(colors=[rgb], radii=[0.012]), static=True)
        times.add(entity, "Arrows3D", "origins", trunk[ok], ok)
        times.add(entity, "Arrows3D", "vectors", scale * _rotate(quat[ok], body[ok]), ok)


# --- plots --------------------------------------------------------------------------------------


def _log_plots(rec: rr.RecordingStream, ts: _Columns, times: _TemporalBatch) -> None:
    """One multi-series scalar entity per plot group; the series are named after their timeseries columns."""
    for group, columns in PLOT_GROUPS.items():
        values = np.stack([np.degrees(ts[DEG_COLUMNS[c]]) if c in DEG_COLUMNS else ts[c] for c in columns], axis=1)
        rec.log(
            plot_path(group),
            rr.SeriesLines(names=columns, colors=_SERIES_RGB[group], widths=[1.5] * len(columns)),
            static=True,
        )
        times.add(plot_path(group), "Scalars", "scalars", values)  # (n, k): k series per row
