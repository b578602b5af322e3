"""The local worker pool's processes: forked from a fork server that has imported the simulation once.

Standard library only, so that `repro run` can start the server first thing, before its own imports
and the sweep's planning (~0.6 s of the server's imports then overlap them on another core). After its
fork a worker runs the main module again (multiprocessing's spawn preparation): for the `repro` script
that is `from repro.entry import main` (standard library only), so the server does not import the CLI
(typer, rich: ~50 ms on its way to the first fork); for `python -m repro.cli` it is the CLI, which the
server then imports too, so that a worker's run of it finds typer and rich imported (it runs the module's
own body again, and Python warns once a worker that repro.cli is in sys.modules already).
(`"__main__"` in the preload would not do it on CPython 3.11: the fork server is never given the main
module's path.)
"""

from __future__ import annotations

PRELOAD = ["repro.preload"]  # the simulation and the store, collector off while they import


def preload() -> list[str]:
    """What the server imports: PRELOAD, and the CLI where it is this process's main module."""
    import sys

    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return PRELOAD + (["repro.cli"] if spec is not None and spec.name == "repro.cli" else [])


def pool_context():
    # forkserver: workers fork from a clean server that has already imported the simulation (fast start,
    # no fork of this process, which may hold threads: rich's progress refresh).
    from multiprocessing import get_context  # here: a one-run command never imports multiprocessing (~8 ms)

    ctx = get_context("forkserver")
    ctx.set_forkserver_preload(preload())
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


# `repro run`'s options that take a value (repro.cli.run), for reading a command line before the CLI does
_VALUED = {"--out", "--jobs", "-j", "--duration", "--seeds", "--set", "--executor", "--address", "--max-runs"}


def start_early_for(argv: list[str]) -> bool:
    """Start the fork server from the raw command line, before the CLI imports and parses (typer's parse
    costs ~0.3 s), where it is `run` of a sweep on the local executor with more than one job. Only a
    head start: the CLI parses and checks every option itself, and an unusual line (or a guess that is
    wrong) costs an idle server or no head start, never a different run. True if it started it."""
    if not argv or argv[0] != "run":
        return False
    values: dict[str, str] = {}
    positional: list[str] = []
    args = iter(argv[1:])
    for a in args:
        if a.startswith("--") and "=" in a:
            key, value = a.split("=", 1)
            values[key] = value
        elif a in _VALUED:
            values[a] = next(args, "")
        elif a.startswith("-j") and len(a) > 2:
            values["-j"] = a[2:]
        elif not a.startswith("-"):
            positional.append(a)
    jobs = values.get("--jobs", values.get("-j"))
    try:
        seeds = int(values["--seeds"]) if "--seeds" in values else None
        one_job = jobs is not None and int(jobs) <= 1
    except ValueError:
        return False
    import os

    if (not positional or one_job or values.get("--executor", "local") != "local" or (os.cpu_count() or 1) < 2
            or not looks_like_a_sweep(positional[0], seeds)):  # fmt: skip
        return False
    start_fork_server()
    return True
