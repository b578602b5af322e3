"""The `repro` command line: thin typer commands that parse, call one function, and report."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
err = Console(stderr=True)
out = Console()

DEFAULT_RUNS = Path("runs")


def _fail(message: str, code: int = 2) -> None:
    for line in message.splitlines():
        err.print(Text("error: ", style="red") + Text(line), highlight=False, soft_wrap=True)
    raise typer.Exit(code)


@app.command()
def run(
    experiment: Annotated[str, typer.Argument(help="experiment name in experiments/ or a path to a .yaml file")],
    out_dir: Annotated[Path, typer.Option("--out", help="run store folder")] = DEFAULT_RUNS,
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", help="parallel runs (default: cores)")] = None,
    force: Annotated[bool, typer.Option("--force", help="rerun runs that exist")] = False,
    duration: Annotated[Optional[float], typer.Option(help="override base.duration [s]")] = None,
    seeds: Annotated[Optional[int], typer.Option(help="sweep seeds 0..N-1")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="dotted.path=value (repeatable)")] = None,
    record: Annotated[bool, typer.Option("--record/--no-record", help="write recording.rrd per run")] = True,
    executor: Annotated[str, typer.Option(help="local | ray")] = "local",
    address: Annotated[Optional[str], typer.Option(help="Ray cluster address (auto | HOST:PORT)")] = None,
) -> None:
    """Run an experiment (all its sweep points) into the run store; finished runs are reused."""
    from repro.api import run_experiment
    from repro.config.files import ConfigError
    from repro.store.execute import default_jobs

    if jobs is not None and jobs < 1:
        _fail(f"--jobs {jobs}: must be at least 1")
    try:
        outcomes = run_experiment(
            experiment, out_dir, jobs or default_jobs(), force=force, record=record, duration=duration,
            seeds=seeds, sets=set_, executor=executor, address=address, console=err,
        )  # fmt: skip
    except ConfigError as exc:
        _fail(str(exc))
    except (ImportError, ConnectionError, ValueError) as exc:
        _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    failed = []
    for o in outcomes:
        falls = sum(1 for s in o.summaries if s.get("fell"))
        out.print(
            f"{o.experiment}: {o.total} runs ({o.ran} simulated, {o.reused} reused), {falls} fell, "
            f"{len(o.failed)} failed -> {out_dir / o.experiment}",
            highlight=False,
        )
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
    """The experiments in experiments/ with their descriptions and run counts."""
    from repro.api import resolve_experiments
    from repro.config.experiment import expand, list_experiments
    from repro.config.files import ConfigError

    table = Table("experiment", "runs", "description")
    for path in list_experiments():
        try:
            exps = resolve_experiments(path.stem)
            n = sum(len(expand(e)) for e in exps)
            from repro.config.experiment import load_experiment

            desc = load_experiment(path.stem).description
        except ConfigError as exc:
            n, desc = "-", f"[red]invalid:[/red] {str(exc).splitlines()[0]}"
        table.add_row(path.stem, str(n), desc)
    out.print(table)


@app.command()
def assumptions(as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Every value the paper leaves out, with the reason for our choice."""
    from dataclasses import asdict

    from repro.assumptions import ASSUMPTIONS

    if as_json:
        print(json.dumps([asdict(a) for a in ASSUMPTIONS], indent=2))
        return
    table = Table("key", "topic", "our value", "the paper", "why", show_lines=True)
    for a in ASSUMPTIONS:
        table.add_row(a.key, a.topic, a.value, a.paper, a.reason)
    out.print(table)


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
) -> None:
    """Build the report (figures, tables, claims) from stored runs; simulates nothing."""
    from repro.report.build import build_report
    from repro.report.claims import ClaimError

    if not runs_dir.is_dir():
        _fail(f"{runs_dir}: no such run store (make runs with `repro run paper --out {runs_dir}`)")
    try:
        result = build_report(runs_dir, out_dir)
    except ClaimError as exc:
        _fail(str(exc))
    except OSError as exc:
        _fail(f"--out {out_dir}: cannot write the report ({exc.strerror or exc})")
    out.print(f"wrote {result.report} ({len(result.figures)} figures, {len(result.written)} files in {out_dir})",
              highlight=False)
    for c in result.claims:
        out.print(f"  {c.id}: {c.verdict}", highlight=False)
    for m in result.missing:
        err.print(f"[yellow]missing:[/yellow] {m.line()}", highlight=False, soft_wrap=True)


@app.command()
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="tiny sizes: checks that it works, measures little")] = False,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="also write the figures to this file")] = None,
) -> None:
    """Speed and scale: mj_step rate, loop overhead, recording cost, timestep study, workers, memory."""
    from repro.bench import run_bench
    from repro.bench_table import print_bench

    results = run_bench(quick=quick)
    print_bench(results, out)
    if json_out is not None:
        json_out.write_text(json.dumps(results, indent=2))


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # python -m repro.cli
    main()
