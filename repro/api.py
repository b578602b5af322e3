"""What the CLI commands call: one function per command, no typer here (usable from notebooks)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterable

from repro.config.experiment import MAX_RUNS, PlannedRun, expand, grid_size, load_experiment, with_overrides
from repro.config.files import ConfigError
from repro.config.schema import ExperimentConfig, missing_engine
from repro.collector import settle
from repro.store.refresh import refresh_summaries
from repro.progress import RunsProgress
from repro.store.execute import (
    ExperimentOutcome,
    in_process,
    is_failure,
    local_executor,
    plan_pending,
    prestart_workers,
    write_experiment_summary,
)
from repro.store.runstore import MANIFEST_FILE, RunStore, run_id

if TYPE_CHECKING:
    from rich.console import Console


class Interrupted(Exception):
    """Ctrl-C during a sweep: the runs finished so far are kept (a rerun resumes)."""

    def __init__(self, finished: int, total: int):
        super().__init__(f"interrupted: {finished} runs finished, rerun to resume")
        self.finished, self.total = finished, total


def resolve_experiments(
    name: str,
    duration: float | None = None,
    seeds: int | None = None,
    sets: list[str] | None = None,
    max_runs: int = MAX_RUNS,
) -> list[ExperimentConfig]:
    """The experiment and, depth first, the experiments it includes; overrides apply to each.

    Include cycles are refused by load_experiment (which validates the whole include tree first)."""
    seen: dict[str, ExperimentConfig] = {}
    visited: set[str] = set()
    root = load_experiment(name, max_runs)  # validates every included file, refuses cycles

    def visit(exp: ExperimentConfig) -> None:
        for inc in exp.include:
            if inc not in visited:
                visited.add(inc)
                visit(load_experiment(inc, max_runs))
        if exp.name not in seen and (exp.axes or not exp.include):  # an include-only file has no runs
            seen[exp.name] = with_overrides(exp, duration, seeds, sets, max_runs)

    visit(root)
    return list(seen.values())


def run_experiment(
    name: str,
    out: Path,
    jobs: int,
    force: bool = False,
    record: bool = True,
    duration: float | None = None,
    seeds: int | None = None,
    sets: list[str] | None = None,
    executor: str = "local",
    address: str | None = None,
    console: Console | None = None,
    max_runs: int = MAX_RUNS,
) -> list[ExperimentOutcome]:
    """Run every planned run that is not complete in the store. A damaged run (its manifest does not verify)
    is redone, and said so on the console (default: stderr). Ctrl-C raises Interrupted once the runs in
    flight are written."""
    store = RunStore(out)
    experiments = resolve_experiments(name, duration, seeds, sets, max_runs)
    total = sum(grid_size(exp) for exp in experiments)
    if total > max_runs:
        raise ConfigError(f"{name}: {total} runs over its included experiments "
                          f"({', '.join(f'{e.name} {grid_size(e)}' for e in experiments)}), "
                          f"more than the limit of {max_runs} (raise it with --max-runs)")
    if executor == "local":
        prestart_workers(jobs, total)  # the workers' imports run beside the planning below
    store.prepare()
    planned: list[PlannedRun] = [run for exp in experiments for run in expand(exp, max_runs=max_runs)]
    for exp in experiments:
        store.prepare_experiment(exp.name)
        store.clean_temporaries(exp.name)
    pending, done, damaged = plan_pending(planned, store, force)
    settle()  # the command's imports and planning are done: the garbage collector back on (repro.collector)
    for engine in sorted({run.config.physics.engine for run in pending}):  # before any run starts
        if (missing := missing_engine(engine)) is not None:
            n = sum(run.config.physics.engine == engine for run in pending)
            raise ConfigError(f"{name}: {n} runs to do with physics.engine '{engine}', which {missing}")
    if damaged:
        from rich.console import Console
        from rich.text import Text

        console = console or Console(stderr=True)
        for d in damaged:
            console.print(Text("redoing damaged run ", style="yellow") + Text(d.line()), highlight=False, soft_wrap=True)
    done, recomputed = refresh_summaries(store.root, done, jobs)  # a metric change re-simulates nothing
    outcomes = {
        exp.name: ExperimentOutcome(exp.name, total=0, reused=0, ran=0) for exp in experiments
    }
    for run in planned:
        outcomes[run.experiment].total += 1
    for s in done:
        outcomes[s["experiment"]].reused += 1
        outcomes[s["experiment"]].recomputed += s["run_id"] in recomputed
        outcomes[s["experiment"]].summaries.append(s)
        if is_failure(s):
            outcomes[s["experiment"]].failed.append(s)

    if pending:
        try:
            results = _executor(executor, jobs, pending, store, recorder() if record else None, address)
            here = executor == "local" and in_process(jobs, len(pending), record)  # the bar beside its physics
            with RunsProgress(f"{name}: runs", len(planned), len(done), console, beside_physics=here) as progress:
                for summary in results:
                    o = outcomes[summary["experiment"]]
                    o.ran += 1
                    o.summaries.append(summary)
                    if is_failure(summary):
                        o.failed.append(summary)
                    progress.advance()
        except KeyboardInterrupt:  # the pool has let the runs in flight finish: count what is in the store
            finished = sum(1 for r in planned if (store.run_dir(r.experiment, run_id(r.config)) / MANIFEST_FILE).is_file())
            _write_summaries(store, experiments, planned)
            raise Interrupted(finished, len(planned)) from None
    _write_summaries(store, experiments, planned, outcomes)
    return list(outcomes.values())


def _write_summaries(store: RunStore, experiments: list[ExperimentConfig], planned: list[PlannedRun],
                     outcomes: dict[str, ExperimentOutcome] | None = None) -> None:  # fmt: skip
    """Each experiment's table: of the summaries in hand after a whole sweep, else (interrupted) of what the
    store holds, verified."""
    for exp in experiments:
        ids = {run_id(r.config) for r in planned if r.experiment == exp.name}
        write_experiment_summary(store, exp.name, ids, None if outcomes is None else outcomes[exp.name].summaries)


def recorder():
    """The writer of a run's recording.rrd, passed to the store (which does not import the recording)."""
    from repro.record.recording import write_recording

    return write_recording


def _executor(kind: str, jobs: int, runs: list[PlannedRun], store: RunStore, recorder, address: str | None):
    if kind == "local":
        return local_executor(jobs, runs, store, recorder)
    if kind == "ray":
        from repro.store.ray_executor import ray_executor

        return ray_executor(jobs, runs, store, recorder, address)
    raise ValueError(f"unknown executor '{kind}' (known: local, ray)")


def validate_files(files: Iterable[str]) -> list[str]:
    """One message line per problem over all files; empty when every file is valid."""
    from repro.config.files import ConfigError

    problems: list[str] = []
    for f in files:
        try:
            load_experiment(f)
        except ConfigError as exc:
            problems.extend(str(exc).splitlines())
    return problems
