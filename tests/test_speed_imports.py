"""Issue 20: what a command imports before it needs it. A sweep's driver (repro.api, the CLI) imports no
pandas, no MuJoCo or dm_control, no plotting or recording library: the workers preload the simulation, and
pandas is imported where a table is built (the experiment's summary, a report)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ["pandas", "dm_control", "mujoco", "matplotlib", "rerun", "optuna", "ray"]


def _imported_by(code: str) -> dict[str, bool]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="disable")
    probe = f"import sys, json\n{code}\nprint(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_api_and_the_cli_import_no_heavy_library():
    assert not any(_imported_by("import repro.api, repro.cli, repro.store.execute, repro.metrics.summary").values())


def test_the_worker_preload_imports_the_simulation():
    got = _imported_by("import repro.store.execute, repro.sim.episode")
    assert got["mujoco"] and got["dm_control"]


def test_the_column_layout_s_joint_names_are_the_robot_s():
    from repro.model.robot import JOINT_NAMES
    from repro.sim import timeseries

    assert timeseries.JOINT_NAMES == JOINT_NAMES
