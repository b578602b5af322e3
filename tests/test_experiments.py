"""Declarative experiments: bad-file corpus, sweep expansion, run ids, the cached/resumable store, --jobs."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from repro.cli import app
from repro.config.experiment import expand, load_experiment, with_overrides
from repro.config.files import ConfigError
from repro.config.schema import RunConfig
from repro.store.runstore import run_id

runner = CliRunner()
BAD = Path(__file__).parent / "bad_experiments"

# file -> a fragment the one-line error must contain (besides the file name)
EXPECTED = {
    "key_typo.yaml": "base.controler: unknown field",
    "wrong_type.yaml": "base.duration: Input should be a number",
    "negative_duration.yaml": "base.duration: Input should be greater than 0",
    "mu_out_of_range.yaml": "base.swing.mu: Input should be less than or equal to 0.2",
    "timestep_not_dividing.yaml": "does not divide the control period",
    "unknown_controller.yaml": "base.controller.name: unknown controller 'mpc' (known: proposed, trajectory, vmc_fixed_swing",
    "unknown_gait.yaml": "base.gait.name: Input should be 'trot' or 'pace'",
    "missing_terrain.yaml": "unknown terrain 'mountains'",
    "empty_sweep_axis.yaml": "sweep axis 'seed' is empty",
    "invalid_yaml.yaml": "invalid YAML",
    "empty.yaml": "file is empty",
    "terrain_path_escape.yaml": "must be a name from terrains/ (no paths)",
    "sweep_bad_value.yaml": "sweep point (terrain.height=-1.0): terrain.height: Input should be greater than 0",
    "sweep_unknown_path.yaml": "controler: unknown field",
    "yaml_object_construction.yaml": "invalid YAML: could not determine a constructor",
    "not_a_mapping.yaml": "top level must be a mapping",
    "bad_name.yaml": "name: String should match pattern",
    "unknown_foot.yaml": "base.robot.foot.shape: Input should be 'sphere', 'cylinder', 'capsule' or 'box', got 'cube'",
    "unreachable_height.yaml": "leg cannot reach",
    "missing_include.yaml": "include: unknown experiment 'no-such-experiment'",
    "include_path_escape.yaml": "include.0: String should match pattern",
    # issue 17: YAML without limits, grids, values
    "duplicate_key.yaml": ":4: invalid YAML: duplicate key 'duration' (first on line 3)",
    "billion_laughs.yaml": "invalid YAML: aliases expand to more than 100000 nodes",
    "deep_nesting.yaml": ":3: invalid YAML: nested deeper than 32 levels",
    "tab_indent.yaml": "invalid YAML",
    "not_utf8.yaml": "cannot read (not UTF-8 text)",
    "two_documents.yaml": "invalid YAML: but found another document",
    "sweep_too_large.yaml": ":2: sweep: 20200 runs (200 seed x 101 swing.mu), more than the limit of 10000",
    "repeated_sweep_value.yaml": ":3: sweep.seed: value 0 is repeated",
    "repeated_sweep_run.yaml": ":3: sweep points (seed=1) and (seed=1.0) are the same run",
    "sweep_axis_not_list.yaml": "sweep.seed: Input should be a valid list",
    "sweep_axis_into_a_value.yaml": ":3: sweep.seed.x: 'seed' is not a section",
    "registered_name.yaml": ":1: name: 'controller-comparison' belongs to experiments/controller-comparison.yaml",
    "inf_gain.yaml": ":4: base.controller.vmc.k_h: Input should be a finite number",
    "nan_fixed_swing_foot.yaml": ":5: base.controller.fixed_swing_foot.0: Input should be a finite number",
    "inf_mass.yaml": ":3: base.robot.trunk_mass: Input should be a finite number",
    "inf_noise.yaml": ":3: base.noise.gyro_rad_s: Input should be a finite number",
    "inf_fall_height.yaml": ":3: base.fall.min_height: Input should be a finite number",
    "sweep_nonfinite_value.yaml": "sweep point (init.height_offset=-inf): init.height_offset: Input should be a finite number",
    "bool_duration.yaml": ":3: base.duration: Input should be a number, not the boolean true",
    "bool_seed_sweep.yaml": "sweep point (seed=True): seed: Input should be a number, not the boolean true",
    "number_for_bool.yaml": ":3: base.swing.liftoff_blend: Input should be true or false, not the number 1",
    "quoted_number.yaml": ":3: base.duration: Input should be a number, not the string '20'",
    # issue 19: the zip and one-at-a-time sweep forms
    "training_seed.yaml": ":3: seed: 10000 is a training seed of `repro tune` (seeds from 1000 up)",
    "zip_unequal_lengths.yaml": ":2: zip: every zip axis needs the same number of values, got terrain.size_x 2, "
                                "terrain.size_y 1",
    "zip_repeated_row.yaml": ":2: zip: row 3 (seed=0, swing.mu=0.05) repeats row 1",
    "axis_in_two_forms.yaml": ":5: zip.seed: also an axis of sweep",
    "one_at_a_time_base_value.yaml": ":4: one_at_a_time.controller.vmc.k_h: value 4000.0 makes the base run",
    "times_not_a_number.yaml": ":3: one_at_a_time.controller.name: times needs a number at this path of the base "
                               "run, it is 'proposed'",
    "one_at_a_time_bad_form.yaml": ":2: one_at_a_time: axis 'controller.vmc.k_vx': a list of values or "
                                   "{times: [factors]}, got the keys factor",
}


def test_corpus_is_complete():
    assert {p.name for p in BAD.glob("*.yaml")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_file_gives_one_line_error_and_exit_2(name):
    path = BAD / name
    res = runner.invoke(app, ["validate", str(path)])
    assert res.exit_code == 2
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    assert EXPECTED[name] in lines[0]
    if name not in ("missing_include.yaml",):
        assert str(path) in lines[0]
    assert "Traceback" not in res.output
    # run refuses it the same way, before simulating anything
    res = runner.invoke(app, ["run", str(path), "--out", "/nonexistent/never-written"])
    assert res.exit_code == 2 and EXPECTED[name] in res.output


def test_missing_file_and_unknown_name():
    for target, fragment in (("nope/missing.yaml", "file not found"), ("no-such-exp", "unknown experiment")):
        res = runner.invoke(app, ["validate", target])
        assert res.exit_code == 2 and fragment in res.output


def test_yaml_is_loaded_safely(tmp_path):
    marker = tmp_path / "pwned"
    bad = tmp_path / "evil.yaml"
    bad.write_text(f'name: evil\nbase: !!python/object/apply:os.system ["touch {marker}"]\n')
    res = runner.invoke(app, ["validate", str(bad)])
    assert res.exit_code == 2 and not marker.exists()


def test_every_shipped_experiment_is_valid():
    res = runner.invoke(app, ["validate", *map(str, sorted(Path("experiments").glob("*.yaml")))])
    assert res.exit_code == 0, res.output


def test_sweep_expansion_counts():
    assert len(expand(load_experiment("terrain-sweep"))) == 3 * 6 * 10
    assert len(expand(load_experiment("controller-comparison"))) == 3 * 2 * 30
    assert len(expand(load_experiment("flat-trot"))) == 1
    exp = with_overrides(load_experiment("terrain-sweep"), seeds=2, sets=["sweep.terrain.height=[0.2, 0.3]"])
    runs = expand(exp)
    assert len(runs) == 3 * 2 * 2
    assert {r.config.terrain.height for r in runs} == {0.2, 0.3}
    assert len({run_id(r.config) for r in runs}) == len(runs)


def test_overrides_are_validated_like_files():
    exp = load_experiment("flat-trot")
    for kwargs, fragment in (
        ({"duration": -1.0}, "duration"),
        ({"sets": ["swing.mu=0.5"]}, "swing.mu"),
        ({"sets": ["controller.nmae=proposed"]}, "unknown field"),
        ({"sets": ["novalue"]}, "expected dotted.path=value"),
        ({"seeds": 0}, "at least 1"),
    ):
        with pytest.raises(ConfigError, match=fragment):
            with_overrides(exp, **kwargs)
    res = runner.invoke(app, ["run", "flat-trot", "--set", "physics.timestep=0.003", "--out", "/nonexistent/x"])
    assert res.exit_code == 2 and "does not divide" in res.output


def test_run_id_is_stable_and_changes_with_any_resolved_field():
    base = RunConfig()
    assert run_id(base) == run_id(RunConfig.model_validate(base.model_dump(mode="json")))
    assert run_id(base) == run_id(RunConfig())
    variants = [
        {"seed": 1},
        {"duration": 19.0},
        {"controller": {"vmc": {"k_h": 4001.0}}},
        {"robot": {"foot": {"half_width": 0.081}}},
        {"terrain": "uneven"},
        {"physics": {"friction": 0.8}},
        {"swing": {"mu": 0.0}},
    ]
    ids = {run_id(RunConfig.model_validate(v)) for v in variants}
    assert len(ids) == len(variants) and run_id(base) not in ids


def _experiment_file(tmp_path: Path, n_seeds: int, duration: float = 1.0) -> Path:
    path = tmp_path / "mini.yaml"
    path.write_text(
        "name: mini\ndescription: test sweep\nbase:\n"
        f"  duration: {duration}\n  stats_start: 0.5\nsweep:\n  seed: {list(range(n_seeds))}\n"
    )
    return path


def _complete_runs(store: Path) -> list[Path]:
    # not the staging folders (.tmp-*): they hold a summary.json before their manifest and rename
    return sorted(p for p in (store / "mini").iterdir()
                  if p.is_dir() and not p.name.startswith(".tmp-") and (p / "summary.json").exists())


def test_second_run_simulates_nothing_and_force_reruns(tmp_path):
    exp = _experiment_file(tmp_path, 2)
    store = tmp_path / "runs"
    args = ["run", str(exp), "--out", str(store), "--no-record", "-j", "1"]
    first = runner.invoke(app, args)
    assert first.exit_code == 0 and "2 simulated, 0 reused" in first.output
    mtimes = {p: (p / "summary.json").stat().st_mtime_ns for p in _complete_runs(store)}
    second = runner.invoke(app, args)
    assert second.exit_code == 0 and "0 simulated, 2 reused" in second.output
    assert {p: (p / "summary.json").stat().st_mtime_ns for p in _complete_runs(store)} == mtimes
    third = runner.invoke(app, args + ["--force"])
    assert "2 simulated" in third.output


def test_killed_sweep_is_completed_by_the_rerun(tmp_path):
    exp = _experiment_file(tmp_path, 6, duration=2.0)
    store = tmp_path / "runs"
    cmd = [sys.executable, "-m", "repro.cli", "run", str(exp), "--out", str(store), "--no-record", "-j", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        if (store / "mini").is_dir() and len(_complete_runs(store)) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = _complete_runs(store)
    assert 2 <= len(done_before) < 6
    res = runner.invoke(app, ["run", str(exp), "--out", str(store), "--no-record", "-j", "1"])
    assert res.exit_code == 0, res.output
    assert f"{len(done_before)} reused" in res.output
    runs = _complete_runs(store)
    assert len(runs) == 6
    assert not [p for p in (store / "mini").iterdir() if p.name.startswith(".tmp-")]
    table = pd.read_csv(store / "mini" / "summary.csv")
    assert len(table) == 6 and table.run_id.is_unique and sorted(table.seed) == list(range(6))


def test_jobs_do_not_change_results(tmp_path):
    exp = _experiment_file(tmp_path, 3)
    tables = []
    for jobs in ("1", "2"):
        store = tmp_path / f"runs{jobs}"
        res = runner.invoke(app, ["run", str(exp), "--out", str(store), "--no-record", "-j", jobs])
        assert res.exit_code == 0, res.output
        df = pd.read_csv(store / "mini" / "summary.csv")
        tables.append(df.drop(columns=["wall_time_s", "physics_wall_time_s", "real_time_factor"]))
    pd.testing.assert_frame_equal(*tables)


def test_a_process_that_records_is_replaced_after_its_share_of_runs(tmp_path, monkeypatch):
    """Rerun keeps ~4 MB per recording in the process that wrote it: recorded sweeps recycle workers."""
    import json

    from repro.store import execute

    monkeypatch.setattr(execute, "RECORDED_RUNS_PER_WORKER", 2)
    exp = _experiment_file(tmp_path, 5, duration=0.6)

    def workers(store: Path) -> list[str]:
        return [json.loads((p / "provenance.json").read_text())["worker"] for p in _complete_runs(store)]

    res = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "rec"), "-j", "1"])
    assert res.exit_code == 0, res.output
    recorded = workers(tmp_path / "rec")
    assert len(recorded) == 5 and all(not w.endswith(f":{os.getpid()}") for w in recorded)  # not in-process
    assert max(recorded.count(w) for w in recorded) <= 2 and len(set(recorded)) >= 3
    res = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "plain"), "-j", "1", "--no-record"])
    assert res.exit_code == 0, res.output
    assert set(workers(tmp_path / "plain")) == {f"{os.uname().nodename}:{os.getpid()}"}  # one job: in-process


def test_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    path = tmp_path / "mini.yaml"
    path.write_text(
        "name: mini\nbase:\n  duration: 1.0\n  stats_start: 0.5\n  robot: {torque_limit: 1.0e12}\n"
        "sweep:\n  controller.swing_pd.kp: [800.0, 1.0e+10]\n"
    )
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "runs"), "--no-record", "-j", "1"])
    assert res.exit_code == 1
    assert "failed: mini/" in res.output and "diverged" in res.output
    table = pd.read_csv(tmp_path / "runs" / "mini" / "summary.csv")
    assert sorted(table.status) == ["diverged", "ok"]


def test_unwritable_output_folder_is_a_one_line_error(tmp_path):
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("")
    res = runner.invoke(app, ["run", "flat-trot", "--out", str(not_a_dir), "--duration", "1", "--no-record"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --out {not_a_dir}: cannot write the run store")


def test_run_folder_is_complete_only_when_every_writer_succeeded(tmp_path):
    """Extra files (the recording) are written beside the timeseries; a failing one leaves no complete run."""
    from repro.sim.episode import run_episode
    from repro.store.execute import build_summary
    from repro.store.runstore import RunStore, now, provenance

    cfg = RunConfig.model_validate({"duration": 0.2, "stats_start": 0.1})
    result = run_episode(cfg)
    summary = build_summary("mini", cfg, result, {})
    store = RunStore(tmp_path / "runs")

    def broken(path: Path) -> None:
        path.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        store.write_run("mini", cfg, result.timeseries, summary, provenance(now()), {"recording.rrd": broken})
    assert not store.is_complete("mini", summary["run_id"]) and not _complete_runs(tmp_path / "runs")

    folder = store.write_run("mini", cfg, result.timeseries, summary, provenance(now()),
                             {"extra.bin": lambda p: p.write_bytes(b"x" * 10)})  # fmt: skip
    assert store.is_complete("mini", summary["run_id"]) and (folder / "extra.bin").read_bytes() == b"x" * 10
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "timeseries.parquet"), result.timeseries)


def test_the_json_schema_accepts_what_the_loader_accepts():
    """`repro schema` (for editors): inline built-in terrains, terrain names and plug-in kinds validate with the
    jsonschema reader; an unknown built-in field does not."""
    import jsonschema

    from repro.config.schema import ExperimentConfig

    schema = ExperimentConfig.model_json_schema()
    for base in ({"terrain": {"kind": "uneven", "height": 0.2}}, {"terrain": "uneven"}, {"terrain": {"kind": "flat"}},
                 {"terrain": {"kind": "ramp.py:Ramp", "slope": 0.1}}, {"controller": {"name": "proposed"}}):
        jsonschema.validate({"name": "x", "base": base}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"name": "x", "base": {"terrain": {"kind": "uneven", "heigth": 0.2}}}, schema)
