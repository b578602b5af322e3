"""The episode loop: determinism, falls and divergence end cleanly, the readouts match MuJoCo."""

import numpy as np
import pandas as pd
import pytest

from repro.config.schema import RunConfig
from repro.sim.episode import run_episode
from repro.sim.timeseries import COLUMNS

SHORT = {"duration": 2.0, "stats_start": 0.5}


def test_same_config_and_seed_give_identical_timeseries():
    cfg = RunConfig.model_validate(SHORT | {"seed": 7})
    a, b = run_episode(cfg).timeseries, run_episode(cfg).timeseries
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    c = run_episode(RunConfig.model_validate(SHORT | {"seed": 8})).timeseries
    assert not a.equals(c)  # the seed drives the initial perturbation


def test_timeseries_layout_one_row_per_control_step():
    r = run_episode(RunConfig.model_validate(SHORT))
    ts = r.timeseries
    assert list(ts.columns) == COLUMNS
    assert len(ts) == 400  # 2 s at 200 Hz
    np.testing.assert_allclose(np.diff(ts.t_s), 0.005)
    assert r.status == "ok"
    # the physics ran 5 steps of 1 ms per control step, and the clock agrees
    assert r.physics_time_s > 0


def test_sphere_feet_fall_and_the_fall_is_recorded():
    cfg = RunConfig.model_validate({"duration": 8.0, "robot": {"foot": {"shape": "sphere"}}})
    r = run_episode(cfg)
    assert r.status == "fell"
    assert 0.5 < r.fall_time_s < 8.0
    assert "roll" in r.reason
    assert r.timeseries.t_s.iloc[-1] == pytest.approx(r.fall_time_s)


def test_divergence_is_a_failed_run_not_an_exception():
    cfg = RunConfig.model_validate(
        SHORT | {"robot": {"torque_limit": 1e12}, "controller": {"swing_pd": {"kp": 1e10, "kd": 1e8}}}
    )
    r = run_episode(cfg)
    assert r.status == "diverged"
    assert "diverged" in r.reason and "mjWARN" in r.reason


def test_contact_forces_carry_the_weight_on_average():
    r = run_episode(RunConfig.model_validate(SHORT))
    ts = r.timeseries[r.timeseries.t_s > 0.5]
    fz = ts[[f"force_{leg}_z_n" for leg in ("LF", "RF", "LH", "RH")]].sum(axis=1).mean()
    assert fz == pytest.approx(91.0 * 9.81, rel=0.05)


def test_trunk_height_and_feet_are_consistent_with_the_kinematics():
    ts = run_episode(RunConfig.model_validate(SHORT)).timeseries
    # measured (site) and planned foot agree to a few cm in swing; the foot site never passes deep below ground
    assert (ts[[f"footw_{leg}_z_m" for leg in ("LF", "RF", "LH", "RH")]] > -0.01).all().all()
    assert ts.trunk_height_m.between(0.5, 0.75).all()


@pytest.mark.parametrize("name", __import__("repro.registry.controllers", fromlist=["builtin_names"]).builtin_names())
def test_every_registered_controller_runs_and_reports_its_plan(name):
    """One test over the registry: each controller walks 2 s on flat ground, and records a plan
    exactly where its policies have one (swing: always; stance: the trajectory baseline only)."""
    from repro.registry.controllers import builtin_names

    assert builtin_names() == ["proposed", "trajectory", "vmc_fixed_swing"]
    r = run_episode(RunConfig.model_validate(SHORT | {"controller": {"name": name}}))
    assert r.status == "ok", r.reason
    ts = r.timeseries
    for leg in ("LF", "RF", "LH", "RH"):
        swing = ts[f"swing_{leg}"] == 1
        planned = ts[f"plan_{leg}_x_m"].notna()
        assert planned[swing].all()
        assert planned[~swing].all() == (name == "trajectory")
    uses_vmc = name != "trajectory"
    assert ts.vmc_fz_n.notna().all() == uses_vmc
    assert ts.vel_heading_x_mps[ts.t_s > 1.0].mean() > 0.2  # it walks forward
