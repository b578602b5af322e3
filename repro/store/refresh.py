"""Recompute stale summaries from the stored tables: a metric change never re-simulates a run.

A summary is stale when its `metrics_version` is not the current one (repro.metrics.metrics_version).
Its simulation fields (status, fall time, wall times, axes) are kept; the metric values are computed
again from config.yaml, timeseries.parquet and contacts.parquet. The run id does not change and
neither do the tables.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterable

import yaml

from repro.config.schema import RunConfig
from repro.metrics import metrics_version
from repro.metrics.summary import METRICS, episode_metrics
from repro.store.runstore import (
    CONFIG_FILE, CONTACTS_FILE, SUMMARY_FILE, TIMESERIES_FILE, TMP_PREFIX, RunStore, StoreError,
)  # fmt: skip

PARALLEL_FROM = 40  # below this many stale runs a process pool costs more than it saves


def is_stale(summary: dict[str, Any]) -> bool:
    return summary.get("status") in ("ok", "fell") and summary.get("metrics_version") != metrics_version()


def recompute_summary(run_dir: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """The summary with every metric recomputed from the run folder's tables."""
    cfg = RunConfig.model_validate(yaml.safe_load((run_dir / CONFIG_FILE).read_text()))
    import pandas as pd

    ts = pd.read_parquet(run_dir / TIMESERIES_FILE)
    contacts_path = run_dir / CONTACTS_FILE
    contacts = pd.read_parquet(contacts_path) if contacts_path.is_file() else None
    fresh = {k: v for k, v in summary.items() if k not in METRICS}
    fresh["metrics_version"] = metrics_version()
    fresh.update(episode_metrics(ts, contacts, cfg, summary.get("fall_time_s")))
    return fresh


def refresh_run(run_dir: str) -> dict[str, Any] | None:
    """Recompute one run's summary.json and replace it through the store (atomic, manifest updated);
    None for a damaged run, which is left to `repro run` / `repro verify` to redo."""
    folder = Path(run_dir)
    store, experiment, rid = RunStore(folder.parent.parent), folder.parent.name, folder.name
    try:
        fresh = recompute_summary(folder, json.loads((folder / SUMMARY_FILE).read_text()))
        # replace_files verifies the run's manifest first: a damaged run is never given new metrics
        store.replace_files(experiment, rid, {SUMMARY_FILE: json.dumps(fresh, indent=2).encode()})
    except (StoreError, OSError, ValueError):  # ValueError: an unreadable table or config
        return None
    return fresh


def refresh_summaries(root: Path, summaries: list[dict[str, Any]], jobs: int = 1) -> tuple[list[dict[str, Any]], set[str]]:
    """The summaries with the stale ones recomputed (same order), and the run ids that were."""
    stale = [i for i, s in enumerate(summaries) if is_stale(s)]
    dirs = [str(Path(root) / summaries[i]["experiment"] / summaries[i]["run_id"]) for i in stale]
    out, done = list(summaries), set()
    for i, fresh in zip(stale, _map(refresh_run, dirs, jobs)):
        if fresh is not None:
            out[i] = fresh
            done.add(summaries[i]["run_id"])
    return out, done


def _map(fn: Callable[[str], dict | None], items: list[str], jobs: int) -> Iterable[dict | None]:
    if jobs <= 1 or len(items) < PARALLEL_FROM:
        yield from map(fn, items)
        return
    from concurrent.futures import ProcessPoolExecutor  # multiprocessing's import: only where a pool runs

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        yield from pool.map(fn, items, chunksize=8)


def stale_in_store(root: Path) -> list[dict[str, Any]]:
    """Summaries of every complete run in the store whose metrics are stale."""
    out = []
    for path in sorted(Path(root).glob(f"*/*/{SUMMARY_FILE}")):
        if path.parent.name.startswith(TMP_PREFIX):
            continue
        try:
            s = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # a damaged run is the store check's business, not the metrics'
        if isinstance(s, dict) and is_stale(s) and "experiment" in s and "run_id" in s:
            out.append(s)
    return out


def refresh_store(root: Path, jobs: int = 1) -> int:
    """Recompute every stale summary in the store, then each affected experiment's summary table (for
    the same runs as before). Returns how many summaries were recomputed."""
    import pandas as pd

    from repro.store.execute import write_experiment_summary

    stale = stale_in_store(root)
    _, ids = refresh_summaries(root, stale, jobs)
    store = RunStore(Path(root))
    for experiment in sorted({s["experiment"] for s in stale}):
        table = Path(root) / experiment / "summary.parquet"
        if table.is_file():
            write_experiment_summary(store, experiment, set(pd.read_parquet(table, columns=["run_id"]).run_id))
    return len(ids)
