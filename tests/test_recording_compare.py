"""`repro view EXPERIMENT`: the runs of an experiment as one comparison recording, named by what differs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from repro.config.schema import RunConfig
from repro.record import compare, view
from repro.record.recording import write_recording
from repro.record.series import plot_path
from repro.store.execute import execute_run
from repro.store.runstore import RECORDING_FILE

EXPERIMENT = "cmp-test"
CONTROLLERS = ("proposed", "trajectory")
_RUN = subprocess.run  # view.subprocess.run is replaced in a test


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    rr.set_strict_mode(True)
    root = tmp_path_factory.mktemp("store")
    folders = []
    for controller in CONTROLLERS:
        for seed in (0, 1):
            cfg = RunConfig.model_validate({"duration": 0.4, "stats_start": 0.2, "seed": seed, "controller": {"name": controller}})
            summary = execute_run(EXPERIMENT, cfg.model_dump(mode="json"), str(root), {}, write_recording)
            assert summary["status"] == "ok", summary
            folders.append(root / EXPERIMENT / summary["run_id"])
    return root, folders


def test_labels_name_what_differs() -> None:
    base = RunConfig.model_validate({"duration": 1.0, "stats_start": 0.5})
    configs = [base.model_copy(update={"seed": s, "controller": base.controller.model_copy(update={"name": c})})
               for c in CONTROLLERS for s in (0, 3)]  # fmt: skip
    labels = compare.describe(configs)
    assert labels[0] == {"controller": "proposed", "seed": "seed 0"}
    assert labels[3] == {"controller": "trajectory", "seed": "seed 3"}
    uneven = RunConfig.model_validate({"duration": 1.0, "stats_start": 0.5, "terrain": "uneven"})
    assert compare.describe([base, uneven]) == [{"terrain": "flat"}, {"terrain": "uneven 0.20 m"}]


def test_view_experiment_opens_one_comparison_recording(runs, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root, folders = runs
    monkeypatch.setattr(compare.tempfile, "gettempdir", lambda: str(tmp_path))
    calls = []
    monkeypatch.setattr(view.subprocess, "run", lambda cmd, check: calls.append(cmd))
    view.view_target(EXPERIMENT, root, web=True)
    (cmd,) = calls
    rrd = Path(cmd[-1])
    assert rrd.parent == tmp_path / "repro-view" and rrd.is_file()
    assert all(str(f / RECORDING_FILE) not in cmd for f in folders)  # one recording, not one per run
    view.view_target(EXPERIMENT, root, web=True)
    assert calls[1] == cmd  # built once, then reused
    assert _RUN([sys.executable, "-m", "rerun", "rrd", "verify", str(rrd)], capture_output=True).returncode == 0

    reader = rr.chunk.RrdReader(rrd)
    (bp,) = reader.blueprints()
    layout = reader.store(store=bp).summary()
    assert layout.count("/EyeControls3D rows=") == len(CONTROLLERS)  # one following 3D view per controller, side by side
    store = reader.store()
    summary = store.summary()
    # Every run's attitude and speed, under a prefix naming what differs (controller, then seed).
    for controller in CONTROLLERS:
        for seed in (0, 1):
            for group in ("roll", "pitch", "velocity"):
                assert f"/{controller}/seed_{seed}/{plot_path(group)} rows=" in summary
        assert f"/{controller}/seed_0/world/robot/trunk rows=" in summary  # the first seed drawn in 3D
        assert f"/{controller}/seed_1/world/robot/trunk rows=" not in summary
    names = [v for chunk in store.stream().filter(content=f"/trajectory/seed_1/{plot_path('roll')}", is_static=True,
                                                  components="SeriesLines:names").to_chunks()  # fmt: skip
             for v in chunk.to_record_batch().column("SeriesLines:names").to_pylist()]
    assert names == [["trajectory · seed 1"]]
    rolls = [v for chunk in store.stream().filter(content=f"/proposed/seed_0/{plot_path('roll')}", is_static=False,
                                                  components="Scalars:scalars").to_chunks()  # fmt: skip
             for v in chunk.to_record_batch().column("Scalars:scalars").to_pylist()]
    assert len(rolls) == 80 and np.isfinite(np.array(rolls, dtype=float)).all()  # 0.4 s at 200 Hz
