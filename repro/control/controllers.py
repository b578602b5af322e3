"""The three controllers of Sec. 5, composed from one gait scheduler, one kinematics, one VMC.

A controller is a swing policy plus a stance policy; the paper's three differ only there:
- proposed:        cycloid swing (eqs. 1-10, joint PD)   + virtual model stance (eqs. 11-23)
- trajectory:      cycloid swing                         + planned stance sweep (ref. [14], joint PD)
- vmc_fixed_swing: swing legs held at fixed joint values + virtual model stance (ref. [15])

Each policy writes torques (and its planned foot, where it has one) for its own legs into the
Command. Joint lists are flat: [LF_hip, LF_knee, RF_hip, ..., RH_knee].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

from repro.config.schema import RunConfig
from repro.model import kinematics as kin
from repro.control import vmc
from repro.control.gait import EPS, GaitScheduler, GaitState, StanceOnContact
from repro.control.swing import swing_x, swing_z
from repro.model.robot import hip_offsets, total_mass
from repro.registry import controllers as registry

NAN = float("nan")


@dataclass(slots=True)
class Observation:
    """What the robot senses at one control step: an ideal IMU and joint encoders (+ optional noise)."""

    t: float
    roll: float
    pitch: float
    yaw: float
    omega: tuple[float, float, float]  # body-frame angular velocity [rad/s]
    v_heading: tuple[float, float, float]  # trunk velocity in the yaw-aligned frame [m/s]
    q: list[float]  # 8 joint angles [rad]
    dq: list[float]  # 8 joint rates [rad/s]
    contact: tuple[bool, ...] = (False,) * 4  # foot contact sensors (used by gait.stance_on_contact only)


@dataclass(slots=True)
class Command:
    tau: list[float] = field(default_factory=lambda: [0.0] * 8)  # before the actuator limit
    planned_foot: list[float] = field(default_factory=lambda: [NAN] * 8)  # (x, z) per leg, hip frame
    wrench: tuple[float, ...] = (NAN,) * 5  # virtual force/torque of eq. 23 (NaN if unused)
    gait: GaitState | None = None


@dataclass(frozen=True)
class Leg:
    """Geometry every policy needs, derived once from the run config."""

    l1: float
    l2: float
    hip_height: float
    theta_h: tuple[float, ...]  # balance angles with eq. 10's signs
    hips: tuple[tuple[float, float, float], ...]  # hip positions in the trunk frame

    @classmethod
    def from_config(cls, cfg: RunConfig) -> "Leg":
        r = cfg.robot
        th = math.radians(r.balance_angle_deg)
        hips = tuple(tuple(float(v) for v in row) for row in hip_offsets(r))
        return cls(r.thigh_length, r.shin_length, r.hip_height, tuple(e * th for e in EPS), hips)

    def ik(self, i: int, x: float, z: float) -> tuple[float, float]:
        return kin.inverse(x, z, self.l1, self.l2, EPS[i], self.theta_h[i])

    def fk(self, q: list[float], i: int) -> tuple[float, float]:
        return kin.forward(q[2 * i], q[2 * i + 1], self.l1, self.l2)

    def jacobian(self, q1: float, q2: float) -> tuple[float, float, float, float]:
        return kin.jacobian(q1, q2, self.l1, self.l2)

    def stance_height(self, q: list[float], swing: tuple[bool, ...]) -> float:
        """h_b = -(z_F + z_H) / 2 (Sec. 4.2): mean depth of the stance feet below the hips.

        Also eq. 1's h, the hip's height above the ground the robot stands on."""
        depth, n = 0.0, 0
        for i in range(4):
            if not swing[i]:
                depth -= self.fk(q, i)[1]
                n += 1
        return depth / n if n else self.hip_height


def _pd(cmd: Command, obs: Observation, i: int, q_des: tuple[float, float], dq_des: tuple[float, float],
        kp: float, kd: float) -> None:  # fmt: skip
    j = 2 * i
    cmd.tau[j] = kp * (q_des[0] - obs.q[j]) + kd * (dq_des[0] - obs.dq[j])
    cmd.tau[j + 1] = kp * (q_des[1] - obs.q[j + 1]) + kd * (dq_des[1] - obs.dq[j + 1])


def _track_foot_frame(cmd: Command, obs: Observation, leg: Leg, i: int, h: float,
                      x_f: float, z_f: float, dx_f: float, dz_f: float, kp: float, kd: float) -> None:  # fmt: skip
    """Foot-frame target -> hip frame (eq. 2) -> IK (eqs. 6-10) -> joint PD with J^-1 velocity feed-forward."""
    px, pz = kin.body_from_foot_frame(x_f, z_f, obs.pitch, h)
    c, s = math.cos(obs.pitch), math.sin(obs.pitch)
    q_des = leg.ik(i, px, pz)
    dq_des = kin.damped_inverse_velocity(leg.jacobian(*q_des), c * dx_f - s * dz_f, s * dx_f + c * dz_f)
    _pd(cmd, obs, i, q_des, dq_des, kp, kd)
    cmd.planned_foot[2 * i], cmd.planned_foot[2 * i + 1] = px, pz


class SwingPolicy(Protocol):
    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        """Write torques (and the planned foot) of the legs in swing."""


class StancePolicy(Protocol):
    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        """Write torques (and wrench or planned foot) of the legs in stance."""


class CycloidSwing:
    """Eqs. 3-5 in the foot frame, eq. 2 into the hip frame, eqs. 6-10 IK, joint PD + feed-forward."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.so, self.ho, self.ty, self.mu = cfg.swing.step_length, cfg.swing.step_height, cfg.gait.swing_period, cfg.swing.mu
        self.blend = cfg.swing.liftoff_blend
        self.leg = leg
        self.kp, self.kd = cfg.controller.swing_pd.kp, cfg.controller.swing_pd.kd
        self.liftoff_offset = [0.0] * 4  # measured lift-off x minus -S_o/2, per leg
        self.was_swing = [False] * 4

    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        so, leg = self.so, self.leg
        for i in range(4):
            if not gait.swing[i]:
                self.was_swing[i] = False
                continue
            if self.blend and not self.was_swing[i]:
                # Where the foot actually was at lift-off (foot frame), so the swing starts there.
                x, z = leg.fk(obs.q, i)
                self.liftoff_offset[i] = kin.foot_frame_from_body(x, z, obs.pitch, h)[0] + 0.5 * so
            self.was_swing[i] = True
            t = min(gait.swing_time[i], self.ty)
            x_f, dx_f, _ = swing_x(t, so, self.ty, self.mu)
            z_f, dz_f, _ = swing_z(t, self.ho, self.ty)
            if self.blend:
                # Fade the lift-off offset out along the cycloid's own progress: the foot starts where it
                # is and still lands at +S_o/2 with eq. 4's zero boundary velocities.
                off = self.liftoff_offset[i]
                x_f, dx_f = x_f + off * (0.5 - x_f / so), dx_f - off * dx_f / so
            _track_foot_frame(cmd, obs, leg, i, h, x_f, z_f, dx_f, dz_f, self.kp, self.kd)


class FixedSwing:
    """Baseline (ii): swing legs held at fixed joint values (the IK of a fixed foot point)."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        x, lift = cfg.controller.fixed_swing_foot
        self.foot = (x, -leg.hip_height + lift)
        self.q_des = [leg.ik(i, *self.foot) for i in range(4)]
        self.kp, self.kd = cfg.controller.swing_pd.kp, cfg.controller.swing_pd.kd

    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        for i in range(4):
            if gait.swing[i]:
                _pd(cmd, obs, i, self.q_des[i], (0.0, 0.0), self.kp, self.kd)
                cmd.planned_foot[2 * i], cmd.planned_foot[2 * i + 1] = self.foot


class VirtualModelStance:
    """Eqs. 11-23: virtual spring-dampers on the trunk -> foot forces (Q^-1) -> -J^T f."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.leg, self.gains = leg, cfg.controller.vmc
        self.mass = total_mass(cfg.robot) if self.gains.mass_model == "whole_robot" else cfg.robot.trunk_mass
        self.v_xd, self.h_d = cfg.target_speed, cfg.target_height

    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        leg = self.leg
        stance = [i for i in range(4) if not gait.swing[i]]
        if not stance:
            return
        wrench = vmc.virtual_wrench(
            self.gains, obs.v_heading[0], obs.v_heading[2], h, obs.roll, obs.pitch, obs.omega, self.v_xd, self.h_d
        )
        rhs = vmc.wrench_vector(wrench, *vmc.gravity_term(self.mass, obs.pitch))
        feet = []
        for i in stance:
            x, z = leg.fk(obs.q, i)
            hx, hy, hz = leg.hips[i]
            feet.append((hx + x, hy, hz + z))
        forces, _ = vmc.foot_forces(rhs, feet)
        for i, f in zip(stance, forces):
            j = 2 * i
            cmd.tau[j], cmd.tau[j + 1] = vmc.stance_torques(leg.jacobian(obs.q[j], obs.q[j + 1]), f[0], f[2])
        cmd.wrench = wrench


class PlannedStance:
    """Baseline (i): the stance foot sweeps back from +S_o/2 to -S_o/2 at S_o / T_stance, joint PD."""

    def __init__(self, cfg: RunConfig, leg: Leg):
        self.leg, self.so, self.t_st = leg, cfg.swing.step_length, cfg.gait.stance_period
        self.kp, self.kd = cfg.controller.stance_pd.kp, cfg.controller.stance_pd.kd

    def __call__(self, obs: Observation, gait: GaitState, h: float, cmd: Command) -> None:
        v = -self.so / self.t_st
        for i in range(4):
            if not gait.swing[i]:
                t = min(max(gait.stance_time[i], 0.0), self.t_st)
                # The plan's ground is the nominal hip height: a position-controlled stance holds it.
                _track_foot_frame(cmd, obs, self.leg, i, self.leg.hip_height, 0.5 * self.so + v * t, 0.0, v, 0.0,
                                  self.kp, self.kd)  # fmt: skip


class GaitController:
    """One interface for all controllers: schedule the gait, let each policy command its legs.

    A controller is a subclass naming its two policies (the paper's three below; a plug-in may do the
    same with its own policies, or override __call__). Built as cls(cfg), called with an Observation,
    returns a Command. `params` is the validated `controller.params` (a plug-in's own Params model)."""

    swing_policy: Callable[[RunConfig, Leg], SwingPolicy]
    stance_policy: Callable[[RunConfig, Leg], StancePolicy]

    def __init__(self, cfg: RunConfig):
        spec = registry.get(cfg.controller.name)
        self.params = spec.params.model_validate(cfg.controller.params) if spec.params is not None else None
        self.leg = Leg.from_config(cfg)
        self.gait = GaitScheduler(cfg.gait)
        self.contact_switch = StanceOnContact(cfg.gait) if cfg.gait.stance_on_contact else None
        self.swing = type(self).swing_policy(cfg, self.leg)
        self.stance = type(self).stance_policy(cfg, self.leg)

    def __call__(self, obs: Observation) -> Command:
        gait = self.gait(obs.t)
        if self.contact_switch is not None:
            gait = self.contact_switch(gait, obs.contact)
        h = self.leg.stance_height(obs.q, gait.swing)
        cmd = Command(gait=gait)
        self.swing(obs, gait, h, cmd)
        self.stance(obs, gait, h, cmd)
        return cmd


# The paper's three (Sec. 5); their names, labels and colours are in repro.registry.controllers.
class Proposed(GaitController):
    swing_policy, stance_policy = CycloidSwing, VirtualModelStance


class TrajectoryPlanning(GaitController):
    swing_policy, stance_policy = CycloidSwing, PlannedStance


class VMCFixedSwing(GaitController):
    swing_policy, stance_policy = FixedSwing, VirtualModelStance


def make_controller(cfg: RunConfig) -> GaitController:
    """The run's controller, built from the registry entry its name resolves to."""
    return registry.get(cfg.controller.name).cls(cfg)
