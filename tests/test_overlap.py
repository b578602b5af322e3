"""repro.overlap: work queued beside the physics starts on a thread when an episode's C loop starts, or
runs where its result is needed; repro.progress's bar counts the same either way."""

from __future__ import annotations

import io
import threading
import time

import pytest

from repro import overlap
from repro.progress import RunsProgress


@pytest.fixture(autouse=True)
def _empty_queue():
    """A test that fails leaves no task for a later test's episode to start."""
    yield
    with overlap._lock:
        overlap._queued.clear()


def test_a_task_starts_on_a_thread_at_the_physics_and_gives_its_value():
    ran_on = []
    task = overlap.beside_physics(lambda: ran_on.append(threading.current_thread()) or 42)
    assert not ran_on  # queued, not started
    overlap.physics_starting()
    assert task.result() == 42
    assert ran_on and ran_on[0] is not threading.main_thread()
    overlap.physics_starting()  # nothing queued any more: starts nothing
    assert len(ran_on) == 1


def test_a_task_not_started_runs_in_the_caller_once():
    ran_on = []
    task = overlap.beside_physics(lambda: ran_on.append(threading.current_thread()))
    task.result()
    task.result()
    assert ran_on == [threading.main_thread()]
    overlap.physics_starting()  # taken off the queue: not run again
    assert len(ran_on) == 1


def test_a_task_s_error_is_raised_in_the_caller():
    def fails():
        raise ValueError("no")

    task = overlap.beside_physics(fails)
    overlap.physics_starting()
    with pytest.raises(ValueError, match="no"):
        task.result()


def test_an_episode_starts_the_queued_task_and_it_runs_during_the_c_loop(monkeypatch):
    """The task starts when the episode's C loop does (not before the episode, not after the loop), on
    another thread, and runs while the loop does: it leaves time marks inside the C call's span (a loop
    that held the GIL, or a task started after it, would leave none there)."""
    from repro.config.schema import RunConfig
    from repro.sim.episode import run_episode
    from repro.sim.steppers import _native

    spans, c_run = [], _native.run

    def timed(*args):
        t0 = time.perf_counter()
        try:
            return c_run(*args)
        finally:
            spans.append((t0, time.perf_counter()))

    monkeypatch.setattr(_native, "run", timed)
    cfg = RunConfig.model_validate({"duration": 10.0, "stats_start": 0.5})
    stop, marks = threading.Event(), []

    def count() -> threading.Thread:
        n = 0
        while not stop.is_set():
            n += 1
            if n % 1000 == 0:
                marks.append(time.perf_counter())
        return threading.current_thread()

    task = overlap.beside_physics(count)
    t0 = time.perf_counter()
    try:
        result = run_episode(cfg, backend="native")  # whatever $REPRO_BACKEND says: the C loop's case
    finally:
        stop.set()
    assert result.backend == "native"  # the C loop ran
    assert task.result() is not threading.main_thread()
    (enter, leave), *_ = spans
    assert leave - enter > 0.02, "the loop was too short to tell"
    assert t0 < marks[0]
    assert sum(enter < m < leave for m in marks) > 10


def test_a_task_with_a_latest_start_starts_without_an_episode():
    started = threading.Event()
    task = overlap.beside_physics(lambda: started.set() or threading.current_thread(), at_latest=0.05)
    assert started.wait(5.0)  # no episode: its timer started it
    assert task.result() is not threading.main_thread()
    overlap.physics_starting()  # off the queue: not started again


def test_a_task_whose_thread_cannot_start_runs_in_the_caller(monkeypatch):
    """A process at its thread limit: the episode goes on, and the task runs where its result is needed."""
    ran_on = []
    task = overlap.beside_physics(lambda: ran_on.append(threading.current_thread()))

    def refuse(self):
        raise RuntimeError("can't start new thread")

    monkeypatch.setattr(threading.Thread, "start", refuse)
    overlap.physics_starting()  # does not raise into the episode
    monkeypatch.undo()
    task.result()
    assert ran_on == [threading.main_thread()]


def _bar(beside_physics: bool) -> tuple[RunsProgress, io.StringIO]:
    from rich.console import Console

    buf = io.StringIO()
    return RunsProgress("exp: runs", total=5, completed=2, console=Console(file=buf, width=100),
                        beside_physics=beside_physics), buf  # fmt: skip


@pytest.mark.parametrize("physics", [True, False], ids=["an episode starts it", "no episode: built at the end"])
def test_the_bar_beside_the_physics_counts_every_run(physics):
    bar, buf = _bar(beside_physics=True)
    with bar:
        bar.advance()  # before the bar exists
        if physics:
            overlap.physics_starting()
        bar.advance()
        bar.advance()
    assert "exp: runs" in buf.getvalue() and "5/5" in buf.getvalue()


def test_the_bar_not_beside_the_physics_starts_at_once():
    bar, buf = _bar(beside_physics=False)
    with bar:
        assert bar._progress is not None
        bar.advance()
    assert "3/5" in buf.getvalue()


def test_the_block_s_own_exception_is_not_replaced_by_the_bar_s():
    def broken():
        raise RuntimeError("no bar")

    interrupted, ended = _bar(beside_physics=True)[0], _bar(beside_physics=True)[0]
    interrupted._start = ended._start = broken  # the bar's build fails
    with pytest.raises(KeyboardInterrupt):
        with interrupted:
            raise KeyboardInterrupt
    with pytest.raises(RuntimeError, match="no bar"):  # a block that raised nothing: the bar's error
        with ended:
            pass


def test_the_bar_starts_beside_the_physics_only_where_the_runs_execute_here(tmp_path, monkeypatch):
    """repro.api: one run (in this process) -> beside the physics; a sweep on 2 workers -> at once."""
    import repro.api as api

    seen = []
    real = api.RunsProgress

    def spy(*args, **kwargs):
        seen.append(kwargs["beside_physics"])
        return real(*args, **kwargs)

    monkeypatch.setattr(api, "RunsProgress", spy)
    common = dict(record=False, duration=0.3)
    api.run_experiment("flat-trot", tmp_path / "one", 2, **common)
    api.run_experiment("flat-trot", tmp_path / "two", 2, seeds=2, **common)
    assert seen == [True, False]
