"""One control step of the episode loop: observe, control, write ctrl, record, test for a fall.

Two implementations with bit-identical results (tests/test_native.py runs whole episodes on both):
- `PythonStep`, the reference: `observe` (the ideal IMU and encoders), the controllers of
  repro.control, the fall test;
- `NativeStep`: the same step in C (repro/control/_native.c), ~50x cheaper; it hands a step back
  to the Python reference where the stance solve needs least squares (pace, or Q singular), and is
  not used with sensor noise (the noise is drawn by numpy's generator in Python) or with
  gait.stance_on_contact (`python_only`).

Both write row k of a preallocated `StepLog` and return FELL or OK. `REPRO_BACKEND=python|native`
forces one (default `auto`: native where it is built and applies).
"""

from __future__ import annotations

import math
import os
from typing import Protocol

import mujoco
import numpy as np

from repro.config.schema import NoiseConfig, RunConfig
from repro.control.controllers import (
    CycloidSwing, FixedSwing, GaitController, Observation, PlannedStance, VirtualModelStance,
)  # fmt: skip
from repro.model.terrain import TerrainSurface
from repro.sim.physics import QuadrupedPhysics, quat_to_rpy
from repro.sim.timeseries import N_CONTROL, StepLog, control_row

try:
    from repro.control import _native
except ImportError:  # no C compiler at install time: the Python reference runs
    _native = None

OK, FELL, PYTHON = 0, 1, 2  # the C step's return codes
BACKENDS = ("auto", "native", "python")
UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class Step(Protocol):
    backend: str

    def __call__(self, k: int) -> int:
        """Control step k: set ctrl, record row k, return FELL if the robot has fallen, else OK."""

    def diverged(self) -> bool:
        """After mj_step: an instability warning was raised or the state is not finite."""


def observe(t: float, qp: list[float], qv: list[float], qpos_idx: list[int], dof_idx: list[int],
            contact: tuple[bool, ...] = (False,) * 4) -> Observation:  # fmt: skip
    """The ideal IMU and encoders: attitude from the free joint's quaternion, its body-frame angular
    velocity, the trunk velocity rotated into the heading (yaw) frame, joint angles and rates; the
    foot contact flags (from the last physics step)."""
    roll, pitch, yaw = quat_to_rpy(qp[3:7])
    cy, sy = math.cos(yaw), math.sin(yaw)
    return Observation(
        t, roll, pitch, yaw, (qv[3], qv[4], qv[5]),
        (cy * qv[0] + sy * qv[1], -sy * qv[0] + cy * qv[1], qv[2]),
        [qp[i] for i in qpos_idx], [qv[i] for i in dof_idx], contact,
    )  # fmt: skip


class FallTest:
    """The fall test of run_episode: trunk roll or pitch beyond its limit, or the trunk too low over
    the ground under it. One copy of the thresholds, for the Python step, the reason, and the C step."""

    def __init__(self, cfg: RunConfig, terrain: TerrainSurface):
        self.max_roll, self.max_pitch = math.radians(cfg.fall.max_roll_deg), math.radians(cfg.fall.max_pitch_deg)
        self.min_height = cfg.fall.min_height
        self.terrain, self.flat = terrain, terrain.heights is None

    def height(self, qp: list[float]) -> float:
        """Trunk height over the ground under it."""
        return qp[2] - (self.terrain.plane_height if self.flat else self.terrain.height_at(qp[0], qp[1]))

    def __call__(self, roll: float, pitch: float, qp: list[float]) -> bool:
        return abs(roll) > self.max_roll or abs(pitch) > self.max_pitch or self.height(qp) < self.min_height

    def reason(self, qp: list[float]) -> str:
        """The state of a recorded fall, in one line."""
        roll, pitch, _ = quat_to_rpy(qp[3:7])
        return f"roll {math.degrees(roll):.1f} deg, pitch {math.degrees(pitch):.1f} deg, height {self.height(qp):.3f} m"


def is_noisy(noise: NoiseConfig) -> bool:
    return bool(noise.imu_angle_deg or noise.gyro_rad_s or noise.encoder_rad)


def python_only(cfg: RunConfig) -> str | None:
    """Why a run needs the Python step (features the C step does not have), or None."""
    if is_noisy(cfg.noise):
        return "sensor noise (noise.*)"
    if cfg.gait.stance_on_contact:
        return "gait.stance_on_contact"
    return None


class PythonStep:
    backend = "python"

    def __init__(self, cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface,
                 controller: GaitController, rng: np.random.Generator, log: StepLog):  # fmt: skip
        self.controller, self.rng, self.log = controller, rng, log
        self.fell = FallTest(cfg, terrain)
        self.d = physics.data.ptr
        self.qpos_idx, self.dof_idx = physics.ids.qpos.tolist(), physics.ids.dof.tolist()
        self.dt_ctrl = cfg.physics.substeps * cfg.physics.timestep
        self.noise, self.noisy = cfg.noise, is_noisy(cfg.noise)
        self.contact_adr = physics.ids.contact_sensors.tolist() if cfg.gait.stance_on_contact else None
        self.warnings = self.d.warning

    def __call__(self, k: int) -> int:
        d = self.d
        t = k * self.dt_ctrl
        qp, qv = d.qpos.tolist(), d.qvel.tolist()
        sd = d.sensordata
        contact = (False,) * 4 if self.contact_adr is None else tuple(sd[a] > 0 for a in self.contact_adr)
        obs = observe(t, qp, qv, self.qpos_idx, self.dof_idx, contact)
        roll, pitch = obs.roll, obs.pitch
        if self.noisy:
            obs = _noisy(obs, self.noise, self.rng)
        cmd = self.controller(obs)
        d.ctrl[:] = cmd.tau  # MuJoCo clamps to the torque limit (ctrlrange)
        self.log.write(k, qp, qv, sd.tolist(), control_row(cmd))
        return FELL if self.fell(roll, pitch, qp) else OK

    def diverged(self) -> bool:
        w = self.warnings
        return any(w[code].number > 0 for code in UNSTABLE) or not math.isfinite(self.d.qpos[2])


class NativeStep:
    """The C step, sharing the controller's state with a `PythonStep` it hands the odd step to."""

    backend = "native"

    def __init__(self, cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface,
                 controller: GaitController, rng: np.random.Generator, log: StepLog):  # fmt: skip
        assert _native is not None
        self.reference = PythonStep(cfg, physics, terrain, controller, rng, log)
        self.controller = controller
        # liftoff_offset[4], was_swing[4] of CycloidSwing: one copy, shared with the reference step
        self.state = np.zeros(8)
        d = physics.data.ptr
        self._keep = (d, log.buffer, self.state, heights := _heights(terrain), number := d.warning.number)
        self.ctx = _native.create(_params(cfg, physics, terrain, controller, d, log, self.state, heights, number))
        self._step, self._diverged = _native.step, _native.diverged

    def __call__(self, k: int) -> int:
        code = self._step(self.ctx, k)
        if code == PYTHON:
            swing = self.controller.swing
            if isinstance(swing, CycloidSwing):
                swing.liftoff_offset = self.state[0:4].tolist()
                swing.was_swing = [bool(s) for s in self.state[4:8]]
            code = self.reference(k)
            if isinstance(swing, CycloidSwing):
                self.state[:] = [*swing.liftoff_offset, *map(float, swing.was_swing)]
        return code

    def diverged(self) -> bool:
        return self._diverged(self.ctx)


def make_step(cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface, controller: GaitController,
              rng: np.random.Generator, log: StepLog, backend: str | None = None) -> Step:  # fmt: skip
    backend = backend or os.environ.get("REPRO_BACKEND", "auto")
    if backend not in BACKENDS:
        raise ValueError(f"REPRO_BACKEND={backend!r}: must be one of {', '.join(BACKENDS)}")
    needs_python = python_only(cfg)
    if backend == "native":
        if _native is None:
            raise RuntimeError("REPRO_BACKEND=native, but repro.control._native is not built (reinstall with a C compiler)")
        if needs_python:
            raise RuntimeError(f"REPRO_BACKEND=native does not support {needs_python}; use auto or python")
    if backend == "python" or _native is None or needs_python:
        return PythonStep(cfg, physics, terrain, controller, rng, log)
    return NativeStep(cfg, physics, terrain, controller, rng, log)


def native_available() -> bool:
    return _native is not None


def _heights(terrain: TerrainSurface) -> np.ndarray:
    if terrain.heights is None:
        return np.zeros((1, 1))
    return np.ascontiguousarray(terrain.heights, dtype=np.float64)


def _params(cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface, controller: GaitController,
            d: mujoco.MjData, log: StepLog, state: np.ndarray, heights: np.ndarray, number: np.ndarray) -> dict:  # fmt: skip
    """Everything the C step reads, taken from the Python objects it mirrors (one source of truth)."""
    leg, gait, swing, stance = controller.leg, controller.gait, controller.swing, controller.stance
    fall = FallTest(cfg, terrain)
    m = physics.model.ptr
    for name in ("qpos", "qvel", "sensordata", "ctrl"):
        arr = getattr(d, name)
        assert arr.dtype == np.float64 and arr.flags.c_contiguous, name
    assert number.dtype == np.int32 and number.strides[0] % 4 == 0
    p: dict = {
        "qpos": d.qpos.ctypes.data, "qvel": d.qvel.ctypes.data, "sensordata": d.sensordata.ctypes.data,
        "ctrl": d.ctrl.ctypes.data, "log": log.buffer.ctypes.data, "state": state.ctypes.data,
        "heights": heights.ctypes.data, "warning_number": number.ctypes.data,
        "warning_stride": number.strides[0] // 4, "unstable": [int(u) for u in UNSTABLE], "n_unstable": len(UNSTABLE),
        "nq": m.nq, "nv": m.nv, "nsensor": m.nsensordata, "n_rows": log.buffer.shape[0],
        "qpos_idx": physics.ids.qpos.tolist(), "dof_idx": physics.ids.dof.tolist(),
        "dt_ctrl": cfg.physics.substeps * cfg.physics.timestep,
        "cycle": gait.cycle, "swing_fraction": gait.swing_fraction, "offsets": gait.offsets,
        "l1": leg.l1, "l2": leg.l2, "hip_height": leg.hip_height, "theta_h": leg.theta_h,
        "hips": [v for hip in leg.hips for v in hip],
        "max_roll": fall.max_roll, "max_pitch": fall.max_pitch, "min_height": fall.min_height,
        "plane_height": terrain.plane_height,
        "size_x": terrain.size_x if terrain.heights is not None else 0.0,
        "size_y": terrain.size_y if terrain.heights is not None else 0.0,
        "nrow": 0 if terrain.heights is None else heights.shape[0],
        "ncol": 0 if terrain.heights is None else heights.shape[1],
    }  # fmt: skip
    assert log.buffer.shape[1] == m.nq + m.nv + m.nsensordata + N_CONTROL and log.buffer.flags.c_contiguous
    # Policies: the C step knows the registered ones; anything else is a programming error here.
    zeros = {"so": 0.0, "ho": 0.0, "ty": 1.0, "mu": 0.0, "swing_kp": 0.0, "swing_kd": 0.0, "blend": 0,
             "fixed_foot": (0.0, 0.0), "fixed_q": [0.0] * 8, "t_st": 1.0, "stance_kp": 0.0, "stance_kd": 0.0,
             "k_vx": 0.0, "k_h": 0.0, "k_vz": 0.0, "k_phi_x": 0.0, "k_omega_x": 0.0, "k_psi_y": 0.0,
             "k_omega_y": 0.0, "k_omega_z": 0.0, "mass": 0.0, "v_xd": 0.0, "h_d": 0.0}  # fmt: skip
    p.update(zeros)
    if isinstance(swing, CycloidSwing):
        p.update(swing_kind=0, so=swing.so, ho=swing.ho, ty=swing.ty, mu=swing.mu, blend=int(bool(swing.blend)),
                 swing_kp=swing.kp, swing_kd=swing.kd)  # fmt: skip
    elif isinstance(swing, FixedSwing):
        p.update(swing_kind=1, fixed_foot=swing.foot, fixed_q=[v for q in swing.q_des for v in q],
                 swing_kp=swing.kp, swing_kd=swing.kd)  # fmt: skip
    else:
        raise TypeError(f"no native step for swing policy {type(swing).__name__}")
    if isinstance(stance, PlannedStance):
        p.update(stance_kind=1, so=stance.so, t_st=stance.t_st, stance_kp=stance.kp, stance_kd=stance.kd)
    elif isinstance(stance, VirtualModelStance):
        g = stance.gains
        p.update(stance_kind=0, k_vx=g.k_vx, k_h=g.k_h, k_vz=g.k_vz, k_phi_x=g.k_phi_x, k_omega_x=g.k_omega_x,
                 k_psi_y=g.k_psi_y, k_omega_y=g.k_omega_y, k_omega_z=g.k_omega_z, mass=stance.mass,
                 v_xd=stance.v_xd, h_d=stance.h_d)  # fmt: skip
    else:
        raise TypeError(f"no native step for stance policy {type(stance).__name__}")
    return p


def _noisy(obs: Observation, noise: NoiseConfig, rng: np.random.Generator) -> Observation:
    a = math.radians(noise.imu_angle_deg)
    r, p, y = (np.array([obs.roll, obs.pitch, obs.yaw]) + a * rng.standard_normal(3)).tolist()
    omega = (np.array(obs.omega) + noise.gyro_rad_s * rng.standard_normal(3)).tolist()
    q = (np.array(obs.q) + noise.encoder_rad * rng.standard_normal(8)).tolist()
    return Observation(obs.t, r, p, y, tuple(omega), obs.v_heading, q, obs.dq, obs.contact)
