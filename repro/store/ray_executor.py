"""Runs as Ray tasks, for sweeps that outgrow one machine (`repro run NAME --executor ray`).

Workers simulate and return the run folder's contents; the driver writes the store (so the store may
live on the driver's disk only) and the progress bar. `ray` is imported here and only here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

from repro.config.experiment import PlannedRun
from repro.store.execute import Recorder
from repro.store.runstore import RunStore

_ray_tasks: dict[bool, Any] = {}  # the remote function, with and without recording, created once ray is imported

# A Ray worker that records grows as a local one does (repro.store.execute.RECORDED_RUNS_PER_WORKER): it
# is replaced after this many recorded runs. More than locally, since a Ray worker takes ~1-2 s to start.
RECORDED_RUNS_PER_RAY_WORKER = 50


class RayUnavailable(ImportError):
    pass


def _import_ray():
    try:
        import ray
    except ImportError:
        raise RayUnavailable("the ray executor needs the optional extra: pip install 'repro[ray]'") from None
    return ray


def simulate_to_payload(experiment: str, cfg_json: dict[str, Any], axes: dict[str, Any], recorder: Recorder | None) -> dict:
    """On a worker: simulate into a private temporary store, return every file's bytes."""
    import tempfile

    from repro.store.execute import execute_run

    with tempfile.TemporaryDirectory() as tmp:
        summary = execute_run(experiment, cfg_json, tmp, axes, recorder)
        files: dict[str, bytes] = {}
        run_dir = Path(tmp) / experiment / summary["run_id"]
        if summary.get("status") != "error" and run_dir.is_dir():
            files = {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()}
    return {"summary": summary, "files": files}


def _check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """Fail in seconds, with one line, where ray.init would retry for minutes."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ConnectionError(f"--address {address!r}: expected auto or HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ConnectionError(f"cannot reach Ray cluster at {address}: {exc.strerror or exc}") from None


def ray_executor(
    jobs: int, runs: list[PlannedRun], store: RunStore, recorder: Recorder | None, address: str | None
) -> Iterator[dict]:
    """Connect (or start a local instance) now, so a bad address fails before any progress is shown."""
    record = bool(recorder)
    ray = _import_ray()
    if not ray.is_initialized():
        if address and address != "auto":
            _check_reachable(address)
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=jobs, log_to_driver=False, include_dashboard=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = address or "a local Ray instance"
            raise ConnectionError(f"cannot reach Ray cluster at {where}: {str(exc).splitlines()[0]}") from None
    if record not in _ray_tasks:  # max_calls=0: a worker is never replaced
        _ray_tasks[record] = ray.remote(max_calls=RECORDED_RUNS_PER_RAY_WORKER if record else 0)(simulate_to_payload)
    task = _ray_tasks[record]
    refs = [task.remote(r.experiment, r.config.model_dump(mode="json"), r.axes, recorder) for r in runs]
    return _collect(ray, refs, store)


def _collect(ray, refs: list, store: RunStore) -> Iterator[dict]:
    while refs:
        done, refs = ray.wait(refs, num_returns=1)
        payload = ray.get(done[0])
        summary = payload["summary"]
        if payload["files"]:
            store.write_files(summary["experiment"], summary["run_id"], payload["files"])
        yield summary
