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


def _spec(spec: dict | None = None, engine: str = "bullet") -> dict:
    """A run on `engine` with the model both engines have (no armature: A-bullet), no start tilt."""
    spec = dict(spec or {})
    robot = {"armature": 0.0, **spec.pop("robot", {})}
    return {"physics": {"engine": engine}, "init": {"perturbation_deg": 0.0}, "robot": robot} | spec


def _reference(spec: dict | None = None):
    """The same run on MuJoCo: its physics, initial state set."""
    cfg = RunConfig.model_validate(_spec(spec, "mujoco"))
    physics, terrain = episode_physics(cfg)
    initial_state(physics, cfg, terrain, np.random.default_rng(0))
    return physics


def _world(spec: dict | None = None):
    cfg = RunConfig.model_validate(_spec(spec))
    physics, terrain = episode_physics(cfg)
    m, d = physics.model.ptr, physics.data.ptr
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
    """The MuJoCo engine's step is mujoco.mj_step, not a wrapper (tests/test_speed_identity.py compares 17
    whole runs through the seam with values stored before it existed, bit for bit)."""
    assert engines.MuJoCoEngine.step is mujoco.mj_step


@pytest.mark.parametrize("spec", [{}, {"robot": {"foot": {"shape": "box"}}}], ids=["cylinder", "box"])
def test_masses_inertias_and_frames_agree_with_mujoco(spec):
    _, physics, _, engine = _world(spec)
    m, c, lay = physics.model.ptr, engine.client, engine.layout
    info = [c.getDynamicsInfo(engine.robot, i) for i in range(-1, len(lay.link_bodies))]
    bodies = [lay.trunk, *lay.link_bodies]
    assert sum(i[0] for i in info) == pytest.approx(m.body_mass[bodies].sum(), abs=1e-9)
    for i, b in zip(info, bodies):
        assert i[0] == pytest.approx(m.body_mass[b], abs=1e-9)
        np.testing.assert_allclose(i[2], m.body_inertia[b], atol=1e-9)
        np.testing.assert_allclose(i[3], m.body_ipos[b], atol=1e-9)


def test_mass_matrix_and_kinematics_agree_with_mujoco_on_sampled_states():
    _, physics, _, engine = _world()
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
            frame = np.zeros(9)
            mujoco.mju_quat2Mat(frame, np.array([state[1][3], *state[1][:3]]))  # Bullet's xyzw
            np.testing.assert_allclose(frame, d.ximat[b], atol=1e-6)
            # MuJoCo's velocity of the body's centre of mass (mjOBJ_BODY): (angular, linear), world axes
            np.testing.assert_allclose(state[7], vel[:3], atol=1e-6)
            np.testing.assert_allclose(state[6], vel[3:], atol=1e-6)
        mujoco.mj_fullM(m, d, full)  # the joint block: Bullet puts its 6 base dofs first too
        bullet = np.array(c.calculateMassMatrix(engine.robot, d.qpos[7:].tolist()))
        np.testing.assert_allclose(bullet[6:, 6:], full[6:, 6:], atol=1e-6)
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        engine._read_state()  # and back: the same state (a quaternion's sign is kept)
        np.testing.assert_allclose(d.qpos, qpos, atol=1e-9)
        np.testing.assert_allclose(d.qvel, qvel, atol=1e-9)


def test_the_feet_are_the_geoms_shapes():
    """Implicit shapes, not meshes (Bullet meshes a URDF cylinder unless told not to)."""
    for shape, kind in (("cylinder", "GEOM_CYLINDER"), ("box", "GEOM_BOX"), ("sphere", "GEOM_SPHERE"),
                        ("capsule", "GEOM_CAPSULE")):  # fmt: skip
        _, physics, _, engine = _world({"robot": {"foot": {"shape": shape}}})
        c = engine.client
        for link in engine.layout.foot_links:
            assert c.getCollisionShapeData(engine.robot, link)[0][2] == getattr(c, kind), shape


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


def _hold(step, physics, seconds: float, push=None) -> None:
    """Joint PD on the balance pose (no controller): what a standing robot does."""
    m, d, ids = physics.model.ptr, physics.data.ptr, physics.ids
    q0 = nominal_joint_angles(RunConfig().robot).reshape(8)
    for _ in range(int(round(seconds / m.opt.timestep))):
        d.ctrl[:] = 2000.0 * (q0 - d.qpos[ids.qpos]) - 50.0 * d.qvel[ids.dof]
        if push is not None:
            d.xfrc_applied[ids.trunk_body, 0:3] = push
        step(m, d)


def _ground_forces(physics) -> np.ndarray:
    """(4, 3): the ground's force on each foot, from the contact sensors (the force the foot exerts, negated)."""
    sd, adr = physics.data.sensordata, physics.ids.contact_sensors
    return -np.array([sd[a + 1 : a + 4] for a in adr])


def test_free_fall_agrees_with_mujoco():
    """Dropped 0.2 m with no torques, tilted and turning: until the first touchdown both engines integrate
    gravity and the free rotation alike."""
    spec = {"init": {"perturbation_deg": 2.0, "height_offset": 0.2}}
    _, physics, _, engine = _world(spec)
    ref = _reference(spec)
    for p in (physics, ref):
        p.data.qvel[3:6] = [0.5, -0.3, 0.2]  # body-frame angular velocity
    engine.start()
    for _ in range(60):  # 0.15 s, the feet above the ground
        engine.step(physics.model.ptr, physics.data.ptr)
        mujoco.mj_step(ref.model.ptr, ref.data.ptr)
    np.testing.assert_allclose(physics.data.qpos, ref.data.qpos, atol=1e-4)  # semi-implicit vs implicitfast
    np.testing.assert_allclose(physics.data.qvel, ref.data.qvel, atol=1e-3)


def test_a_held_drop_settles_as_on_mujoco():
    """Dropped 5 cm onto the ground holding the balance pose: both settle standing, within 2.5 mm of each
    other, each foot carrying a quarter of the weight (the landing's peak forces differ: A-bullet)."""
    spec = {"init": {"perturbation_deg": 0.0, "height_offset": 0.05}}
    _, physics, _, engine = _world(spec)
    ref = _reference(spec)
    _hold(engine.step, physics, 1.5)
    _hold(mujoco.mj_step, ref, 1.5)
    assert abs(physics.data.qpos[2] - ref.data.qpos[2]) < 0.0025, (physics.data.qpos[2], ref.data.qpos[2])
    weight = physics.model.ptr.body_mass.sum() * -physics.model.ptr.opt.gravity[2]
    for p in (physics, ref):
        np.testing.assert_allclose(_ground_forces(p)[:, 2], weight / 4, rtol=0.03)


def test_standing_agrees_with_mujoco_and_friction_balances_a_push():
    _, physics, _, engine = _world()
    ref = _reference()
    _hold(engine.step, physics, 1.0)
    _hold(mujoco.mj_step, ref, 1.0)
    assert (physics.data.sensordata[physics.ids.contact_sensors] > 0).all()
    np.testing.assert_allclose(_ground_forces(physics)[:, 2], _ground_forces(ref)[:, 2], rtol=0.03)
    assert abs(physics.data.qpos[2] - ref.data.qpos[2]) < 0.0015, (physics.data.qpos[2], ref.data.qpos[2])
    # the foot rests on the ground: its site (the cylinder's axis) one radius above it
    radius = RunConfig().robot.foot.radius
    np.testing.assert_allclose(physics.data.site_xpos[physics.ids.foot_sites, 2], radius, atol=0.001)
    _hold(engine.step, physics, 1.0, push=[60.0, 0.0, 0.0])  # below the friction limit: the feet stick
    assert _ground_forces(physics)[:, 0].sum() == pytest.approx(-60.0, rel=0.05)


def test_the_proposed_controller_trots_20_s_on_bullet():
    cfg = RunConfig.model_validate({"physics": {"engine": "bullet"}, "robot": {"armature": 0.0}, "duration": 20.0})
    result = run_episode(cfg)
    assert result.status == "ok", result.reason
    assert result.engine["engine"] == "bullet"
    assert result.timeseries.trunk_x_m.iloc[-1] > 5.0  # it walks (about 7.5 m; MuJoCo 7.3 m)


def test_bullet_runs_are_deterministic():
    cfg = RunConfig.model_validate(_spec({"duration": 1.0, "stats_start": 0.25, "terrain": {"kind": "uneven"}}))
    a, b = run_episode(cfg), run_episode(cfg)
    assert a.timeseries.equals(b.timeseries) and a.contacts.equals(b.contacts)


def test_mujoco_settings_are_refused_on_bullet():
    with pytest.raises(ValueError, match="cone is a MuJoCo setting; engine 'bullet' does not use it"):
        RunConfig.model_validate({"physics": {"engine": "bullet", "cone": "elliptic"}, "robot": {"armature": 0.0}})
    with pytest.raises(ValueError, match="Bullet has no joint armature"):
        RunConfig.model_validate({"physics": {"engine": "bullet"}})
    with pytest.raises(ValueError, match="engine"):
        RunConfig.model_validate({"physics": {"engine": "ode"}})


def test_sensors_describe_the_state_the_step_started_from_as_on_mujoco():
    """After mj_step, MjData holds the new state and the sensors of the old one (contacts.parquet's t = j dt);
    the Bullet step keeps that: the foot-site sensor equals the kinematics of the state before the step."""
    for engine_name in ("bullet", "mujoco"):
        cfg = RunConfig.model_validate(_spec({"init": {"height_offset": 0.1}}, engine_name))
        physics, terrain = episode_physics(cfg)
        m, d = physics.model.ptr, physics.data.ptr
        initial_state(physics, cfg, terrain, np.random.default_rng(0))
        engine = engines.make_engine(engine_name, m, d, terrain, physics.ids.contact_sensors)
        engine.start()
        for _ in range(5):
            engine.step(m, d)
        before = mujoco.MjData(m)
        before.qpos[:], before.qvel[:] = d.qpos, d.qvel
        mujoco.mj_kinematics(m, before)
        engine.step(m, d)
        adr = physics.ids.foot_pos_sensors
        got = np.array([d.sensordata[a : a + 3] for a in adr])
        np.testing.assert_allclose(got, before.site_xpos[physics.ids.foot_sites], atol=1e-12, err_msg=engine_name)
        assert not np.allclose(d.qpos, before.qpos)  # and the state moved on
        engine.close()


def test_a_run_that_raises_leaves_no_bullet_world(monkeypatch):
    import pybullet

    import repro.sim.episode as episode

    connected = lambda: sum(pybullet.isConnected(physicsClientId=i) for i in range(64))  # noqa: E731
    before = connected()
    monkeypatch.setattr(episode, "make_step", lambda *a, **k: _Broken())
    for _ in range(3):
        with pytest.raises(RuntimeError, match="a controller bug"):
            run_episode(RunConfig.model_validate(_spec({"duration": 1.0, "stats_start": 0.25})))
    assert connected() == before


class _Broken:
    backend, reason = "python", ""

    def __call__(self, k: int) -> int:
        raise RuntimeError("a controller bug")

    def diverged(self) -> bool:
        return False
