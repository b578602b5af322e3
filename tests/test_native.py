"""The C control step (repro/control/_native.c) against the Python reference, bit for bit.

Whole episodes run on both backends must give equal timeseries (every column, NaNs in the same
places), the same status and the same fall/divergence reason: over every registered controller on
flat and uneven ground, the pace gait (whose singular Q hands every step back to Python), a foot
that falls and a timestep that diverges. Not skipped without the extension: the README promises it
(tests/test_native_kernels.py says why it is missing or stale).
"""

import pytest

from repro.config.schema import RunConfig
from repro.registry.controllers import builtin_names
from repro.sim import steppers
from repro.sim.episode import run_episode


@pytest.fixture(autouse=True)
def needs_native():
    assert steppers.native_available(), steppers.NATIVE_UNAVAILABLE


SHORT = {"duration": 1.5, "stats_start": 0.5}


def _both(cfg: dict):
    c = RunConfig.model_validate(SHORT | cfg)
    return run_episode(c, backend="python"), run_episode(c, backend="native")


def _assert_same(a, b) -> None:
    assert (a.backend, b.backend) == ("python", "native")
    assert (a.status, a.reason, a.fall_time_s) == (b.status, b.reason, b.fall_time_s)
    assert a.timeseries.shape == b.timeseries.shape
    assert a.timeseries.equals(b.timeseries)  # exact: equal floats, NaN where NaN


@pytest.mark.parametrize("terrain", ["flat", "uneven"])
@pytest.mark.parametrize("name", builtin_names())
def test_every_controller_is_bit_identical(name, terrain):
    a, b = _both({"controller": {"name": name}, "terrain": terrain, "seed": 3})
    assert a.status == "ok"
    _assert_same(a, b)


def test_options_the_c_step_reads_are_bit_identical():
    """Stop time, no lift-off blending, another speed and mass model, friction: each parameter is read."""
    a, b = _both({"swing": {"mu": 0.1, "liftoff_blend": False}, "physics": {"friction": 0.8},
                  "controller": {"target_speed": 0.3, "vmc": {"mass_model": "trunk", "k_vx": 150.0}}})  # fmt: skip
    _assert_same(a, b)


def test_pace_falls_back_to_python_and_stays_identical():
    a, b = _both({"gait": {"name": "pace"}})
    _assert_same(a, b)


def test_a_fall_is_the_same_step_and_reason():
    a, b = _both({"duration": 8.0, "robot": {"foot": {"shape": "sphere", "radius": 0.03}}})
    assert a.status == "fell"
    _assert_same(a, b)


def test_divergence_is_detected_at_the_same_step():
    a, b = _both({"robot": {"torque_limit": 1e12}, "controller": {"swing_pd": {"kp": 1e10, "kd": 1e8}}})
    assert a.status == "diverged"
    _assert_same(a, b)


def test_noise_runs_on_the_python_reference():
    cfg = RunConfig.model_validate(SHORT | {"noise": {"imu_angle_deg": 0.5}})
    assert run_episode(cfg).backend == "python"
    with pytest.raises(RuntimeError, match="noise"):
        run_episode(cfg, backend="native")


def test_an_unknown_backend_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("REPRO_BACKEND", "fortran")
    with pytest.raises(ValueError, match="REPRO_BACKEND='fortran'"):
        run_episode(RunConfig.model_validate(SHORT))
