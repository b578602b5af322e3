"""`repro tune`: equal-budget tuning of a controller's free values with Optuna (issue 15).

`spec` (the YAML tuning spec), `objective` (a trial's runs and its value), `study` (the Optuna study on
SQLite, trials executed by the sweep executors) and `overlay` (best parameters, trials and importances
written as committed data). `tune` is what the command line calls."""

from __future__ import annotations

import time
from pathlib import Path

from rich.console import Console


def tune(spec_name: str, out: Path, jobs: int, trials: int | None = None, study_dir: Path | None = None,
         executor: str = "local", address: str | None = None, gains_dir: Path | None = None,
         console: Console | None = None) -> list[str]:
    """Run (or resume) the study and write its results; returns the lines to print."""
    from repro.tune.overlay import write_results
    from repro.tune.spec import load_spec, with_trials
    from repro.tune.study import default_study_dir, evaluate_params, run_study, study_path

    spec = with_trials(load_spec(spec_name), trials)
    study_dir = Path(study_dir) if study_dir is not None else default_study_dir(out)
    started = time.perf_counter()
    res = run_study(spec, Path(out), jobs, study_dir, executor, address, console)
    minutes = (time.perf_counter() - started) / 60
    hand = evaluate_params(spec, {}, Path(out), jobs, executor, address)  # the schema defaults, same runs
    kwargs = {} if gains_dir is None else {"gains_dir": gains_dir}
    written = write_results(spec, res.study, study_dir, hand_picked=hand, **kwargs)
    return [
        f"{spec.name}: {res.completed} completed trials ({res.ran_trials} now"
        f"{f', {res.recovered} interrupted trials retried' if res.recovered else ''}), {spec.runs_per_trial} runs "
        f"per trial ({res.runs_simulated} simulated, {res.runs_reused} reused), {minutes:.1f} min; "
        f"best {res.study.best_value:.5g} (trial {res.study.best_trial.number}); hand-picked gains {hand:.5g}",
        f"study: {study_path(study_dir, spec)} (optuna-dashboard sqlite:///{study_path(study_dir, spec)})",
        f"wrote {written.overlay}, {written.trials.name}, {written.importance.name}",
    ]
