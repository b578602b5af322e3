"""The `repro` command's process: what it does before the CLI is imported and after it has returned.

Standard library only at import, so that it runs first:

- `run` starts a sweep's fork server from the raw command line (repro.store.pool.start_early_for), before
  the CLI's imports and parse, and turns MuJoCo's OpenGL backend off (runs never render).
- `run` imports with the garbage collector held off, until the work starts (repro.collector).
- pydantic's plug-ins are not looked up (PYDANTIC_DISABLE_PLUGINS, unless set): the lookup reads every
  installed package's entry points, ~15 ms, for validating repro's own configs. Set the variable to an
  empty string to have them.
- On the way out, `exit_now` runs the exit handlers (atexit: multiprocessing's, Ray's, temporary folders'
  finalizers) and flushes the standard streams (Python's and the C library's), then ends the process
  without the interpreter's teardown (freeing every module and object, the libraries' destructors: ~0.15 s
  after a run's imports). Every file
  repro writes is closed before the command returns (the run store writes each file and renames it into
  place), so nothing is lost. With a non-daemon thread still running, or a stream that cannot be flushed,
  it exits the normal way instead.
"""

from __future__ import annotations

import os
import sys
import threading

from repro import collector


def main() -> None:
    """The console script (pyproject.toml [project.scripts])."""
    argv = sys.argv[1:]
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    if argv[:1] == ["run"]:
        collector.hold()
        if "mujoco" not in sys.modules:
            os.environ["MUJOCO_GL"] = "disable"  # before the fork server inherits the environment
        from repro.store.pool import start_early_for

        start_early_for(argv)  # a sweep's workers start importing now, beside this process's imports
    from repro.cli import app

    try:
        app()  # typer's standalone mode: ends in SystemExit with the command's code
    except SystemExit as exc:
        exit_now(exc.code)
        raise


def exit_now(code: object) -> None:
    """End the process with `code` (an int or None) after the exit handlers, skipping the interpreter's
    teardown; returns (and the caller exits normally) where that could lose something: a non-daemon thread
    still running, a stream that does not flush, a code that is not a number (Python prints it)."""
    if code is not None and not isinstance(code, int):
        return
    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
        return
    import atexit

    atexit._run_exitfuncs()  # what a normal exit runs first (after joining threads: none are left)
    try:
        for stream in {id(s): s for s in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__) if s is not None}.values():
            stream.flush()
    except (OSError, ValueError):  # a closed pipe: the normal exit reports it as Python does
        return
    _flush_c_stdio()  # what C code printed (a library's warnings) and still holds in its buffers
    os._exit(code or 0)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask (not on this platform): nothing buffered there
        pass
