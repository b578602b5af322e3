"""Issue 20: the in-place build (what `pip install -e` runs) compiles repro's modules to bytecode that
Python then reads, also where PYTHONDONTWRITEBYTECODE=1; a changed source is compiled again, its stale
bytecode not used. Built in a copy of the project, so the work tree is not touched."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from repro.bench_sweep import _compiled

ROOT = Path(__file__).resolve().parents[1]

# counts the repro modules Python compiles from source while importing these
_PROBE = """
import importlib._bootstrap_external as be, json, sys
compiled = []
_s2c = be.SourceLoader.source_to_code
def source_to_code(self, data, path, *, _optimize=-1):
    compiled.append(path)
    return _s2c(self, data, path, _optimize=_optimize)
be.SourceLoader.source_to_code = source_to_code
import repro.config.schema, repro.metrics.summary, repro.store.runstore
print(json.dumps([p for p in compiled if "/repro/" in p]))
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    project = tmp_path_factory.mktemp("project")
    shutil.copy(ROOT / "setup.py", project)
    shutil.copy(ROOT / "pyproject.toml", project)
    shutil.copytree(ROOT / "repro", project / "repro", ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.pyd"))
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=project, env=env,
                   check=True, capture_output=True)  # fmt: skip
    return project


def _compiled_on_import(project: Path) -> list[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=str(project))
    out = subprocess.run([sys.executable, "-c", _PROBE], cwd=project, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_module_gets_hash_checked_bytecode(built):
    sources = sorted((built / "repro").rglob("*.py"))
    assert len(sources) > 50
    assert all(_compiled(f) for f in sources)
    import importlib.util

    pyc = Path(importlib.util.cache_from_source(str(built / "repro" / "config" / "schema.py"))).read_bytes()
    assert int.from_bytes(pyc[4:8], "little") == 0b11  # hash-based, checked against the source at import


def test_python_reads_it_and_compiles_a_changed_source_again(built):
    assert _compiled_on_import(built) == []
    summary = built / "repro" / "metrics" / "summary.py"
    original = summary.read_text()
    try:
        summary.write_text(original + "\nCHANGED = True\n")
        assert not _compiled(summary)
        assert _compiled_on_import(built) == [str(summary)]  # the stale bytecode is not used
    finally:
        summary.write_text(original)
    assert _compiled(summary)
