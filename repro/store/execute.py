"""Run the planned runs of an experiment into the store: cached, atomic, in parallel, with progress.

The driver (this process) decides what to run, shows progress and writes the experiment summary;
workers (local processes, or Ray tasks: repro.store.ray_executor) run `execute_run`, which writes one
complete run folder and returns its summary. Results do not depend on the number of workers.
"""

from __future__ import annotations

import functools
import json
import os
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from repro.config.experiment import PlannedRun
from repro.config.schema import RunConfig
from repro.metrics import metrics_version
from repro.metrics.summary import episode_metrics
from repro.store.pool import pool_context, start_fork_server
from repro.store.runstore import (
    CONTACTS_FILE, RECORDING_FILE, RunStore, now, prepare_provenance, provenance, run_id, write_parquet,
)  # fmt: skip
from repro.store.refresh import is_stale
from repro.store.summary_table import table_rows, write_summary_tables


def tables(result) -> tuple[Any, Any]:
    """(timeseries, contacts) of an episode as its column arrays where it has them (the DataFrames' own
    columns, which the metrics and the parquet writer read without building the frames), else its frames."""
    ts = result.timeseries if result.timeseries_arrays is None else result.timeseries_arrays
    return ts, result.contacts if result.contacts_arrays is None else result.contacts_arrays


def build_summary(experiment: str, cfg: RunConfig, result, axes: dict[str, Any]) -> dict[str, Any]:
    ts, contacts = tables(result)
    t = ts["t_s"]
    sim_time = float(t[len(t) - 1] + cfg.physics.substeps * cfg.physics.timestep) if len(t) else 0.0
    summary: dict[str, Any] = {
        "run_id": run_id(cfg),
        "experiment": experiment,
        "controller": cfg.controller.name,
        "gait": cfg.gait.name,
        "terrain": cfg.terrain.model_dump(mode="json") | {"resolved_seed": cfg.terrain_seed, "label": cfg.terrain.label()},
        "seed": cfg.seed,
        "duration_s": cfg.duration,
        "sim_time_s": sim_time,
        "status": result.status,
        "error": result.reason or None,
        "fell": result.status == "fell",
        "fall_time_s": result.fall_time_s,
    }
    summary["metrics_version"] = metrics_version()
    summary.update(episode_metrics(ts, contacts, cfg, result.fall_time_s))
    summary["wall_time_s"] = result.wall_time_s
    summary["physics_wall_time_s"] = result.physics_time_s
    summary["real_time_factor"] = sim_time / result.wall_time_s if result.wall_time_s > 0 else None
    summary["axes"] = axes
    summary["conditions"] = condition_summary(cfg)
    return summary


def condition_summary(cfg: RunConfig) -> dict[str, Any]:
    """The drawn conditions as scalars for the summary table (`cond_*` columns); all in config.yaml."""
    c = cfg.conditions
    impulse = [sum(p.impulse_x_ns for p in c.pushes), sum(p.impulse_y_ns for p in c.pushes)]
    return {
        "friction_scale": c.friction_scale, "trunk_mass_scale": c.trunk_mass_scale,
        "com_offset_x_m": c.com_offset_m[0], "com_offset_y_m": c.com_offset_m[1], "latency_s": c.latency_s,
        "push_impulse_ns": float(np.hypot(*impulse)), "push_time_s": c.pushes[0].time_s if c.pushes else None,
        "randomized": cfg.randomize is not None,
    }  # fmt: skip


# Writes a run's recording file: (episode result, summary, path) -> None. The store does not know what a
# recording is: the caller passes the writer in (repro.api: repro.record.recording.write_recording), a
# module-level function, so that it pickles to the workers by name.
Recorder = Callable[[Any, dict, Path], None]


def execute_run(experiment: str, cfg_json: dict[str, Any], root: str, axes: dict[str, Any],
                recorder: Recorder | None = None) -> dict:  # fmt: skip
    """Simulate one run and write its folder (with a recording if a `recorder` is given). Never raises for
    a bad episode: errors are recorded."""
    store = RunStore(Path(root))
    started = now()
    cfg = None
    try:
        cfg = RunConfig.model_validate(cfg_json)  # in this worker: its plug-ins must import here (e.g. on Ray)
        from repro.sim.episode import run_episode  # here: a sweep's driver never simulates (the workers preload it)

        prepare_provenance()  # beside the episode, where this process has not got it yet
        result = run_episode(cfg)
        summary = build_summary(experiment, cfg, result, axes)
        # extra files of the run folder, each written by a function of its path
        timeseries, contacts = tables(result)
        writers: dict[str, Callable[[Path], None]] = {CONTACTS_FILE: functools.partial(write_parquet, contacts)}
        if recorder:
            writers[RECORDING_FILE] = functools.partial(recorder, result, summary)
        # which control step ran (Python reference or its bit-identical C twin, repro.sim.steppers)
        prov = provenance(started) | {"control_backend": result.backend, "control_backend_reason": result.backend_reason,
                                      "engine": result.engine}
        store.write_run(experiment, cfg, timeseries, summary, prov, writers)
        return summary
    except Exception as exc:  # a bug or an unexpected failure: recorded, not cached, the sweep goes on
        if cfg is None:  # the config did not validate here (a plug-in that does not import): as planned
            cfg = RunConfig.model_validate(cfg_json, context={"stored": True})
        return {
            "run_id": run_id(cfg),
            "experiment": experiment,
            "controller": cfg.controller.name,
            "seed": cfg.seed,
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "axes": axes,
        }


@dataclass
class ExperimentOutcome:
    experiment: str
    total: int
    reused: int
    ran: int
    recomputed: int = 0  # reused runs whose metrics were recomputed from their tables (repro.store.refresh)
    failed: list[dict[str, Any]] = field(default_factory=list)  # status error or diverged
    summaries: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class Damaged:
    experiment: str
    run_id: str
    problem: str  # what is wrong, naming the file

    def line(self) -> str:
        return f"{self.experiment}/{self.run_id}: {self.problem}"


def plan_pending(
    runs: list[PlannedRun], store: RunStore, force: bool
) -> tuple[list[PlannedRun], list[dict], list[Damaged]]:
    """(runs to simulate, summaries of complete runs to reuse, existing runs that are damaged: redone)."""
    pending, done, damaged = [], [], []
    if force:
        return list(runs), [], []
    ids = [run_id(run.config) for run in runs]
    # verification hashes every file of a run (~6 ms for a recorded 20 s run): threads, as hashlib and
    # file reads release the GIL; a run without a folder (all of a new sweep's) is pending without a thread
    present = [i for i, (run, rid) in enumerate(zip(runs, ids)) if store.run_dir(run.experiment, rid).exists()]
    with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        problems = dict(zip(present, pool.map(lambda i: store.verify_run(runs[i].experiment, ids[i]), present)))
    for i, (run, rid) in enumerate(zip(runs, ids)):
        if i not in problems:
            pending.append(run)
        elif problems[i] is None:
            done.append(store.read_summary(run.experiment, rid))
        else:
            damaged.append(Damaged(run.experiment, rid, problems[i]))
            pending.append(run)
    return pending, done, damaged


# Rerun 0.41 does not give back or reuse the memory of a finished recording: a process grows by ~4 MB
# per recorded run, without bound (measured: 286 MB -> 3.5 GB over 800 recordings; with mimalloc's
# MIMALLOC_PURGE_DELAY=0 it stays flat, so it is freed memory that its allocator keeps, at +30-40 % per
# recording). So a worker that records is replaced after this many runs: ~400 MB per worker at most, for
# a new worker from the fork server (~0.5 s: Rerun's import) every 20 runs.
RECORDED_RUNS_PER_WORKER = 20


def local_executor(jobs: int, runs: list[PlannedRun], store: RunStore, recorder: Recorder | None) -> Iterable[dict]:
    """Yield summaries as local worker processes finish them (in-process for one job, unless it records
    more runs than a process should: see RECORDED_RUNS_PER_WORKER)."""
    record = bool(recorder)
    if in_process(jobs, len(runs), record):
        for run in runs:
            yield execute_run(run.experiment, run.config.model_dump(mode="json"), str(store.root), run.axes, recorder)
        return
    from concurrent.futures import ProcessPoolExecutor  # multiprocessing's import: only where a pool runs

    ctx = pool_context()
    workers, recycle = max(1, min(jobs, len(runs))), RECORDED_RUNS_PER_WORKER if record else None
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, max_tasks_per_child=recycle,
                             initializer=_ignore_sigint) as pool:
        queue = list(runs)
        inflight: set[Future] = set()
        try:
            while queue or inflight:
                while queue and len(inflight) < 2 * workers:  # bounded: the driver never holds the whole grid
                    run = queue.pop(0)
                    inflight.add(
                        pool.submit(
                            execute_run, run.experiment, run.config.model_dump(mode="json"), str(store.root),
                            run.axes, recorder,
                        )
                    )  # fmt: skip
                finished, inflight = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in finished:
                    yield fut.result()
        except BaseException:
            for fut in inflight:
                fut.cancel()
            raise


def in_process(jobs: int, n_runs: int, record: bool) -> bool:
    """Whether local_executor runs these runs in this process (else in a pool of workers)."""
    return n_runs <= 1 or (jobs <= 1 and not (record and n_runs > RECORDED_RUNS_PER_WORKER))


def prestart_workers(jobs: int, n_runs: int) -> None:
    """Start the fork server now if a sweep will likely need a pool (local_executor's condition on the
    planned runs): its imports (~0.7 s: the simulation, MuJoCo) then overlap the driver's planning
    (validating and hashing every run, verifying the store) instead of following it. `repro run` starts
    it earlier still, before its imports (repro.store.pool). If every run turns out to be reused, the idle
    server exits with this process."""
    if jobs > 1 and n_runs > 1:
        start_fork_server()


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the driver: it stops submitting, the runs in flight finish and are kept."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def summary_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per run, flattened for analysis, in a stable order (independent of completion order)."""
    import pandas as pd

    return pd.DataFrame(table_rows(summaries))


def write_experiment_summary(store: RunStore, experiment: str, expected_ids: set[str],
                             summaries: list[dict[str, Any]] | None = None) -> None:  # fmt: skip
    """summary.csv / summary.parquet of the runs this experiment defines now (atomic replace): of the store's
    complete runs, each verified, or, after a sweep, of the `summaries` its driver holds (every run it
    planned: a reused run was verified when planned, a new one has just been written), asking the store
    only for what it may hold otherwise (see _as_stored)."""
    if summaries is None:
        rows = store.experiment_summaries(experiment, expected_ids)  # complete (verified) runs only
    else:
        by_id = {s["run_id"]: s for s in summaries if s["run_id"] in expected_ids}
        rows = [row for s in by_id.values() if (row := _as_stored(store, experiment, s)) is not None]
    write_summary_tables(table_rows(rows), store.root / experiment)


def _as_stored(store: RunStore, experiment: str, summary: dict[str, Any]) -> dict[str, Any] | None:
    """The run's summary as its folder holds it: the one in hand as summary.json reads back (a tuple a list),
    but for a run that failed here (status error: nothing written, a complete folder of an earlier try may
    remain, as with --force) or whose stale metrics could not be recomputed: the store's, if complete."""
    if summary.get("status") == "error" or is_stale(summary):
        rid = summary["run_id"]
        return store.read_summary(experiment, rid) if store.is_complete(experiment, rid) else None
    return json.loads(json.dumps(summary))


def is_failure(summary: dict[str, Any]) -> bool:
    return summary.get("status") in ("error", "diverged")


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


def max_jobs() -> int:
    """The most local workers a sweep starts: one per core (more only compete for the same cores)."""
    return default_jobs()
