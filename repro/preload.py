"""What the fork server imports before it forks workers (repro.store.pool.PRELOAD): the simulation, the run
store and the CLI, with the garbage collector off while they import (~70k objects, no garbage: see
repro.collector), then frozen, so that no worker's collection scans them (and their pages stay shared)."""

import gc

gc.disable()
try:
    import repro.cli  # noqa: F401  (a worker runs the main module again after its fork: see repro.store.pool)
    import repro.sim.episode  # noqa: F401
    import repro.store.execute  # noqa: F401
    from repro.store.runstore import now, provenance

    provenance(now())  # the code's and platform's part, once for every worker (git and platform run programs)
finally:
    gc.freeze()
    gc.enable()
