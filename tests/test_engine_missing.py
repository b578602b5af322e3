"""A run on an engine that is not installed (PyBullet without the '.[bullet]' extra): one line naming the
extra, exit 2, before any run starts or anything is written. Runs whether or not pybullet is installed."""

from __future__ import annotations

import importlib.util

from typer.testing import CliRunner

from repro.cli import app


def test_missing_pybullet_stops_the_sweep_before_it_starts(monkeypatch, tmp_path):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pybullet" else real(name, *a))
    out = tmp_path / "runs"
    res = CliRunner().invoke(app, ["run", "flat-trot", "--set", "physics.engine=bullet", "--set", "robot.armature=0", "--out", str(out), "--no-record"])
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    assert "physics.engine 'bullet'" in lines[0] and "pip install -e '.[bullet]'" in lines[0], lines[0]
    runs = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert not [p for p in runs if p.name in ("summary.csv", "summary.parquet", "config.yaml")], runs


def test_the_schema_names_every_registered_engine():
    import typing

    from repro.config.schema import PhysicsConfig
    from repro.sim.engines import ENGINES

    assert typing.get_args(PhysicsConfig.model_fields["engine"].annotation) == tuple(ENGINES)
