"""dm_control Physics with named readouts of the quadruped's state (no magic indices elsewhere).

The readouts use index arrays resolved once by name and the raw `mujoco` arrays, so they are cheap
enough for the 200 Hz loop.
"""

from __future__ import annotations

from functools import cached_property

import mujoco
import numpy as np
from dm_control import mjcf

from repro.control.gait import LEG_NAMES
from repro.model.robot import JOINT_NAMES
from repro.model.scene import ROBOT_PREFIX


def quat_to_rpy(q: np.ndarray) -> tuple[float, float, float]:
    """MuJoCo wxyz quaternion -> roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll); pitch > 0 nose down)."""
    w, x, y, z = q
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return float(roll), float(pitch), float(yaw)


class QuadrupedPhysics(mjcf.Physics):
    @cached_property
    def ids(self) -> "_Ids":
        return _Ids(self.model.ptr)

    # --- trunk (an ideal IMU) ---
    def trunk_position(self) -> np.ndarray:
        return self.data.qpos[0:3].copy()

    def trunk_quat(self) -> np.ndarray:
        return self.data.qpos[3:7].copy()

    def trunk_rpy(self) -> tuple[float, float, float]:
        return quat_to_rpy(self.data.qpos[3:7])

    def trunk_velocity_world(self) -> np.ndarray:
        return self.data.qvel[0:3].copy()

    def trunk_angular_velocity_body(self) -> np.ndarray:
        """A free joint's angular velocity is in the body frame: what a gyro reads."""
        return self.data.qvel[3:6].copy()

    # --- joints (encoders) ---
    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self.ids.qpos].reshape(4, 2)

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.ids.dof].reshape(4, 2)

    def set_joint_angles(self, q: np.ndarray) -> None:
        self.data.qpos[self.ids.qpos] = np.asarray(q).reshape(8)

    # --- feet ---
    def foot_positions(self) -> np.ndarray:
        """(4, 3) world positions of the foot sites (kinematics must be current)."""
        return self.data.site_xpos[self.ids.foot_sites].copy()

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """(4,) contact flags and (4, 3) total world-frame ground force on each foot."""
        return foot_contacts(self.model.ptr, self.data.ptr, self.ids)


class _Ids:
    """Indices of the robot's joints, sites and geoms in the compiled model, resolved by name."""

    def __init__(self, m: mujoco.MjModel):
        def jid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + name)

        joints = [jid(n) for n in JOINT_NAMES]
        self.qpos = np.array([m.jnt_qposadr[j] for j in joints])
        self.dof = np.array([m.jnt_dofadr[j] for j in joints])
        self.foot_sites = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{ROBOT_PREFIX}{leg}_foot") for leg in LEG_NAMES]
        )
        self.foot_geoms = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{ROBOT_PREFIX}{leg}_foot") for leg in LEG_NAMES]
        )
        self.trunk_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + "trunk")
        self.trunk_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, ROBOT_PREFIX + "trunk")
        # geom id -> leg index (or -1), for fast contact sorting
        self.leg_of_geom = np.full(m.ngeom, -1, dtype=int)
        self.leg_of_geom[self.foot_geoms] = np.arange(4)
        if (self.qpos < 0).any() or (self.foot_sites < 0).any() or (self.foot_geoms < 0).any():
            raise ValueError("model is missing a quadruped joint, foot site or foot geom")


_FORCE = np.zeros(6)


def foot_contacts(m: mujoco.MjModel, d: mujoco.MjData, ids: _Ids) -> tuple[np.ndarray, np.ndarray]:
    flags = np.zeros(4, dtype=bool)
    forces = np.zeros((4, 3))
    leg_of = ids.leg_of_geom
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = c.geom
        leg, sign = (leg_of[g2], 1.0) if leg_of[g2] >= 0 else (leg_of[g1], -1.0)
        if leg < 0:
            continue
        mujoco.mj_contactForce(m, d, i, _FORCE)
        # The contact frame's rows are its axes (normal first); the force acts on geom2 along +normal.
        forces[leg] += sign * (c.frame.reshape(3, 3).T @ _FORCE[:3])
        flags[leg] = True
    return flags, forces
