"""One episode: build the scene, run the controller at control_hz on MuJoCo, record every step.

Raw `mujoco` calls in the loop (mj_step with nstep, direct array views); the dm_control Physics is
used for building and for the named index lookups. A fall ends the episode cleanly; NaNs or MuJoCo
instability warnings end it as `diverged` with the reason. Nothing here raises for a bad episode.
"""

from __future__ import annotations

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
from repro.sim.physics import QuadrupedPhysics, foot_contacts, quat_to_rpy
from repro.sim.timeseries import TimeseriesBuffer

_UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


@dataclass
class EpisodeResult:
    config: RunConfig
    timeseries: pd.DataFrame
    status: str  # "ok" | "fell" | "diverged"
    reason: str  # empty when ok
    fall_time_s: float | None
    wall_time_s: float
    physics_time_s: float  # wall time spent inside mj_step


def make_physics(cfg: RunConfig) -> tuple[QuadrupedPhysics, "object"]:
    scene = build_scene(cfg)
    physics = QuadrupedPhysics.from_mjcf_model(scene.mjcf_model)
    return physics, scene.terrain


def initial_state(physics: QuadrupedPhysics, cfg: RunConfig, terrain, rng: np.random.Generator) -> None:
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
    buf = TimeseriesBuffer(n_steps)
    lim = cfg.robot.torque_limit
    fall = cfg.fall
    max_roll, max_pitch = np.radians(fall.max_roll_deg), np.radians(fall.max_pitch_deg)
    noise = cfg.noise
    hips = controller.leg.hips
    v_target = cfg.target_speed
    qpos_idx, dof_idx = ids.qpos, ids.dof

    status, reason, fall_time = "ok", "", None
    physics_time = 0.0
    for k in range(n_steps):
        t = k * dt_ctrl
        quat = d.qpos[3:7].copy()
        roll, pitch, yaw = quat_to_rpy(quat)
        cy, sy = np.cos(yaw), np.sin(yaw)
        v_w = d.qvel[0:3].copy()
        v_h = np.array([cy * v_w[0] + sy * v_w[1], -sy * v_w[0] + cy * v_w[1], v_w[2]])
        omega = d.qvel[3:6].copy()
        q = d.qpos[qpos_idx].reshape(4, 2)
        dq = d.qvel[dof_idx].reshape(4, 2)
        obs = Observation(t, roll, pitch, yaw, omega, v_h, q, dq)
        if noise.imu_angle_deg or noise.gyro_rad_s or noise.encoder_rad:
            obs = _noisy(obs, noise, rng)

        cmd = controller(obs)
        tau = np.clip(cmd.tau.reshape(8), -lim, lim)
        d.ctrl[:] = tau

        # Measured state of this row, read before stepping so every column refers to time t.
        contact, force = foot_contacts(m, d, ids)
        foot_w = d.site_xpos[ids.foot_sites]
        rot = d.xmat[ids.trunk_body].reshape(3, 3)
        foot_h = (foot_w - d.qpos[0:3]) @ rot - hips  # world -> trunk frame, relative to each hip
        ground = terrain.height_at(float(d.qpos[0]), float(d.qpos[1]))
        row = buf.data[k]
        row[buf.s_trunk] = np.concatenate(
            [[t], d.qpos[0:3], quat, [roll, pitch, yaw], v_w, v_h, omega, [v_target, d.qpos[2] - ground], cmd.wrench]
        )
        row[buf.s_joints] = np.stack([q.reshape(8), dq.reshape(8), tau], axis=1).reshape(-1)
        row[buf.s_legs] = np.concatenate(
            [
                cmd.phase[:, None], cmd.swing[:, None], contact[:, None], force,
                cmd.planned_foot, foot_h[:, [0, 2]], foot_w,
            ],
            axis=1,
        ).reshape(-1)  # fmt: skip
        buf.n = k + 1

        if abs(roll) > max_roll or abs(pitch) > max_pitch or d.qpos[2] - ground < fall.min_height:
            status, fall_time = "fell", t
            reason = f"fell at t={t:.3f} s (roll {np.degrees(roll):.1f} deg, pitch {np.degrees(pitch):.1f} deg, " \
                     f"height {d.qpos[2] - ground:.3f} m)"  # fmt: skip
            break

        t0 = time.perf_counter()
        mujoco.mj_step(m, d, substeps)
        physics_time += time.perf_counter() - t0
        mujoco.mj_kinematics(m, d)  # site and body poses at the new time, for the next row
        bad = [w for w in _UNSTABLE if d.warning[w].number > 0]
        if bad or not np.isfinite(d.qpos).all():
            status = "diverged"
            what = ", ".join(mujoco.mjtWarning(w).name for w in bad) or "non-finite state"
            reason = f"simulation diverged at t={t + dt_ctrl:.3f} s ({what})"
            break
        if on_step is not None and k % 200 == 0:
            on_step(t)

    return EpisodeResult(
        config=cfg,
        timeseries=buf.frame(),
        status=status,
        reason=reason,
        fall_time_s=fall_time,
        wall_time_s=time.perf_counter() - wall0,
        physics_time_s=physics_time,
    )


def _noisy(obs: Observation, noise, rng: np.random.Generator) -> Observation:
    a = np.radians(noise.imu_angle_deg)
    r, p, y = (obs.roll, obs.pitch, obs.yaw) + a * rng.standard_normal(3)
    return Observation(
        obs.t, float(r), float(p), float(y),
        obs.omega + noise.gyro_rad_s * rng.standard_normal(3),
        obs.v_heading,
        obs.q + noise.encoder_rad * rng.standard_normal((4, 2)),
        obs.dq,
    )  # fmt: skip
