"""The simulation code version: a hash of every source a run's result depends on besides its config.

Standard library only (the run store, the run ids and the compiled-model cache of repro.sim.models use
it; none of them should import more to know it)."""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import repro

PACKAGE_DIR = Path(repro.__file__).resolve().parent
# What a run's result depends on besides its resolved config: the schema (derived values such as the
# substeps and target speed) and the model, controller and loop code. Loading and sweep expansion
# (config/files.py, config/experiment.py) produce the resolved config and are covered by it.
SIM_SOURCES = ("native_table.py", "config/schema.py", "registry/*.py", "model/*.py", "control/*.py", "control/*.c", "sim/*.py")


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the simulation source files and the package version."""
    h = hashlib.sha256(repro.__version__.encode())
    for pattern in SIM_SOURCES:
        for path in sorted(PACKAGE_DIR.glob(pattern)):
            h.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]
