"""The robot in a recording: one entity per MuJoCo body, posed per step by MuJoCo itself.

The robot alone (no terrain) is compiled once per robot configuration. Every recorded row's state
(trunk free joint + 8 joint angles) goes through `mujoco.mj_kinematics`, and each body's world pose
(`xpos`, `xquat`) becomes that body entity's Transform3D at that step. The geoms are static in their
body's frame (MuJoCo's `geom_pos`, `geom_quat`), one archetype per shape, labelled with their names.
"""

from __future__ import annotations

import functools
from collections import defaultdict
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
from repro.record.series import Frame
from repro.sim.timeseries import joint_cols

ROBOT = "world/robot"  # + "/<body>": trunk, LF_thigh, LF_shin, ...
TRUNK = f"{ROBOT}/trunk"
TRUNK_POSE = ("trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz")


@dataclass(frozen=True, eq=False)
class RobotModel:
    """The robot alone compiled, with its bodies' entities and static shapes, per robot config."""

    model: mujoco.MjModel
    bodies: tuple[int, ...]  # ids of the bodies that carry geoms (the trunk first)
    entities: tuple[str, ...]  # each body's entity path
    shapes: tuple[tuple[str, Any], ...]  # (entity, archetype): the geoms, static in their body's frame
    free_qpos: int  # qpos address of the trunk's free joint
    joint_qpos: np.ndarray  # qpos address of each joint, JOINT_NAMES order
    trunk_half_height: float  # of the trunk box [m]

    def qpos(self, ts: Frame | pd.DataFrame) -> np.ndarray:
        """(n, nq) qpos from the recorded state of every row: trunk free joint + 8 joint angles."""
        if isinstance(ts, pd.DataFrame):
            ts = Frame(ts)
        qpos = np.tile(self.model.qpos0, (len(ts), 1))
        a = self.free_qpos
        qpos[:, a : a + 7] = ts[TRUNK_POSE]
        qpos[:, self.joint_qpos] = ts[joint_cols("q")]
        return qpos

    def body_poses(self, ts: Frame | pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """World poses of `bodies` at every row, by `mj_kinematics`: positions (n, b, 3), wxyz quaternions (n, b, 4)."""
        m, d = self.model, mujoco.MjData(self.model)
        qpos = self.qpos(ts)
        xpos, xquat = np.empty((len(qpos), m.nbody, 3)), np.empty((len(qpos), m.nbody, 4))
        d_qpos, d_xpos, d_xquat, kinematics = d.qpos, d.xpos, d.xquat, mujoco.mj_kinematics
        for i, q in enumerate(qpos):  # ~0.8 us of mj_kinematics a row, as much again of Python
            d_qpos[:] = q
            kinematics(m, d)
            xpos[i], xquat[i] = d_xpos, d_xquat
        b = list(self.bodies)
        return xpos[:, b], xquat[:, b]


@functools.lru_cache(maxsize=8)
def _robot_model(robot_json: str) -> RobotModel:
    arena = mjcf.RootElement(model="arena")
    frame = arena.attach(build_robot(RobotConfig.model_validate_json(robot_json)))
    frame.add("freejoint", name="root")  # as in build_scene: the robot's bodies, joints and geoms
    m = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())

    def name(kind: mujoco.mjtObj, i: int) -> str:
        return (mujoco.mj_id2name(m, kind, i) or "").removeprefix(ROBOT_PREFIX)

    geoms = [g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(ROBOT_PREFIX)]
    by_body: dict[int, list[int]] = defaultdict(list)
    for g in geoms:
        by_body[int(m.geom_bodyid[g])].append(g)
    bodies = tuple(sorted(by_body))
    entities = tuple(f"{ROBOT}/{name(mujoco.mjtObj.mjOBJ_BODY, b)}" for b in bodies)
    shapes = []
    for b, entity in zip(bodies, entities):
        by_kind: dict[int, list[int]] = defaultdict(list)
        for g in by_body[b]:
            by_kind[int(m.geom_type[g])].append(g)
        shapes += [(entity, _shapes(m, ids, [name(mujoco.mjtObj.mjOBJ_GEOM, g) for g in ids])) for ids in by_kind.values()]
    (free,) = m.jnt_qposadr[m.jnt_type == mujoco.mjtJoint.mjJNT_FREE]
    joints = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + j)] for j in JOINT_NAMES]
    trunk = by_body[bodies[0]][0]
    return RobotModel(m, bodies, entities, tuple(shapes), int(free), np.array(joints), float(m.geom_size[trunk, 2]))


def robot_model(robot: RobotConfig) -> RobotModel:
    """The compiled robot of a configuration: built once per configuration (a few ms), then cached."""
    return _robot_model(robot.model_dump_json())


def _rgb(m: mujoco.MjModel, g: int) -> np.ndarray:
    rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
    return (np.asarray(rgba[:3]) * 255).astype(np.uint8)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (k, 3) by unit wxyz quaternions q (k, 4) (numpy, broadcast)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _shapes(m: mujoco.MjModel, geoms: list[int], names: list[str]):
    """The geoms of one body and shape as one archetype, in the body's frame (MuJoCo: centred, axis local z)."""
    ids = np.array(geoms)
    size, kind, pos, quat = m.geom_size[ids], m.geom_type[ids[0]], m.geom_pos[ids], m.geom_quat[ids]
    style: dict[str, Any] = {"colors": [_rgb(m, g) for g in ids], "labels": names, "show_labels": False, "fill_mode": "solid"}
    xyzw = quat[:, [1, 2, 3, 0]]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=size, centers=pos, quaternions=xyzw, **style)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # Rerun's capsule runs from its translation along its +z
        start = pos - rotate(quat, size[:, 1:2] * [0.0, 0.0, 1.0])
        return rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], translations=start, quaternions=xyzw, **style)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], centers=pos, quaternions=xyzw,
                              **style)  # fmt: skip
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=np.repeat(size[:, :1], 3, axis=1), centers=pos, **style)
    raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} has no Rerun shape here")
