"""One episode: build the scene, run the controller at control_hz on MuJoCo, record every step.

The loop uses raw `mujoco` calls (mj_step with nstep, array views) and records only raw arrays
(qpos, qvel, torques, contact sensors, the controller's plan); the timeseries columns are derived
from them after the episode (repro.sim.timeseries). A fall ends the episode cleanly; NaNs or MuJoCo
instability warnings end it as `diverged` with the reason. Nothing here raises for a bad episode.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np
import pandas as pd

from repro.config.schema import RunConfig
from repro.control.controllers import Observation, make_controller
from repro.model.robot import foot_clearance, nominal_joint_angles
from repro.model.scene import build_scene
from repro.model.terrain import TerrainSurface
from repro.sim.physics import QuadrupedPhysics, quat_to_rpy
from repro.sim.timeseries import RawLog, build_timeseries

_UNSTABLE = np.array(
    [
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADCTRL,
    ],
    dtype=int,
)


@dataclass
class EpisodeResult:
    config: RunConfig
    timeseries: pd.DataFrame
    status: str  # "ok" | "fell" | "diverged"
    reason: str  # empty when ok
    fall_time_s: float | None
    wall_time_s: float  # build + loop + timeseries
    loop_time_s: float  # the control loop alone (controller, readout, recording, physics)
    physics_time_s: float  # wall time spent inside mj_step


def make_physics(cfg: RunConfig) -> tuple[QuadrupedPhysics, TerrainSurface]:
    scene = build_scene(cfg)
    return QuadrupedPhysics.from_mjcf_model(scene.mjcf_model), scene.terrain


def initial_state(physics: QuadrupedPhysics, cfg: RunConfig, terrain: TerrainSurface, rng: np.random.Generator) -> None:
    """Balance pose over the start pad, with a small random trunk tilt drawn from the run seed."""
    d = physics.data
    z0 = terrain.start_height + cfg.robot.hip_height + foot_clearance(cfg.robot) + cfg.init.height_offset
    d.qpos[0:3] = [0.0, 0.0, z0]
    angles = np.radians(cfg.init.perturbation_deg) * rng.standard_normal(3)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, angles, "XYZ")
    d.qpos[3:7] = quat
    physics.set_joint_angles(nominal_joint_angles(cfg.robot))
    d.qvel[:] = 0.0
    mujoco.mj_forward(physics.model.ptr, d.ptr)


def observe(t: float, qp: list[float], qv: list[float], qpos_idx: list[int], dof_idx: list[int]) -> Observation:
    """The ideal IMU and encoders: attitude from the free joint's quaternion, its body-frame angular
    velocity, the trunk velocity rotated into the heading (yaw) frame, joint angles and rates."""
    roll, pitch, yaw = quat_to_rpy(qp[3:7])
    cy, sy = math.cos(yaw), math.sin(yaw)
    return Observation(
        t, roll, pitch, yaw, (qv[3], qv[4], qv[5]),
        (cy * qv[0] + sy * qv[1], -sy * qv[0] + cy * qv[1], qv[2]),
        [qp[i] for i in qpos_idx], [qv[i] for i in dof_idx],
    )  # fmt: skip


def run_episode(cfg: RunConfig, on_step: Callable[[float], None] | None = None) -> EpisodeResult:
    wall0 = time.perf_counter()
    physics, terrain = make_physics(cfg)
    rng = np.random.default_rng(cfg.seed)
    initial_state(physics, cfg, terrain, rng)
    controller = make_controller(cfg)
    m, d, ids = physics.model.ptr, physics.data.ptr, physics.ids
    substeps = cfg.physics.substeps
    dt_ctrl = substeps * cfg.physics.timestep
    n_steps = int(round(cfg.duration / dt_ctrl))
    log = RawLog()
    max_roll, max_pitch = math.radians(cfg.fall.max_roll_deg), math.radians(cfg.fall.max_pitch_deg)
    min_height = cfg.fall.min_height
    noise = cfg.noise
    noisy = bool(noise.imu_angle_deg or noise.gyro_rad_s or noise.encoder_rad)
    qpos_idx, dof_idx = ids.qpos.tolist(), ids.dof.tolist()
    flat = terrain.heights is None
    warnings = d.warning

    status, reason, fall_time = "ok", "", None
    physics_time = 0.0
    loop0 = time.perf_counter()
    for k in range(n_steps):
        t = k * dt_ctrl
        qp, qv = d.qpos.tolist(), d.qvel.tolist()
        obs = observe(t, qp, qv, qpos_idx, dof_idx)
        roll, pitch = obs.roll, obs.pitch
        if noisy:
            obs = _noisy(obs, noise, rng)
        cmd = controller(obs)
        d.ctrl[:] = cmd.tau  # MuJoCo clamps to the torque limit (ctrlrange)
        log.record(qp, qv, d.sensordata.tolist(), cmd)

        ground = terrain.plane_height if flat else terrain.height_at(qp[0], qp[1])
        if abs(roll) > max_roll or abs(pitch) > max_pitch or qp[2] - ground < min_height:
            status, fall_time = "fell", t
            reason = (
                f"fell at t={t:.3f} s (roll {math.degrees(roll):.1f} deg, pitch {math.degrees(pitch):.1f} deg, "
                f"height {qp[2] - ground:.3f} m)"
            )
            break

        t0 = time.perf_counter()
        mujoco.mj_step(m, d, substeps)
        physics_time += time.perf_counter() - t0
        if (warnings.number.any() and warnings.number[_UNSTABLE].any()) or not math.isfinite(d.qpos[2]):
            status = "diverged"
            bad = [mujoco.mjtWarning(w).name for w in _UNSTABLE if warnings[w].number > 0]
            reason = f"simulation diverged at t={t + dt_ctrl:.3f} s ({', '.join(bad) or 'non-finite state'})"
            break
        if on_step is not None and k % 200 == 0:
            on_step(t)
    loop_time = time.perf_counter() - loop0

    timeseries = build_timeseries(log, physics, terrain, cfg)
    return EpisodeResult(
        config=cfg,
        timeseries=timeseries,
        status=status,
        reason=reason,
        fall_time_s=fall_time,
        wall_time_s=time.perf_counter() - wall0,
        loop_time_s=loop_time,
        physics_time_s=physics_time,
    )


def _noisy(obs: Observation, noise, rng: np.random.Generator) -> Observation:
    a = math.radians(noise.imu_angle_deg)
    r, p, y = (np.array([obs.roll, obs.pitch, obs.yaw]) + a * rng.standard_normal(3)).tolist()
    omega = (np.array(obs.omega) + noise.gyro_rad_s * rng.standard_normal(3)).tolist()
    q = (np.array(obs.q) + noise.encoder_rad * rng.standard_normal(8)).tolist()
    return Observation(obs.t, r, p, y, tuple(omega), obs.v_heading, q, obs.dq)
