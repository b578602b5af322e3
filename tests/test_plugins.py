"""A plug-in controller from a file outside the package, exactly as the README's "Extending" section shows it:
validated with its own Params, run by `repro run` in worker processes, recorded, and shown by `repro report`."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from repro.cli import app
from repro.config.schema import RunConfig
from repro.registry import controllers as registry
from repro.sim.episode import run_episode

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def readme_plugin() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(# soft_vmc\.py:.*?)```", text, flags=re.S)
    assert len(blocks) == 1, "the README's Extending section has one soft_vmc.py example"
    return blocks[0]


@pytest.fixture()
def plugin(tmp_path, monkeypatch) -> str:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "soft_vmc.py").write_text(readme_plugin())
    return "soft_vmc.py:SoftVMC"


SHORT = {"duration": 2.0, "stats_start": 1.0}


def test_plugin_validates_its_own_params(plugin):
    cfg = RunConfig.model_validate(SHORT | {"controller": {"name": plugin}})
    assert cfg.controller.params == {"stiffness": 0.5}  # completed with the plug-in's default
    assert cfg.controller.source_sha and len(cfg.controller.source_sha) == 16
    spec = registry.get(plugin)
    assert spec.label.startswith("soft VMC") and spec.color == "#1b9e77" and not spec.builtin
    with pytest.raises(ValueError, match=r"params\.stiffness"):
        RunConfig.model_validate({"controller": {"name": plugin, "params": {"stiffness": 9}}})
    with pytest.raises(ValueError, match=r"params\.stifness"):
        RunConfig.model_validate({"controller": {"name": plugin, "params": {"stifness": 1}}})
    with pytest.raises(ValueError, match="takes no params"):
        RunConfig.model_validate({"controller": {"name": "proposed", "params": {"x": 1}}})
    with pytest.raises(ValueError, match="has no class Nope"):
        RunConfig.model_validate({"controller": {"name": "soft_vmc.py:Nope"}})
    with pytest.raises(ValueError, match="no such file"):
        RunConfig.model_validate({"controller": {"name": "missing.py:SoftVMC"}})


def test_plugin_equals_the_proposed_controller_at_stiffness_one(plugin):
    """At scale 1 the plug-in's stance is the proposed controller's: the same episode, bit for bit."""
    ours = run_episode(RunConfig.model_validate(SHORT | {"controller": {"name": plugin, "params": {"stiffness": 1.0}}}))
    ref = run_episode(RunConfig.model_validate(SHORT | {"controller": {"name": "proposed"}}))
    pd.testing.assert_frame_equal(ours.timeseries, ref.timeseries, check_exact=True)
    soft = run_episode(RunConfig.model_validate(SHORT | {"controller": {"name": plugin, "params": {"stiffness": 0.5}}}))
    assert not soft.timeseries.roll_rad.equals(ref.timeseries.roll_rad)  # the parameter reaches the stance


def test_plugin_source_change_changes_the_run_id(plugin, tmp_path):
    from repro.store.runstore import run_id

    cfg = RunConfig.model_validate({"controller": {"name": plugin}})
    before = run_id(cfg)
    (tmp_path / "other.py").write_text(readme_plugin() + "\n# edited\n")
    edited = RunConfig.model_validate({"controller": {"name": "other.py:SoftVMC"}})
    assert edited.controller.source_sha != cfg.controller.source_sha
    assert run_id(edited.model_copy(update={"controller": cfg.controller.model_copy(
        update={"source_sha": edited.controller.source_sha})})) != before


def test_plugin_runs_in_workers_is_recorded_and_reported(plugin, tmp_path):
    store = tmp_path / "runs"
    names = f"[proposed, {plugin}]"
    res = runner.invoke(app, ["run", "controller-comparison", "--out", str(store), "--seeds", "2", "--duration", "2",
                              "--set", f"sweep.controller.name={names}", "--set", "sweep.terrain=[flat]", "-j", "2"])
    assert res.exit_code == 0, res.output
    table = pd.read_parquet(store / "controller-comparison" / "summary.parquet")
    assert sorted(table.controller.unique()) == sorted(["proposed", plugin])
    for rid in table[table.controller == plugin].run_id:
        folder = store / "controller-comparison" / rid
        assert (folder / "recording.rrd").stat().st_size > 0
        cfg = yaml.safe_load((folder / "config.yaml").read_text())
        assert cfg["controller"]["name"] == plugin and cfg["controller"]["params"] == {"stiffness": 0.5}
    rep = runner.invoke(app, ["report", "--runs", str(store), "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
    report = (tmp_path / "rep" / "REPORT.md").read_text()
    assert "soft VMC (cycloid swing + VMC x stiffness)" in report


def readme_terrain() -> str:
    blocks = re.findall(r"```python\n(# ramp\.py:.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def test_plugin_terrain_builds_walks_and_is_labelled(tmp_path, monkeypatch):
    """A ramp from a file: validated by its own model, built into MuJoCo (the foot rises with the ground),
    read by the fall test's height, labelled in the recording and grouped in the report's tables."""
    import mujoco
    from repro.model.scene import build_scene
    from repro.record.recording import terrain_label
    from repro.report.tables import _terrain_groups

    monkeypatch.chdir(tmp_path)
    (tmp_path / "ramp.py").write_text(readme_terrain())
    cfg = RunConfig.model_validate(SHORT | {"duration": 6.0, "terrain": {"kind": "ramp.py:Ramp", "slope": 0.1}})
    assert cfg.terrain.slope == 0.1 and terrain_label(cfg) == "ramp 10 %"
    with pytest.raises(ValueError, match=r"terrain\.slope"):
        RunConfig.model_validate({"terrain": {"kind": "ramp.py:Ramp", "slope": 2}})
    with pytest.raises(ValueError, match="unknown terrain kind 'ramps'"):
        RunConfig.model_validate({"terrain": {"kind": "ramps"}})
    # MuJoCo's own ray cast onto the built ground agrees with the surface the fall test reads
    from dm_control import mjcf

    scene = build_scene(cfg)
    physics, terrain = mjcf.Physics.from_mjcf_model(scene.mjcf_model), scene.terrain
    m, d = physics.model.ptr, physics.data.ptr
    geomid = np.array([-1], dtype=np.int32)
    for x in (0.0, 2.0, 4.0):
        dist = mujoco.mj_ray(m, d, np.array([x, 0.3, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
        assert abs((5.0 - dist) - terrain.height_at(x, 0.3)) < 1e-6
    assert abs(terrain.height_at(4.0, 0.0) - 0.3) < 1e-9
    r = run_episode(cfg)
    assert r.status in ("ok", "fell")
    ts = r.timeseries
    # Stance feet on the ramp stand on it: foot centre one foot radius above the ground under it.
    # (The proposed controller does not walk far up a 10 % ramp: it falls within a few metres; a finding
    # of this plug-in, not a test of it.)
    on_ramp = []
    for leg in ("LF", "RF", "LH", "RH"):
        x, y, z = (ts[f"footw_{leg}_{a}_m"] for a in "xyz")
        stance = (ts[f"swing_{leg}"] == 0) & (x > 1.1) & (ts.t_s < (r.fall_time_s or 1e9) - 0.5)
        on_ramp += [zi - cfg.robot.foot.radius - terrain.height_at(xi, yi) for xi, yi, zi in zip(x[stance], y[stance], z[stance])]
    assert len(on_ramp) > 20 and np.median(np.abs(on_ramp)) < 0.01, (len(on_ramp), np.median(on_ramp))
    groups = _terrain_groups(pd.DataFrame({"terrain_kind": ["ramp.py:Ramp", "flat", "ramp.py:Ramp", "uneven"],
                                           "terrain_label": ["ramp 10 %", "flat", "ramp 2 %", "uneven 0.20 m"]}))
    assert [g for g, _ in groups] == ["flat", "uneven 0.20 m", "ramp 10 %", "ramp 2 %"]  # two ramps: two groups


def test_report_reads_a_plugin_run_without_the_plugin(plugin, tmp_path, monkeypatch):
    """A stored run of a plug-in whose file is gone: its config reads back as stored (name, params, hash),
    the report builds and shows it under its label or name."""
    store = tmp_path / "runs"
    res = runner.invoke(app, ["run", "controller-comparison", "--out", str(store), "--seeds", "1", "--duration", "2",
                              "--set", f"sweep.controller.name=[proposed, {plugin}]", "--set", "sweep.terrain=[flat]",
                              "--no-record"])  # fmt: skip
    assert res.exit_code == 0, res.output
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # soft_vmc.py does not resolve from here
    from repro.report.data import load_runs

    data = load_runs(store, {"controller-comparison": "test"})
    rid = data.summary("controller-comparison").query("controller == @plugin").run_id.iloc[0]
    cfg = data.config("controller-comparison", rid)
    assert cfg.controller.name == plugin and cfg.controller.params == {"stiffness": 0.5} and cfg.controller.source_sha
    rep = runner.invoke(app, ["report", "--runs", str(store), "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
