"""The local worker pool's processes: forked from a fork server that has imported the simulation once.

Standard library only, so that `repro run` can start the server first thing, before its own imports
and the sweep's planning (~0.7 s of the server's imports then overlap them on another core). The
server also imports the main module once (`__main__` in the preload), which each worker would
otherwise import again after its fork (the `repro` script: the CLI, typer).
"""

from __future__ import annotations

from multiprocessing import get_context

PRELOAD = ["__main__", "repro.store.execute", "repro.sim.episode"]


def pool_context():
    # forkserver: workers fork from a clean server that has already imported the simulation (fast start,
    # no fork of this process, which may hold threads: rich's progress refresh).
    ctx = get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def start_fork_server() -> None:
    """Start the server now (idempotent). If no pool is needed after all, the idle server exits with
    this process."""
    from multiprocessing import forkserver

    pool_context()
    forkserver.ensure_running()


def looks_like_a_sweep(path: str, seeds: int | None) -> bool:
    """Whether an experiment file (a name in experiments/ or a path) plans more than one run, read
    cheaply (its top-level keys, without validating it: that is the planning's job), so that `repro run`
    starts the fork server before its imports only where a pool will be needed."""
    if seeds is not None and seeds > 1:
        return True
    try:
        import yaml

        from repro.config.files import EXPERIMENTS_DIR, resolve_named

        text = resolve_named(path, EXPERIMENTS_DIR, "experiment").read_text()
        data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except Exception:  # noqa: BLE001 (a bad file: the planning reports it, with its line)
        return False
    return isinstance(data, dict) and any(data.get(k) for k in ("sweep", "zip", "one_at_a_time", "include"))
