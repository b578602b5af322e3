"""The layers of pyproject.toml's import-linter contract hold: no module imports from a layer above it."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_upward_imports():
    exe = shutil.which("lint-imports")
    assert exe, "import-linter is a test dependency (pip install -e '.[test]')"
    res = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "1 kept, 0 broken" in res.stdout


def test_registry_imports_nothing_of_repro_at_module_level():
    """The registry sits below the schema, which validates names with it: it must not import upward."""
    import ast

    for path in (ROOT / "repro" / "registry").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in tree.body:  # module level only; entries import their implementation on first use
            if isinstance(node, ast.ImportFrom):
                module = node.module or ""
                assert not module.startswith("repro") or module.startswith("repro.registry"), f"{path.name}: {module}"
            if isinstance(node, ast.Import):
                assert not any(a.name.startswith("repro") for a in node.names), path.name
