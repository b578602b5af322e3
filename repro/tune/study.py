"""The study runner: Optuna (TPE, seeded) on an SQLite database under the run store.

Trials are asked `spec.batch` at a time; the runs of a batch go to the sweep executors together (local
process pool or Ray), so trials run in parallel and every run is an ordinary cached run in the store
(`<store>/tune-<spec>/<run_id>`). A killed `repro tune` resumes: completed trials stay in the database,
a trial left RUNNING by a dead process is marked FAIL and its parameters are asked again (its finished
runs are reused from the store), and the study goes on until it has `trials` completed trials.

The sampler is reseeded per trial with (sampler_seed, trial number), so a trial's suggestion depends on
the seed and the history only: the same spec and seed give the same sequence when a study is stopped and
resumed between completed trials (a trial killed mid-run is asked again, and later suggestions then differ).
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import optuna
from optuna.trial import TrialState
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from repro.config.experiment import PlannedRun
from repro.store.execute import plan_pending, write_experiment_summary
from repro.store.runstore import RunStore, run_id
from repro.tune.objective import TrialFailed, store_experiment, trial_runs, trial_value
from repro.tune.spec import TuneSpec

N_STARTUP_TRIALS = 10  # random (seeded) trials before TPE models the history: Optuna's default

optuna.logging.set_verbosity(optuna.logging.WARNING)
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def spec_digest(spec: TuneSpec) -> str:
    """What a study's trials depend on (not `trials`: more trials extend the same study)."""
    data = spec.model_dump(mode="json", exclude={"trials", "description"})
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def default_study_dir(out: Path) -> Path:
    """Inside the run store, hidden from its experiment listing (a folder with a dot is not an experiment)."""
    return Path(out) / ".tune"


def study_path(study_dir: Path, spec: TuneSpec) -> Path:
    return Path(study_dir) / f"{spec.name}.db"


def sampler_for(spec: TuneSpec, number: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.TPESampler(seed=(spec.sampler_seed * 1_000_003 + number) % 2**32,
                                      n_startup_trials=N_STARTUP_TRIALS, constant_liar=True)


def open_study(spec: TuneSpec, study_dir: Path) -> optuna.Study:
    """Create or load the study; refuse one made from a different spec (its trials would not compare)."""
    path = study_path(study_dir, spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.RDBStorage(f"sqlite:///{path}", engine_kwargs={"connect_args": {"timeout": 60}})
    study = optuna.create_study(storage=storage, study_name=spec.name, direction=spec.objective.direction,
                                sampler=sampler_for(spec, 0), load_if_exists=True)
    digest = study.user_attrs.get("spec_digest")
    if digest is None:
        study.set_user_attr("spec_digest", spec_digest(spec))
        study.set_user_attr("controller", spec.controller)
    elif digest != spec_digest(spec):
        from repro.config.files import ConfigError

        raise ConfigError(f"{path}: study '{spec.name}' was made from another version of the spec "
                          "(space, training or objective changed); delete the database or rename the spec")
    return study


def _alive(trial: optuna.trial.FrozenTrial) -> bool:
    pid, host = trial.user_attrs.get("pid"), trial.user_attrs.get("host")
    if pid is None or host != socket.gethostname():
        return False
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, PermissionError, ValueError):
        return False
    return int(pid) != os.getpid()  # this process runs none yet: a trial with its pid is stale


def recover(study: optuna.Study) -> int:
    """Trials left RUNNING by a dead process: FAIL, their parameters queued again. Returns how many."""
    n = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if _alive(t):
            continue
        study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        if t.params:  # killed after its suggestion (not between ask and suggest): ask that point again
            study.enqueue_trial(t.params, user_attrs={"retry_of": t.number})
        n += 1
    return n


@dataclass
class TuneResult:
    study: optuna.Study
    completed: int
    ran_trials: int
    recovered: int
    runs_simulated: int
    runs_reused: int


Executor = Callable[[int, list[PlannedRun], RunStore, bool], Iterable[dict]]


def _executor(kind: str, address: str | None) -> Executor:
    if kind == "local":
        from repro.store.execute import local_executor

        return local_executor
    if kind == "ray":
        from repro.store.ray_executor import ray_executor

        return lambda jobs, runs, store, record: ray_executor(jobs, runs, store, record, address)
    raise ValueError(f"unknown executor '{kind}' (known: local, ray)")


def ask(study: optuna.Study, spec: TuneSpec) -> optuna.Trial:
    """One trial, its parameters suggested with the sampler seeded for its number."""
    number = len(study.get_trials(deepcopy=False))
    study.sampler = sampler_for(spec, number)
    trial = study.ask()
    trial.set_user_attr("pid", os.getpid())
    trial.set_user_attr("host", socket.gethostname())
    for path, p in spec.space.items():
        if p.choices is not None:
            trial.suggest_categorical(path, p.choices)
        else:
            trial.suggest_float(path, p.low, p.high, log=p.log)
    return trial


def run_study(spec: TuneSpec, out: Path, jobs: int, study_dir: Path | None = None, executor: str = "local",
              address: str | None = None, console: Console | None = None) -> TuneResult:
    """Run trials until the study has spec.trials completed ones."""
    console = console or Console(stderr=True)
    study = open_study(spec, study_dir or default_study_dir(out))
    recovered = recover(study)
    store = RunStore(Path(out))
    store.prepare()
    exp = store_experiment(spec)
    store.prepare_experiment(exp)
    store.clean_temporaries(exp)
    execute = _executor(executor, address)
    ran_trials = simulated = reused = 0

    def completed() -> list[optuna.trial.FrozenTrial]:
        return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))

    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("elapsed"),
                  TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(), console=console) as progress:
        def describe() -> str:
            done = completed()
            best = f"best {study.best_value:.4g}" if done else "best –"
            return f"tune {spec.name} ({spec.runs_per_trial} runs/trial): {best}"

        task = progress.add_task(describe(), total=spec.trials, completed=min(len(completed()), spec.trials))
        while (left := spec.trials - len(completed())) > 0:
            trials = [ask(study, spec) for _ in range(min(spec.batch, left))]
            planned = {t.number: trial_runs(spec, t.params) for t in trials}
            unique: dict[str, PlannedRun] = {}
            for runs in planned.values():
                for r in runs:
                    unique.setdefault(run_id(r.config), r)
            pending, done, _ = plan_pending(list(unique.values()), store, force=False)
            by_id = {s["run_id"]: s for s in done}
            reused += len(done)
            for s in execute(jobs, pending, store, False):
                by_id[s["run_id"]] = s
                simulated += 1
            for t in trials:
                summaries = [by_id[run_id(r.config)] for r in planned[t.number] if run_id(r.config) in by_id]
                try:
                    value = trial_value(summaries, spec.objective, len(planned[t.number]))
                except TrialFailed as exc:
                    console.print(f"trial {t.number} failed: {exc}", highlight=False, soft_wrap=True)
                    study.tell(t, state=TrialState.FAIL)
                    continue
                study.tell(t, value)
                ran_trials += 1
            progress.update(task, description=describe(), completed=min(len(completed()), spec.trials))
    ids = {run_id(r.config) for t in completed() for r in trial_runs(spec, t.params)}
    write_experiment_summary(store, exp, ids)
    return TuneResult(study, len(completed()), ran_trials, recovered, simulated, reused)


def evaluate_params(spec: TuneSpec, params: dict[str, Any], out: Path, jobs: int, executor: str = "local",
                    address: str | None = None) -> float:
    """The objective of one point on the training runs, outside the study (e.g. the hand-picked gains: {})."""
    store = RunStore(Path(out))
    runs = trial_runs(spec, params)
    pending, done, _ = plan_pending(runs, store, force=False)
    summaries = done + list(_executor(executor, address)(jobs, pending, store, False))
    return trial_value(summaries, spec.objective, len(runs))


def trials_frame(study: optuna.Study, hand_picked: float | None = None):
    """Completed trials in order, with the best value so far (the tuning curve) and the objective of the
    hand-picked gains on the same training runs; no timestamps."""
    import pandas as pd

    rows, best = [], None
    sign = 1.0 if study.direction == optuna.study.StudyDirection.MAXIMIZE else -1.0
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        best = t.value if best is None or sign * t.value > sign * best else best
        rows.append({"number": t.number, "value": t.value, "best_so_far": best,
                     "hand_picked_value": hand_picked, **{f"param:{k}": v for k, v in t.params.items()}})
    return pd.DataFrame(rows)


def importances(study: optuna.Study) -> dict[str, float]:
    """PED-ANOVA importances over the completed trials ({} with fewer than two of them): Optuna's evaluator
    that needs no scikit-learn (fANOVA, its default, does); deterministic for a given set of trials."""
    if len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < 2:
        return {}
    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
    return dict(optuna.importance.get_param_importances(study, evaluator=evaluator))
