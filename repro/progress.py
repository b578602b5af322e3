"""The progress bar of `repro run` (rich), kept off the critical path of a one-run command.

rich's import is ~25-30 ms of a one-run process of ~0.6 s. Where the runs execute in this process, the
bar is built beside the first episode's physics (repro.overlap: on a thread, while the C loop has let go
of the GIL), so it shows a few tens of ms into that run, or LATEST_START s after the runs began where no
episode has entered the C loop by then (the Python step, Bullet); where workers run them, this process
only waits, and the bar starts at once. Either way it counts the same and ends drawn in full."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from repro import overlap

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress


LATEST_START = 0.25  # s: the bar's start where no episode's C loop has started it


class RunsProgress:
    """`with RunsProgress(...) as bar: ... bar.advance()`: one bar of runs done out of `total`."""

    def __init__(self, description: str, total: int, completed: int, console: Console | None = None,
                 beside_physics: bool = False):  # fmt: skip
        self._description, self._total, self._completed, self._console = description, total, completed, console
        self._beside_physics = beside_physics
        self._lock = threading.Lock()  # advance() and the bar's start may run on two threads
        self._progress: Progress | None = None
        self._task = None
        self._advanced = 0  # advances before the bar existed
        self._closed = False  # __exit__ has run: a bar built after it stops itself
        self._build: overlap.Beside | None = None

    def __enter__(self) -> RunsProgress:
        if self._beside_physics:
            self._build = overlap.beside_physics(self._start, at_latest=LATEST_START)
        else:
            self._start()
        return self

    def _start(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        progress = Progress(
            # plain text columns: rich's markup parse loads its emoji table (~3 ms a process)
            TextColumn("{task.description}", style="bold", markup=False), BarColumn(), MofNCompleteColumn(),
            TextColumn("elapsed", markup=False), TimeElapsedColumn(), TextColumn("left", markup=False),
            TimeRemainingColumn(),
            console=self._console or Console(stderr=True), transient=False,
            refresh_per_second=4,  # each refresh draws the bar: CPU the sweep needs
        )  # fmt: skip
        progress.start()
        with self._lock:
            if self._closed:  # the block ended while this was building (a second Ctrl-C in its wait)
                progress.stop()
                return
            self._task = progress.add_task(self._description, total=self._total, completed=self._completed + self._advanced)
            self._progress = progress

    def advance(self) -> None:
        with self._lock:
            if self._progress is None:
                self._advanced += 1
            else:
                self._progress.advance(self._task)

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        try:
            if self._build is not None:
                try:
                    self._build.result()  # the bar is up (built here if nothing started it)
                except Exception:
                    if exc_type is None:  # else the block's own exception goes on, not the bar's
                        raise
        finally:
            with self._lock:
                self._closed, progress = True, self._progress
            if progress is not None:
                progress.stop()
