"""Eqs. 11-23: Q, its determinant, the force solve, the torque map and a static weight hold."""

import mujoco
import numpy as np
import pytest

from repro.config.schema import GaitConfig, RunConfig
from repro.model import kinematics as kin
from repro.control import vmc
from repro.control.controllers import Leg
from repro.control.gait import PAIRS, GaitScheduler
from repro.model.robot import nominal_joint_angles, total_mass
from repro.sim.episode import initial_state, make_physics


def _feet(rng, legs):
    leg = Leg.from_config(RunConfig())
    x = rng.uniform(-0.1, 0.1, 4)
    z = -rng.uniform(0.5, 0.65, 4)
    p = np.array(leg.hips) + np.stack([x, np.zeros(4), z], axis=1)
    return [tuple(row) for row in p[list(legs)]]


def test_det_q_closed_form_and_trot_regular():
    rng = np.random.default_rng(0)
    for _ in range(200):
        pu, pv = _feet(rng, PAIRS["trot"][rng.integers(2)])
        q = vmc.q_matrix(pu, pv)
        assert np.linalg.det(q) == pytest.approx(vmc.det_q_closed_form(pu, pv), rel=1e-9, abs=1e-12)
        assert abs(vmc.det_q_closed_form(pu, pv)) > 0.3


def test_pace_q_singular_and_least_squares_used():
    rng = np.random.default_rng(1)
    for pair in PAIRS["pace"]:
        pu, pv = _feet(rng, pair)
        assert vmc.det_q_closed_form(pu, pv) == 0.0
        assert np.linalg.matrix_rank(vmc.q_matrix(pu, pv)) < 6
        rhs = np.array([10.0, 0.0, 900.0, 0.0, 5.0, 1.0])
        f, lstsq = vmc.foot_forces(rhs, [pu, pv])
        f = np.array(f)
        assert lstsq and np.all(np.isfinite(f))
        # it is the least-squares solution: the residual is orthogonal to Q's range (normal equations),
        # and of minimum norm (no component in Q's null space)
        q = vmc.q_matrix(pu, pv)
        x = f.reshape(6)
        np.testing.assert_allclose(q.T @ (q @ x - rhs), 0.0, atol=1e-8)
        _, sv, vt = np.linalg.svd(q)
        null = vt[sv < 1e-9 * sv[0]]
        np.testing.assert_allclose(null @ x, 0.0, atol=1e-9)


def test_trot_solution_realises_the_wrench():
    rng = np.random.default_rng(2)
    pu, pv = _feet(rng, (0, 3))
    rhs = vmc.wrench_vector((20.0, 50.0, 3.0, -4.0, 2.0), *vmc.gravity_term(91.0, 0.05))
    f, lstsq = vmc.foot_forces(rhs, [pu, pv])
    f = np.array(f)
    assert not lstsq
    assert f[:, 0].sum() == pytest.approx(rhs[0])
    assert f[:, 2].sum() == pytest.approx(rhs[2])
    assert f[0, 1] == pytest.approx(f[1, 1])  # the sixth constraint f_yu = f_yv
    torque = np.cross(pu, f[0]) + np.cross(pv, f[1])
    np.testing.assert_allclose(torque, rhs[3:], atol=1e-9)


def test_closed_form_pair_solve_equals_q_inverse():
    rng = np.random.default_rng(5)
    for _ in range(300):
        pu, pv = _feet(rng, PAIRS["trot"][rng.integers(2)])
        rhs = tuple(rng.standard_normal(6) * 300)
        fu, fv = vmc.solve_pair(rhs, pu, pv)
        np.testing.assert_allclose(np.r_[fu, fv], np.linalg.solve(vmc.q_matrix(pu, pv), rhs), atol=1e-9)


def test_gravity_term_boundaries():
    gx, gz = vmc.gravity_term(91.0, 0.0)
    assert gx == 0.0 and gz == pytest.approx(-91.0 * 9.81)
    gx, _ = vmc.gravity_term(91.0, 0.1)
    assert gx > 0  # nose down: gravity has a forward body-frame component


def test_torques_satisfy_virtual_work():
    rng = np.random.default_rng(3)
    for _ in range(20):
        jac = kin.jacobian(rng.uniform(-0.6, 0.6), rng.uniform(-2, -0.3), 0.35, 0.35)
        fx, fz = rng.standard_normal(2) * 100
        tau = vmc.stance_torques(jac, fx, fz)
        dq = rng.standard_normal(2) * 1e-3
        dp = (jac[0] * dq[0] + jac[1] * dq[1], jac[2] * dq[0] + jac[3] * dq[1])
        # the leg does work -f.dp on the ground: tau . dq = -f . dp
        assert tau[0] * dq[0] + tau[1] * dq[1] == pytest.approx(-(fx * dp[0] + fz * dp[1]), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("legs", [(0, 1, 2, 3), (0, 3), (1, 2)])
def test_vmc_torques_hold_the_robot_in_static_stance(legs):
    """Apply the VMC torques of a level, motionless robot with `legs` on the ground, through MuJoCo's own
    inverse dynamics: the contact forces they require must hold the weight (sum f_z = M g)."""
    cfg = RunConfig()
    ph, terrain = make_physics(cfg)
    m, d = ph.model.ptr, ph.data.ptr
    initial_state(ph, cfg.model_copy(update={"init": cfg.init.model_copy(update={"perturbation_deg": 0.0})}),
                  terrain, np.random.default_rng(0))
    leg = Leg.from_config(cfg)
    q = nominal_joint_angles(cfg.robot)
    feet = []
    for i in legs:
        x, z = kin.forward(q[i, 0], q[i, 1], 0.35, 0.35)
        hx, hy, hz = leg.hips[i]
        feet.append((hx + x, hy, hz + z))
    mass = total_mass(cfg.robot)
    rhs = vmc.wrench_vector((0.0,) * 5, *vmc.gravity_term(mass, 0.0))
    f, _ = vmc.foot_forces(rhs, feet)
    f = np.array(f)
    assert f[:, 2].sum() == pytest.approx(mass * 9.81, rel=1e-9)
    # Static equilibrium of each stance leg (legs massless, as in eq. 22's model): joint torque
    # balances the ground force, J^T f + tau = 0, checked against MuJoCo's Jacobian of the foot site.
    jacp = np.zeros((3, m.nv))
    for i, leg_i in enumerate(legs):
        tau = vmc.stance_torques(kin.jacobian(q[leg_i, 0], q[leg_i, 1], 0.35, 0.35), f[i, 0], f[i, 2])
        mujoco.mj_jacSite(m, d, jacp, None, ph.ids.foot_sites[leg_i])
        jl = jacp[:, ph.ids.dof[2 * leg_i : 2 * leg_i + 2]]
        f_world = np.array([f[i, 0], 0.0, f[i, 2]])
        np.testing.assert_allclose(jl.T @ f_world + np.array(tau), 0.0, atol=1e-6)


def test_gait_pairs_alternate():
    g = GaitScheduler(GaitConfig())
    s0, s1 = g(0.1), g(0.6)
    assert list(s0.swing) == [True, False, False, True]  # LF + RH
    assert list(s1.swing) == [False, True, True, False]
    gp = GaitScheduler(GaitConfig(name="pace"))
    assert list(gp(0.1).swing) == [True, False, True, False]
    assert g(0.25).swing_time[0] == pytest.approx(0.25)
    assert g(0.75).stance_time[0] == pytest.approx(0.25)


@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (0, 3)])
def test_vmc_holds_the_robot_up_in_simulation(stance):
    """Eqs. 11-23 alone (no gait) keep the trunk at its height in MuJoCo: four feet down, or one trot
    pair down with the other two legs held by joint PD off the ground."""
    from repro.control.controllers import Command, FixedSwing, VirtualModelStance
    from repro.control.gait import GaitState
    from repro.sim.steppers import observe

    cfg = RunConfig.model_validate({"controller": {"target_speed": 0.0}, "init": {"perturbation_deg": 0.0}})
    ph, terrain = make_physics(cfg)
    initial_state(ph, cfg, terrain, np.random.default_rng(0))
    m, d = ph.model.ptr, ph.data.ptr
    leg = Leg.from_config(cfg)
    swing = tuple(i not in stance for i in range(4))
    gait = GaitState(swing, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4)
    vmc_stance, hold = VirtualModelStance(cfg, leg), FixedSwing(cfg, leg)
    qi, di = ph.ids.qpos.tolist(), ph.ids.dof.tolist()
    z0 = d.qpos[2]
    for k in range(200):  # 1 s at 200 Hz
        obs = observe(k * 0.005, d.qpos.tolist(), d.qvel.tolist(), qi, di)
        cmd = Command(gait=gait)
        hold(obs, gait, leg.stance_height(obs.q, swing), cmd)
        vmc_stance(obs, gait, leg.stance_height(obs.q, swing), cmd)
        d.ctrl[:] = cmd.tau
        mujoco.mj_step(m, d, cfg.physics.substeps)
    assert abs(d.qpos[2] - z0) < 0.05  # stands at (about) the commanded height
    final = observe(1.0, d.qpos.tolist(), d.qvel.tolist(), qi, di)
    assert abs(np.degrees(final.roll)) < 10 and abs(np.degrees(final.pitch)) < 10
    assert np.linalg.norm(d.qvel[0:3]) < 0.2  # and is not falling
