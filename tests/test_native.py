"""The C control step (repro/control/_native.c) against the Python reference, bit for bit.

Whole episodes run on both backends must give equal timeseries (every column, NaNs in the same
places), the same status and the same fall/divergence reason: over every registered controller on
flat and uneven ground, the pace gait (whose singular Q hands every step back to Python), a foot
that falls and a timestep that diverges. Not skipped without the extension: the README promises it
(tests/test_native_kernels.py says why it is missing or stale).
"""

import sys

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
    """The Python step in the Python loop against the C step in the C loop (repro.sim.native_loop)."""
    assert (a.backend, b.backend) == ("python", "native")
    assert (a.status, a.reason, a.fall_time_s) == (b.status, b.reason, b.fall_time_s)
    for name, x, y in (("timeseries", a.timeseries_arrays, b.timeseries_arrays), ("contacts", a.contacts_arrays, b.contacts_arrays)):
        assert list(x) == list(y), name  # every physics step in contacts
        for col in x:  # bit for bit: the sign of a zero and a NaN's payload too (DataFrame.equals ignores both)
            assert x[col].dtype == y[col].dtype and x[col].tobytes() == y[col].tobytes(), (name, col)
    assert b.physics_time_s > 0 and b.loop_time_s >= b.physics_time_s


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


def test_a_divergence_that_resets_the_state_inside_a_step():
    """A push so large that the accelerations blow up in the period's first step: MuJoCo resets the state
    there (mjWARN_BADQACC), so that step's kinematics are not the logged state's; the C loop then replays
    every row, and the columns are the Python loop's."""
    a, b = _both({"conditions": {"pushes": [{"time_s": 0.2, "duration_s": 0.01, "impulse_x_ns": 1e10, "impulse_y_ns": 0.0}]}})
    assert a.status == "diverged" and "BADQACC" in a.reason, a.reason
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


@pytest.mark.parametrize("conditions", [{"latency_s": 0.0025}, {"latency_s": 0.005},
                                        {"pushes": [{"time_s": 0.6, "duration_s": 0.1, "impulse_x_ns": -2.0, "impulse_y_ns": 8.0}]},
                                        {"friction_scale": 0.7, "trunk_mass_scale": 1.1, "latency_s": 0.0025}])  # fmt: skip
def test_drawn_conditions_are_bit_identical_in_the_c_loop(conditions):
    """Latency of one physics step and of a whole (2-step) period, a push, drawn physics."""
    a, b = _both({"conditions": conditions})
    _assert_same(a, b)


def test_progress_reports_come_at_the_same_steps():
    seen = {"python": [], "native": []}
    cfg = RunConfig.model_validate({"duration": 2.5})
    for backend, times in seen.items():
        run_episode(cfg, on_step=times.append, backend=backend)
    assert seen["python"] == seen["native"] == [0.0, 1.0, 2.0]  # every 200 control steps (200 Hz)


def test_a_mujoco_error_in_the_c_loop_raises_as_the_bindings_do(monkeypatch):
    """mju_error inside mj_step (an integrator MuJoCo does not know): mujoco.FatalError with MuJoCo's
    message on both loops, and libmujoco's error handler is left as it was."""
    import ctypes

    import mujoco

    from repro.sim import episode
    from repro.sim.native_loop import mujoco_functions

    handler = ctypes.c_void_p.from_address(mujoco_functions()[0]["user_error"])
    before = handler.value
    build = episode.episode_physics

    def broken(cfg):
        physics, terrain = build(cfg)
        physics.model.ptr.opt.integrator = 17
        return physics, terrain

    monkeypatch.setattr(episode, "episode_physics", broken)
    cfg = RunConfig.model_validate(SHORT)
    for backend in ("python", "native"):
        with pytest.raises(mujoco.FatalError, match="mj_step: invalid integrator"):
            run_episode(cfg, backend=backend)
    assert handler.value == before


def test_c_loops_on_two_threads_keep_the_error_handler_and_catch_their_own_errors(monkeypatch):
    """The loop runs without the GIL, so two threads' loops overlap: libmujoco's (process-wide) error handler
    is ours while any is in flight and the one before after the last; an error in one thread's loop raises
    there while the other's runs on to the same result as alone."""
    import ctypes
    import threading

    import mujoco

    from repro.sim import episode
    from repro.sim.native_loop import mujoco_functions

    handler = ctypes.c_void_p.from_address(mujoco_functions()[0]["user_error"])
    before = handler.value
    build = episode.episode_physics

    def broken_for_seed_1(cfg):  # an integrator MuJoCo does not know: mju_error in mj_step
        physics, terrain = build(cfg)
        if cfg.seed == 1:
            physics.model.ptr.opt.integrator = 17
        return physics, terrain

    monkeypatch.setattr(episode, "episode_physics", broken_for_seed_1)
    good = RunConfig.model_validate(SHORT | {"duration": 3.0})
    alone = run_episode(good, backend="native")
    out: dict[str, object] = {}

    def run(name: str, cfg: RunConfig) -> None:
        try:
            out[name] = run_episode(cfg, backend="native")
        except Exception as exc:  # noqa: BLE001 (compared below)
            out[name] = exc

    for _ in range(5):
        # two good loops that overlap (the second starts while the first runs: each installs and restores
        # the handler) and one that fails at its first step, each on its own thread
        cases = {"good": good, "also good": good, "bad": good.model_copy(update={"seed": 1})}
        threads = [threading.Thread(target=run, args=item) for item in cases.items()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert isinstance(out["bad"], mujoco.FatalError) and "invalid integrator" in str(out["bad"])
        for name in ("good", "also good"):
            assert out[name].status == alone.status
            for col, values in alone.timeseries_arrays.items():
                assert values.tobytes() == out[name].timeseries_arrays[col].tobytes(), (name, col)
        assert handler.value == before


@pytest.fixture()
def loops(monkeypatch):
    """The C loops the episodes run, kept in order (to read what each one captured)."""
    from repro.sim import episode, native_loop

    made = []

    class Recorded(native_loop.NativeLoop):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(episode, "NativeLoop", Recorded)
    return made


@pytest.mark.parametrize("integrator", ["implicitfast", "Euler", "implicit", "RK4"])
def test_kinematics_captured_in_the_loop_are_the_replayed_ones(integrator, loops):
    """The C loop keeps each row's site positions and trunk frame from its period's first mj_step (whose
    mj_forward poses the logged state) instead of replaying the row: the same columns as the Python loop's
    replay of every row, for each integrator; RK4 (posed at its stages) replays every row (and so does an
    episode after a divergence, and a fall's last row, which ran no physics step: the next test)."""
    a, b = _both({"physics": {"integrator": integrator}, "seed": 5})
    _assert_same(a, b)
    captured = int(loops[-1].captured.sum())
    assert captured == (0 if integrator == "RK4" else len(b.timeseries))


def test_a_fall_and_a_divergence_replay_what_the_loop_did_not_capture(loops):
    fell = _both({"duration": 8.0, "robot": {"foot": {"shape": "sphere", "radius": 0.03}}})
    _assert_same(*fell)
    assert fell[1].status == "fell" and int(loops[-1].captured.sum()) == len(fell[1].timeseries) - 1
    diverged = _both({"robot": {"torque_limit": 1e12}, "controller": {"swing_pd": {"kp": 1e10, "kd": 1e8}}})
    _assert_same(*diverged)
    assert diverged[1].status == "diverged" and not loops[-1]._capturing


def test_other_threads_run_while_the_c_loop_steps(monkeypatch):
    """The C loop releases the GIL (it calls no Python): a thread counting in Python advances while the
    loop's call runs, as the first run's provenance does beside it (repro.store.runstore.prepare_provenance)."""
    import threading

    from repro.sim import native_loop

    seen = []

    class Watched:  # the extension module, its run watched by a counting thread
        def __init__(self, module):
            self._module = module

        def __getattr__(self, name):
            return getattr(self._module, name)

        def run(self, *args):
            count, stop = [0], threading.Event()

            def counter() -> None:
                while not stop.is_set():
                    count[0] += 1

            thread = threading.Thread(target=counter, daemon=True)
            interval = sys.getswitchinterval()
            # a waiting thread asks for the GIL only after 0.5 s: with the GIL held through the call, the
            # counter cannot move between the two reads around it
            sys.setswitchinterval(0.5)
            try:
                thread.start()
                before = count[0]
                out = self._module.run(*args)
                seen.append((count[0] - before, out[2]))  # out[2]: the call's seconds in mj_step
            finally:
                stop.set()
                thread.join()
                sys.setswitchinterval(interval)
            return out

    original = native_loop.NativeLoop.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self._native = Watched(self._native)

    monkeypatch.setattr(native_loop.NativeLoop, "__init__", init)
    result = run_episode(RunConfig.model_validate({"duration": 2.0, "stats_start": 0.5}), backend="native")
    assert result.backend == "native" and len(seen) == 1
    (counted, physics), = seen
    # a call far shorter than the switch interval (mj_step is most of it): had it held the GIL, the
    # counter could not have been handed it before the second read
    assert physics < 0.25
    assert counted > 1000, seen
