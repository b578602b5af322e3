"""A run's id: a stable hash of its resolved config and the simulation's code version (repro.code_version),
the name of its folder in the run store (repro.store.runstore re-exports it). Here, below the store, so
that the sweep's expansion (repro.config.experiment: two points that are one run) uses the same id."""

from __future__ import annotations

import hashlib
import json
import weakref
from typing import Any

from repro.code_version import code_version
from repro.config.schema import RunConfig


def config_dict(cfg: RunConfig) -> dict[str, Any]:
    return cfg.model_dump(mode="json")


# Ids by config object: a config is frozen, and a sweep's driver asks for each run's id several times
# (expansion, the store's check, its summaries; ~0.2 ms each). An entry goes with its config.
_IDS: dict[int, tuple[weakref.ref, str]] = {}


def run_id(cfg: RunConfig, dumped: dict[str, Any] | None = None) -> str:
    """`dumped`: config_dict(cfg), where the caller has it already (a sweep's expansion)."""
    key = id(cfg)
    hit = _IDS.get(key)
    if hit is not None and hit[0]() is cfg:
        return hit[1]
    config = config_dict(cfg) if dumped is None else dumped
    blob = json.dumps({"config": config, "code": code_version()}, sort_keys=True, separators=(",", ":"))
    rid = hashlib.sha256(blob.encode()).hexdigest()[:16]
    _IDS[key] = (weakref.ref(cfg, lambda _ref, key=key: _IDS.pop(key, None)), rid)
    return rid
