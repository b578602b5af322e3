"""One control step of the episode loop: observe, control, write ctrl, record, test for a fall.

Two implementations with bit-identical results (tests/test_native.py runs whole episodes on both,
tests/test_native_kernels.py each C kernel against its Python reference):
- `PythonStep`, the reference: `observe` (the ideal IMU and encoders), the controllers of
  repro.control, the fall test;
- `NativeStep`: the same step in C (repro/control/_native.c), ~50x cheaper; it hands a step back
  to the Python reference where the stance solve needs least squares (pace, or Q singular).

The C step has a kernel for the policy classes in `NATIVE_SWING` / `NATIVE_STANCE` (exact classes: a
subclass may change what a step does). A controller with any other policy, sensor noise (drawn by
numpy's generator in Python), gait.stance_on_contact, or an extension that is missing or stale (built
from other sources than those beside it: native_table.source_hash) run on the Python step, and the
step says why (`Step.reason`). Both write row k of a preallocated `StepLog` and return FELL or OK.
`REPRO_BACKEND=python|native` forces one (default `auto`: native where it is built and applies;
`native` where it does not apply is an error).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any, Callable, Protocol

import mujoco
import numpy as np

from repro.config.schema import NoiseConfig, RunConfig
from repro.control.controllers import (
    CycloidSwing, FixedSwing, GaitController, Leg, Observation, PlannedStance, VirtualModelStance,
)  # fmt: skip
from repro.control.gait import GaitScheduler
from repro import native_table as table
from repro.model.terrain import TerrainSurface
from repro.sim.physics import quat_to_rpy
from repro.sim.timeseries import N_CONTROL, StepLog, control_row

if TYPE_CHECKING:
    from repro.sim.physics import QuadrupedPhysics



def _load_native() -> tuple[Any, str]:
    """The extension if it is built from the sources beside it, else None and why not."""
    try:
        from repro.control import _native
    except ImportError:  # no C compiler at install time: the Python reference runs
        return None, "repro.control._native is not built (reinstall with a C compiler)"
    built = getattr(_native, "SOURCE_HASH", None)
    if not table.SOURCE.exists():  # an installed wheel without the C source: nothing to compare with
        return _native, ""
    if built != (expected := table.source_hash()):
        return None, (f"repro.control._native is stale (built from {built or 'unhashed sources'}, the sources are "
                      f"{expected}; rebuild: python setup.py build_ext --inplace)")  # fmt: skip
    return _native, ""


_native, NATIVE_UNAVAILABLE = _load_native()
OK, FELL, PYTHON = (table.STEP_CODES[k] for k in ("STEP_OK", "STEP_FELL", "STEP_PYTHON"))
BACKENDS = ("auto", "native", "python")
UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class Step(Protocol):
    backend: str  # "native" | "python": which step runs
    reason: str  # why the Python step runs where the C step was wanted ("" otherwise)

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


# The C step's kernels, by exact policy class: (kind id of native_table, the parameters it reads).
Kernel = tuple[int, Callable[[Any], dict[str, Any]]]
NATIVE_SWING: dict[type, Kernel] = {
    CycloidSwing: (table.SWING_KINDS["SWING_CYCLOID"],
                   lambda s: {"so": s.so, "ho": s.ho, "ty": s.ty, "mu": s.mu, "blend": int(bool(s.blend)),
                              "swing_kp": s.kp, "swing_kd": s.kd}),
    FixedSwing: (table.SWING_KINDS["SWING_FIXED"],
                 lambda s: {"fixed_foot": s.foot, "fixed_q": [v for q in s.q_des for v in q],
                            "swing_kp": s.kp, "swing_kd": s.kd}),
}  # fmt: skip
NATIVE_STANCE: dict[type, Kernel] = {
    VirtualModelStance: (table.STANCE_KINDS["STANCE_VMC"],
                         lambda s: {"k_vx": s.gains.k_vx, "k_h": s.gains.k_h, "k_vz": s.gains.k_vz,
                                    "k_phi_x": s.gains.k_phi_x, "k_omega_x": s.gains.k_omega_x,
                                    "k_psi_y": s.gains.k_psi_y, "k_omega_y": s.gains.k_omega_y,
                                    "k_omega_z": s.gains.k_omega_z, "mass": s.mass, "v_xd": s.v_xd, "h_d": s.h_d}),
    PlannedStance: (table.STANCE_KINDS["STANCE_PLANNED"],
                    lambda s: {"so": s.so, "t_st": s.t_st, "stance_kp": s.kp, "stance_kd": s.kd}),
}  # fmt: skip


def missing_kernels(controller: GaitController) -> list[str]:
    """What of the controller the C step does not have: policy classes without a kernel, and a changed
    step around them (the C step is GaitController.__call__ with GaitScheduler and Leg)."""
    if not isinstance(controller, GaitController):
        return [type(controller).__name__]  # a plug-in with its own interface: the C step knows nothing of it
    missing = []
    if type(controller).__call__ is not GaitController.__call__:
        missing.append(f"{type(controller).__name__}.__call__")
    missing += [type(part).__name__ for part, cls in ((controller.gait, GaitScheduler), (controller.leg, Leg))
                if type(part) is not cls]  # fmt: skip
    parts = ((controller.swing, NATIVE_SWING), (controller.stance, NATIVE_STANCE))
    missing += [type(policy).__name__ for policy, kernels in parts if type(policy) not in kernels]
    # The kernels read the controller's one leg model: a policy given another one is not the kernel's.
    return missing + [f"{type(p).__name__}.leg" for p, _ in parts if getattr(p, "leg", controller.leg) is not controller.leg]


def python_only(cfg: RunConfig, controller: GaitController | None = None) -> str | None:
    """Why a run needs the Python step (what the C step does not have), or None."""
    if is_noisy(cfg.noise):
        return "sensor noise (noise.*)"
    if cfg.gait.stance_on_contact:
        return "gait.stance_on_contact"
    if controller is not None and (missing := missing_kernels(controller)):
        return f"controller {cfg.controller.name} has no native kernel ({', '.join(missing)})"
    return None


class PythonStep:
    backend = "python"

    def __init__(self, cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface,
                 controller: GaitController, rng: np.random.Generator, log: StepLog, reason: str = ""):  # fmt: skip
        self.reason = reason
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
    reason = ""

    def __init__(self, cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface,
                 controller: GaitController, rng: np.random.Generator, log: StepLog):  # fmt: skip
        assert _native is not None
        self.reference = PythonStep(cfg, physics, terrain, controller, rng, log)
        self.log = log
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
            cycloid = type(swing) is CycloidSwing  # the one kernel with state (NATIVE_SWING)
            if cycloid:
                swing.liftoff_offset = self.state[0:4].tolist()
                swing.was_swing = [bool(s) for s in self.state[4:8]]
            code = self.reference(k)
            if cycloid:
                self.state[:] = [*swing.liftoff_offset, *map(float, swing.was_swing)]
        return code

    def diverged(self) -> bool:
        return self._diverged(self.ctx)


def make_step(cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface, controller: GaitController,
              rng: np.random.Generator, log: StepLog, backend: str | None = None) -> Step:  # fmt: skip
    backend = backend or os.environ.get("REPRO_BACKEND", "auto")
    if backend not in BACKENDS:
        raise ValueError(f"REPRO_BACKEND={backend!r}: must be one of {', '.join(BACKENDS)}")
    if backend == "python":
        return PythonStep(cfg, physics, terrain, controller, rng, log)
    reason = NATIVE_UNAVAILABLE or python_only(cfg, controller)
    if reason and backend == "native":
        raise RuntimeError(f"REPRO_BACKEND=native: {reason}; use auto or python")
    if reason:
        return PythonStep(cfg, physics, terrain, controller, rng, log, reason)
    return NativeStep(cfg, physics, terrain, controller, rng, log)


def native_available() -> bool:
    """The extension is built and not stale (NATIVE_UNAVAILABLE says why not)."""
    return _native is not None


def _heights(terrain: TerrainSurface) -> np.ndarray:
    if terrain.heights is None:
        return np.zeros((1, 1))
    return np.ascontiguousarray(terrain.heights, dtype=np.float64)


def _params(cfg: RunConfig, physics: QuadrupedPhysics, terrain: TerrainSurface, controller: GaitController,
            d: mujoco.MjData, log: StepLog, state: np.ndarray, heights: np.ndarray, number: np.ndarray) -> dict:  # fmt: skip
    """Everything the C step reads (native_table.FIELDS, exactly), from the Python objects it mirrors."""
    leg, gait = controller.leg, controller.gait
    fall = FallTest(cfg, terrain)
    m = physics.model.ptr
    for name in ("qpos", "qvel", "sensordata", "ctrl"):
        arr = getattr(d, name)
        assert arr.dtype == np.float64 and arr.flags.c_contiguous, name
    assert number.dtype == np.int32 and number.strides[0] % 4 == 0
    assert log.buffer.shape[1] == m.nq + m.nv + m.nsensordata + N_CONTROL and log.buffer.flags.c_contiguous
    assert len(UNSTABLE) <= table.MAX_UNSTABLE
    flat = terrain.heights is None
    swing_kind, swing_params = NATIVE_SWING[type(controller.swing)]
    stance_kind, stance_params = NATIVE_STANCE[type(controller.stance)]
    p: dict = {
        "qpos": d.qpos.ctypes.data, "qvel": d.qvel.ctypes.data, "sensordata": d.sensordata.ctypes.data,
        "ctrl": d.ctrl.ctypes.data, "log": log.buffer.ctypes.data, "state": state.ctypes.data,
        "heights": heights.ctypes.data, "warning_number": number.ctypes.data,
        "warning_stride": number.strides[0] // 4,
        "unstable": [int(u) for u in UNSTABLE] + [-1] * (table.MAX_UNSTABLE - len(UNSTABLE)), "n_unstable": len(UNSTABLE),
        "nq": m.nq, "nv": m.nv, "nsensor": m.nsensordata, "row": log.buffer.shape[1], "n_rows": log.buffer.shape[0],
        "qpos_idx": physics.ids.qpos.tolist(), "dof_idx": physics.ids.dof.tolist(),
        "dt_ctrl": cfg.physics.substeps * cfg.physics.timestep,
        "cycle": gait.cycle, "swing_fraction": gait.swing_fraction, "offsets": gait.offsets,
        "l1": leg.l1, "l2": leg.l2, "hip_height": leg.hip_height, "theta_h": leg.theta_h,
        "hips": [v for hip in leg.hips for v in hip],
        "max_roll": fall.max_roll, "max_pitch": fall.max_pitch, "min_height": fall.min_height,
        "plane_height": terrain.plane_height,
        "size_x": 0.0 if flat else terrain.size_x, "size_y": 0.0 if flat else terrain.size_y,
        "nrow": 0 if flat else heights.shape[0], "ncol": 0 if flat else heights.shape[1],
        **table.POLICY_DEFAULTS, "swing_kind": swing_kind, "stance_kind": stance_kind,
    }  # fmt: skip
    swing, stance = swing_params(controller.swing), stance_params(controller.stance)
    # a parameter both kernels read (the step length S_o) must be one value
    assert all(swing[k] == stance[k] for k in swing.keys() & stance.keys()), sorted(swing.keys() & stance.keys())
    p.update(swing)
    p.update(stance)
    if set(p) != table.NAMES:  # the C parser reads exactly the table; so must this dict
        raise AssertionError(f"native parameters differ from native_table.FIELDS: {sorted(set(p) ^ table.NAMES)}")
    return p


def _noisy(obs: Observation, noise: NoiseConfig, rng: np.random.Generator) -> Observation:
    a = math.radians(noise.imu_angle_deg)
    r, p, y = (np.array([obs.roll, obs.pitch, obs.yaw]) + a * rng.standard_normal(3)).tolist()
    omega = (np.array(obs.omega) + noise.gyro_rad_s * rng.standard_normal(3)).tolist()
    q = (np.array(obs.q) + noise.encoder_rad * rng.standard_normal(8)).tolist()
    return Observation(obs.t, r, p, y, tuple(omega), obs.v_heading, q, obs.dq, obs.contact)
