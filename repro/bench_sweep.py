"""Sweep throughput (`repro bench`, issue 20): how much of a sweep's CPU time is MuJoCo's `mj_step`.

Each figure is measured in a fresh Python process on a source tree (this one by default; `--tree DIR`
measures another checkout the same way, for before/after figures in one session):

- `sweep`: an N-run sweep of T-second runs (uneven ground, the terrain seed = the run seed, drawn
  conditions: the terrain-sweep's runs) through `repro.api.run_experiment` with 2 workers and no
  recordings. Steady state is the window from the first finished run to the last: its CPU-seconds
  (the driver and every worker, read from /proc) and the `mj_step` time of the runs finished in it.
  The episodes measure mj_step in wall time, which on a busy machine counts time the worker waited
  for a core: its CPU time is estimated as that wall time times the share of a core the workers had
  in the window (their CPU-seconds / (window x workers)). Start-up = from launching the process to
  the first finished run, less that run's own time (wall; and in CPU, estimated the same way).
- `per_run`: runs one after the other in one process (`execute_run`, the worker's function): the time
  of a whole run (simulate, summarise, write its folder) outside mj_step, median, wall and CPU (mj_step's
  CPU estimated from its wall time by the run's CPU/wall ratio).
- `one_run`: `repro run flat-trot --no-record` as a whole process (a fresh store), wall and CPU.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

_SWEEP = r"""
import json, os, sys, time
from pathlib import Path
from rich.console import Console
import repro.api as api

PIDS = []  # this process and every process below it, found once (a sweep without recordings keeps its workers)
def tree_cpu():  # CPU-seconds of this process, and of the processes below it (workers, fork server)
    tick, me = os.sysconf("SC_CLK_TCK"), os.getpid()
    if not PIDS:
        parents = {}
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                parents[int(pid)] = int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1])
            except OSError:
                pass
        below, frontier = {me}, {me}
        while frontier:
            frontier = {p for p, pp in parents.items() if pp in frontier} - below
            below |= frontier
        PIDS.extend(sorted(below))
    cpu = {}
    for pid in PIDS:
        try:
            f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            cpu[pid] = (int(f[11]) + int(f[12])) / tick
        except OSError:
            cpu[pid] = 0.0
    return cpu[me], sum(v for p, v in cpu.items() if p != me)

marks, physics = [], []
inner = api.local_executor
def timed(*args, **kw):
    for s in inner(*args, **kw):
        marks.append((time.time(), tree_cpu()))
        physics.append(s.get("physics_wall_time_s") or 0.0)
        yield s
api.local_executor = timed
exp, out, jobs = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
api.run_experiment(exp, out, jobs, record=False, console=Console(file=open(os.devnull, "w")))
summaries = [json.loads(p.read_text()) for p in (out / "bench").glob("*/summary.json")]
first = min(summaries, key=lambda s: (out / "bench" / s["run_id"] / "summary.json").stat().st_mtime)
print(json.dumps({"marks": marks, "physics": physics, "first_run_wall_s": first["wall_time_s"],
                  "statuses": sorted({s["status"] for s in summaries}), "n": len(summaries)}))
"""

_PER_RUN = r"""
import json, sys, tempfile, time
from repro.config.experiment import expand, load_experiment
from repro.store.execute import execute_run
runs = expand(load_experiment(sys.argv[1]))
rows = []
with tempfile.TemporaryDirectory() as tmp:
    for r in runs:
        w0, c0 = time.perf_counter(), time.process_time()
        s = execute_run(r.experiment, r.config.model_dump(mode="json"), tmp, r.axes, None)
        rows.append((time.perf_counter() - w0, time.process_time() - c0, s["physics_wall_time_s"]))
print(json.dumps(rows))
"""

_ONE_RUN = "import sys\nfrom repro.cli import main\nsys.argv = ['repro', *sys.argv[1:]]\nmain()\n"


def _experiment(folder: Path, n_runs: int, duration: float) -> Path:
    """The terrain-sweep's runs (uneven, terrain seed = run seed, nominal drawn conditions), n seeds."""
    exp = folder / "bench.yaml"
    exp.write_text(f"name: bench\nbase: {{terrain: uneven, duration: {duration}, stats_start: {duration / 4}, "
                   f"randomize: nominal}}\nsweep:\n  seed: {list(range(n_runs))}\n")  # fmt: skip
    return exp


def _python(code: str, args: list[str], tree: Path | None) -> str:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=tree)
    if out.returncode != 0:
        raise RuntimeError(f"benchmark process failed: {out.stderr.strip().splitlines()[-1:]}")
    return out.stdout.strip().splitlines()[-1]


def sweep(n_runs: int, duration: float, jobs: int = 2, tree: Path | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        exp = _experiment(Path(tmp), n_runs, duration)
        launched = time.time()
        r = json.loads(_python(_SWEEP, [str(exp), str(Path(tmp) / "runs"), str(jobs)], tree))
    (t1, (d1, w1)), (t2, (d2, w2)) = r["marks"][0], r["marks"][-1]
    wall, driver_cpu, worker_cpu = t2 - t1, d2 - d1, w2 - w1
    cores = worker_cpu / (wall * jobs) if wall > 0 else 0.0  # the share of a core each worker had
    physics_wall = sum(r["physics"][1:])  # the runs finished inside the window
    physics_cpu = physics_wall * cores  # mj_step's CPU time, preempted as the rest of the worker was
    done = len(r["marks"]) - 1
    return {"runs": n_runs, "duration_s": duration, "jobs": jobs, "statuses": r["statuses"],
            "mj_step_share_pct": 100 * physics_cpu / (driver_cpu + worker_cpu) if worker_cpu > 0 else None,
            "mj_step_share_of_worker_wall_pct": 100 * physics_wall / (wall * jobs) if wall > 0 else None,
            "steady_cpu_s": driver_cpu + worker_cpu, "driver_cpu_s": driver_cpu, "steady_wall_s": wall,
            "core_share": cores, "mj_step_cpu_s": physics_cpu,
            "runs_per_s": done / wall if wall > 0 else None,
            # what a run costs in CPU: the rate that does not depend on how busy the machine was
            "cpu_per_run_ms": 1000 * (driver_cpu + worker_cpu) / max(1, done),
            "runs_per_cpu_s": done / (driver_cpu + worker_cpu) if worker_cpu > 0 else None,
            # launching the process, imports, the pool: until the first run finished, less that run's time
            "startup_s": (t1 - launched) - r["first_run_wall_s"],
            "startup_cpu_s": d1 + w1 - r["first_run_wall_s"] * cores,
            "total_wall_s": time.time() - launched}  # fmt: skip


def per_run(n_runs: int, duration: float, tree: Path | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        rows = json.loads(_python(_PER_RUN, [str(_experiment(Path(tmp), n_runs + 1, duration))], tree))[1:]
    # mj_step's CPU time in a run: its wall time, scaled by the share of a core the run had
    return {"runs": n_runs, "duration_s": duration,
            "overhead_wall_ms": 1000 * statistics.median(w - p for w, _, p in rows),
            "overhead_cpu_ms": 1000 * statistics.median(c - p * min(1.0, c / w) for w, c, p in rows),
            "run_cpu_ms": 1000 * statistics.median(c for _, c, _ in rows),
            "run_wall_ms": 1000 * statistics.median(w for w, _, _ in rows),
            "mj_step_ms": 1000 * statistics.median(p for _, _, p in rows)}  # fmt: skip


def one_run(repeats: int = 5, tree: Path | None = None) -> dict[str, Any]:
    """`repro run flat-trot --no-record` into a fresh store, as a whole process (median of repeats)."""
    walls, cpus = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            _python(_ONE_RUN, ["run", "flat-trot", "--no-record", "--out", str(Path(tmp) / "runs")], tree)
            walls.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return {"repeats": repeats, "wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus)}


def sweep_figures(quick: bool = False, tree: Path | None = None) -> dict[str, Any]:
    if quick:
        return {"sweep_long": sweep(4, 1.0, tree=tree), "sweep_short": sweep(6, 0.5, tree=tree),
                "per_run": per_run(3, 0.5, tree=tree), "one_run": one_run(1, tree=tree)}  # fmt: skip
    return {"sweep_long": sweep(90, 20.0, tree=tree), "sweep_short": sweep(400, 5.0, tree=tree),
            "per_run": per_run(40, 5.0, tree=tree), "one_run": one_run(5, tree=tree)}  # fmt: skip


if __name__ == "__main__":  # python -m repro.bench_sweep [--quick] [--tree DIR]
    args = sys.argv[1:]
    tree = Path(args[args.index("--tree") + 1]).resolve() if "--tree" in args else None
    print(json.dumps(sweep_figures("--quick" in args, tree), indent=1))
