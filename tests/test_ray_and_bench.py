"""The Ray executor against a local Ray instance, its failure modes, and `repro bench --quick`."""

import json
import sys

import pandas as pd
import pytest
from typer.testing import CliRunner

from repro.cli import app

runner = CliRunner()
TIMING = ["wall_time_s", "physics_wall_time_s", "real_time_factor"]


def _mini(tmp_path, n=3):
    path = tmp_path / "mini.yaml"
    path.write_text(f"name: mini\nbase:\n  duration: 1.0\n  stats_start: 0.5\nsweep:\n  seed: {list(range(n))}\n")
    return path


def test_ray_and_local_give_identical_summaries(tmp_path):
    ray = pytest.importorskip("ray")
    exp = _mini(tmp_path)
    try:
        res = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "ray"), "--no-record", "--executor", "ray",
                                  "-j", "2"])  # fmt: skip
        assert res.exit_code == 0, res.output
    finally:
        ray.shutdown()
    res = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "local"), "--no-record", "-j", "2"])
    assert res.exit_code == 0, res.output
    a = pd.read_csv(tmp_path / "ray" / "mini" / "summary.csv").drop(columns=TIMING)
    b = pd.read_csv(tmp_path / "local" / "mini" / "summary.csv").drop(columns=TIMING)
    pd.testing.assert_frame_equal(a, b)
    # the driver wrote complete run folders: the same files as local execution
    for run in (tmp_path / "local" / "mini").iterdir():
        if run.is_dir():
            twin = tmp_path / "ray" / "mini" / run.name
            assert sorted(p.name for p in twin.iterdir()) == sorted(p.name for p in run.iterdir())
            pd.testing.assert_frame_equal(pd.read_parquet(twin / "timeseries.parquet"),
                                          pd.read_parquet(run / "timeseries.parquet"))  # fmt: skip


def test_a_ray_worker_that_records_is_replaced_after_its_share_of_runs(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    from repro.store import ray_executor

    monkeypatch.setattr(ray_executor, "RECORDED_RUNS_PER_RAY_WORKER", 1)
    monkeypatch.setattr(ray_executor, "_ray_tasks", {})  # the remote function is made again, with max_calls=1
    try:
        res = runner.invoke(app, ["run", str(_mini(tmp_path)), "--out", str(tmp_path / "r"), "--executor", "ray", "-j", "1"])
        assert res.exit_code == 0, res.output
    finally:
        ray.shutdown()
    runs = [p for p in (tmp_path / "r" / "mini").iterdir() if p.is_dir()]
    workers = {json.loads((p / "provenance.json").read_text())["worker"] for p in runs}
    assert len(runs) == 3 and all((p / "recording.rrd").stat().st_size > 0 for p in runs) and len(workers) == 3


def test_missing_ray_extra_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    res = runner.invoke(app, ["run", str(_mini(tmp_path)), "--out", str(tmp_path / "r"), "--executor", "ray"])
    assert res.exit_code == 2
    assert "pip install 'repro[ray]'" in res.output and len(res.output.strip().splitlines()) == 1


def test_unreachable_cluster_is_a_one_line_error(tmp_path):
    pytest.importorskip("ray")
    res = runner.invoke(app, ["run", str(_mini(tmp_path)), "--out", str(tmp_path / "r"), "--executor", "ray",
                              "--address", "127.0.0.1:1"])  # fmt: skip
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert lines[-1].startswith("error: cannot reach Ray cluster at 127.0.0.1:1")
    assert not (tmp_path / "r" / "mini").exists() or not any((tmp_path / "r" / "mini").iterdir())


def test_unknown_executor(tmp_path):
    res = runner.invoke(app, ["run", str(_mini(tmp_path)), "--out", str(tmp_path / "r"), "--executor", "slurm"])
    assert res.exit_code == 2 and "unknown executor 'slurm'" in res.output


def test_bench_quick_prints_every_figure_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    res = runner.invoke(app, ["bench", "--quick", "--json", str(out)])
    assert res.exit_code == 0, res.output
    for words in ("control loop", "recording: a run with vs without", "timestep study", "chosen timestep", "workers:",
                  "driver peak RSS", "worker peak RSS", "sweeps, 2 workers", "per-run overhead outside mj_step",
                  "one run as a process"):  # fmt: skip
        assert words in res.output
    data = json.loads(out.read_text())
    assert {row["terrain"] for row in data["loop"]} == {"flat", "uneven"}
    for row in data["loop"]:
        assert row["mj_step_s"] > 0 and row["loop_s"] >= row["mj_step_s"]  # the loop contains the physics
    assert {r["dt_ms"] for r in data["timestep_study"]} == {5.0, 1.0}
    assert data["scaling"]["runs"] == 4 and data["driver_memory"]["rss_small_mb"] > 0
    assert data["worker_memory"]["worker_rss_small_mb"] > 50  # a worker holds at least the simulation's imports
    assert [r["terrain"] for r in data["recording"]] == ["flat", "uneven"]
    sweep = data["sweep"]  # issue 20: every run of each sweep finished; shares are fractions of measured times
    import os

    from repro.bench_sweep import MEMORY_FOLDER

    keys = [("sweep_long", 8), ("sweep_short", 12)] + [("sweep_long_in_memory", 12)] * os.path.isdir(MEMORY_FOLDER)
    for key, runs in keys:
        row = sweep[key]
        assert row["runs"] == runs and set(row["statuses"]) <= {"ok", "fell"} and row["steady_cpu_s"] > 0
        assert row["mj_step_cpu_s"] > 0 and row["mj_step_share_pct"] > 0 and row["startup_s"] > 0
    assert sweep["per_run"]["run_cpu_ms"] > sweep["per_run"]["overhead_cpu_ms"] > 0 and sweep["one_run"]["cpu_s"] > 0
    one = sweep["one_run"]  # the floor: a process of the libraries alone runs, and the run's mj_step took time
    assert one["libraries_wall_s"] > 0 and one["physics_s"] > 0 and 0 < one["modules"] >= one["bytecode_modules"]
    assert "the floor under it" in res.output
    if os.path.isdir(MEMORY_FOLDER):
        assert f"store in {MEMORY_FOLDER}" in res.output
    for row in data["recording"]:  # a recorded run wrote a real file; times are positive, never asserted as speeds
        assert row["pairs"] == 2 and row["file_mb"] > 0.01 and row["run_wall_s"] > 0 and row["write_alone_s"] > 0
        assert row["build_parts_s"] > 0 and row["rerun_alone_s"] > 0
