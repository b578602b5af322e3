"""The engine seam and PyBullet as the second engine (repro.sim.engines, repro.sim.bullet).

References are MuJoCo's own: its model arrays, its mass matrix (mj_fullM), its kinematics (xipos, site
positions) and its height-field ray cast (TerrainSurface.heights_at equals mj_ray, tests/test_terrain.py);
and physics with a known answer: free fall, a standing robot carrying its weight, a push balanced by friction.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")  # CI installs the extra ('.[test,ray,bullet]'): there this always runs

import mujoco  # noqa: E402

from repro.config.schema import RunConfig  # noqa: E402
from repro.model.robot import nominal_joint_angles  # noqa: E402
from repro.sim import engines  # noqa: E402
from repro.sim.bullet import BulletEngine  # noqa: E402
from repro.sim.episode import episode_physics, initial_state, run_episode  # noqa: E402


def _world(spec: dict | None = None, armature: bool = True):
    cfg = RunConfig.model_validate({"physics": {"engine": "bullet"}, "init": {"perturbation_deg": 0.0}} | (spec or {}))
    physics, terrain = episode_physics(cfg)
    m, d = physics.model.ptr, physics.data.ptr
    if not armature:
        m.dof_armature[:] = 0.0
    initial_state(physics, cfg, terrain, np.random.default_rng(0))
    engine = BulletEngine(m, d, terrain, physics.ids.contact_sensors)
    engine.start()
    return cfg, physics, terrain, engine


def _random_state(d, rng) -> None:
    d.qpos[0:3] = rng.normal(size=3)
    q = rng.normal(size=4)
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qpos[7:] = rng.uniform(-1.5, 1.5, 8)
    d.qvel[:] = rng.normal(size=d.qvel.size)


def test_mujoco_engine_steps_with_mj_step_itself():
    """Runs through the seam are today's runs: the MuJoCo engine's step is mujoco.mj_step, not a wrapper."""
    assert engines.MuJoCoEngine.step is mujoco.mj_step


@pytest.mark.parametrize("spec", [{}, {"robot": {"foot": {"shape": "box"}}}], ids=["cylinder", "box"])
def test_masses_inertias_and_frames_agree_with_mujoco(spec):
    _, physics, _, engine = _world(spec, armature=False)
    m, c, lay = physics.model.ptr, engine.client, engine.layout
    info = [c.getDynamicsInfo(engine.robot, i) for i in range(-1, len(lay.link_bodies))]
    bodies = [lay.trunk, *lay.link_bodies]
    assert sum(i[0] for i in info) == pytest.approx(m.body_mass[bodies].sum(), abs=1e-9)
    for i, b in zip(info, bodies):
        assert i[0] == pytest.approx(m.body_mass[b], abs=1e-9)
        np.testing.assert_allclose(i[2], m.body_inertia[b], atol=1e-9)
        np.testing.assert_allclose(i[3], m.body_ipos[b], atol=1e-9)


def test_mass_matrix_and_kinematics_agree_with_mujoco_on_sampled_states():
    _, physics, _, engine = _world(armature=False)
    m, d, c = physics.model.ptr, physics.data.ptr, engine.client
    rng = np.random.default_rng(7)
    full = np.zeros((m.nv, m.nv))
    for _ in range(5):
        _random_state(d, rng)
        mujoco.mj_forward(m, d)
        engine.start()
        for i, b in enumerate(engine.layout.link_bodies):  # every link's centre of mass and velocity
            state = c.getLinkState(engine.robot, i, computeLinkVelocity=1)
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            np.testing.assert_allclose(state[0], d.xipos[b], atol=1e-6)
            np.testing.assert_allclose(state[7], vel[:3], atol=1e-6)
        mujoco.mj_fullM(m, d, full)  # the joint block: Bullet puts its 6 base dofs first too
        bullet = np.array(c.calculateMassMatrix(engine.robot, d.qpos[7:].tolist()))
        np.testing.assert_allclose(bullet[6:, 6:], full[6:, 6:], atol=1e-6)
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        engine._read_state()  # and back: the same state (a quaternion's sign is kept)
        np.testing.assert_allclose(d.qpos, qpos, atol=1e-9)
        np.testing.assert_allclose(d.qvel, qvel, atol=1e-9)


def test_armature_as_a_rotor_in_the_link():
    """The knee's own diagonal exact; the knee's rotor rides on the thigh, so it adds its inertia to the hip's
    diagonal and to the hip-knee coupling, as a real knee motor would (A-bullet); nothing else changes."""
    _, physics, _, engine = _world()
    m, d = physics.model.ptr, physics.data.ptr
    a = m.dof_armature[6:]
    assert a.min() > 0
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    bullet = np.array(engine.client.calculateMassMatrix(engine.robot, d.qpos[7:].tolist()))
    expected = full[6:, 6:].copy()
    for hip, knee in ((0, 1), (2, 3), (4, 5), (6, 7)):
        expected[hip, hip] += a[knee]
        expected[hip, knee] += a[knee]
        expected[knee, hip] += a[knee]
    np.testing.assert_allclose(bullet[6:, 6:], expected, atol=1e-6)


def test_the_ground_is_the_same_height_field():
    _, _, terrain, engine = _world({"terrain": {"kind": "uneven"}, "seed": 4})
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.49, 0.49, 400) * terrain.size_x
    y = rng.uniform(-0.49, 0.49, 400) * terrain.size_y
    hits = engine.client.rayTestBatch([[a, b, 5.0] for a, b in zip(x, y)], [[a, b, -5.0] for a, b in zip(x, y)])
    ground = np.array([h[0] in engine.ground for h in hits])  # not the robot standing at the origin
    assert ground.sum() >= 390
    bullet = np.array([h[3][2] for h in hits])
    # MuJoCo stores the field as float32 normalised to its range: ~1e-8 m
    np.testing.assert_allclose(bullet[ground], terrain.heights_at(x, y)[ground], atol=1e-6)
    assert np.ptp(terrain.heights) > 0.02  # a real relief, not a flat field


def _hold(engine, physics, seconds: float, push=None):
    """Joint PD on the balance pose (no controller): what a standing robot does."""
    m, d, ids = physics.model.ptr, physics.data.ptr, physics.ids
    q0 = nominal_joint_angles(RunConfig().robot).reshape(8)
    for _ in range(int(round(seconds / m.opt.timestep))):
        d.ctrl[:] = 2000.0 * (q0 - d.qpos[ids.qpos]) - 50.0 * d.qvel[ids.dof]
        if push is not None:
            d.xfrc_applied[ids.trunk_body, 0:3] = push
        engine.step(m, d)


def test_free_fall_agrees_with_mujoco():
    """Dropped 0.2 m with no torques: until the first touchdown both engines integrate gravity alike."""
    spec = {"init": {"perturbation_deg": 0.0, "height_offset": 0.2}}
    _, physics, _, engine = _world(spec)
    cfg = RunConfig.model_validate(spec)
    ref, terrain = episode_physics(cfg)
    initial_state(ref, cfg, terrain, np.random.default_rng(0))
    for _ in range(60):  # 0.15 s, the feet 0.11 m above the ground
        engine.step(physics.model.ptr, physics.data.ptr)
        mujoco.mj_step(ref.model.ptr, ref.data.ptr)
    np.testing.assert_allclose(physics.data.qpos, ref.data.qpos, atol=1e-6)
    np.testing.assert_allclose(physics.data.qvel, ref.data.qvel, atol=1e-6)


def test_standing_carries_the_weight_and_friction_balances_a_push():
    _, physics, _, engine = _world()
    m, d, adr = physics.model.ptr, physics.data.ptr, physics.ids.contact_sensors
    weight = m.body_mass.sum() * -m.opt.gravity[2]
    _hold(engine, physics, 1.0)
    ground_force = -np.array([d.sensordata[a + 1 : a + 4] for a in adr])  # the ground's force on each foot
    assert (d.sensordata[adr] > 0).all()
    assert ground_force[:, 2].sum() == pytest.approx(weight, rel=0.01)
    np.testing.assert_allclose(ground_force[:, 2], weight / 4, rtol=0.05)
    assert abs(d.qpos[2] - 0.6266) < 0.005  # MuJoCo stands at 0.6266 m (its soft contact sinks ~2 mm more)
    _hold(engine, physics, 1.0, push=[60.0, 0.0, 0.0])  # below the friction limit: the feet stick
    ground_force = -np.array([d.sensordata[a + 1 : a + 4] for a in adr])
    assert ground_force[:, 0].sum() == pytest.approx(-60.0, rel=0.05)


def test_the_proposed_controller_trots_20_s_on_bullet():
    cfg = RunConfig.model_validate({"physics": {"engine": "bullet"}, "duration": 20.0})
    result = run_episode(cfg)
    assert result.status == "ok", result.reason
    assert result.engine["engine"] == "bullet"
    assert result.timeseries.trunk_x_m.iloc[-1] > 5.0  # it walks (about 7.5 m; MuJoCo 7.3 m)


def test_bullet_runs_are_deterministic():
    cfg = RunConfig.model_validate({"physics": {"engine": "bullet"}, "duration": 1.0, "stats_start": 0.25,
                                    "terrain": {"kind": "uneven"}})  # fmt: skip
    a, b = run_episode(cfg), run_episode(cfg)
    assert a.timeseries.equals(b.timeseries) and a.contacts.equals(b.contacts)


def test_mujoco_settings_are_refused_on_bullet():
    with pytest.raises(ValueError, match="cone is a MuJoCo setting; engine 'bullet' does not use it"):
        RunConfig.model_validate({"physics": {"engine": "bullet", "cone": "elliptic"}})
    with pytest.raises(ValueError, match="engine"):
        RunConfig.model_validate({"physics": {"engine": "ode"}})


def test_a_missing_pybullet_is_one_line(monkeypatch):
    monkeypatch.setattr(engines.importlib.util, "find_spec", lambda name: None)
    physics, terrain = episode_physics(RunConfig())
    with pytest.raises(engines.EngineUnavailable, match=r"pip install -e '\.\[bullet\]'"):
        engines.make_engine("bullet", physics.model.ptr, physics.data.ptr, terrain, physics.ids.contact_sensors)
