"""The three controllers of Sec. 5, composed from one gait scheduler, one kinematics, one VMC.

A controller is a swing policy plus a stance policy; the paper's three differ only there:
- proposed:        cycloid swing (eqs. 3-10, joint PD)  + virtual model stance (eqs. 11-23)
- trajectory:      cycloid swing                        + planned stance sweep (ref. [14], joint PD)
- vmc_fixed_swing: swing legs held at fixed joint values + virtual model stance (ref. [15])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from repro.config.schema import RunConfig
from repro.control import kinematics as kin
from repro.control import vmc
from repro.control.gait import EPS, GaitScheduler, GaitState
from repro.control.swing import swing_x, swing_z
from repro.model.robot import hip_offsets, total_mass


@dataclass
class Observation:
    """What the robot senses at one control step: an ideal IMU and joint encoders (+ optional noise)."""

    t: float
    roll: float
    pitch: float
    yaw: float
    omega: np.ndarray  # (3,) body-frame angular velocity [rad/s]
    v_heading: np.ndarray  # (3,) trunk velocity in the yaw-aligned frame [m/s]
    q: np.ndarray  # (4, 2) hip, knee [rad]
    dq: np.ndarray  # (4, 2)


@dataclass
class Command:
    tau: np.ndarray  # (4, 2) joint torques before the actuator limit
    planned_foot: np.ndarray  # (4, 2) planned foot (x, z) in the hip frame; NaN where no plan
    swing: np.ndarray  # (4,) bool
    phase: np.ndarray  # (4,)
    wrench: np.ndarray  # (5,) virtual force/torque of eq. 23 (NaN for the trajectory controller)
    forces: np.ndarray = field(default_factory=lambda: np.full((4, 3), np.nan))  # VMC foot forces


@dataclass(frozen=True)
class Leg:
    """Geometry every policy needs, derived once from the run config."""

    l1: float
    l2: float
    hip_height: float
    theta_h: np.ndarray  # (4,) balance angles, eq. 10 signs
    hips: np.ndarray  # (4, 3) hip positions in the trunk frame

    @classmethod
    def from_config(cls, cfg: RunConfig) -> "Leg":
        r = cfg.robot
        return cls(r.thigh_length, r.shin_length, r.hip_height, EPS * np.radians(r.balance_angle_deg), hip_offsets(r))

    def ik(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        q1, q2 = kin.inverse(x, z, self.l1, self.l2, EPS, self.theta_h)
        return np.stack([q1, q2], axis=-1)

    def fk(self, q: np.ndarray) -> np.ndarray:
        x, z = kin.forward(q[:, 0], q[:, 1], self.l1, self.l2)
        return np.stack([x, z], axis=-1)

    def stance_height(self, q: np.ndarray, swing: np.ndarray) -> float:
        """h_b = -(z_F + z_H) / 2 (Sec. 4.2): mean depth of the stance feet below the hips.

        Also eq. 1's h, the hip's height above the ground, when legs are on the ground."""
        stance = ~swing
        if not stance.any():
            return self.hip_height
        x, z = kin.forward(q[stance, 0], q[stance, 1], self.l1, self.l2)
        return -float(np.mean(z))

    def joint_velocity(self, q: np.ndarray, dp: np.ndarray) -> np.ndarray:
        """dq = J^-1 dp, the velocity feed-forward of a planned foot velocity."""
        return kin.damped_inverse_velocity(kin.jacobian(q[:, 0], q[:, 1], self.l1, self.l2), dp)


def _pd(q_des: np.ndarray, dq_des: np.ndarray, obs: Observation, kp: float, kd: float) -> np.ndarray:
    return kp * (q_des - obs.q) + kd * (dq_des - obs.dq)


class SwingPolicy(Protocol):
    def __call__(self, obs: Observation, gait: GaitState) -> tuple[np.ndarray, np.ndarray]:
        """Torques (4, 2) and planned foot (4, 2) in the hip frame, for the legs in swing."""


class StancePolicy(Protocol):
    def __call__(
        self, obs: Observation, gait: GaitState
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Torques (4, 2), planned foot (4, 2) or NaN, wrench (5,), foot forces (4, 3)."""


class CycloidSwing:
    """Eqs. 3-5 in the foot frame, eq. 2 into the hip frame, eqs. 6-10 IK, joint PD + feed-forward."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.s, self.g, self.leg = cfg.swing, cfg.gait, leg
        self.kp, self.kd = cfg.controller.swing_pd.kp, cfg.controller.swing_pd.kd
        self.liftoff_x = np.full(4, -0.5 * cfg.swing.step_length)
        self.was_swing = np.zeros(4, dtype=bool)

    def __call__(self, obs: Observation, gait: GaitState) -> tuple[np.ndarray, np.ndarray]:
        s, leg = self.s, self.leg
        if self.s.liftoff_blend:
            # Remember where each foot actually was when it lifted off (in the foot frame).
            lifted = gait.swing & ~self.was_swing
            if lifted.any():
                p = leg.fk(obs.q)
                x_f, _ = kin.foot_frame_from_body(p[:, 0], p[:, 1], obs.pitch, leg.stance_height(obs.q, gait.swing))
                self.liftoff_x = np.where(lifted, x_f, self.liftoff_x)
        self.was_swing = gait.swing.copy()
        # Eq. 1: the foot frame sits h below the hip, h measured from the stance legs (so the swing
        # starts and lands on the ground the robot is standing on, not on a nominal 0.6 m plane).
        h = leg.stance_height(obs.q, gait.swing)

        xs, dxs, zs, dzs = (np.zeros(4) for _ in range(4))
        for i in np.flatnonzero(gait.swing):
            t = min(gait.swing_time[i], self.g.swing_period)
            xs[i], dxs[i], _ = swing_x(t, s.step_length, self.g.swing_period, s.mu)
            zs[i], dzs[i], _ = swing_z(t, s.step_height, self.g.swing_period)
            if s.liftoff_blend:
                # Fade the lift-off offset out along the cycloid's own progress, so the foot starts where
                # it is and still lands at +S_o/2 with zero velocity.
                progress = (xs[i] + 0.5 * s.step_length) / s.step_length
                offset = self.liftoff_x[i] + 0.5 * s.step_length
                xs[i] += offset * (1.0 - progress)
                dxs[i] -= offset * dxs[i] / s.step_length
        px, pz = kin.body_from_foot_frame(xs, zs, obs.pitch, h)
        c, sn = np.cos(obs.pitch), np.sin(obs.pitch)
        dp = np.stack([c * dxs - sn * dzs, sn * dxs + c * dzs], axis=-1)
        q_des = leg.ik(px, pz)
        dq_des = leg.joint_velocity(q_des, dp)
        tau = _pd(q_des, dq_des, obs, self.kp, self.kd)
        planned = np.where(gait.swing[:, None], np.stack([px, pz], axis=-1), np.nan)
        return tau, planned


class FixedSwing:
    """Baseline (ii): swing legs held at fixed joint values (the IK of a fixed foot point)."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        x, lift = cfg.controller.fixed_swing_foot
        self.foot = np.tile([x, -leg.hip_height + lift], (4, 1))
        self.q_des = leg.ik(self.foot[:, 0], self.foot[:, 1])
        self.kp, self.kd = cfg.controller.swing_pd.kp, cfg.controller.swing_pd.kd

    def __call__(self, obs: Observation, gait: GaitState) -> tuple[np.ndarray, np.ndarray]:
        tau = _pd(self.q_des, np.zeros((4, 2)), obs, self.kp, self.kd)
        return tau, np.where(gait.swing[:, None], self.foot, np.nan)


class VirtualModelStance:
    """Eqs. 11-23: virtual spring-dampers on the trunk -> foot forces (Q^-1) -> -J^T f."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.leg, self.gains = leg, cfg.controller.vmc
        self.mass = total_mass(cfg.robot) if self.gains.mass_model == "whole_robot" else cfg.robot.trunk_mass
        self.v_xd, self.h_d = cfg.target_speed, cfg.target_height

    def __call__(self, obs: Observation, gait: GaitState):
        leg = self.leg
        stance = np.flatnonzero(~gait.swing)
        tau = np.zeros((4, 2))
        forces = np.full((4, 3), np.nan)
        if stance.size == 0:
            return tau, np.full((4, 2), np.nan), np.full(5, np.nan), forces
        p = leg.fk(obs.q)
        height = leg.stance_height(obs.q, gait.swing)
        wrench = vmc.virtual_wrench(
            self.gains, obs.v_heading[0], obs.v_heading[2], height, obs.roll, obs.pitch, obs.omega, self.v_xd, self.h_d
        )
        g_x, g_z = vmc.gravity_term(self.mass, obs.pitch)
        feet = leg.hips[stance] + np.stack([p[stance, 0], np.zeros(stance.size), p[stance, 1]], axis=-1)
        f, _ = vmc.foot_forces(vmc.wrench_vector(wrench, g_x, g_z), feet)
        jac = kin.jacobian(obs.q[stance, 0], obs.q[stance, 1], leg.l1, leg.l2)
        tau[stance] = vmc.stance_torques(jac, f[:, [0, 2]])
        forces[stance] = f
        return tau, np.full((4, 2), np.nan), wrench, forces


class PlannedStance:
    """Baseline (i): the stance foot sweeps back from +S_o/2 to -S_o/2 at S_o / T_stance, joint PD."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.leg, self.so, self.t_st = leg, cfg.swing.step_length, cfg.gait.stance_period
        self.kp, self.kd = cfg.controller.stance_pd.kp, cfg.controller.stance_pd.kd

    def __call__(self, obs: Observation, gait: GaitState):
        leg = self.leg
        t = np.clip(gait.stance_time, 0.0, self.t_st)
        x_f = 0.5 * self.so - self.so * t / self.t_st
        px, pz = kin.body_from_foot_frame(x_f, np.zeros(4), obs.pitch, leg.hip_height)
        c, s = np.cos(obs.pitch), np.sin(obs.pitch)
        dxf = -self.so / self.t_st
        dp = np.tile([c * dxf, s * dxf], (4, 1))
        q_des = leg.ik(px, pz)
        tau = _pd(q_des, leg.joint_velocity(q_des, dp), obs, self.kp, self.kd)
        planned = np.where(gait.swing[:, None], np.nan, np.stack([px, pz], axis=-1))
        return tau, planned, np.full(5, np.nan), np.full((4, 3), np.nan)


class GaitController:
    """One interface for all controllers: schedule the gait, ask each policy for its legs."""

    def __init__(self, cfg: RunConfig, swing: Callable[..., SwingPolicy], stance: Callable[..., StancePolicy]):
        self.leg = Leg.from_config(cfg)
        self.gait = GaitScheduler(cfg.gait)
        self.swing = swing(cfg, self.leg)
        self.stance = stance(cfg, self.leg)

    def __call__(self, obs: Observation) -> Command:
        gait = self.gait(obs.t)
        tau_sw, plan_sw = self.swing(obs, gait)
        tau_st, plan_st, wrench, forces = self.stance(obs, gait)
        sw = gait.swing[:, None]
        return Command(
            tau=np.where(sw, tau_sw, tau_st),
            planned_foot=np.where(sw, plan_sw, plan_st),
            swing=gait.swing,
            phase=gait.phase,
            wrench=wrench,
            forces=forces,
        )


CONTROLLERS: dict[str, tuple[Callable[..., SwingPolicy], Callable[..., StancePolicy]]] = {
    "proposed": (CycloidSwing, VirtualModelStance),
    "trajectory": (CycloidSwing, PlannedStance),
    "vmc_fixed_swing": (FixedSwing, VirtualModelStance),
}


def make_controller(cfg: RunConfig) -> GaitController:
    swing, stance = CONTROLLERS[cfg.controller.name]
    return GaitController(cfg, swing, stance)
