"""Leg kinematics (eqs. 6-10) against MuJoCo's own kinematics and Jacobians on sampled states."""

import mujoco
import numpy as np
import pytest

from repro.config.schema import RunConfig
from repro.model import kinematics as kin
from repro.control.gait import EPS
from repro.model.robot import hip_offsets
from repro.sim.episode import make_physics

L1 = L2 = 0.35


def _sample_reachable(rng, n):
    # Points inside the annulus the leg reaches, below the hip.
    r = rng.uniform(0.25, 0.68, n)
    a = rng.uniform(-0.9, 0.9, n)
    return r * np.sin(a), -r * np.cos(a)


@pytest.mark.parametrize("leg_eps", [1.0, -1.0])
def test_ik_then_fk_is_identity(leg_eps):
    rng = np.random.default_rng(1)
    x, z = _sample_reachable(rng, 2000)
    q1, q2 = kin.inverse_array(x, z, L1, L2, leg_eps, leg_eps * np.radians(30))
    fx, fz = kin.forward_array(q1, q2, L1, L2)
    assert np.max(np.hypot(fx - x, fz - z)) < 1e-12
    # knees point to the body centre: front knees bend with q2 < 0, hind with q2 > 0
    assert np.all(leg_eps * q2 < 0)


def test_paper_angles_are_zero_near_balance_pose():
    eps = np.array(EPS)
    th = eps * np.radians(30)
    t1, t2 = kin.paper_ik_array(np.zeros(4), -0.6 * np.ones(4), L1, L2, eps, th)
    # theta_h = 30 deg makes theta_2 ~ 0 at the nominal 0.6 m stance (Sec. 3.4)
    assert np.all(np.abs(np.degrees(t2)) < 3)
    q1, q2 = kin.paper_to_joint(t1, t2, eps, th)
    back = kin.joint_to_paper(q1, q2, eps, th)
    np.testing.assert_allclose(back, (t1, t2), atol=1e-12)


@pytest.fixture(scope="module")
def physics():
    cfg = RunConfig()
    ph, _ = make_physics(cfg)
    return ph, cfg


def _random_state(ph, rng):
    d = ph.data
    d.qpos[0:3] = rng.uniform(-1, 1, 3) + [0, 0, 1]
    quat = rng.standard_normal(4)
    d.qpos[3:7] = quat / np.linalg.norm(quat)
    q = np.empty((4, 2))
    q[:, 0] = rng.uniform(-0.8, 0.8, 4)
    q[:, 1] = -np.array(EPS) * rng.uniform(0.3, 2.2, 4)
    ph.set_joint_angles(q)
    mujoco.mj_kinematics(ph.model.ptr, d.ptr)
    mujoco.mj_comPos(ph.model.ptr, d.ptr)
    return q


def test_ik_agrees_with_mujoco_foot_sites(physics):
    ph, cfg = physics
    rng = np.random.default_rng(2)
    hips = hip_offsets(cfg.robot)
    for _ in range(200):
        q = _random_state(ph, rng)
        rot = ph.data.xmat[ph.ids.trunk_body].reshape(3, 3)
        site = (ph.foot_positions() - ph.data.qpos[0:3]) @ rot - hips  # trunk frame, from each hip
        assert np.max(np.abs(site[:, 1])) < 1e-9  # planar legs
        x, z = kin.forward_array(q[:, 0], q[:, 1], L1, L2)
        np.testing.assert_allclose(site[:, 0], x, atol=1e-9)
        np.testing.assert_allclose(site[:, 2], z, atol=1e-9)
        # and IK of the MuJoCo site recovers the joint angles
        eps = np.array(EPS)
        q1, q2 = kin.inverse_array(site[:, 0], site[:, 2], L1, L2, eps, eps * np.radians(30))
        x2, z2 = kin.forward_array(q1, q2, L1, L2)
        assert np.max(np.hypot(x2 - site[:, 0], z2 - site[:, 2])) < 1e-6


def test_jacobian_agrees_with_mj_jacsite(physics):
    ph, cfg = physics
    m, d = ph.model.ptr, ph.data.ptr
    rng = np.random.default_rng(3)
    jacp = np.zeros((3, m.nv))
    for _ in range(100):
        q = _random_state(ph, rng)
        rot = d.xmat[ph.ids.trunk_body].reshape(3, 3)
        jac = np.stack(kin.jacobian_array(q[:, 0], q[:, 1], L1, L2), axis=-1).reshape(4, 2, 2)
        for leg in range(4):
            mujoco.mj_jacSite(m, d, jacp, None, ph.ids.foot_sites[leg])
            j_body = rot.T @ jacp[:, ph.ids.dof[2 * leg : 2 * leg + 2]]  # world -> trunk axes
            np.testing.assert_allclose(j_body[[0, 2]], jac[leg], atol=1e-6)
            np.testing.assert_allclose(j_body[1], 0.0, atol=1e-9)


def test_damped_inverse_velocity_is_exact_away_from_singularity():
    rng = np.random.default_rng(4)
    for _ in range(50):
        q1, q2 = rng.uniform(-1, 1), rng.uniform(0.5, 2.0)
        a, b, c, d = kin.jacobian(q1, q2, L1, L2)
        dq = rng.standard_normal(2)
        dx, dz = a * dq[0] + b * dq[1], c * dq[0] + d * dq[1]
        np.testing.assert_allclose(kin.damped_inverse_velocity((a, b, c, d), dx, dz, damping=1e-9), dq, atol=1e-6)
    # bounded at the straight-leg singularity
    assert np.all(np.isfinite(kin.damped_inverse_velocity(kin.jacobian(0.0, 0.0, L1, L2), 0.0, 1.0)))


def test_foot_frame_transform_round_trip_and_pitch_sign():
    x, z = kin.body_from_foot_frame(0.0, 0.0, np.radians(10), 0.6)
    # nose down (pitch > 0): a foot straight below the hip in the world lies ahead along the body x axis
    assert x > 0
    xf, zf = kin.foot_frame_from_body(x, z, np.radians(10), 0.6)
    np.testing.assert_allclose([xf, zf], [0.0, 0.0], atol=1e-12)
