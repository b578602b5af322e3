"""The robot's geom poses replayed from the recorded state, without re-simulating.

The recorded state (trunk pose + 8 joint angles) of every row goes through a vectorised forward
kinematics over the compiled robot model (`geom_poses`, the same computation as `mj_kinematics` for a
free joint and hinges), which gives each geom's world pose as MuJoCo had it. The robot-only model is
compiled once per robot configuration and cached.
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
from repro.record.series import _Columns
from repro.sim.timeseries import joint_cols

ROBOT = "world/robot"  # + "/<geom>" (trunk, LF_thigh, LF_shin, LF_foot, ...)

_QUAT_ID = np.array([1.0, 0.0, 0.0, 0.0])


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


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4), broadcast over leading axes."""
    return np.moveaxis(_rot_c(np.moveaxis(q, -1, 0), np.moveaxis(v, -1, 0)), 0, -1)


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
