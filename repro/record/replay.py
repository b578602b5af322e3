"""The robot's geom poses replayed from the recorded state, without re-simulating, and logged per step.

The recorded state (trunk pose + 8 joint angles) of every row goes through a vectorised forward
kinematics over the compiled robot model (`geom_poses`, the same computation as `mj_kinematics` for a
free joint and hinges), which gives each geom's world pose as MuJoCo had it. The robot-only model is
compiled once per robot configuration and cached. The recording's trunk-frame poses come from the same
computation in C (`_kinematics.c`, same float32 values, GIL released) where it is built.

Layout: every entity costs a chunk with its own row-id and time columns, and every chunk a fixed cost
in the file sink, so the robot is one entity. Its Transform3D is the recorded trunk pose; the trunk's
geoms are static in that frame, and the geoms moved by the joints are one archetype per shape (the
thigh and shin capsules, the feet), posed per instance in trunk axes. In trunk axes the kinematics
starts from a constant frame, and a foot cylinder whose axis stays along the hinge axes needs no
rotation per step (turning about its own axis does not show). Hovering an instance shows its geom name.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import pandas as pd
import rerun as rr
from dm_control import mjcf

from repro.config.schema import RobotConfig
from repro.model.robot import JOINT_NAMES, build_robot
from repro.model.scene import ROBOT_PREFIX
from repro.record.series import _Columns, _static_chunks, _StaticBatch, _TemporalBatch
from repro.sim.timeseries import joint_cols

try:
    from repro.record import _kinematics  # optional C kernel (setup.py); numpy otherwise
except ImportError:
    _kinematics = None

# Transform3D = the recorded trunk pose. Boxes3D: the trunk (static); Capsules3D: thighs and shins,
# Cylinders3D (or Ellipsoids3D): the feet, posed per step in trunk axes.
ROBOT = "world/robot"
TRUNK_POSE = ("trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz")

_QUAT_ID = np.array([1.0, 0.0, 0.0, 0.0])
_ROUND = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))  # round about their local z


@dataclass(frozen=True, eq=False)
class GeomGroup:
    """Geoms of one shape moved by the joints: the instances of one archetype, posed per step in trunk axes."""

    archetype: str  # "Capsules3D", "Cylinders3D" or "Ellipsoids3D"
    geoms: np.ndarray  # geom ids, instance order (labelled with their names)
    bodies: np.ndarray  # each geom's body
    local_pos: np.ndarray  # (k, 3) the instance's origin in its body (a capsule's: its start, Rerun's origin)
    local_quat: np.ndarray  # (k, 4) the geom's wxyz rotation in its body
    turns: bool  # whether the rotations show per step (else static, or none for spheres)


@dataclass(frozen=True, eq=False)
class RobotReplay:
    """The robot alone (no terrain) compiled, with what the recording needs of it, per robot config."""

    model: mujoco.MjModel
    geoms: np.ndarray  # ids of the robot's geoms
    groups: tuple[GeomGroup, ...]  # the geoms moved by joints, per shape
    static: tuple[rr.chunk.Chunk, ...]  # the robot's static shapes (sizes, colors, names)
    free_qpos: int  # qpos address of the trunk's free joint
    joint_qpos: np.ndarray  # qpos address of each joint, JOINT_NAMES order
    frame_bodies: np.ndarray  # the groups' instances end to end: body (int32), local pos, local wxyz quat
    frame_pos: np.ndarray
    frame_quat: np.ndarray

    def qpos(self, ts: _Columns | pd.DataFrame) -> np.ndarray:
        """(n, nq) qpos from the recorded state of every row: trunk free joint + 8 joint angles."""
        if isinstance(ts, pd.DataFrame):
            ts = _Columns(ts)
        qpos = np.tile(self.model.qpos0, (len(ts), 1))
        a = self.free_qpos
        qpos[:, a : a + 7] = ts[TRUNK_POSE]
        qpos[:, self.joint_qpos] = ts[tuple(joint_cols("q"))]
        return qpos


@functools.lru_cache(maxsize=8)
def _robot_replay(robot_json: str) -> RobotReplay:
    arena = mjcf.RootElement(model="arena")
    frame = arena.attach(build_robot(RobotConfig.model_validate_json(robot_json)))
    frame.add("freejoint", name="root")  # as in build_scene: the robot's bodies, joints and geoms
    m = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    names = [(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "") for g in range(m.ngeom)]
    geoms = np.array([g for g in range(m.ngeom) if names[g].startswith(ROBOT_PREFIX)])
    (free,) = m.jnt_qposadr[m.jnt_type == mujoco.mjtJoint.mjJNT_FREE]  # the trunk's (the only one)
    joints = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + j)] for j in JOINT_NAMES]

    # Geom poses in the trunk frame: the free joint at the origin, unrotated.
    q0 = m.qpos0.copy()
    q0[free : free + 7] = [0, 0, 0, 1, 0, 0, 0]
    local_pos, local_quat = (a[0] for a in geom_poses(m, q0[None], geoms))
    rigid = [_on_trunk(m, g) for g in geoms]
    static = _StaticBatch()
    trunk_shapes = [_geom_shape(m, g, names[g].removeprefix(ROBOT_PREFIX), pos, quat)
                    for g, pos, quat in zip(geoms[rigid], local_pos[rigid], local_quat[rigid])]  # fmt: skip
    if len({type(a) for a in trunk_shapes}) < len(trunk_shapes):
        raise ValueError("several trunk geoms of one shape are not drawn here")
    static.add(ROBOT, *trunk_shapes)
    groups = []
    moving = [g for g, r in zip(geoms, rigid) if not r]
    for kind in dict.fromkeys(int(m.geom_type[g]) for g in moving):
        ids = np.array([g for g in moving if m.geom_type[g] == kind])
        shape = _geom_shapes(m, ids, tuple(names[g].removeprefix(ROBOT_PREFIX) for g in ids))
        if type(shape) in {type(a) for a in trunk_shapes}:
            raise ValueError(f"{type(shape).__name__}: on the trunk and moved by joints")
        static.add(ROBOT, shape)
        origin = m.geom_pos[ids].copy()
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # Rerun's capsule runs from its origin along its +z
            origin -= _rotate(m.geom_quat[ids], m.geom_size[ids, 1:2] * [0.0, 0.0, 1.0])
        origin[np.abs(origin) < 1e-12] = 0.0  # exact zeros are skipped by frame_poses
        turns = kind in _ROUND and not _axis_fixed(m, ids)
        if kind in _ROUND and not turns:  # the rotation at qpos0 looks the same at every step
            xyzw = local_quat[np.searchsorted(geoms, ids)][:, [1, 2, 3, 0]]
            static.add_values(ROBOT, type(shape).__name__, "quaternions", xyzw)
        groups.append(GeomGroup(type(shape).__name__, ids, m.geom_bodyid[ids], origin, m.geom_quat[ids], turns))
    return RobotReplay(
        model=m, geoms=geoms, groups=tuple(groups), static=_static_chunks(static.columns), free_qpos=int(free),
        joint_qpos=np.array(joints),
        frame_bodies=np.concatenate([g.bodies for g in groups]).astype(np.int32),
        frame_pos=np.concatenate([g.local_pos for g in groups]), frame_quat=np.concatenate([g.local_quat for g in groups]),
    )  # fmt: skip


def robot_replay(robot: RobotConfig) -> RobotReplay:
    """The compiled robot of a configuration; built once per configuration (a few ms), then cached."""
    return _robot_replay(robot.model_dump_json())


def log_robot(times: _TemporalBatch, robot: RobotReplay, ts: _Columns) -> None:
    """The trunk pose (recorded) and the trunk-frame pose of every other geom (replayed), at every step;
    their shapes are in `robot.static`."""
    trunk = ts[TRUNK_POSE]
    quat = trunk[:, [4, 5, 6, 3]]  # xyzw
    times.add(ROBOT, "Transform3D", "translation", trunk[:, :3])
    times.add(ROBOT, "Transform3D", "quaternion", quat / np.linalg.norm(quat, axis=1, keepdims=True))
    for g, (pos, quat) in zip(robot.groups, group_poses(robot, robot.qpos(ts))):
        origins = "translations" if g.archetype == "Capsules3D" else "centers"
        times.add(ROBOT, g.archetype, origins, pos.reshape(-1, 3))
        if quat is not None:
            times.add(ROBOT, g.archetype, "quaternions", quat.reshape(-1, 4))


def group_poses(robot: RobotReplay, qpos: np.ndarray, native: bool = True) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Per geom group: its instances' trunk-frame positions (n, k, 3) and xyzw rotations (n, k, 4), float32
    (rotations None where they do not show). The C kernel (_kinematics.c) if built (~20x faster, and
    without the GIL), else the numpy reference; they agree to float32 rounding."""
    m = robot.model
    if native and _kinematics is not None:  # one pass over the rows for the frames of every group
        groups = robot.groups
        pos = np.empty((len(qpos), sum(len(g.bodies) for g in groups), 3), np.float32)
        quat = np.empty(pos.shape[:2] + (4,), np.float32)
        _kinematics.frame_poses(m.body_parentid, m.body_pos, m.body_quat, m.body_jntadr, m.body_jntnum, m.jnt_type,
                                m.jnt_qposadr, m.jnt_pos, m.jnt_axis, m.qpos0, qpos, robot.frame_bodies,
                                robot.frame_pos, robot.frame_quat, pos, quat)  # fmt: skip
        cuts = np.cumsum([len(g.bodies) for g in groups])[:-1]
        return [(p, q if g.turns else None) for g, p, q in zip(groups, np.split(pos, cuts, axis=1), np.split(quat, cuts, axis=1))]
    xpos, xquat = body_poses(m, qpos, trunk_frame=True)
    points = _child_origins(m, xpos)  # shared by the capsules' ends and the feet
    return [frame_poses(xpos, xquat, g.bodies, g.local_pos, g.local_quat, np.float32, True, points, g.turns)
            for g in robot.groups]  # fmt: skip


def geom_poses(m: mujoco.MjModel, qpos: np.ndarray, geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of `geoms` for every qpos row: positions (n, g, 3) and wxyz quaternions (n, g, 4)."""
    return frame_poses(*body_poses(m, qpos), m.geom_bodyid[geoms], m.geom_pos[geoms], m.geom_quat[geoms])


def body_poses(m: mujoco.MjModel, qpos: np.ndarray, trunk_frame: bool = False) -> tuple[list, list]:
    """World pose of every body for every qpos row, component-first: positions (3, n), wxyz quaternions (4, n).

    trunk_frame: poses relative to the free joint's body instead (its qpos ignored). Poses that do not
    change from row to row are then (3, 1), (4, 1) and broadcast, so the trunk level costs nothing.

    `mj_kinematics` vectorised over the rows, for trees of free and hinge joints (what the robot has):
    per body, the parent's frame times the body offset, then each joint's rotation about its anchor.
    Component-first, every operation runs on contiguous rows (and batching bodies into larger blocks
    was measured slower: the rows of one body stay in cache).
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
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and trunk_frame:
                pos, quat = np.zeros((3, 1)), _QUAT_ID[:, None]
            elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                pos = np.ascontiguousarray(qpos[:, adr : adr + 3].T)
                quat = np.ascontiguousarray(qpos[:, adr + 3 : adr + 7].T)
                quat = quat / np.sqrt(np.einsum("ij,ij->j", quat, quat))
            elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                anchor = pos + _rot_c(quat, m.jnt_pos[j][:, None]) if m.jnt_pos[j].any() else pos
                half = 0.5 * (qpos[:, adr] - m.qpos0[adr])
                hinge = np.concatenate([np.cos(half)[None], np.sin(half)[None] * m.jnt_axis[j][:, None]])
                quat = hinge if quat.shape[1] == 1 and np.array_equal(quat[:, 0], _QUAT_ID) else _qmul_c(quat, hinge)
                pos = anchor - _rot_c(quat, m.jnt_pos[j][:, None]) if m.jnt_pos[j].any() else anchor
            else:
                raise ValueError(f"joint type {mujoco.mjtJoint(m.jnt_type[j]).name} is not replayed here")
        xpos[b], xquat[b] = pos, quat
    return xpos, xquat


def frame_poses(
    xpos: list, xquat: list, bodies: np.ndarray, pos: np.ndarray, quat: np.ndarray, dtype: type = np.float64,
    xyzw: bool = False, points: dict | None = None, rotations: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Poses (n, k, 3), (n, k, 4) of k frames fixed in bodies at local pos (k, 3), wxyz quat (k, 4).

    Written straight into arrays of `dtype` (float32: what Rerun stores), quaternions xyzw if asked
    (none if not `rotations`). `points`: world points already known, by (body, local pos).
    """
    n = max(x.shape[1] for x in xpos)
    points = {} if points is None else points
    out_pos = np.empty((n, len(bodies), 3), dtype)
    out_quat = np.empty((n, len(bodies), 4), dtype) if rotations else None
    order = [1, 2, 3, 0] if xyzw else [0, 1, 2, 3]
    for i, (b, p, q) in enumerate(zip(bodies, pos, quat)):  # zero offsets and unit rotations skipped: most are
        key = (int(b), tuple(p))
        if key not in points:
            points[key] = xpos[b] + _rot_c(xquat[b], p[:, None]) if p.any() else xpos[b]
        out_pos[:, i] = points[key].T
        if out_quat is not None:
            out_quat[:, i] = (xquat[b] if np.array_equal(q, _QUAT_ID) else _qmul_c(xquat[b], q[:, None]))[order].T
    return out_pos, out_quat


def _child_origins(m: mujoco.MjModel, xpos: list) -> dict:
    """{(parent, body offset): the body's origin}: a hinge about its body's origin does not move it."""
    return {(int(m.body_parentid[b]), tuple(m.body_pos[b])): xpos[b] for b in range(1, m.nbody)
            if m.body_jntnum[b] and all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and not m.jnt_pos[j].any()
                                        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))}  # fmt: skip


def _axis_fixed(m: mujoco.MjModel, geoms: np.ndarray) -> bool:
    """Whether the geoms' local z axes keep their direction in the trunk frame, whatever the joints."""
    rng = np.random.default_rng(0)
    qpos = np.tile(m.qpos0, (8, 1))
    hinges = m.jnt_qposadr[m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
    qpos[:, hinges] += rng.uniform(-1.5, 1.5, (8, len(hinges)))
    xpos, xquat = body_poses(m, qpos, trunk_frame=True)
    _, quat = frame_poses(xpos, xquat, m.geom_bodyid[geoms], m.geom_pos[geoms], m.geom_quat[geoms])
    z = _rotate(quat, np.array([0.0, 0.0, 1.0]))
    return bool(np.abs(z - z[:1]).max() < 1e-9)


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


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4), broadcast over leading axes."""
    return np.moveaxis(_rot_c(np.moveaxis(q, -1, 0), np.moveaxis(v, -1, 0)), 0, -1)


def _on_trunk(m: mujoco.MjModel, g: int) -> bool:
    """Whether a geom moves rigidly with the free joint's body (no other joint between them)."""
    b = m.geom_bodyid[g]
    while m.body_jntnum[b] == 0 and b > 0:
        b = m.body_parentid[b]
    return b > 0 and all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
                         for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))  # fmt: skip


def _rgb(m: mujoco.MjModel, g: int) -> np.ndarray:
    rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
    return (np.asarray(rgba) * 255).astype(np.uint8)


def _geom_shape(m: mujoco.MjModel, g: int, name: str, pos: np.ndarray, quat: np.ndarray):
    """One geom at a fixed pose (pos, wxyz quat) in its entity's frame (MuJoCo: centred, axis local z)."""
    size, kind = m.geom_size[g], m.geom_type[g]
    style: dict[str, Any] = {"colors": [_rgb(m, g)], "labels": [name], "show_labels": False, "fill_mode": "solid"}
    xyzw = [quat[[1, 2, 3, 0]]]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=xyzw, **style)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        start = pos - _rotate(quat, np.array([0.0, 0.0, size[1]]))
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=xyzw, **style)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=xyzw, **style)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], **style)
    raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} has no Rerun shape here")


def _geom_shapes(m: mujoco.MjModel, geoms: np.ndarray, names: tuple[str, ...]):
    """The static part (sizes, colors, names) of geoms of one shape, one instance each."""
    size, kind = m.geom_size[geoms], m.geom_type[geoms[0]]
    style: dict[str, Any] = {"colors": [_rgb(m, g) for g in geoms], "labels": list(names), "show_labels": False,
                             "fill_mode": "solid"}  # fmt: skip
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], **style)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], **style)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=np.repeat(size[:, :1], 3, axis=1), **style)
    raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} is not drawn here when moved by joints")

