"""Issue 17, the store that verifies itself: damage is found (named, one line), redone or refused, never
trusted; temporaries of live writers survive; concurrent --force runs and Ctrl-C lose nothing."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from repro.cli import app
from repro.config.schema import RunConfig
from repro.store.execute import execute_run, write_experiment_summary
from repro.store.runstore import MANIFEST_FILE, TMP_PREFIX, RunStore, StoreError, run_id
from repro.store.verify import check_store

runner = CliRunner()
HANG_GUARD_S = 180


def _mini(tmp_path: Path, n: int, duration: float = 0.4, name: str = "mini") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nbase:\n  duration: {duration}\n  stats_start: {duration / 2}\n"
                    f"sweep:\n  seed: {list(range(n))}\n")
    return path


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> tuple[Path, Path]:
    """A store of 3 short runs of a file outside experiments/ (its runs are redone from their config.yaml)."""
    root = tmp_path_factory.mktemp("pristine")
    exp = _mini(root, 3)
    res = runner.invoke(app, ["run", str(exp), "--out", str(root / "runs"), "--no-record", "-j", "1"])
    assert res.exit_code == 0, res.output
    return exp, root / "runs"


@pytest.fixture
def store(pristine, tmp_path) -> tuple[Path, Path, list[Path]]:
    exp, runs = pristine
    copy = tmp_path / "runs"
    shutil.copytree(runs, copy)
    return exp, copy, sorted(p for p in (copy / "mini").iterdir() if p.is_dir())


def _truncate(path: Path, n: int) -> None:
    path.write_bytes(path.read_bytes()[:n])


def _zero_4k(path: Path) -> None:
    data = bytearray(path.read_bytes())
    start = len(data) // 3
    data[start:start + 4096] = bytes(min(4096, len(data) - start))
    path.write_bytes(bytes(data))


DAMAGE = {
    "truncated summary.json": (lambda run: _truncate(run / "summary.json", 498), "summary.json: 498 bytes, the manifest says"),
    "empty-object summary.json": (lambda run: (run / "summary.json").write_text("{}"), "summary.json: 2 bytes"),
    "deleted timeseries": (lambda run: (run / "timeseries.parquet").unlink(), "timeseries.parquet: missing"),
    "truncated timeseries": (lambda run: _truncate(run / "timeseries.parquet", 1000), "timeseries.parquet: 1000 bytes"),
    "4 KB zeroed in timeseries": (lambda run: _zero_4k(run / "timeseries.parquet"),
                                  "timeseries.parquet: content differs from the manifest"),
    "a file not in the manifest": (lambda run: (run / "stray.bin").write_bytes(b"x"), "stray.bin: not in the manifest"),
    "deleted manifest": (lambda run: (run / MANIFEST_FILE).unlink(), "manifest.json: missing"),
    "truncated manifest": (lambda run: _truncate(run / MANIFEST_FILE, 40), "manifest.json: cannot be read"),
    "manifest of the wrong shape": (lambda run: (run / MANIFEST_FILE).write_text('{"files": {"summary.json": 5}}'),
                                    "manifest.json: cannot be read"),
    "manifest a list": (lambda run: (run / MANIFEST_FILE).write_text("[1]"), "manifest.json: cannot be read"),
    "manifest of another run": (lambda run: (run / MANIFEST_FILE).write_text(
        (run / MANIFEST_FILE).read_text().replace(run.name, "0" * 16)), "manifest.json: belongs to mini/0000"),
}


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_damaged_run_is_named_and_redone(store, case):
    exp, runs, folders = store
    damage, fragment = DAMAGE[case]
    victim = folders[1]
    damage(victim)
    res = runner.invoke(app, ["verify", "--runs", str(runs)])
    assert res.exit_code == 1 and "Traceback" not in res.output, res.output
    [line] = [x for x in res.output.splitlines() if x.startswith("damaged:")]
    assert line.startswith(f"damaged: {victim}: ") and fragment in line, line
    assert f"{runs}: 2 runs verified, 1 damaged" in res.output
    # repro run redoes exactly that run, and says which file was wrong
    res = runner.invoke(app, ["run", str(exp), "--out", str(runs), "--no-record", "-j", "1"])
    assert res.exit_code == 0, res.output
    assert f"redoing damaged run mini/{victim.name}: " in res.output and fragment in res.output
    assert "mini: 3 runs (1 simulated, 2 reused)" in res.output
    assert not (victim / "stray.bin").exists()
    assert check_store(runs).ok and check_store(runs).verified == 3
    assert len(pd.read_parquet(runs / "mini" / "summary.parquet")) == 3


def test_verify_repair_redoes_runs_and_rebuilds_tables(store):
    exp, runs, folders = store
    _truncate(folders[0] / "summary.json", 100)
    _zero_4k(folders[2] / "timeseries.parquet")
    _truncate(runs / "mini" / "summary.parquet", 500)
    res = runner.invoke(app, ["verify", "--runs", str(runs)])
    assert res.exit_code == 1
    assert f"damaged: {runs}/mini/summary.parquet: cannot be read" in res.output
    res = runner.invoke(app, ["verify", "--runs", str(runs), "--repair"])
    assert res.exit_code == 0, res.output
    assert f"redone: mini/{folders[0].name}" in res.output and f"redone: mini/{folders[2].name}" in res.output
    res = runner.invoke(app, ["verify", "--runs", str(runs)])
    assert res.exit_code == 0 and f"{runs}: 3 runs verified, 0 damaged, 0 damaged tables" in res.output
    table = pd.read_parquet(runs / "mini" / "summary.parquet")
    assert sorted(table.run_id) == sorted(p.name for p in folders) and sorted(table.seed) == [0, 1, 2]
    assert sorted(table.axis_seed) == [0, 1, 2]  # the sweep point survived the damaged summary.json


def test_a_run_that_cannot_be_redone_is_said_so(store):
    _, runs, folders = store
    (folders[0] / "config.yaml").write_text("controller: {name: nope}\n")
    res = runner.invoke(app, ["verify", "--runs", str(runs), "--repair"])
    assert res.exit_code == 1, res.output
    assert f"not repaired: mini/{folders[0].name}: cannot be redone: its config.yaml is damaged" in res.output


def test_report_never_reads_a_damaged_run(tmp_path):
    """A damaged run of an experiment the report reads: one line naming it, exit 2, nothing written."""
    store = RunStore(tmp_path / "pristine")
    cfg = RunConfig.model_validate({"duration": 0.4, "stats_start": 0.2})
    s = execute_run("controller-comparison", cfg.model_dump(mode="json"), str(store.root), {"seed": 0}, None)
    assert s["status"] == "ok"
    write_experiment_summary(store, "controller-comparison", {s["run_id"]})
    cases = (("timeseries.parquet", _zero_4k, "timeseries.parquet: content differs"),
             ("timeseries.parquet", Path.unlink, "timeseries.parquet: missing"),
             ("summary.json", lambda p: p.write_text("{}"), "summary.json: 2 bytes"),
             ("../summary.parquet", lambda p: _truncate(p, 300), "summary.parquet: cannot be read"))
    for i, (name, damage, fragment) in enumerate(cases):
        root = tmp_path / f"runs{i}"
        shutil.copytree(store.root, root)
        damage(root / "controller-comparison" / s["run_id"] / name)
        report_dir = tmp_path / f"report{i}"
        res = runner.invoke(app, ["report", "--runs", str(root), "--out", str(report_dir)])
        assert res.exit_code == 2 and "Traceback" not in res.output, res.output
        lines = [x for x in res.output.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"error: {root}/controller-comparison/"), res.output
        assert fragment in lines[0] and "--skip-damaged" in lines[0]
        assert not report_dir.exists()


def test_report_readers_skip_damaged_runs(tmp_path):
    """What --skip-damaged relies on: the report's readers keep to intact runs (table rows and folders)."""
    from repro.report.data import load_runs

    store = RunStore(tmp_path / "runs")
    ids = []
    for seed in (0, 1):
        cfg = RunConfig.model_validate({"duration": 0.4, "stats_start": 0.2, "seed": seed})
        ids.append(execute_run("stop-time", cfg.model_dump(mode="json"), str(store.root), {"seed": seed}, None)["run_id"])
    write_experiment_summary(store, "stop-time", set(ids))
    (store.run_dir("stop-time", ids[0]) / "summary.json").write_text("{}")
    data = load_runs(store.root, {"stop-time": "test"})
    assert list(data.summary("stop-time").run_id) == [ids[1]]
    (store.root / "stop-time" / "summary.parquet").unlink()
    (store.root / "stop-time" / "summary.csv").unlink()
    data = load_runs(store.root, {"stop-time": "test"})  # from the run folders: the damaged one is not read
    assert list(data.summary("stop-time").run_id) == [ids[1]]


def test_report_on_an_empty_store_writes_nothing(tmp_path):
    (tmp_path / "runs").mkdir()
    res = runner.invoke(app, ["report", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "report")])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert res.output.strip().splitlines() == [
        f"error: {tmp_path / 'runs'}: no runs of the report's experiments in this store, nothing written "
        f"(make them with `repro run paper --out {tmp_path / 'runs'}`)"
    ]
    assert not (tmp_path / "report").exists()


def test_manifest_covers_every_file_and_replace_files_keeps_the_run_verified(tmp_path):
    store = RunStore(tmp_path / "runs")
    cfg = RunConfig.model_validate({"duration": 0.3, "stats_start": 0.1})
    from repro.sim.episode import run_episode
    from repro.store.execute import build_summary
    from repro.store.runstore import now, provenance

    result = run_episode(cfg)
    summary = build_summary("mini", cfg, result, {"seed": 0})
    folder = store.write_run("mini", cfg, result.timeseries, summary, provenance(now()),
                             {"contacts.parquet": lambda p: p.write_bytes(b"c" * 100)})  # a file the store does not know
    rid = summary["run_id"]
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    assert set(manifest["files"]) == {"config.yaml", "timeseries.parquet", "summary.json", "provenance.json",
                                      "contacts.parquet"}
    assert store.is_complete("mini", rid)
    (folder / "contacts.parquet").write_bytes(b"d" * 100)  # same size, other content
    assert "contacts.parquet: content differs" in store.verify_run("mini", rid)
    (folder / "contacts.parquet").write_bytes(b"c" * 100)
    # replace_files: a recomputed summary (and a new file) keep the run verified; the rest is untouched
    ts_before = (folder / "timeseries.parquet").read_bytes()
    new_summary = dict(summary, extra_metric=1.5)
    store.replace_files("mini", rid, {"summary.json": json.dumps(new_summary).encode(), "recording.rrd": b"r" * 10})
    assert store.verify_run("mini", rid) is None
    assert json.loads((folder / "summary.json").read_text())["extra_metric"] == 1.5
    assert (folder / "timeseries.parquet").read_bytes() == ts_before and (folder / "recording.rrd").read_bytes() == b"r" * 10
    assert set(json.loads((folder / MANIFEST_FILE).read_text())["files"]) >= {"recording.rrd", "contacts.parquet"}
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(TMP_PREFIX)]
    for bad in ({"manifest.json": b"{}"}, {"../escape": b"x"}, {"sub/file": b"x"}):
        with pytest.raises(StoreError):
            store.replace_files("mini", rid, bad)
    _truncate(folder / "summary.json", 10)
    with pytest.raises(StoreError, match="damaged or missing run"):
        store.replace_files("mini", rid, {"summary.json": b"{}"})


def test_temporaries_are_cleaned_only_when_their_writer_is_gone(tmp_path):
    store = RunStore(tmp_path / "runs")
    (tmp_path / "runs" / "mini").mkdir(parents=True)
    stale = tmp_path / "runs" / "mini" / f"{TMP_PREFIX}abc-1-dead"  # left by a killed writer of older code: no lock
    stale.mkdir()
    with store._staged("mini", "0123456789abcdef") as live:
        (live / "summary.json").write_text("{}")
        assert store.clean_temporaries("mini") == 1  # the stale one only
        assert live.is_dir() and not stale.exists()
    # a writer killed with -9 while it held its lock: the lock is released by the kernel, its folder cleaned
    code = ("import sys, time; from pathlib import Path; from repro.store.runstore import RunStore\n"
            f"cm = RunStore(Path({str(tmp_path / 'runs')!r}))._staged('mini', 'fedcba9876543210')\n"
            "tmp = cm.__enter__(); print(tmp, flush=True); time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    tmp = Path(proc.stdout.readline().strip())
    assert tmp.is_dir() and store.clean_temporaries("mini") == 0 and tmp.is_dir()  # its writer is alive
    proc.kill()
    proc.wait()
    assert store.clean_temporaries("mini") == 1 and not tmp.exists()
    assert [p.name for p in (tmp_path / "runs" / "mini").iterdir()] == ["0123456789abcdef"]  # the one that finished


def test_concurrent_force_runs_do_not_break_each_other(tmp_path):
    """Three `--force` runs of one experiment started apart: every one succeeds, the store verifies."""
    exp = _mini(tmp_path, 4, duration=2.0)
    runs = tmp_path / "runs"
    cmd = [sys.executable, "-m", "repro.cli", "run", str(exp), "--out", str(runs), "--no-record", "-j", "1", "--force"]
    procs = []
    # a fourth writer, in this process, holds its temporary folder through all three starts (each of which
    # cleans temporaries): it must survive, as every writer's does
    with RunStore(runs)._staged("mini", "0123456789abcdef") as live:
        for _ in range(3):
            procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
            time.sleep(0.5)
        outputs = [p.communicate(timeout=HANG_GUARD_S)[0] for p in procs]
        assert live.is_dir()
        (live / "summary.json").write_text(json.dumps({"run_id": "0123456789abcdef", "experiment": "mini"}))
    assert RunStore(runs).is_complete("mini", "0123456789abcdef")
    shutil.rmtree(runs / "mini" / "0123456789abcdef")
    for p, output in zip(procs, outputs):
        assert p.returncode == 0 and "Traceback" not in output, output
        assert "mini: 4 runs (4 simulated, 0 reused), 0 fell, 0 failed" in output
    check = check_store(runs)
    assert check.ok and check.verified == 4 and not check.stale_temporaries
    assert not [p for p in (runs / "mini").iterdir() if p.name.startswith(".")]
    assert len(pd.read_parquet(runs / "mini" / "summary.parquet")) == 4


def test_ctrl_c_prints_one_line_and_keeps_the_finished_runs(tmp_path):
    exp = _mini(tmp_path, 30, duration=1.5)
    runs = tmp_path / "runs"
    cmd = [sys.executable, "-m", "repro.cli", "run", str(exp), "--out", str(runs), "--no-record", "-j", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + HANG_GUARD_S
    while time.time() < deadline:  # until 2 runs are complete
        if (runs / "mini").is_dir() and len(list((runs / "mini").glob(f"*/{MANIFEST_FILE}"))) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole process group
    out, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err and "Traceback" not in out, err
    done = len(list((runs / "mini").glob(f"*/{MANIFEST_FILE}")))
    assert 2 <= done < 30
    lines = [x for x in err.splitlines() if x.startswith("interrupted")]
    assert lines == [f"interrupted: {done} runs finished, rerun to resume"], err
    check = check_store(runs)
    assert check.ok and check.verified == done and not check.stale_temporaries
    assert len(pd.read_parquet(runs / "mini" / "summary.parquet")) == done


def test_summary_table_is_not_shrunk_by_a_file_with_a_registered_name(tmp_path):
    """The case of issue 17: a copy named controller-comparison would have cut its table from 12 rows to 1."""
    copy = tmp_path / "cc.yaml"
    copy.write_text("name: controller-comparison\nbase: {duration: 0.4, stats_start: 0.2}\n")
    res = runner.invoke(app, ["run", str(copy), "--out", str(tmp_path / "runs")])
    assert res.exit_code == 2 and not (tmp_path / "runs").exists()
    assert f"{copy}:1: name: 'controller-comparison' belongs to experiments/controller-comparison.yaml" in res.output


def test_run_id_of_runs_is_unchanged_by_the_manifest(pristine):
    """The manifest is not part of what a run depends on: its id is still the hash of config and code."""
    _, runs = pristine
    for folder in (runs / "mini").iterdir():
        if folder.is_dir():
            import yaml

            cfg = RunConfig.model_validate(yaml.safe_load((folder / "config.yaml").read_text()))
            assert run_id(cfg) == folder.name


def test_report_skip_damaged_leaves_the_damaged_run_out(tmp_path):
    store = RunStore(tmp_path / "runs")
    ids = []
    for seed, terrain in ((1, "flat"), (0, "flat"), (0, "uneven")):
        cfg = RunConfig.model_validate({"duration": 0.4, "stats_start": 0.2, "seed": seed, "terrain": terrain})
        axes = {"terrain": terrain, "seed": seed}
        s = execute_run("controller-comparison", cfg.model_dump(mode="json"), str(store.root), axes, None)
        ids.append(s["run_id"])
    write_experiment_summary(store, "controller-comparison", set(ids))
    _zero_4k(store.run_dir("controller-comparison", ids[0]) / "timeseries.parquet")
    res = runner.invoke(app, ["report", "--runs", str(store.root), "--out", str(tmp_path / "report"), "--skip-damaged"])
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    assert f"skipped damaged: {store.run_dir('controller-comparison', ids[0])}: timeseries.parquet" in res.output
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert "`controller-comparison`: 2 runs" in report  # the provenance section counts the intact runs only


def test_verify_repair_removes_stale_temporaries_only(tmp_path):
    store = RunStore(tmp_path / "runs")
    (store.root / "mini").mkdir(parents=True)
    stale = store.root / "mini" / f"{TMP_PREFIX}0123-1-dead"
    stale.mkdir()
    (stale / "timeseries.parquet").write_bytes(b"half")
    with store._staged("mini", "fedcba9876543210") as live:
        res = runner.invoke(app, ["verify", "--runs", str(store.root)])
        assert res.exit_code == 0 and "0 runs verified, 0 damaged, 0 damaged tables, 1 stale temporary" in res.output
        res = runner.invoke(app, ["verify", "--runs", str(store.root), "--repair"])
        assert res.exit_code == 0 and "removed 1 stale temporary folders" in res.output, res.output
        assert live.is_dir() and not stale.exists()
        (live / "summary.json").write_text(json.dumps({"run_id": "fedcba9876543210", "experiment": "mini"}))
    res = runner.invoke(app, ["verify", "--runs", str(store.root)])
    assert res.exit_code == 0 and "1 runs verified, 0 damaged" in res.output


def test_files_where_folders_belong(store, tmp_path):
    exp, runs, folders = store
    shutil.rmtree(folders[0])
    folders[0].write_text("not a run")
    res = runner.invoke(app, ["run", str(exp), "--out", str(runs), "--no-record", "-j", "1"])
    assert res.exit_code == 0 and f"redoing damaged run mini/{folders[0].name}: not a folder" in res.output, res.output
    assert check_store(runs).ok and check_store(runs).verified == 3 and folders[0].is_dir()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "mini").write_text("")
    res = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "other"), "--no-record"])
    _ = [line for line in res.output.splitlines() if line.strip()]
    assert res.exit_code == 2 and _ == [f"error: {tmp_path / 'other' / 'mini'}: not a folder (the run store keeps "
                                        "the runs of mini there)"], res.output


def test_the_store_does_not_import_the_recording():
    """Issue 19: the caller passes the recording's writer in (repro.api.recorder)."""
    code = ("import sys, repro.store.execute, repro.store.runstore, repro.store.ray_executor\n"
            "print(sorted(m for m in sys.modules if m.startswith('repro.record')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_config_yaml_is_the_text_of_safe_dump():
    """config.yaml is written with libyaml's emitter where it is there: the same text as before, for the runs of
    every experiment (drawn conditions, pushes, sweeps of nested fields)."""
    import yaml

    from repro.config.experiment import expand, list_experiments, load_experiment
    from repro.store.runstore import config_dict, config_yaml

    n = 0
    for name in list_experiments():
        exp = load_experiment(str(name))
        if exp.sweep or not exp.include:
            for run in expand(exp)[:3]:
                assert config_yaml(run.config) == yaml.safe_dump(config_dict(run.config), sort_keys=False)
                n += 1
    assert n > 50


def test_a_run_folder_reads_back_as_the_episode_tables(tmp_path):
    """The tables are written from their column arrays (no pandas conversion): pandas.read_parquet gives the
    episode's frames, every column, dtype and value."""
    from repro.sim.episode import run_episode
    from repro.store.runstore import CONTACTS_FILE, TIMESERIES_FILE

    cfg = RunConfig.model_validate({"terrain": "uneven", "duration": 0.5, "stats_start": 0.25, "randomize": "nominal"})
    s = execute_run("mini", cfg.model_dump(mode="json"), str(tmp_path), {"seed": 0}, None)
    folder = tmp_path / "mini" / s["run_id"]
    episode = run_episode(cfg)
    pd.testing.assert_frame_equal(pd.read_parquet(folder / TIMESERIES_FILE), episode.timeseries, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(folder / CONTACTS_FILE), episode.contacts, check_exact=True)
    assert RunStore(tmp_path).verify_run("mini", s["run_id"]) is None
