"""What the CLI commands call: one function per command, no typer here (usable from notebooks)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from repro.config.experiment import PlannedRun, expand, load_experiment, with_overrides
from repro.config.schema import ExperimentConfig
from repro.store.execute import (
    ExperimentOutcome,
    is_failure,
    local_executor,
    plan_pending,
    write_experiment_summary,
)
from repro.store.runstore import RunStore, run_id


def resolve_experiments(
    name: str, duration: float | None = None, seeds: int | None = None, sets: list[str] | None = None
) -> list[ExperimentConfig]:
    """The experiment and, depth first, the experiments it includes; overrides apply to each."""
    seen: dict[str, ExperimentConfig] = {}

    def visit(n: str) -> None:
        exp = load_experiment(n)
        for inc in exp.include:
            visit(inc)
        if exp.name not in seen and (exp.sweep or not exp.include):
            seen[exp.name] = with_overrides(exp, duration, seeds, sets)

    visit(name)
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
) -> list[ExperimentOutcome]:
    console = console or Console(stderr=True)
    store = RunStore(out)
    experiments = resolve_experiments(name, duration, seeds, sets)
    store.prepare()
    planned: list[PlannedRun] = [run for exp in experiments for run in expand(exp)]
    for exp in experiments:
        store.clean_temporaries(exp.name)
    pending, done = plan_pending(planned, store, force)
    outcomes = {
        exp.name: ExperimentOutcome(exp.name, total=0, reused=0, ran=0) for exp in experiments
    }
    for run in planned:
        outcomes[run.experiment].total += 1
    for s in done:
        outcomes[s["experiment"]].reused += 1
        outcomes[s["experiment"]].summaries.append(s)
        if is_failure(s):
            outcomes[s["experiment"]].failed.append(s)

    if pending:
        results = _executor(executor, jobs, pending, store, record, address)
        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("elapsed"), TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
            console=console, transient=False,
        ) as progress:  # fmt: skip
            task = progress.add_task(f"{name}: runs", total=len(planned), completed=len(done))
            for summary in results:
                o = outcomes[summary["experiment"]]
                o.ran += 1
                o.summaries.append(summary)
                if is_failure(summary):
                    o.failed.append(summary)
                progress.advance(task)
    for exp in experiments:
        ids = {run_id(r.config) for r in planned if r.experiment == exp.name}
        write_experiment_summary(store, exp.name, ids)
    return list(outcomes.values())


def _executor(kind: str, jobs: int, runs: list[PlannedRun], store: RunStore, record: bool, address: str | None):
    if kind == "local":
        return local_executor(jobs, runs, store, record)
    if kind == "ray":
        from repro.store.ray_executor import ray_executor

        return ray_executor(jobs, runs, store, record, address)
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
