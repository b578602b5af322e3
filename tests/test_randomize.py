"""Randomized conditions: common random numbers across controllers, recorded draws, and each drawn
condition checked in MuJoCo against an independent reference (masses, friction, pushes: MuJoCo's own
model and momentum; latency and the physics-rate rows: a plain reference loop)."""

import mujoco
import numpy as np
import pytest

from repro.config.experiment import expand, load_experiment
from repro.config.randomize import NOMINAL, with_drawn_conditions
from repro.config.schema import Conditions, RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.robot import JOINT_NAMES, total_mass
from repro.control.controllers import make_controller
from repro.sim.contacts import contact_table
from repro.sim.episode import initial_state, make_physics, run_episode
from repro.sim.steppers import make_step
from repro.sim.timeseries import StepLog


def _drawn(**over) -> RunConfig:
    return with_drawn_conditions(RunConfig.model_validate({"randomize": "nominal", **over}))


def test_every_controller_sees_the_same_conditions_for_a_seed():
    runs = expand(load_experiment("controller-comparison"))
    by_seed: dict[tuple, set] = {}
    for r in runs:
        key = (r.config.seed, r.config.terrain.kind)
        by_seed.setdefault(key, set()).add(r.config.conditions.model_dump_json())
    assert all(len(v) == 1 for v in by_seed.values())  # paired: one set of conditions per seed
    per_seed = {r.config.seed: r.config.conditions for r in runs}
    assert len({c.model_dump_json() for c in per_seed.values()}) == len(per_seed)  # seeds differ
    frictions = np.array([c.friction_scale for c in per_seed.values()])
    assert 0.8 <= frictions.min() and frictions.max() <= 1.2 and frictions.std() > 0.05


def test_draws_are_recorded_deterministic_and_independent_per_entry():
    a, b = _drawn(seed=3), _drawn(seed=3)
    assert a.conditions == b.conditions and a.conditions != Conditions()
    assert RunConfig.model_validate(a.model_dump(mode="json")) == a  # config.yaml round trip keeps the draws
    # changing one entry's distribution leaves the other entries' draws as they were
    other = with_drawn_conditions(RunConfig.model_validate(
        {"seed": 3, "randomize": NOMINAL | {"friction_scale": {"low": 0.5, "high": 0.6}}}))
    assert other.conditions.friction_scale != a.conditions.friction_scale
    assert other.conditions.trunk_mass_scale == a.conditions.trunk_mass_scale
    assert other.conditions.link_mass_scale == a.conditions.link_mass_scale
    none = with_drawn_conditions(RunConfig.model_validate({"randomize": "none"}))
    assert none.randomize is None and none.conditions == Conditions()


def test_drawn_masses_and_friction_are_in_the_compiled_model():
    cfg = _drawn(seed=5)
    c = cfg.conditions
    nominal, _ = make_physics(RunConfig())
    physics, _ = make_physics(cfg)
    m0, m = nominal.model.ptr, physics.model.ptr
    trunk = physics.ids.trunk_body
    assert m.body_mass[trunk] == pytest.approx(cfg.robot.trunk_mass * c.trunk_mass_scale)
    np.testing.assert_allclose(m.body_ipos[trunk, :2] - m0.body_ipos[trunk, :2], c.com_offset_m, atol=1e-12)
    links = total_mass(cfg.robot) - cfg.robot.trunk_mass
    assert m.body_subtreemass[trunk] == pytest.approx(
        cfg.robot.trunk_mass * c.trunk_mass_scale
        + sum(s * mass for s, mass in zip(c.link_mass_scale, [cfg.robot.thigh_mass, cfg.robot.shin_mass] * 4)))
    assert m0.body_subtreemass[trunk] == pytest.approx(cfg.robot.trunk_mass + links)
    np.testing.assert_allclose(m.actuator_gear[:, 0], c.motor_strength_scale)
    foot = physics.ids.foot_geoms[0]
    assert m.geom_friction[foot, 0] == pytest.approx(cfg.physics.friction * c.friction_scale)


def test_a_push_changes_the_robots_momentum_by_its_impulse():
    cfg = with_drawn_conditions(RunConfig.model_validate({
        "duration": 3.0, "controller": {"name": "proposed"},
        "randomize": {"push": {"impulse_ns": {"low": 30.0, "high": 30.0}, "direction": "lateral",
                               "time_s": {"low": 2.0, "high": 2.0}}}}))
    (push,) = cfg.conditions.pushes
    assert abs(push.impulse_y_ns) == pytest.approx(30.0) and abs(push.impulse_x_ns) < 1e-9
    result = run_episode(cfg)
    assert result.status == "ok"
    # Momentum theorem on the whole robot, MuJoCo's own subtree momentum as the reference:
    # p(t1) - p(t0) = push impulse + the ground's forces (timeseries, per control step) over [t0, t1).
    physics, _ = make_physics(cfg)
    m, d = physics.model.ptr, mujoco.MjData(physics.model.ptr)
    ts = result.timeseries
    dt = cfg.physics.substeps * cfg.physics.timestep

    def momentum_y(k: int) -> float:
        row = ts.iloc[k]
        d.qpos[0:3] = [row.trunk_x_m, row.trunk_y_m, row.trunk_z_m]
        d.qpos[3:7] = [row.trunk_qw, row.trunk_qx, row.trunk_qy, row.trunk_qz]
        d.qvel[0:3] = [row.vel_world_x_mps, row.vel_world_y_mps, row.vel_world_z_mps]
        d.qvel[3:6] = [row.angvel_body_x_radps, row.angvel_body_y_radps, row.angvel_body_z_radps]
        for j, name in enumerate(JOINT_NAMES):
            d.qpos[physics.ids.qpos[j]], d.qvel[physics.ids.dof[j]] = row[f"q_{name}_rad"], row[f"dq_{name}_radps"]
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        root = physics.ids.trunk_body
        return float(m.body_subtreemass[root] * d.subtree_linvel[root, 1])

    k0, k1 = int(round(push.time_s / dt)), int(round((push.time_s + push.duration_s) / dt))
    ground = ts[[f"force_{leg}_y_n" for leg in LEG_NAMES]].to_numpy()[k0 + 1 : k1 + 1].sum() * dt
    dp = momentum_y(k1) - momentum_y(k0)
    assert dp == pytest.approx(push.impulse_y_ns + ground, abs=0.1 * abs(push.impulse_y_ns))
    assert abs(dp) > 0.3 * abs(push.impulse_y_ns)  # the push moved the robot, not only the ground


@pytest.mark.parametrize("latency_steps", [0, 1, 2])
def test_physics_rate_rows_and_latency_match_a_plain_reference_loop(latency_steps):
    """The episode loop (sensors copied between substeps, the command delayed by whole physics steps)
    against a plain loop: mj_step one step at a time, sensordata saved after every step, the command
    taken from a queue. Both on the Python step; contacts.parquet must be identical."""
    lat = latency_steps * 0.0025
    cfg = RunConfig.model_validate({"duration": 1.5, "conditions": {"latency_s": lat}})
    result = run_episode(cfg, backend="python")
    physics, terrain = make_physics(cfg)
    rng = np.random.default_rng(cfg.seed)
    initial_state(physics, cfg, terrain, rng)
    m, d = physics.model.ptr, physics.data.ptr
    substeps = cfg.physics.substeps
    n = int(round(cfg.duration / (substeps * cfg.physics.timestep)))
    log = StepLog(n, m.nq, m.nv, m.nsensordata)
    step = make_step(cfg, physics, terrain, make_controller(cfg), rng, log, "python")
    rows, previous = [], np.zeros(m.nu)
    for k in range(n):
        if step(k):
            break
        command = d.ctrl.copy()
        for s in range(substeps):
            d.ctrl[:] = previous if s < latency_steps else command
            mujoco.mj_step(m, d)
            rows.append(d.sensordata.copy())
        previous = command
    reference = contact_table(np.array(rows), physics.ids, terrain, cfg.physics.timestep)
    assert len(reference) == len(result.contacts)
    for col in reference.columns:
        np.testing.assert_array_equal(result.contacts[col].to_numpy(), reference[col].to_numpy(), err_msg=col)
    with pytest.raises(ValueError, match="longer than a control period"):
        RunConfig.model_validate({"conditions": {"latency_s": 0.006}})


def test_flat_ground_is_a_heightfield_and_the_plane_is_an_ablation():
    flat, _ = make_physics(RunConfig.model_validate({"terrain": "flat"}))
    plane, _ = make_physics(RunConfig.model_validate({"terrain": "plane"}))
    kinds = lambda p: {mujoco.mjtGeom(t).name for t in p.model.ptr.geom_type}  # noqa: E731
    assert "mjGEOM_HFIELD" in kinds(flat) and "mjGEOM_HFIELD" not in kinds(plane)
    assert float(np.ptp(flat.model.ptr.hfield_data)) == 0.0


def test_feet_on_flat_ground_touch_the_heightfield_only():
    """The fallback plane lies below the field: a stance foot never touches both (doubled contacts)."""
    cfg = RunConfig.model_validate({"terrain": "flat"})
    physics, terrain = make_physics(cfg)
    initial_state(physics, cfg, terrain, np.random.default_rng(0))
    m, d = physics.model.ptr, physics.data.ptr
    ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    field = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
    rng = np.random.default_rng(0)
    step = make_step(cfg, physics, terrain, make_controller(cfg), rng, StepLog(400, m.nq, m.nv, m.nsensordata))
    seen = set()
    for k in range(400):  # 2 s of the proposed controller trotting
        assert not step(k)
        for _ in range(cfg.physics.substeps):
            mujoco.mj_step(m, d)
            seen |= {int(g) for g in d.contact.geom.ravel()[: 2 * d.ncon]}
    assert field in seen and ground not in seen


def test_kept_draws_are_the_generators_own():
    """randomize._drawn keeps a (distribution, seed, entry)'s values: the same as drawing them afresh, and a
    distribution that differs only in a zero's sign is another key (-0.0 == 0.0 in Python)."""
    from repro.config.randomize import _drawn, _rng, draw
    from repro.config.schema import Dist

    for spec in NOMINAL.values():
        d = Dist.model_validate(spec)
        for seed in (0, 7, 2**31 - 1):
            for n in (None, 3):
                assert _drawn(d, seed, "friction_scale", n) == draw(d, _rng(seed, "friction_scale"), n)
                assert _drawn(d, seed, "friction_scale", n) == _drawn(d, seed, "friction_scale", n)
    from repro.config.randomize import _drawn_once

    _drawn_once.cache_clear()
    for low in (0.0, -0.0, 0.0):
        d = Dist(dist="normal", mean=low, std=0.0, low=low, high=1.0)
        assert repr(_drawn(d, 11, "latency_s", 4)) == repr(draw(d, _rng(11, "latency_s"), 4))
    assert _drawn_once.cache_info().currsize == 2


def _validated_with_draws(cfg: RunConfig) -> RunConfig:
    """The reference of with_drawn_conditions: the config with its draws, validated again in full."""
    from repro.config.randomize import draw_conditions

    if cfg.randomize is None:
        return cfg
    return RunConfig.model_validate(cfg.model_dump(mode="json") | draw_conditions(cfg.randomize, cfg))


def test_drawn_configs_are_the_fully_validated_ones_on_every_experiment(monkeypatch):
    """The copy with validated drawn fields (no second validation of the rest) against validating the
    changed config, on every run of the shipped experiments (pushes, latency, engines, terrains,
    gains), and on sensor noise draws."""
    import repro.config.experiment as experiment
    from repro.config.files import EXPERIMENTS_DIR
    from repro.store.runstore import run_id

    compared = []

    def both(cfg: RunConfig) -> RunConfig:
        fast = with_drawn_conditions(cfg)
        if len(compared) % 3 and not (cfg.randomize and cfg.randomize.push):  # every third run, and every push
            compared.append(False)
            return fast
        full = _validated_with_draws(cfg)
        assert repr(fast) == repr(full) and fast.model_dump(mode="json") == full.model_dump(mode="json")
        assert run_id(fast) == run_id(full)
        compared.append(True)
        return fast

    monkeypatch.setattr(experiment, "with_drawn_conditions", both)
    for path in sorted(EXPERIMENTS_DIR.glob("*.yaml")):
        experiment._EXPANDED.clear()
        expand(load_experiment(str(path)))
    noise = {"imu_angle_deg": {"low": 0.0, "high": 0.5}, "gyro_rad_s": {"dist": "normal", "mean": 0.1, "std": 0.05,
                                                                        "low": 0.0, "high": 0.3}}  # fmt: skip
    both(RunConfig.model_validate({"randomize": {**NOMINAL, **noise}, "seed": 7}))
    assert sum(compared) > 500


def test_a_draw_the_run_refuses_is_reported_as_validation_reports_it():
    """A push drawn to end after the run: the same ValidationError from both paths."""
    from pydantic import ValidationError

    push = {"time_s": {"low": 0.9, "high": 0.95}, "impulse_ns": {"low": 10.0, "high": 20.0}, "duration_s": 0.2}
    cfg = RunConfig.model_validate({"randomize": {**NOMINAL, "push": push}, "duration": 1.0, "stats_start": 0.5})
    with pytest.raises(ValidationError) as fast:
        with_drawn_conditions(cfg)
    with pytest.raises(ValidationError) as full:
        _validated_with_draws(cfg)
    def shown(e):  # ctx holds the exception object itself: compared by its text
        return [(d["type"], d["loc"], d["msg"], d["input"]) for d in e.value.errors()]

    assert shown(fast) == shown(full) and "ends after the run" in str(fast.value)


def test_the_drawn_fields_are_checked_by_the_one_after_validator():
    """with_drawn_conditions runs RunConfig's _consistent on its copy: it must be RunConfig's only
    after-validator, and no field validator may read the fields it replaces."""
    decorators = RunConfig.__pydantic_decorators__
    modes = {name: d.info.mode for name, d in decorators.model_validators.items()}
    assert modes == {"_no_bool_number_coercion": "before", "_consistent": "after"}  # the before one only checks
    read = {f for d in decorators.field_validators.values() for f in d.info.fields}
    assert not read & {"conditions", "noise", "*"}
    assert not decorators.root_validators and not decorators.field_serializers and not decorators.model_serializers
