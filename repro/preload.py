"""What the fork server imports before it forks workers (repro.store.pool.PRELOAD): the simulation, the run
store and the CLI, with the garbage collector off while they import (~70k objects, no garbage: see
repro.collector), then frozen, so that no worker's collection scans them (and their pages stay shared)."""

import gc
import importlib

gc.disable()
try:
    # each on its own, as the fork server tries each preload; the CLI: a worker runs the main module (the
    # console script, `from repro.entry import main`) again after its fork, see repro.store.pool
    for _name in ("repro.store.execute", "repro.sim.episode", "repro.cli"):
        try:
            importlib.import_module(_name)
        except ImportError:
            pass
    from repro.store.runstore import now, provenance

    provenance(now())  # the code's and platform's part, once for every worker (git and platform run programs)
finally:
    gc.freeze()
    gc.enable()
