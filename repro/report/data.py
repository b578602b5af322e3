"""What the report reads from a run store, and what it finds missing (with the command that makes it).

Per experiment the report uses `RUNS/<experiment>/summary.parquet` (or .csv): the runs the experiment
defined when it was last run. Without one it falls back to the run folders' summary.json, keeping
only the newest code version. Runs with status `error` or `diverged` are counted but not analysed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import pandas as pd
import yaml

from repro.registry import controllers as registry
from repro.store.runstore import CONFIG_FILE, CONTACTS_FILE, PROVENANCE_FILE, SUMMARY_FILE, TIMESERIES_FILE, TMP_PREFIX
from repro.store.verify import intact_run, intact_table

# The experiments the report draws on, and what each is for.
EXPERIMENTS: dict[str, str] = {
    "controller-comparison": "Fig. 5 snapshots, Fig. 6, the comparison table and the flat/uneven claims",
    "terrain-sweep": "the terrain-height sweep figure and table, and the slip claims",
    "stop-time": "the Sec. 3.3 stop-time (mu) claim on touchdown impact",
}
USABLE_STATUS = ("ok", "fell")
_LOADED: list[str] = []  # the non-built-in controller names in the runs the last load_runs read


class ControllerTable(Mapping[str, str]):
    """Controller order and labels for every figure and table, read from repro.registry.controllers:
    the built-ins, then the other controllers of the loaded runs (plug-ins, imported when their runs are
    loaded; a name that does not resolve here is shown as it is, never dropped)."""

    def __getitem__(self, name: str) -> str:
        spec = registry.find(name)
        return spec.label if spec is not None else name

    def __iter__(self) -> Iterator[str]:
        return iter(registry.builtin_names() + _LOADED)

    def __len__(self) -> int:
        return len(registry.builtin_names()) + len(_LOADED)


CONTROLLERS = ControllerTable()


def note_controllers(names: Iterable[str]) -> None:
    """Register the controllers of loaded runs (plug-ins import here), in order of first appearance."""
    for name in names:
        if isinstance(name, str) and name not in registry.builtin_names() and name not in _LOADED:
            registry.find(name)
            _LOADED.append(name)


def run_command(experiment: str, runs_dir: Path) -> str:
    return f"repro run {experiment} --out {runs_dir}"


@dataclass(frozen=True)
class Missing:
    what: str
    needed_for: str
    command: str

    def line(self) -> str:
        return f"{self.what} (needed for {self.needed_for}): `{self.command}`"


@dataclass
class RunsData:
    runs_dir: Path
    summaries: dict[str, pd.DataFrame] = field(default_factory=dict)  # usable runs only
    excluded: dict[str, pd.DataFrame] = field(default_factory=dict)  # error / diverged
    missing: list[Missing] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def summary(self, experiment: str) -> pd.DataFrame:
        return self.summaries.get(experiment, pd.DataFrame())

    def has(self, experiment: str) -> bool:
        return len(self.summary(experiment)) > 0

    def run_dir(self, experiment: str, rid: str) -> Path:
        return self.runs_dir / experiment / rid

    def timeseries(self, experiment: str, rid: str) -> pd.DataFrame | None:
        path = self.run_dir(experiment, rid) / TIMESERIES_FILE
        return pd.read_parquet(path) if path.is_file() else None

    def contacts(self, experiment: str, rid: str) -> pd.DataFrame | None:
        """The run's physics-rate contact table (repro.sim.contacts), if stored."""
        path = self.run_dir(experiment, rid) / CONTACTS_FILE
        return pd.read_parquet(path) if path.is_file() else None

    def config(self, experiment: str, rid: str):
        from repro.config.schema import RunConfig

        path = self.run_dir(experiment, rid) / CONFIG_FILE
        if not path.is_file():
            return None
        # as stored: a plug-in controller or terrain need not import in the report's process
        return RunConfig.model_validate(yaml.safe_load(path.read_text()), context={"stored": True})

    def find_run(self, experiment: str, **where: Any) -> pd.Series | None:
        """The first run (lowest seed, then run_id) matching equality filters, with a timeseries."""
        df = self.summary(experiment)
        if len(df) == 0:
            return None
        for key, value in where.items():
            if key not in df.columns:
                return None
            df = df[_equal(df[key], value)]
        df = df.sort_values(["seed", "run_id"], kind="stable")
        for _, row in df.iterrows():
            if (self.run_dir(experiment, row.run_id) / TIMESERIES_FILE).is_file():
                return row
        return None

    @cached_property
    def provenance(self) -> list[dict[str, Any]]:
        out = []
        for exp, df in sorted(self.summaries.items()):
            for rid in sorted(df.run_id):
                path = self.run_dir(exp, rid) / PROVENANCE_FILE
                if path.is_file():
                    out.append(json.loads(path.read_text()) | {"experiment": exp})
        return out


def _equal(col: pd.Series, value: Any) -> pd.Series:
    if isinstance(value, float) and pd.api.types.is_numeric_dtype(col):
        return col.apply(lambda x: x is not None and math.isclose(float(x), value, abs_tol=1e-9))
    return col == value


def _read_table(folder: Path) -> pd.DataFrame | None:
    if (folder / "summary.parquet").is_file():
        return pd.read_parquet(folder / "summary.parquet")
    if (folder / "summary.csv").is_file():
        return pd.read_csv(folder / "summary.csv")
    return None


def _from_run_folders(folder: Path) -> tuple[pd.DataFrame, str | None]:
    """Summaries of the newest code version among the complete run folders."""
    from repro.store.execute import summary_table

    by_version: dict[str, list[tuple[str, dict]]] = {}
    for path in sorted(folder.glob(f"*/{SUMMARY_FILE}")):
        if path.parent.name.startswith(TMP_PREFIX):
            continue
        if not intact_run(path.parent):  # store integrity (repro.store.verify): a damaged run is never read
            continue
        prov_path = path.parent / PROVENANCE_FILE
        prov = json.loads(prov_path.read_text()) if prov_path.is_file() else {}
        by_version.setdefault(prov.get("code_version", "?"), []).append(
            (prov.get("started_utc", ""), json.loads(path.read_text()))
        )
    if not by_version:
        return pd.DataFrame(), None
    newest = max(by_version, key=lambda v: max(s for s, _ in by_version[v]))
    note = None
    if len(by_version) > 1:
        note = (f"{folder.name}: no summary table; used the {len(by_version[newest])} runs of the newest code "
                f"version {newest}, ignored {sum(len(v) for k, v in by_version.items() if k != newest)} older runs")
    return summary_table([s for _, s in by_version[newest]]), note


def _coverage(experiment: str, df: pd.DataFrame) -> list[str]:
    """Sweep points the experiment file defines but the store lacks; runs shorter than defined."""
    from repro.config.experiment import expand, load_experiment
    from repro.config.files import ConfigError

    try:
        exp = load_experiment(experiment)
        planned = expand(exp)  # every sweep form (sweep, zip, one_at_a_time), each run's axes resolved
    except ConfigError:
        return []
    notes = []
    axes = list(exp.axes)
    if axes and all(f"axis_{a}" in df.columns for a in axes):
        cols = [f"axis_{a}" for a in axes]
        present = {tuple(_key(v) for v in row) for row in df[cols].itertuples(index=False)}
        expected = [tuple(_key(run.axes[a]) for a in axes) for run in planned]
        lacking = [p for p in expected if p not in present]
        if lacking:
            absent = []
            for i, (a, col) in enumerate(zip(axes, cols)):
                have = {_key(v) for v in df[col]}
                lack = [str(v) for v in dict.fromkeys(p[i] for p in expected) if v not in have]
                if lack:
                    absent.append(f"{a} = {', '.join(lack)}")
            detail = f" (no runs at {'; '.join(absent)})" if absent else ""
            notes.append(f"{experiment}: {len(expected) - len(lacking)} of the {len(expected)} sweep points the "
                         f"experiment defines are in the store{detail}; complete with `repro run {experiment}`")
    if "duration_s" in df.columns and len(df):
        durations = sorted({float(d) for d in df.duration_s.dropna()})
        if durations and durations != [float(exp.base.duration)]:
            notes.append(f"{experiment}: runs are {', '.join(f'{d:g}' for d in durations)} s long "
                         f"(the experiment defines {exp.base.duration:g} s)")
    return notes


def _key(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 9)
    if isinstance(v, (list, dict)):
        return str(v)
    return v


def load_runs(runs_dir: Path, experiments: dict[str, str] | None = None) -> RunsData:
    runs_dir = Path(runs_dir)
    data = RunsData(runs_dir)
    _LOADED.clear()  # the controllers the report shows are the ones in this store
    for exp, purpose in (experiments or EXPERIMENTS).items():
        folder = runs_dir / exp
        df = intact_table(folder) if folder.is_dir() else None  # repro.store.verify: intact runs only
        if df is None and folder.is_dir():
            df, note = _from_run_folders(folder)
            if note:
                data.notes.append(note)
        if df is None or len(df) == 0:
            data.missing.append(Missing(f"no runs of `{exp}` in {runs_dir}", purpose, run_command(exp, runs_dir)))
            continue
        df = df.sort_values("run_id", kind="stable").reset_index(drop=True)
        ok = df.status.isin(USABLE_STATUS)
        if (~ok).any():
            bad = df[~ok]
            data.excluded[exp] = bad
            data.notes.append(f"{exp}: {len(bad)} run(s) excluded with status "
                              + ", ".join(f"{s} ({n})" for s, n in bad.status.value_counts().sort_index().items()))
        data.summaries[exp] = df[ok].reset_index(drop=True)
        if "controller" in df.columns:
            note_controllers(df.controller.unique())
        data.notes.extend(_coverage(exp, df))
    return data
