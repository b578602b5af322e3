"""What the fork server imports before it forks workers (repro.store.pool.PRELOAD): the simulation and the
run store (and, after this, the CLI where it is the main module: repro.store.pool.preload), with the
garbage collector off while they import (~70k objects, no garbage: see
repro.collector), then frozen, so that no worker's collection scans them (and their pages stay shared)."""

import gc
import importlib

gc.disable()
try:
    # each on its own, as the fork server tries each preload
    for _name in ("repro.store.execute", "repro.sim.episode"):
        try:
            importlib.import_module(_name)
        except ImportError:
            pass
    from repro.store.runstore import now, provenance

    provenance(now())  # the code's and platform's part, once for every worker (git and platform run programs)
finally:
    gc.freeze()
    gc.enable()
