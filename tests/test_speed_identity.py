"""Issue 20: the speed work changes no result. Golden values of 17 runs made at d1b3001 (before it):
fallen, pushed (sagittal, lateral, 0-80 N s), uneven, latency, cylinder-foot runs through `execute_run`,
the worker's function: every summary metric, a hash of every column of timeseries.parquet and
contacts.parquet, their schemas (but the fields' nullability: the fixture's tree declared every field nullable,
table format 1; format 2 declares a field without nulls not-null, repro.store.runstore.TABLE_FORMAT) and config.yaml's
content (but the fields added since, at their defaults) must be the same, bit for bit.

The fixture is written by this file run as a script on the tree to compare against:
`PYTHONPATH=TREE python tests/test_speed_identity.py tests/data/speed_golden.json` (the configs are
stored in it, so it does not depend on the experiment files)."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

FIXTURE = Path(__file__).parent / "data" / "speed_golden.json"
PICK = [("flat-trot", 3.0, [0]), ("uneven-trot", 4.0, [0]), ("push-recovery", 7.0, [5, 29, 150, 200, 250, 277, 299]),
        ("latency", 3.0, [0, 3, 5]), ("robustness-map", 3.0, [0, 60, 88]), ("terrain-sweep", 3.0, [0, 7])]  # fmt: skip


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def run_values(experiment: str, cfg_json: dict, axes: dict, root: Path) -> dict:
    """What a run stores, reduced to comparable values."""
    import pyarrow.parquet as pq

    from repro.metrics.summary import METRICS
    from repro.store.execute import execute_run

    s = execute_run(experiment, cfg_json, str(root), axes, None)
    folder = root / experiment / s["run_id"]
    tables = {}
    for name in ("timeseries.parquet", "contacts.parquet"):
        t = pq.read_table(folder / name)
        tables[name] = {"schema": _schema_text(t.schema),
                        "cols": {c: _sha(t.column(c).to_numpy().tobytes()) for c in t.column_names}}  # fmt: skip
    return {"status": s["status"], "fall_time_s": s["fall_time_s"], "metrics": {k: s[k] for k in METRICS},
            "tables": tables, "config_yaml": _config_sha(folder / "config.yaml")}  # fmt: skip


def _schema_text(schema) -> str:
    """The schema's text without its metadata and with every field nullable (the nullability is the table
    format's, not the run's: the same columns, values and dtypes either way)."""
    import pyarrow as pa

    return str(pa.schema([f.with_nullable(True) for f in schema]))


# Config fields added after the fixture's tree, at their defaults (issue 16): not a change of the run.
ADDED_FIELDS = (("physics", "engine", "mujoco"), ("robot", "armature", 0.01))


def _config_sha(path: Path) -> str:
    """config.yaml's content without the fields added since the fixture was made (each at its default)."""
    import yaml

    cfg = yaml.safe_load(path.read_text())
    for section, key, default in ADDED_FIELDS:
        if key in cfg.get(section, {}):
            assert cfg[section][key] == default, (section, key, cfg[section][key])
            del cfg[section][key]
    return _sha(json.dumps(cfg, sort_keys=True).encode())


def make_fixture(path: Path) -> None:
    import tempfile

    from repro.config.experiment import expand, load_experiment, with_overrides

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, duration, picks in PICK:
            runs = expand(with_overrides(load_experiment(name), duration=duration))
            for i in picks:
                r = runs[i]
                cfg_json = r.config.model_dump(mode="json")
                entry = {"name": name, "index": i, "experiment": r.experiment, "axes": r.axes, "config": cfg_json}
                out.append(entry | run_values(r.experiment, cfg_json, r.axes, Path(tmp)))
    path.write_text(json.dumps(out, indent=0, sort_keys=True) + "\n")


def _golden() -> list[dict]:
    return json.loads(FIXTURE.read_text()) if FIXTURE.is_file() else []


@pytest.mark.parametrize("entry", _golden(), ids=lambda e: f"{e['name']}-{e['index']}")
def test_a_run_stores_what_it_stored_before_the_speed_work(entry, tmp_path):
    got = run_values(entry["experiment"], entry["config"], entry["axes"], tmp_path)
    want = {k: entry[k] for k in got}
    assert got["status"] == want["status"] and got["fall_time_s"] == want["fall_time_s"]
    assert got["metrics"] == want["metrics"]
    assert got["tables"] == want["tables"]
    assert got["config_yaml"] == want["config_yaml"]


def test_metrics_of_the_stored_tables_equal_the_episode_s():
    """The metrics computed from a run's parquet files (DataFrames, as `repro refresh` does) equal those
    computed from the episode's arrays (as the worker does), bit for bit."""
    import tempfile

    import pandas as pd

    from repro.config.schema import RunConfig
    from repro.metrics.summary import episode_metrics
    from repro.store.execute import execute_run

    with tempfile.TemporaryDirectory() as tmp:
        for entry in _golden()[::3]:
            s = execute_run(entry["experiment"], entry["config"], tmp, entry["axes"], None)
            folder = Path(tmp) / entry["experiment"] / s["run_id"]
            ts, contacts = pd.read_parquet(folder / "timeseries.parquet"), pd.read_parquet(folder / "contacts.parquet")
            again = episode_metrics(ts, contacts, RunConfig.model_validate(entry["config"]), s["fall_time_s"])
            assert again == {k: s[k] for k in again}, entry["name"]


if __name__ == "__main__":
    make_fixture(Path(sys.argv[1]))
