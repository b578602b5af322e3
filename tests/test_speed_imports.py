"""Issue 20: what a command imports before it needs it. A sweep's driver (repro.api, the CLI) imports no
pandas, no pyarrow, no MuJoCo or dm_control, no plotting or recording library: the workers preload the
simulation, and pandas is imported where a frame is read (a report); a run's tables and the experiment's
summary table are written without either (repro.store.plain_parquet)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ["pandas", "pyarrow", "dm_control", "mujoco", "matplotlib", "rerun", "optuna", "ray", "dm_control.mjcf"]


def _imported_by(code: str, modules: list[str] = HEAVY) -> dict[str, bool]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="disable")
    # printed at exit: the `repro` command ends its process in its exit handlers (repro.entry.exit_now)
    probe = (f"import atexit, sys, json\natexit.register(lambda: print(json.dumps({{m: m in sys.modules for m in {modules!r}}})))\n"
             f"{code}\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_api_and_the_cli_import_no_heavy_library():
    assert not any(_imported_by("import repro.api, repro.cli, repro.store.execute, repro.metrics.summary").values())


def test_the_worker_preload_imports_the_simulation():
    got = _imported_by("import repro.store.execute, repro.sim.episode")
    assert got["mujoco"]
    assert not got["pandas"]  # a run's tables are written and summarised from arrays
    assert not got["pyarrow"]  # and written by repro.store.plain_parquet
    assert not got["dm_control"]  # the MJCF builder is imported where a structure is compiled


def test_a_run_on_a_model_from_disk_imports_no_dm_control(tmp_path):
    """The first process compiles the structure (dm_control's MJCF) and writes it; a second process
    loads it (repro.sim.models' disk cache) and never imports dm_control's MJCF (its provenance reads
    the package's version: `import dm_control` alone, 0.5 ms)."""
    run = f"""
import os
os.environ["REPRO_MODEL_CACHE"] = {str(tmp_path / "models")!r}
from repro.config.schema import RunConfig
from repro.store.execute import execute_run
cfg = RunConfig.model_validate({{"duration": 0.5, "stats_start": 0.25, "terrain": "uneven"}})
s = execute_run("mini", cfg.model_dump(mode="json"), {str(tmp_path / "runs")!r}, {{}}, None)
assert s["status"] == "ok", s.get("traceback")
"""
    assert _imported_by(run)["dm_control.mjcf"]  # compiled
    assert len(list((tmp_path / "models").glob("*/*.mjb"))) == 1
    assert not _imported_by(run.replace('"mini"', '"again"'))["dm_control.mjcf"]  # loaded


def test_the_column_layout_s_joint_names_are_the_robot_s():
    from repro.model.robot import JOINT_NAMES
    from repro.sim import timeseries

    assert timeseries.JOINT_NAMES == JOINT_NAMES


def test_a_worker_runs_without_pandas(tmp_path):
    """A whole run in a worker (simulate, summarise, write its folder) with pandas made unimportable."""
    code = f"""
import sys
sys.modules["pandas"] = None
from repro.config.schema import RunConfig
from repro.store.execute import execute_run
cfg = RunConfig.model_validate({{"duration": 0.5, "stats_start": 0.25, "terrain": "uneven"}})
s = execute_run("mini", cfg.model_dump(mode="json"), {str(tmp_path)!r}, {{}}, None)
assert s["status"] == "ok", s.get("traceback")
"""
    _imported_by(code)
    assert len(list(tmp_path.glob("mini/*/manifest.json"))) == 1


def test_one_run_as_a_command_runs_without_pandas_or_pyarrow(tmp_path):
    """`repro run` of one run, with pandas and pyarrow made unimportable: the run's tables and the
    experiment's summary table are written without them (repro.store.plain_parquet, summary_table), and the
    files read back with pandas."""
    import pandas as pd

    code = f"""
sys.modules["pandas"] = sys.modules["pyarrow"] = None
from repro.cli import main
sys.argv = ["repro", "run", "flat-trot", "--no-record", "--duration", "0.3", "--out", {str(tmp_path)!r}]
try:
    main()
except SystemExit as exc:
    assert not exc.code, exc.code
"""
    _imported_by(code)
    assert pd.read_csv(tmp_path / "flat-trot" / "summary.csv")["status"].tolist() == ["ok"]
    # and with pandas importable, nothing imports it (pyarrow asks for it lazily where given a chance)
    got = _imported_by(code.replace('sys.modules["pandas"] = sys.modules["pyarrow"] = None', "").replace(str(tmp_path), str(tmp_path / "2")))
    assert not got["pandas"] and not got["pyarrow"]
    assert len(list(tmp_path.glob("flat-trot/*/timeseries.parquet"))) == 1
    assert pd.read_parquet(tmp_path / "flat-trot" / "summary.parquet")["status"].tolist() == ["ok"]


def test_the_one_run_command_imports_no_pool_and_no_library_part_it_does_not_use(tmp_path):
    """`repro run` of one run (the console script's function) runs in its own process: no multiprocessing
    (a sweep's pool), no numpy.ma (np.median's NaN check: repro.metrics.summary.median), no rich emoji
    table (the progress bar's columns are plain text), no asyncio or ssl (typing_extensions < 4.16 imported
    asyncio for pydantic_core's deprecated functions). A sweep's command does import multiprocessing."""
    not_needed = ["multiprocessing", "concurrent.futures.process", "numpy.ma", "rich._emoji_codes", "asyncio", "ssl"]
    code = f"""
import sys
from repro.entry import main
sys.argv = ["repro", "run", "flat-trot", "--no-record", "--duration", "0.3", "--out", {str(tmp_path)!r}]
main()
"""
    got = _imported_by(code, not_needed + ["mujoco"])
    assert got.pop("mujoco")  # it ran
    assert not any(got.values()), got
    assert len(list(tmp_path.glob("flat-trot/*/manifest.json"))) == 1


def test_the_one_run_command_imports_rich_beside_the_physics(tmp_path):
    """`repro run` of one run: rich (the progress bar, the result line) is not imported before the episode's
    C loop starts (repro.overlap, repro.progress), and the bar ends drawn in full."""
    code = f"""
import sys
import repro.overlap as overlap
seen = []
starting = overlap.physics_starting
def physics_starting():
    seen.append(any(m == "rich" or m.startswith("rich.") for m in sys.modules))
    starting()
overlap.physics_starting = physics_starting
import atexit
atexit.register(lambda: print("rich before the physics:", seen[:1]))
from repro.entry import main
sys.argv = ["repro", "run", "flat-trot", "--no-record", "--duration", "0.3", "--out", {str(tmp_path)!r}]
main()
"""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="disable", COLUMNS="120", REPRO_BACKEND="auto")  # the C loop's case
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "rich before the physics: [False]" in out.stdout
    assert "flat-trot: 1 runs (1 simulated, 0 reused)" in out.stdout
    assert "flat-trot: runs" in out.stderr and "1/1" in out.stderr  # the bar, drawn at its end
