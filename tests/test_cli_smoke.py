"""The real CLI end to end: repro run on a short flat-trot, then its run folder read back."""

import json
import os

import pandas as pd
import yaml
from typer.testing import CliRunner

from repro.cli import app
from repro.config.schema import RunConfig
from repro.metrics.summary import METRICS
from repro.store.runstore import run_id

runner = CliRunner()


def test_repro_run_flat_trot_writes_a_complete_run_folder(tmp_path):
    res = runner.invoke(app, ["run", "flat-trot", "--duration", "2", "--out", str(tmp_path), "--no-record", "-j", "1"])
    assert res.exit_code == 0, res.output
    runs = [p for p in (tmp_path / "flat-trot").iterdir() if p.is_dir()]
    assert len(runs) == 1
    run = runs[0]
    cfg = RunConfig.model_validate(yaml.safe_load((run / "config.yaml").read_text()))
    assert cfg.duration == 2.0 and cfg.controller.name == "proposed"
    assert run.name == run_id(cfg)
    summary = json.loads((run / "summary.json").read_text())
    assert set(METRICS) | {"run_id", "experiment", "status", "fell", "metrics_version"} <= set(summary)
    contacts = pd.read_parquet(run / "contacts.parquet")
    assert len(contacts) == 800  # every physics step of 2 s at 2.5 ms
    assert summary["run_id"] == run.name and summary["experiment"] == "flat-trot"
    ts = pd.read_parquet(run / "timeseries.parquet")
    assert len(ts) == 400
    prov = json.loads((run / "provenance.json").read_text())
    assert {"git_commit", "git_dirty", "mujoco", "dm_control", "numpy", "repro", "platform", "started_utc"} <= set(prov)
    from repro.sim.steppers import native_available

    native = native_available() and os.environ.get("REPRO_BACKEND", "auto") != "python"
    assert prov["control_backend"] == ("native" if native else "python")
    table = pd.read_csv(tmp_path / "flat-trot" / "summary.csv")
    assert list(table.run_id) == [run.name]
    manifest = json.loads((run / "manifest.json").read_text())  # every other file of the folder, hashed
    assert set(manifest["files"]) == {p.name for p in run.iterdir()} - {"manifest.json"}
    assert manifest["files"]["summary.json"]["size"] == (run / "summary.json").stat().st_size
    res = runner.invoke(app, ["verify", "--runs", str(tmp_path)])
    assert res.exit_code == 0 and f"{tmp_path}: 1 runs verified, 0 damaged" in res.output


def test_assumptions_command_lists_the_register():
    res = runner.invoke(app, ["assumptions", "--json"])
    assert res.exit_code == 0
    keys = {a["key"] for a in json.loads(res.output)}
    assert {"A-foot", "A-vmc-gains", "A-mass", "A-physics", "A-friction", "A-torque", "A-speed", "A-signs"} <= keys
