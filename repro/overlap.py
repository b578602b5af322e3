"""Work done beside the physics: a task queued here starts on a thread when this process's next episode
enters its C loop (repro.sim.native_loop), which releases the GIL, so that the task's Python runs on
another core instead of before or after the episode. Started earlier, it would take turns for the GIL
with the episode's own set-up, which is Python too, and save nothing.

A task may also set a latest start (an episode on the Python step or on Bullet never enters the C loop):
a timer starts it then. One that has not started when its result is needed runs there, in the caller; so
does one whose thread could not start. Used for the progress bar of `repro run` (repro.progress)."""

from __future__ import annotations

import threading
from typing import Any, Callable

_lock = threading.Lock()  # the queue and each task's start: the main thread, a timer's thread
_queued: list[Beside] = []  # tasks to start at the next episode's C loop, in order


class Beside:
    """One task: started on a thread (by `physics_starting` or its timer), or run by `result`."""

    def __init__(self, fn: Callable[[], Any]):
        self._fn, self._thread, self._timer = fn, None, None
        self._claimed = False  # started on a thread, or being run by result(): never twice
        self._ran, self._value, self._error = False, None, None

    def _run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as exc:  # raised again in the caller of result()
            self._error = exc
        finally:
            self._ran = True

    def _claim(self) -> bool:
        """Take the task off the queue to run it; False if it was taken already (call with _lock held)."""
        if self._claimed:
            return False
        self._claimed = True
        if self in _queued:
            _queued.remove(self)
        if self._timer is not None:
            self._timer.cancel()
        return True

    def _start(self) -> None:
        """On a thread of its own; where no thread starts (a process at its thread limit), result() runs it."""
        with _lock:
            if not self._claim():
                return
            thread = threading.Thread(target=self._run, name="repro-beside-physics", daemon=True)
            try:
                thread.start()
            except RuntimeError:  # "can't start new thread": left to result()
                self._claimed = False
                return
            self._thread = thread

    def result(self) -> Any:
        """The task's value (waiting for its thread, or running it here if it has not started)."""
        with _lock:
            here = self._claim()
        if here:
            self._run()
        elif self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def beside_physics(fn: Callable[[], Any], at_latest: float | None = None) -> Beside:
    """Queue fn to start when the next episode's C loop does, or `at_latest` seconds from now if no
    episode's has by then."""
    task = Beside(fn)
    with _lock:
        _queued.append(task)
    if at_latest is not None:
        task._timer = threading.Timer(at_latest, task._start)
        task._timer.daemon = True
        task._timer.start()
    return task


def physics_starting() -> None:
    """Called by the episode loop right before it releases the GIL: start every queued task."""
    with _lock:
        tasks = list(_queued)
    for task in tasks:
        task._start()
