"""repro.entry, the `repro` command's process: the console script is it, its exit loses nothing (output,
exit handlers, files, codes, threads still running), and the collector it holds during a run's imports is
back on, with the imports frozen, once the work starts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from repro import entry
from repro.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, tmp_path: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), REPRO_MODEL_CACHE=str(tmp_path / "models"))
    env.pop("PYTHONUNBUFFERED", None)  # buffered output, as a pipe has it by default: the exit must flush it
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=timeout)  # fmt: skip


def _command(argv: list[str], before: str = "") -> str:
    return f"import sys\n{before}\nfrom repro.entry import main\nsys.argv = ['repro', *{argv!r}]\nmain()\n"


def test_the_console_script_is_the_entry_and_the_bench_times_it():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"repro": "repro.entry:main"}
    from repro.bench_sweep import _ONE_RUN

    assert "from repro.entry import main" in _ONE_RUN


def test_the_entry_imports_only_the_standard_library(tmp_path):
    out = _python("import sys\nbefore = set(sys.modules)\nimport repro.entry\n"
                  "print(sorted(m for m in set(sys.modules) - before if not m.startswith('repro')))", tmp_path)  # fmt: skip
    third_party = [m for m in eval(out.stdout) if m.split(".")[0] not in sys.stdlib_module_names]
    assert out.returncode == 0 and third_party == []


def test_a_run_exits_0_with_its_output_its_files_and_the_exit_handlers(tmp_path):
    marker = tmp_path / "handler-ran"
    before = f"import atexit, pathlib\natexit.register(lambda: pathlib.Path({str(marker)!r}).write_text('ran'))"
    out = _python(_command(["run", "flat-trot", "--no-record", "--duration", "0.3", "--out", str(tmp_path / "runs")],
                           before), tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "flat-trot: 1 runs (1 simulated, 0 reused)" in out.stdout + out.stderr  # flushed before the exit
    assert marker.read_text() == "ran"
    store = RunStore(tmp_path / "runs")
    (folder,) = (tmp_path / "runs" / "flat-trot").glob("*/manifest.json")
    assert store.verify_run("flat-trot", folder.parent.name) is None  # complete: every file as its manifest says
    assert (tmp_path / "runs" / "flat-trot" / "summary.csv").read_text().count("\n") == 2


def test_bad_input_exits_2_with_its_one_line_error(tmp_path):
    out = _python(_command(["run", "no-such-experiment", "--out", str(tmp_path / "runs")]), tmp_path)
    assert out.returncode == 2
    assert out.stderr.startswith("error: ") and "no-such-experiment" in out.stderr
    assert not (tmp_path / "runs").exists()


def test_a_thread_still_running_is_waited_for(tmp_path):
    """With a non-daemon thread alive the process exits the normal way, which joins it. The thread waits
    for the main thread to end, which it does only in a normal shutdown (os._exit would end both first)."""
    marker = tmp_path / "thread-done"
    before = ("import threading, pathlib\n"
              f"threading.Thread(target=lambda: (threading.main_thread().join(), pathlib.Path({str(marker)!r}).write_text('done'))).start()")
    out = _python(_command(["schema"], before), tmp_path)
    assert out.returncode == 0, out.stderr
    assert marker.read_text() == "done"


@pytest.mark.parametrize("code, status", [(0, 0), (3, 3), (None, 0)])
def test_exit_now_ends_with_the_code_after_the_handlers(tmp_path, code, status):
    marker = tmp_path / "handler"
    out = _python("import atexit, pathlib, sys\nfrom repro.entry import exit_now\n"
                  f"atexit.register(lambda: pathlib.Path({str(marker)!r}).write_text('ran'))\n"
                  f"print('said', end='')\nexit_now({code!r})\nprint('not reached')\n", tmp_path)  # fmt: skip
    assert (out.returncode, out.stdout, marker.read_text()) == (status, "said", "ran")


def test_a_text_code_is_left_to_python(tmp_path):
    """exit_now returns for a code that is not a number; Python then prints it, exits 1 and runs the exit
    handlers once (exit_now has not run them)."""
    marker = tmp_path / "handler"
    out = _python("import atexit, pathlib\nfrom repro.entry import exit_now\n"
                  f"atexit.register(lambda: pathlib.Path({str(marker)!r}).open('a').write('ran'))\n"
                  "exit_now('a message')\nraise SystemExit('a message')\n", tmp_path)  # fmt: skip
    assert (out.returncode, out.stderr.strip(), marker.read_text()) == (1, "a message", "ran")


def test_the_collector_is_held_for_the_imports_and_settled_with_them_frozen(tmp_path):
    probe = ("import atexit, gc, json, sys\n"
             "atexit.register(lambda: print(json.dumps([gc.isenabled(), gc.get_freeze_count() > 0,"
             " 'repro.sim.episode' in sys.modules])))")  # fmt: skip
    out = _python(_command(["run", "flat-trot", "--no-record", "--duration", "0.3", "--out", str(tmp_path / "runs")],
                           probe), tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [True, True, True]


def test_settle_does_nothing_where_the_collector_was_not_held(tmp_path):
    out = _python("import gc\nfrom repro.collector import hold, settle\nsettle()\n"
                  "a = (gc.isenabled(), gc.get_freeze_count())\nhold()\nb = gc.isenabled()\nsettle()\n"
                  "print(a[0], a[1], b, gc.isenabled(), gc.get_freeze_count() > 0)", tmp_path)  # fmt: skip
    assert out.stdout.split() == ["True", "0", "False", "True", "True"]


def test_the_fork_server_preload_imports_with_the_collector_off_then_frozen(tmp_path):
    out = _python("import gc, sys\nimport repro.preload\nfrom repro.store import runstore\n"
                  "print(gc.isenabled(), gc.get_freeze_count() > 0, 'repro.sim.episode' in sys.modules,"
                  " 'repro.store.execute' in sys.modules, 'repro.cli' not in sys.modules,"
                  " runstore._versions.cache_info().currsize == 1)", tmp_path)  # fmt: skip
    assert out.stdout.split() == ["True"] * 6  # and the provenance's fixed part is there for every worker


def test_the_fork_server_imports_the_cli_only_where_it_is_the_main_module(tmp_path):
    """A worker runs the main module again after its fork: the console script's is repro.entry (standard
    library only), `python -m repro.cli`'s the CLI, which the server then preloads."""
    script = _python("import sys\nsys.argv = ['repro']\nfrom repro.store.pool import preload\nprint(preload())", tmp_path)
    assert script.stdout.split() == ["['repro.preload']"]
    from repro.store import pool

    main = sys.modules["__main__"]
    spec = main.__spec__
    try:  # as `python -m repro.cli` runs: the main module's spec names the CLI
        main.__spec__ = type("Spec", (), {"name": "repro.cli"})()
        assert pool.preload() == ["repro.preload", "repro.cli"]
    finally:
        main.__spec__ = spec


def test_the_first_run_s_provenance_is_computed_beside_it_and_the_same(tmp_path):
    """prepare_provenance starts the code and platform part on a thread (the first run of a process);
    provenance() waits for it and gives what computing it there gives; once it is known, no thread."""
    out = _python("from repro.store import runstore\nrunstore.prepare_provenance()\nthread = runstore._preparing\n"
                  "got = runstore.provenance(runstore.now())\nthread_done = not thread.is_alive()\n"
                  "runstore._versions.cache_clear()\nwant = runstore._versions()\n"
                  "runstore._preparing = None\nrunstore.prepare_provenance()\n"
                  "print(thread.daemon, thread_done, {k: got[k] for k in want} == want, runstore._preparing is None)",
                  tmp_path)  # fmt: skip
    assert out.stdout.split() == ["True"] * 4, out.stderr
