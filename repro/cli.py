"""The `repro` command line: thin typer commands that parse, call one function, and report."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

if TYPE_CHECKING:
    from rich.console import Console
    from rich.text import Text as RichText


class _LazyConsole:
    """A rich Console made on first use: a one-run `repro run` prints only at its end, by when its
    progress bar has imported rich beside the physics (repro.progress), off the command's critical path."""

    def __init__(self, **kwargs: Any):
        self._kwargs, self._console = kwargs, None

    def get(self) -> Console:
        if self._console is None:
            from rich.console import Console

            self._console = Console(**self._kwargs)
        return self._console

    def __getattr__(self, name: str) -> Any:
        return getattr(self.get(), name)


def _real(console: Console) -> Console:
    """The Console itself, for a function given one (rich also uses it as a context manager)."""
    return console.get() if isinstance(console, _LazyConsole) else console


def Text(*args: Any, **kwargs: Any) -> RichText:  # noqa: N802 - rich's Text, imported on first use
    from rich.text import Text

    return Text(*args, **kwargs)


app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
err: Console = _LazyConsole(stderr=True)  # type: ignore[assignment]
out: Console = _LazyConsole()  # type: ignore[assignment]

DEFAULT_RUNS = Path("runs")


def _fail(message: str, code: int = 2) -> None:
    for line in message.splitlines():
        err.print(Text("error: ", style="red") + Text(line), highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _unwritable(folder: Path) -> str | None:
    """Why a folder cannot be made or written, checked without writing anything (None: it can)."""
    import os

    path = folder
    while not path.exists():
        if path.parent == path:
            break
        path = path.parent
    if not path.is_dir():
        return "Not a directory"
    if not os.access(path, os.W_OK | os.X_OK):
        return "Permission denied"
    return None


@app.command()
def run(
    experiment: Annotated[str, typer.Argument(help="experiment name in experiments/ or a path to a .yaml file")],
    out_dir: Annotated[Path, typer.Option("--out", help="run store folder")] = DEFAULT_RUNS,
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", help="parallel runs (default and most: cores)")] = None,
    force: Annotated[bool, typer.Option("--force", help="rerun runs that exist")] = False,
    duration: Annotated[Optional[float], typer.Option(help="override base.duration [s]")] = None,
    seeds: Annotated[Optional[int], typer.Option(help="sweep seeds 0..N-1 (at most 1000)")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="dotted.path=value (repeatable)")] = None,
    record: Annotated[bool, typer.Option("--record/--no-record", help="write recording.rrd per run")] = True,
    executor: Annotated[str, typer.Option(help="local | ray")] = "local",
    address: Annotated[Optional[str], typer.Option(help="Ray cluster address (auto | HOST:PORT)")] = None,
    max_runs: Annotated[Optional[int], typer.Option("--max-runs", help="refuse sweeps above this many runs (default 10000)")] = None,
) -> None:
    """Run an experiment (all its sweep points) into the run store; finished runs are reused, damaged ones redone."""
    import os
    import sys

    if "mujoco" not in sys.modules:  # runs never render: no OpenGL backend to import (here and in the workers)
        os.environ["MUJOCO_GL"] = "disable"
    from repro.api import Interrupted, run_experiment
    from repro.config.experiment import MAX_RUNS
    from repro.config.files import ConfigError
    from repro.store.execute import default_jobs, max_jobs

    if jobs is not None and jobs < 1:
        _fail(f"--jobs {jobs}: must be at least 1")
    if max_runs is not None and max_runs < 1:
        _fail(f"--max-runs {max_runs}: must be at least 1")
    if jobs is not None and jobs > max_jobs() and not address:
        err.print(Text(f"note: --jobs {jobs}: using {max_jobs()} workers (one per core of this machine)"),
                  highlight=False, soft_wrap=True)
        jobs = max_jobs()
    try:
        outcomes = run_experiment(
            experiment, out_dir, jobs or default_jobs(), force=force, record=record, duration=duration,
            seeds=seeds, sets=set_, executor=executor, address=address,
            max_runs=max_runs or MAX_RUNS,
        )  # fmt: skip
    except ConfigError as exc:
        _fail(str(exc))
    except Interrupted as exc:
        err.print(Text(str(exc)), highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    except KeyboardInterrupt:  # a second Ctrl-C while the runs in flight finish
        err.print(Text("interrupted: rerun to resume"), highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    except (ImportError, ConnectionError, ValueError, OSError) as exc:
        _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    failed = []
    for o in outcomes:
        falls = sum(1 for s in o.summaries if s.get("fell"))
        out.print(
            Text(f"{o.experiment}: {o.total} runs ({o.ran} simulated, {o.reused} reused"
                 f"{f', {o.recomputed} with metrics recomputed' if o.recomputed else ''}), {falls} fell, "
                 f"{len(o.failed)} failed -> {out_dir / o.experiment}"),
            highlight=False, soft_wrap=True,
        )  # fmt: skip
        failed.extend(o.failed)
    if failed:
        for s in failed:
            err.print(
                Text("failed: ", style="red") + Text(f"{s['experiment']}/{s['run_id']}: {s.get('error')}"),
                highlight=False, soft_wrap=True,
            )  # fmt: skip
        raise typer.Exit(1)


@app.command()
def validate(files: Annotated[list[str], typer.Argument(help="experiment files or names")]) -> None:
    """Check experiment files; one line per problem, exit 2 if any."""
    from repro.api import validate_files

    problems = validate_files(files)
    if problems:
        _fail("\n".join(problems))
    out.print(f"{len(files)} file(s) valid")


@app.command()
def schema() -> None:
    """Print the JSON Schema of experiment files (for editor completion)."""
    from repro.config.schema import ExperimentConfig

    print(json.dumps(ExperimentConfig.model_json_schema(), indent=2))


@app.command("list")
def list_() -> None:
    """The experiments in experiments/ with their descriptions and run counts (an invalid file is shown as such)."""
    from rich.table import Table

    from repro.api import resolve_experiments
    from repro.config.experiment import grid_size, list_experiments, load_experiment
    from repro.config.files import ConfigError

    table = Table("experiment", "runs", "description")
    for path in list_experiments():
        try:
            desc = Text(load_experiment(path.stem).description)
            n = str(sum(grid_size(e) for e in resolve_experiments(path.stem)))
        except ConfigError as exc:
            n, desc = "-", Text("invalid: ", style="red") + Text(str(exc).splitlines()[0])
        table.add_row(Text(path.stem), n, desc)
    out.print(table)


@app.command()
def assumptions(as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Every value the paper leaves out, with the reason for our choice."""
    from dataclasses import asdict

    from rich.table import Table

    from repro.assumptions import ASSUMPTIONS

    if as_json:
        print(json.dumps([asdict(a) for a in ASSUMPTIONS], indent=2))
        return
    table = Table("key", "topic", "our value", "the paper", "why", show_lines=True)
    for a in ASSUMPTIONS:
        table.add_row(a.key, a.topic, a.value, a.paper, a.reason)
    out.print(table)


@app.command()
def tune(
    spec: Annotated[str, typer.Argument(help="tuning spec name in experiments/tune/ or a path to a .yaml file")],
    trials: Annotated[Optional[int], typer.Option(help="completed trials of the study (default: the spec's)")] = None,
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", help="parallel runs (default and most: cores)")] = None,
    executor: Annotated[str, typer.Option(help="local | ray")] = "local",
    address: Annotated[Optional[str], typer.Option(help="Ray cluster address (auto | HOST:PORT)")] = None,
    study_dir: Annotated[Optional[Path], typer.Option("--study-dir", help="SQLite study folder (default: OUT/.tune)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", help="run store folder")] = DEFAULT_RUNS,
    gains_dir: Annotated[Optional[Path], typer.Option("--gains-dir", help="where the overlay goes (default: experiments/gains)")] = None,
) -> None:
    """Tune a controller with Optuna on training seeds; resumes a killed study; writes experiments/gains/tuned-SPEC.yaml."""
    from repro.config.files import ConfigError
    from repro.store.execute import default_jobs, max_jobs

    if jobs is not None and jobs < 1:
        _fail(f"--jobs {jobs}: must be at least 1")
    workers = (jobs or default_jobs()) if address else min(jobs or default_jobs(), max_jobs())  # as `repro run`
    try:
        from repro.tune import tune as run_tune

        lines = run_tune(spec, out_dir, workers, trials, study_dir, executor, address, gains_dir, _real(err))
    except ConfigError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        err.print(Text("interrupted: rerun `repro tune` to resume"), highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    except (ImportError, ConnectionError, ValueError, OSError) as exc:
        _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    for line in lines:
        out.print(Text(line), highlight=False, soft_wrap=True)


# --- commands of the recording, report and benchmark modules (each imports its module lazily) ---


@app.command()
def view(
    target: Annotated[str, typer.Argument(help="run folder, <experiment>/<run_id>, run_id prefix, or experiment (all its runs)")],
    runs_dir: Annotated[Path, typer.Option("--runs", help="run store folder (the --out of repro run)")] = DEFAULT_RUNS,
    web: Annotated[bool, typer.Option("--web", help="serve the web viewer on 127.0.0.1 instead of the native viewer")] = False,
) -> None:
    """Open the Rerun viewer on the recording of a run, or on all runs of an experiment together."""
    from repro.config.files import ConfigError
    from repro.record.view import view_target

    try:
        view_target(target, runs_dir, web)
    except ConfigError as exc:
        _fail(str(exc))


@app.command()
def report(
    runs_dir: Annotated[Path, typer.Option("--runs", help="run store folder (the --out of repro run)")] = DEFAULT_RUNS,
    out_dir: Annotated[Path, typer.Option("--out", help="report folder: REPORT.md, figures/, tables/")] = Path("reports"),
    skip_damaged: Annotated[bool, typer.Option("--skip-damaged", help="leave damaged runs out instead of refusing")] = False,
) -> None:
    """Build the report (figures, tables, claims) from stored runs; simulates nothing, never reads a damaged run."""
    from repro.report.build import build_report
    from repro.report.claims import ClaimError
    from repro.report.data import EXPERIMENTS
    from repro.report.sensitivity import EXPERIMENTS as SENSITIVITY_EXPERIMENTS
    from repro.store.verify import has_runs, report_problems

    if not runs_dir.is_dir():
        _fail(f"{runs_dir}: no such run store (make runs with `repro run paper --out {runs_dir}`)")
    if (problem := _unwritable(out_dir)) is not None:
        _fail(f"--out {out_dir}: cannot write the report ({problem})")
    experiments = {**EXPERIMENTS, **SENSITIVITY_EXPERIMENTS}
    if not has_runs(runs_dir, experiments):
        _fail(f"{runs_dir}: no runs of the report's experiments in this store, nothing written "
              f"(make them with `repro run paper --out {runs_dir}`)")
    damaged = report_problems(runs_dir, experiments)
    if damaged and not skip_damaged:
        hint = f"damaged, nothing written: `repro verify --runs {runs_dir} --repair`, or --skip-damaged"
        _fail("\n".join(f"{p.line()} ({hint})" for p in damaged))
    for p in damaged:
        err.print(Text("skipped damaged: ", style="yellow") + Text(p.line()), highlight=False, soft_wrap=True)
    from repro.store.refresh import refresh_store
    from repro.store.execute import default_jobs

    recomputed = refresh_store(runs_dir, jobs=default_jobs())  # summaries of an older metric version
    if recomputed:
        out.print(f"recomputed the metrics of {recomputed} runs from their stored tables", highlight=False)
    try:
        result = build_report(runs_dir, out_dir)
    except ClaimError as exc:
        _fail(str(exc))
    except OSError as exc:
        where = Path(exc.filename) if getattr(exc, "filename", None) else None
        if where is not None and runs_dir.resolve() in where.resolve().parents:
            _fail(f"{where}: cannot be read ({exc.strerror or exc}); check the store with `repro verify --runs {runs_dir}`")
        _fail(f"--out {out_dir}: cannot write the report ({exc.strerror or exc})")
    out.print(Text(f"wrote {result.report} ({len(result.figures)} figures, {len(result.written)} files in {out_dir})"),
              highlight=False, soft_wrap=True)
    for c in result.claims:
        out.print(Text(f"  {c.id}: {c.verdict}"), highlight=False)
    for m in result.missing:
        err.print(Text("missing: ", style="yellow") + Text(m.line()), highlight=False, soft_wrap=True)


@app.command()
def verify(
    runs_dir: Annotated[Path, typer.Option("--runs", help="run store folder (the --out of repro run)")] = DEFAULT_RUNS,
    repair: Annotated[bool, typer.Option("--repair", help="redo damaged runs, rebuild damaged tables, remove stale temporaries")] = False,
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", help="parallel reruns with --repair (default: 1)")] = None,
) -> None:
    """Check every run folder of a store against its manifest, and every experiment table; exit 1 if damaged."""
    from repro.store.execute import max_jobs
    from repro.store.verify import check_store, repair_store

    if not runs_dir.is_dir():
        _fail(f"{runs_dir}: no such run store")
    if jobs is not None and jobs < 1:
        _fail(f"--jobs {jobs}: must be at least 1")
    check = check_store(runs_dir)
    for p in check.problems:
        err.print(Text("damaged: ", style="red") + Text(p.line()), highlight=False, soft_wrap=True)
    n_tables = sum(len(v) for v in check.damaged_tables.values())
    out.print(Text(f"{runs_dir}: {check.verified} runs verified, {len(check.damaged_runs)} damaged, "
                   f"{n_tables} damaged tables, {len(check.stale_temporaries)} stale temporary folders"),
              highlight=False, soft_wrap=True)  # fmt: skip
    if not repair:
        if not check.ok:
            err.print(Text(f"repair with `repro verify --runs {runs_dir} --repair`"), highlight=False, soft_wrap=True)
            raise typer.Exit(1)
        return
    try:
        from repro.api import recorder

        rep = repair_store(check, jobs=min(jobs or 1, max_jobs()), recorder=recorder())
    except KeyboardInterrupt:
        err.print(Text("interrupted: rerun `repro verify --repair` to resume"), highlight=False)
        raise typer.Exit(130)
    for name in rep.redone:
        out.print(Text(f"redone: {name}"), highlight=False, soft_wrap=True)
    for exp in rep.tables:
        out.print(Text(f"rebuilt: {runs_dir / exp}/summary.parquet, summary.csv"), highlight=False, soft_wrap=True)
    for line in rep.failed:
        err.print(Text("not repaired: ", style="red") + Text(line), highlight=False, soft_wrap=True)
    if rep.cleaned:
        out.print(Text(f"removed {rep.cleaned} stale temporary folders"), highlight=False)
    if rep.failed:
        raise typer.Exit(1)


@app.command()
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="tiny sizes: checks that it works, measures little")] = False,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="also write the figures to this file")] = None,
) -> None:
    """Speed and scale: mj_step rate, loop overhead, recording cost, timestep study, workers, memory."""
    from repro.bench import run_bench
    from repro.bench_table import print_bench

    results = run_bench(quick=quick)
    print_bench(results, _real(out))
    if json_out is not None:
        json_out.write_text(json.dumps(results, indent=2))


def main() -> None:  # pragma: no cover
    """The `repro` command (repro.entry.main: what the process does before the imports and at its exit)."""
    from repro.entry import main as entry

    entry()


if __name__ == "__main__":  # python -m repro.cli
    main()
