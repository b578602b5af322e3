"""Checking a run store: which runs and experiment tables are intact, and redoing the damaged ones.

A run is intact when its manifest.json verifies (repro.store.runstore.verify_folder: every file in the
folder listed, with its size and sha256). An experiment's summary.parquet / summary.csv is intact when
it can be read and every run it lists is intact. `repro verify` reports both; `--repair` redoes damaged
runs (the configuration comes from the experiment file, or from the run's own config.yaml when its
run_id still matches it) and rebuilds the tables from the run folders. `repro report` refuses a store
whose runs it would read are damaged (`report_problems`), and its readers keep to intact runs
(`intact_table`, `intact_run`).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable

if TYPE_CHECKING:
    import pandas as pd

from repro.store.runstore import (
    CONFIG_FILE,
    MANIFEST_FILE,
    RECORDING_FILE,
    SUMMARY_FILE,
    TMP_PREFIX,
    RunStore,
    _lock_path,
    _owner_gone,
    verify_folder,
)

TABLES = ("summary.parquet", "summary.csv")


@dataclass(frozen=True)
class Problem:
    path: Path  # the run folder or table
    what: str  # naming the file

    def line(self) -> str:
        return f"{self.path}: {self.what}"


@dataclass
class StoreCheck:
    root: Path
    verified: int = 0
    damaged_runs: dict[tuple[str, str], Problem] = field(default_factory=dict)  # (experiment, run id) -> problem
    damaged_tables: dict[str, list[Problem]] = field(default_factory=dict)  # experiment -> problems
    stale_temporaries: list[Path] = field(default_factory=list)

    @property
    def problems(self) -> list[Problem]:
        return list(self.damaged_runs.values()) + [p for ps in self.damaged_tables.values() for p in ps]

    @property
    def ok(self) -> bool:
        return not self.damaged_runs and not self.damaged_tables


def _read_table(path: Path) -> pd.DataFrame:
    import pandas as pd

    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


def table_problems(store: RunStore, experiment: str) -> tuple[list[Problem], set[str] | None]:
    """(problems of the experiment's tables, the run ids a readable table lists or None)."""
    folder = store.root / experiment
    problems: list[Problem] = []
    listed: set[str] | None = None
    for name in TABLES:
        path = folder / name
        if not path.is_file():
            continue
        try:
            df = _read_table(path)
            ids = set(map(str, df["run_id"])) if len(df) else set()
        except Exception as exc:  # any reader error: the file is damaged
            problems.append(Problem(path, f"cannot be read ({type(exc).__name__})"))
            continue
        for rid in sorted(ids):
            if (problem := store.verify_run(experiment, rid)) is not None:
                problems.append(Problem(path, f"lists run {rid}, which is damaged ({problem})"))
                break
        listed = ids if listed is None else listed | ids
    return problems, listed


def check_store(root: Path, experiments: Iterable[str] | None = None) -> StoreCheck:
    store = RunStore(root)
    check = StoreCheck(Path(root))
    for exp in experiments if experiments is not None else store.experiments():
        folder = store.root / exp
        if not folder.is_dir():
            continue
        ok, damaged = store.verified_runs(exp)
        check.verified += len(ok)
        for rid, problem in damaged.items():
            check.damaged_runs[(exp, rid)] = Problem(store.run_dir(exp, rid), problem)
        problems, _ = table_problems(store, exp)
        problems = [p for p in problems if "which is damaged" not in p.what]  # that run is reported itself
        if problems:
            check.damaged_tables[exp] = problems
        for tmp in folder.glob(f"{TMP_PREFIX}*"):
            if tmp.is_dir() and _owner_gone(_lock_path(tmp)):
                check.stale_temporaries.append(tmp)
    return check


# --- repair -------------------------------------------------------------------------------------------


@dataclass
class Repair:
    redone: list[str] = field(default_factory=list)  # exp/rid
    failed: list[str] = field(default_factory=list)  # exp/rid: why (cannot be redone, or the rerun failed)
    tables: list[str] = field(default_factory=list)  # experiments whose tables were rebuilt
    cleaned: int = 0


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _plan_from_experiment_file(experiment: str) -> dict[str, Any]:
    """run id -> PlannedRun of experiments/<experiment>.yaml as it is now ({} if there is none)."""
    from repro.config.experiment import expand, load_experiment
    from repro.config.files import ConfigError
    from repro.store.runstore import run_id

    try:
        exp = load_experiment(experiment)
    except ConfigError:
        return {}
    if exp.name != experiment:
        return {}
    return {run_id(r.config): r for r in expand(exp)}


def _planned_run(store: RunStore, experiment: str, rid: str, from_file: dict[str, Any]):
    """The run to redo for a damaged folder, or a string saying why it cannot be redone."""
    from pydantic import ValidationError

    from repro.config.experiment import PlannedRun
    from repro.config.files import ConfigError, read_yaml
    from repro.config.schema import RunConfig
    from repro.store.runstore import run_id

    if rid in from_file:
        return from_file[rid]
    folder = store.run_dir(experiment, rid)
    try:
        cfg = RunConfig.model_validate(read_yaml(folder / CONFIG_FILE))
    except (ConfigError, ValidationError, ValueError):
        return f"its {CONFIG_FILE} is damaged and experiments/ defines no such run"
    if run_id(cfg) != rid:
        return "made by another version of the code (its config gives another run_id now); delete it"
    manifest = _json(folder / MANIFEST_FILE) or {}
    summary = _json(folder / SUMMARY_FILE) or {}
    axes = manifest.get("axes") if isinstance(manifest.get("axes"), dict) else summary.get("axes")
    return PlannedRun(experiment, cfg, axes if isinstance(axes, dict) else {})


def _records(store: RunStore, experiment: str, rid: str) -> bool:
    folder = store.run_dir(experiment, rid)
    manifest = _json(folder / MANIFEST_FILE) or {}
    files = manifest.get("files") if isinstance(manifest.get("files"), dict) else {}
    return RECORDING_FILE in files or (folder / RECORDING_FILE).exists()


def repair_store(check: StoreCheck, jobs: int = 1, recorder: Callable[..., Any] | None = None) -> Repair:
    """Redo the damaged runs that can be redone, rebuild the damaged or affected tables, remove stale
    temporaries. Runs are redone with the current code into the same run id (the config is unchanged)."""
    from repro.store.execute import local_executor, write_experiment_summary

    store = RunStore(check.root)
    rep = Repair()
    for tmp in check.stale_temporaries:
        if _owner_gone(_lock_path(tmp)):
            shutil.rmtree(tmp, ignore_errors=True)
            _lock_path(tmp).unlink(missing_ok=True)
            rep.cleaned += 1
    by_record: dict[bool, list] = {True: [], False: []}
    plans: dict[str, dict[str, Any]] = {}
    for (exp, rid), problem in sorted(check.damaged_runs.items()):
        if exp not in plans:
            plans[exp] = _plan_from_experiment_file(exp)
        planned = _planned_run(store, exp, rid, plans[exp])
        if isinstance(planned, str):
            rep.failed.append(f"{exp}/{rid}: cannot be redone: {planned}")
            continue
        by_record[_records(store, exp, rid)].append(planned)
    for record, runs in by_record.items():
        if record and recorder is None:  # the store does not import the recording: the caller passes its writer
            rep.failed += [f"{r.experiment}: a run with a recording, and no recording writer was given"
                           for r in runs]
            continue
        for summary in local_executor(jobs, runs, store, recorder if record else None) if runs else ():
            name = f"{summary['experiment']}/{summary['run_id']}"
            if summary.get("status") == "error":
                rep.failed.append(f"{name}: the rerun failed: {summary.get('error')}")
            else:
                rep.redone.append(name)
    touched = {exp for exp, _ in check.damaged_runs} | set(check.damaged_tables)
    for exp in sorted(touched):
        _, listed = table_problems(store, exp)
        if listed is None:  # no readable table: the runs the experiment file defines, else every intact run
            listed = set(plans.get(exp) or _plan_from_experiment_file(exp)) or set(store.verified_runs(exp)[0])
        write_experiment_summary(store, exp, listed)
        rep.tables.append(exp)
    return rep


# --- what the report reads ----------------------------------------------------------------------------


def report_problems(runs_dir: Path, experiments: Iterable[str]) -> list[Problem]:
    """Damage among what the report would read: the runs each experiment's table lists (every run folder
    when it has no readable table) and the tables themselves."""
    store = RunStore(runs_dir)
    out: list[Problem] = []
    for exp in experiments:
        if not (store.root / exp).is_dir():
            continue
        problems, listed = table_problems(store, exp)
        out += [p for p in problems if "which is damaged" not in p.what]
        ids = listed if listed is not None else set(store.run_ids(exp))
        for rid in sorted(ids):
            if (problem := store.verify_run(exp, rid)) is not None:
                out.append(Problem(store.run_dir(exp, rid), problem))
    return out


def has_runs(runs_dir: Path, experiments: Iterable[str] | None = None) -> bool:
    """True if the store holds at least one run folder (complete or not) of these experiments (default: any),
    or a summary table of one."""
    store = RunStore(runs_dir)
    exps = store.experiments() if experiments is None else [e for e in experiments if (store.root / e).is_dir()]
    return any(store.run_ids(e) or any((store.root / e / t).is_file() for t in TABLES) for e in exps)


def intact_run(folder: Path) -> bool:
    """For readers of a store (the report): the run folder's manifest verifies."""
    folder = Path(folder)
    return verify_folder(folder, folder.parent.name, folder.name) is None


def intact_table(folder: Path) -> pd.DataFrame | None:
    """For the report: the experiment's summary table (parquet, else csv), restricted to intact runs;
    None when neither can be read (the reader then falls back to the run folders)."""
    folder = Path(folder)
    store = RunStore(folder.parent)
    for name in TABLES:
        path = folder / name
        if not path.is_file():
            continue
        try:
            df = _read_table(path)
            if len(df) == 0:
                return df
            # a row whose run folder exists but does not verify is dropped (a table alone, without its
            # run folders, is kept: its rows are the record; `repro report` refuses such a store first)
            keep = [not store.run_dir(folder.name, str(rid)).exists() or store.verify_run(folder.name, str(rid)) is None
                    for rid in df["run_id"]]
        except Exception:  # damaged: try the other format
            continue
        return df[keep].reset_index(drop=True)
    return None
