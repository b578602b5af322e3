"""Summary metrics: derived data, computed from a run's stored tables, never part of its run id.

`METRICS` (repro.metrics.summary) is the registry; `METRICS_VERSION` (a hash of this package's
source) is stamped into every summary.json, and a summary with another version is recomputed from
the stored tables (repro.store.refresh) instead of re-simulating the run.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def metrics_version() -> str:
    h = hashlib.sha256()
    for path in sorted(PACKAGE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]
