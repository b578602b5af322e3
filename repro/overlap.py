"""Work done beside the physics: a task queued here starts on a thread when this process's next episode
enters its C loop (repro.sim.native_loop), which releases the GIL, so that the task's Python runs on
another core instead of before or after the episode. A task that has not started when its result is
needed (no episode ran: an error before it, or an engine without the C loop) runs there, in the caller.

Started earlier, such a task would take turns for the GIL with the episode's own set-up, which is Python
too, and save nothing. Used for rich's import and the progress bar of a one-run command (repro.progress)."""

from __future__ import annotations

from typing import Any, Callable

_queued: list[Beside] = []  # tasks to start at the next episode's C loop, in order


class Beside:
    """One task: started by `physics_starting` (on a thread) or by `result` (in the caller)."""

    def __init__(self, fn: Callable[[], Any]):
        self._fn, self._thread = fn, None
        self._ran, self._value, self._error = False, None, None

    def _run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as exc:  # raised again in the caller of result()
            self._error = exc
        finally:
            self._ran = True

    def _start(self) -> None:
        import threading

        self._thread = threading.Thread(target=self._run, name="repro-beside-physics", daemon=True)
        self._thread.start()

    def result(self) -> Any:
        """The task's value (waiting for its thread, or running it here if it has not started)."""
        if self._thread is None and not self._ran:
            if self in _queued:
                _queued.remove(self)
            self._run()
        elif self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def beside_physics(fn: Callable[[], Any]) -> Beside:
    """Queue fn to start when the next episode's C loop does."""
    task = Beside(fn)
    _queued.append(task)
    return task


def physics_starting() -> None:
    """Called by the episode loop right before it releases the GIL: start every queued task."""
    while _queued:
        _queued.pop(0)._start()
