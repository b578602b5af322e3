"""dm_control Physics with named readouts of the quadruped's state (no magic indices elsewhere).

The readouts use index arrays resolved once by name and the raw `mujoco` arrays, so they are cheap
enough for the 200 Hz loop.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any

import mujoco
import numpy as np

from repro.model import libm
from repro.model.legs import JOINT_NAMES, LEG_NAMES, ROBOT_PREFIX


def quat_to_rpy(q) -> tuple[float, float, float]:
    """MuJoCo wxyz quaternion -> roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll); pitch > 0 nose down)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_rpy_array(q: np.ndarray) -> np.ndarray:
    """`quat_to_rpy` over rows of an (n, 4) array -> (n, 3)."""
    w, x, y, z = q.T
    return np.stack(
        [
            libm.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),  # the C library's, as numpy's without AVX-512
            libm.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)),
            libm.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
        ],
        axis=1,
    )


class _Named:
    """Named access to the quadruped: index arrays resolved once by name (`ids`); the loop reads the
    raw arrays through them (repro.sim.steppers: observe and its C twin), tests and replays through these helpers."""

    model: Any
    data: Any

    @cached_property
    def ids(self) -> "_Ids":
        return _Ids(self.model.ptr)

    def set_joint_angles(self, q: np.ndarray) -> None:
        self.data.qpos[self.ids.qpos] = np.asarray(q).reshape(8)

    def foot_positions(self) -> np.ndarray:
        """(4, 3) world positions of the foot sites (kinematics must be current)."""
        return self.data.site_xpos[self.ids.foot_sites].copy()


def __getattr__(name: str) -> Any:
    """`QuadrupedPhysics`, dm_control's Physics of the quadruped (what its cameras and named indexing need:
    the report's figures), defined on first use: an episode never imports dm_control (PEP 562)."""
    if name != "QuadrupedPhysics":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from dm_control import mjcf

    class QuadrupedPhysics(_Named, mjcf.Physics):
        __doc__ = __getattr__.__doc__
        __module__ = __name__
        __qualname__ = "QuadrupedPhysics"  # found again by name (pickling) as a module-level class

    globals()[name] = QuadrupedPhysics
    return QuadrupedPhysics


class _Handle:
    """`.ptr` is the raw MuJoCo struct, every other attribute is its own (dm_control's wrappers' interface)."""

    __slots__ = ("ptr",)

    def __init__(self, ptr) -> None:
        self.ptr = ptr

    def __getattr__(self, name: str):
        return getattr(self.ptr, name)


class EpisodePhysics(_Named):
    """The quadruped on a raw MjModel and a fresh MjData: what the episode loop needs, without building
    dm_control's named indexers (~4 ms a run). Same interface as QuadrupedPhysics for the loop."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None, structure: str | None = None) -> None:
        """`data`: a data of the model's structure in its reset state (repro.sim.models.take_data), else a new
        one; `structure`: that structure's key (repro.sim.models.structure_key), to give the data back under."""
        self.model, self.data = _Handle(model), _Handle(mujoco.MjData(model) if data is None else data)
        self.structure = structure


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
        if (self.qpos < 0).any() or (self.foot_sites < 0).any() or (self.foot_geoms < 0).any():
            raise ValueError("model is missing a quadruped joint, foot site or foot geom")

        # sensordata addresses per foot (repro.model.robot.FOOT_SENSORS)
        feet = FootSensors(m, ROBOT_PREFIX)
        self.contact_sensors, self.foot_pos_sensors = feet.contact_sensors, feet.foot_pos_sensors
        self.foot_linvel_sensors, self.foot_angvel_sensors = feet.foot_linvel_sensors, feet.foot_angvel_sensors


class FootSensors:
    """sensordata addresses of the foot sensors (repro.model.robot.FOOT_SENSORS), per leg, by name:
    `<prefix><leg>_contact`, `<prefix><leg>_foot_framepos`, ..."""

    def __init__(self, m: mujoco.MjModel, prefix: str = ""):
        def adr(suffix: str) -> np.ndarray:
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{prefix}{leg}_{suffix}") for leg in LEG_NAMES]
            if min(ids) < 0:
                raise ValueError(f"model is missing a foot sensor '{suffix}'")
            return np.array([m.sensor_adr[i] for i in ids])

        self.contact_sensors = adr("contact")
        self.foot_pos_sensors = adr("foot_framepos")
        self.foot_linvel_sensors = adr("foot_framelinvel")
        self.foot_angvel_sensors = adr("foot_frameangvel")


def contacts_from_sensors(sensordata: np.ndarray, ids: _Ids) -> tuple[np.ndarray, np.ndarray]:
    """Rows of sensordata (n, nsensordata) -> flags (n, 4) and ground forces on the feet (n, 4, 3).

    A contact sensor with geom1 = foot reports the net force the foot exerts; the ground's force on
    the robot is its negative."""
    adr = ids.contact_sensors
    found = sensordata[:, adr] > 0
    force = -_vec(sensordata, adr, 1)
    return found, force


def _vec(sensordata: np.ndarray, adr: np.ndarray, first: int = 0) -> np.ndarray:
    """(n, 4, 3): three consecutive sensor values per foot, starting `first` after each address."""
    return sensordata[:, (np.asarray(adr) + first)[:, None] + np.arange(3)]
