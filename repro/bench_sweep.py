"""Sweep throughput (`repro bench`, issue 20): how much of a sweep's CPU time is MuJoCo's `mj_step`.

Each figure is measured in a fresh Python process on a source tree (this one by default; `--tree DIR`
measures another checkout the same way, for before/after figures in one session):

- `sweep`: an N-run sweep of T-second runs (uneven ground, the terrain seed = the run seed, drawn
  conditions: the terrain-sweep's runs) as the command `repro run EXP --no-record -j 2`, watched from
  outside. Steady state is the window from the first finished run to the last: its CPU-seconds (the
  command's process tree: driver, fork server, workers, sampled from /proc every 10 ms) and the
  `mj_step` time of the runs finished in it.
  The episodes measure mj_step in wall time, which on a busy machine counts time the worker waited
  for a core: its CPU time is estimated as that wall time times the share of a core the workers had
  in the window (their CPU-seconds / (window x workers)). Start-up = from launching the process to
  the first finished run, less that run's own time (wall; and in CPU, estimated the same way).
- `per_run`: runs one after the other in one process (`execute_run`, the worker's function): the time
  of a whole run (simulate, summarise, write its folder) outside mj_step, median, wall and CPU (mj_step's
  CPU estimated from its wall time by the run's CPU/wall ratio).
- `planning`: a sweep driver's imports and its planning (load, expand, check the store) of the 400-run
  sweep, apart, in a fresh process: the part of a sweep's start-up that grows with its runs.
- `one_run`: `repro run flat-trot --no-record` as a whole process (a fresh store), wall and CPU, on a cold
  model cache (it compiles) and then a warm one (it loads the compiled model), and warm again with
  repro's modules compiled from source (no bytecode: this machine sets PYTHONDONTWRITEBYTECODE=1); and
  the floor under it: the libraries' imports alone, and the run's mj_step time.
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

# the console script's function (pyproject.toml); a --tree from before repro.entry has it in repro.cli
_ONE_RUN = """import sys
try:
    from repro.entry import main
except ImportError:
    from repro.cli import main
sys.argv = ['repro', *sys.argv[1:]]
main()
"""


def _experiment(folder: Path, n_runs: int, duration: float) -> Path:
    """The terrain-sweep's runs (uneven, terrain seed = run seed, nominal drawn conditions), n seeds."""
    exp = folder / "bench.yaml"
    exp.write_text(f"name: bench\nbase: {{terrain: uneven, duration: {duration}, stats_start: {duration / 4}, "
                   f"randomize: nominal}}\nsweep:\n  seed: {list(range(n_runs))}\n")  # fmt: skip
    return exp


def _python(code: str, args: list[str], tree: Path | None, extra_env: dict[str, str] | None = None) -> str:
    env = dict(os.environ, **(extra_env or {}))
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=tree)
    if out.returncode != 0:
        raise RuntimeError(f"benchmark process failed: {out.stderr.strip().splitlines()[-1:]}")
    return out.stdout.strip().splitlines()[-1]


def _descendants(root: int) -> dict[int, int]:
    """A process and every process below it, alive now, with their depth below it (0: itself): from each
    thread's `children` file where the kernel has them (cheap enough for every sample), else from every
    process's parent in /proc."""
    depth, frontier = {root: 0}, [root]
    try:
        while frontier:
            pid = frontier.pop()
            for tid in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{tid}/children") as fh:
                    for kid in (int(k) for k in fh.read().split()):
                        if kid not in depth:
                            depth[kid] = depth[pid] + 1
                            frontier.append(kid)
        return depth
    except FileNotFoundError:
        if os.path.exists(f"/proc/{root}/task/{root}/children"):
            return depth  # a process that exited while read: the next sample finds the rest
    parents = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            parents[int(pid)] = int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            pass
    depth, frontier = {root: 0}, [root]
    while frontier:
        pid = frontier.pop()
        for kid, parent in parents.items():
            if parent == pid and kid not in depth:
                depth[kid] = depth[pid] + 1
                frontier.append(kid)
    return depth


def _cpu(pid: int, tick: float) -> float | None:
    """CPU-seconds (user + system) of a process, its exited threads included (/proc/PID/stat); None once
    it has exited."""
    try:
        f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / tick
    except (OSError, IndexError, ValueError):
        return None


def _at(samples: list[tuple[float, float]], t: float) -> float:
    """The sampled CPU-seconds at time t, interpolated between the samples around it."""
    for (t0, c0), (t1, c1) in zip(samples, samples[1:]):
        if t0 <= t <= t1:
            return c0 + (c1 - c0) * (t - t0) / (t1 - t0) if t1 > t0 else c1
    return samples[-1][1] if t > samples[-1][0] else samples[0][1]


def sweep(n_runs: int, duration: float, jobs: int = 2, tree: Path | None = None, folder: str | None = None) -> dict[str, Any]:
    """`repro run` of the sweep as a whole command, watched from this process: every 50 ms the CPU of each
    process of the command's tree (read from /proc; the watching takes ~0.7 ms of CPU a sample on this
    process, not the command's); the runs' finish times are their manifests' (written last); a fresh model
    cache (the first run of each worker compiles). The workers are the processes two levels below the
    command (under the fork server): their CPU over the window, per worker and second, is the share of a
    core they had, which turns mj_step's wall time into CPU; the command's whole CPU (driver, fork server,
    workers) is the denominator of the share. Start-up: launch to the first finished run, less its time.
    `folder`: where the run store and the model cache go (default: the system's temporary folder); the
    share depends on its file system (a 20 s run writes 4.4 MB of tables: README, Speed)."""
    tick = os.sysconf("SC_CLK_TCK")
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        exp, runs = _experiment(Path(tmp), n_runs, duration), Path(tmp) / "runs"
        env = dict(os.environ, REPRO_MODEL_CACHE=str(Path(tmp) / "models"))
        if tree is not None:
            env["PYTHONPATH"] = str(tree)
        argv = [sys.executable, "-c", _ONE_RUN, "run", str(exp), "--out", str(runs), "--no-record", "-j", str(jobs)]
        with open(Path(tmp) / "stderr", "w+") as err:
            launched = time.time()
            proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, text=True, env=env, cwd=tree)
            samples, last, depth = [], {}, {}  # (time, all CPU, workers' CPU); the last CPU seen per process
            while proc.poll() is None:
                depth |= _descendants(proc.pid)
                for pid in depth:
                    if (cpu := _cpu(pid, tick)) is not None:
                        last[pid] = cpu  # an exited process keeps what it had used
                samples.append((time.time(), sum(last.values()), sum(c for p, c in last.items() if depth[p] >= 2)))
                time.sleep(0.05)
            ended = time.time()
            if proc.returncode != 0:
                err.seek(0)
                raise RuntimeError(f"benchmark sweep failed: {err.read().strip().splitlines()[-1:]}")
        finished = sorted(((m.stat().st_mtime, json.loads((m.parent / "summary.json").read_text()))
                           for m in (runs / "bench").glob("*/manifest.json")), key=lambda f: f[0])  # fmt: skip
    (t1, first), (t2, _) = finished[0], finished[-1]
    in_window = [s for _, s in finished[1:]]  # the runs finished inside the window
    wall = t2 - t1
    all_cpu = [(t, c) for t, c, _ in samples]
    cpu = _at(all_cpu, t2) - _at(all_cpu, t1)
    worker_cpu = _at([(t, w) for t, _, w in samples], t2) - _at([(t, w) for t, _, w in samples], t1)
    cores = min(1.0, worker_cpu / (wall * jobs)) if wall > 0 else 0.0  # the share of a core each worker had
    physics_wall = sum(s.get("physics_wall_time_s") or 0.0 for s in in_window)
    physics_cpu = physics_wall * cores  # mj_step's CPU time, preempted as the rest of the worker was
    done = len(in_window)
    return {"runs": n_runs, "duration_s": duration, "jobs": jobs, "statuses": sorted({s["status"] for _, s in finished}),
            "mj_step_share_pct": 100 * physics_cpu / cpu if cpu > 0 else None,
            "mj_step_share_of_worker_wall_pct": 100 * physics_wall / (wall * jobs) if wall > 0 else None,
            "steady_cpu_s": cpu, "workers_cpu_s": worker_cpu, "steady_wall_s": wall, "core_share": cores,
            "mj_step_cpu_s": physics_cpu, "runs_per_s": done / wall if wall > 0 else None,
            # what a run costs in CPU: the rate that does not depend on how busy the machine was
            "cpu_per_run_ms": 1000 * cpu / max(1, done),
            "runs_per_cpu_s": done / cpu if cpu > 0 else None,
            # launching the command, its imports, the pool: until the first run finished, less that run's time
            "startup_s": (t1 - launched) - first["wall_time_s"],
            "startup_cpu_s": _at(all_cpu, t1) - first["wall_time_s"] * cores,
            "samples": len(samples), "total_wall_s": ended - launched}  # fmt: skip


def per_run(n_runs: int, duration: float, tree: Path | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        rows = json.loads(_python(_PER_RUN, [str(_experiment(Path(tmp), n_runs + 1, duration))], tree,
                                  {"REPRO_MODEL_CACHE": str(Path(tmp) / "models")}))[1:]  # the first compiles
    # mj_step's CPU time in a run: its wall time, scaled by the share of a core the run had
    return {"runs": n_runs, "duration_s": duration,
            "overhead_wall_ms": 1000 * statistics.median(w - p for w, _, p in rows),
            "overhead_cpu_ms": 1000 * statistics.median(c - p * min(1.0, c / w) for w, c, p in rows),
            "run_cpu_ms": 1000 * statistics.median(c for _, c, _ in rows),
            "run_wall_ms": 1000 * statistics.median(w for w, _, _ in rows),
            "mj_step_ms": 1000 * statistics.median(p for _, _, p in rows)}  # fmt: skip


# repro's own modules compiled from their source at every import, as where no bytecode was written for them
# (an editable install before setup.py compiled them, a changed source) on a Python that writes none
_FROM_SOURCE = """import importlib.machinery as _m
_get_code = _m.SourceFileLoader.get_code
def _from_source(self, fullname):
    if fullname.split(".")[0] != "repro":
        return _get_code(self, fullname)
    path = self.get_filename(fullname)
    return self.source_to_code(self.get_data(path), path)
_m.SourceFileLoader.get_code = _from_source
"""


# the third-party and standard modules a one-run process imported, in its order, and nothing else: the
# floor under what repro's own code costs in that process
_LIBRARIES = """import atexit, gc, importlib, json, os, sys
gc.disable()  # as the command imports (repro.collector.hold)
os.environ["MUJOCO_GL"] = "disable"
for name in json.load(open(sys.argv[1])):
    if name.split(".")[0] not in ("repro", "__main__", "__mp_main__") and name not in sys.modules:
        try:
            importlib.import_module(name)
        except Exception:  # an alias or a module made under another name: imported by its parent
            pass
print(len(sys.modules), flush=True)
atexit._run_exitfuncs()  # as the command ends (repro.entry.exit_now): its exit handlers, no teardown
os._exit(0)
"""


def one_run(repeats: int = 5, tree: Path | None = None) -> dict[str, Any]:
    """`repro run flat-trot --no-record` into a fresh store, as a whole process (median of repeats), three
    times per repeat on a fresh model cache: cold (it compiles the model: what the first run after a code
    change costs), warm (it loads it), and warm from source: repro's own modules compiled from source at
    import (~370 kB; what every process did here before setup.py compiled them at install, this machine
    setting PYTHONDONTWRITEBYTECODE=1). The libraries' bytecode is pip's in every case. And the floor
    under it: `libraries`, a process that imports the modules a one-run process imported (every one not
    repro's, in its order, the collector off as the command has it) and does nothing else, and the run's
    own mj_step time (`physics`). What is beyond the two (`beyond_floor_wall_s`) is repro's code and the
    library work it calls: pydantic building the config models, typer's parse, MuJoCo loading the model."""
    root = tree if tree is not None else Path(__file__).resolve().parent.parent
    times: dict[str, list[tuple[float, float]]] = {"cold": [], "warm": [], "warm_from_source": [], "libraries": []}
    physics: list[float] = []
    with tempfile.TemporaryDirectory() as probe:
        listed, cache = Path(probe) / "modules.json", {"REPRO_MODEL_CACHE": str(Path(probe) / "models")}
        _python(_ONE_RUN, ["run", "flat-trot", "--no-record", "--out", str(Path(probe) / "cold")], tree, cache)
        # a warm process's modules (a cold one also imports dm_control's MJCF builder, to compile the model)
        _python(f"import atexit, json, sys\natexit.register(lambda: json.dump(list(sys.modules), open({str(listed)!r}, 'w')))\n"
                + _ONE_RUN, ["run", "flat-trot", "--no-record", "--out", str(Path(probe) / "warm")], tree, cache)  # fmt: skip
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                for case in times:
                    env = {"REPRO_MODEL_CACHE": str(Path(tmp) / "models"), "PYTHONDONTWRITEBYTECODE": "1"}
                    run = ["run", "flat-trot", "--no-record", "--out", str(Path(tmp) / case)]
                    code, args = {"warm_from_source": (_FROM_SOURCE + _ONE_RUN, run),
                                  "libraries": (_LIBRARIES, [str(listed)])}.get(case, (_ONE_RUN, run))  # fmt: skip
                    before = resource.getrusage(resource.RUSAGE_CHILDREN)
                    t0 = time.perf_counter()
                    _python(code, args, tree, env)
                    after = resource.getrusage(resource.RUSAGE_CHILDREN)
                    times[case].append((time.perf_counter() - t0,
                                        after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime))
                summary = next((Path(tmp) / "warm" / "flat-trot").glob("*/summary.json"))
                physics.append(json.loads(summary.read_text())["physics_wall_time_s"])
    out: dict[str, Any] = {"repeats": repeats}
    for case, rows in times.items():
        out[f"{case}_wall_s"] = statistics.median(w for w, _ in rows)
        out[f"{case}_cpu_s"] = statistics.median(c for _, c in rows)
    out["physics_s"] = statistics.median(physics)
    # what is beyond the floor in the warm process: its wall time less the libraries' imports and mj_step,
    # per repeat (the three were measured within seconds of each other), median
    out["beyond_floor_wall_s"] = statistics.median(w - lw - ph for (w, _), (lw, _), ph in zip(times["warm"], times["libraries"], physics))
    # bytecode beside the sources that matches them (setup.py's, checked by hash): what "warm" read
    out["bytecode_modules"] = sum(1 for f in (root / "repro").rglob("*.py") if _compiled(f))
    out["modules"] = sum(1 for _ in (root / "repro").rglob("*.py"))
    out["wall_s"], out["cpu_s"] = out["warm_wall_s"], out["warm_cpu_s"]
    return out


def _compiled(source: Path) -> bool:
    """Whether source has bytecode beside it that Python would use (its hash or its timestamp matches)."""
    import importlib.util

    try:
        data = Path(importlib.util.cache_from_source(str(source))).read_bytes()
    except OSError:
        return False
    flags = int.from_bytes(data[4:8], "little")
    if flags & 1:  # hash-based: the source's hash
        return data[8:16] == importlib.util.source_hash(source.read_bytes())
    st = source.stat()
    return int.from_bytes(data[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF and \
        int.from_bytes(data[12:16], "little") == st.st_size & 0xFFFFFFFF


_PLANNING = r"""
import json, sys, time
t0 = time.perf_counter()
from pathlib import Path
from repro.api import resolve_experiments
from repro.config.experiment import expand
from repro.store.execute import plan_pending
from repro.store.runstore import RunStore
t1 = time.perf_counter()
exps = resolve_experiments(sys.argv[1])
planned = [r for e in exps for r in expand(e)]
t2 = time.perf_counter()
store = RunStore(Path(sys.argv[2]))
store.prepare()
pending, _, _ = plan_pending(planned, store, False)
t3 = time.perf_counter()
print(json.dumps([t1 - t0, t2 - t1, t3 - t2, len(pending)]))
"""


def planning(n_runs: int, duration: float = 5.0, repeats: int = 3, tree: Path | None = None) -> dict[str, Any]:
    """What a sweep's driver does before its first run can start, apart: its imports (of repro.api; the CLI
    adds typer's), then loading and expanding the experiment (validating each run, drawing its conditions)
    and checking the store for it (an empty store: every run pending), in a fresh process (median of
    repeats; the collector on, as in a library caller's process). The bench's sweeps draw a new seed per
    run, the dearest case: a sweep of controllers or heights per seed draws each seed once."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        exp = _experiment(Path(tmp), n_runs, duration)
        for i in range(repeats):
            rows.append(json.loads(_python(_PLANNING, [str(exp), str(Path(tmp) / f"runs{i}")], tree)))
    imports, expand_s, store_s = (statistics.median(r[k] for r in rows) for k in range(3))
    return {"runs": n_runs, "imports_s": imports, "expand_s": expand_s, "store_check_s": store_s,
            "per_run_ms": 1000 * (expand_s + store_s) / n_runs, "pending": rows[0][3]}  # fmt: skip


# a folder in memory (tmpfs), where the system has one: the long sweep again with its store there, since
# the share moves with the store's file system (a 20 s run writes 4.4 MB of tables: README, Speed)
MEMORY_FOLDER = "/dev/shm"


def sweep_figures(quick: bool = False, tree: Path | None = None) -> dict[str, Any]:
    long = (8, 1.0) if quick else (90, 20.0)
    # the quick one in memory with longer runs: its window (first to last finished run) then spans several
    # of the sampler's 50 ms steps; one of ~50 ms can show no worker CPU at all (seen in CI)
    in_memory = (12, 4.0) if quick else long
    if quick:
        out = {"sweep_long": sweep(*long, tree=tree), "sweep_short": sweep(12, 0.5, tree=tree),
               "per_run": per_run(3, 0.5, tree=tree), "one_run": one_run(1, tree=tree),
               "planning": planning(12, repeats=1, tree=tree)}  # fmt: skip
    else:
        out = {"sweep_long": sweep(*long, tree=tree), "sweep_short": sweep(400, 5.0, tree=tree),
               "per_run": per_run(40, 5.0, tree=tree), "one_run": one_run(5, tree=tree),
               "planning": planning(400, tree=tree)}  # fmt: skip
    if os.path.isdir(MEMORY_FOLDER) and os.access(MEMORY_FOLDER, os.W_OK | os.X_OK):
        out["sweep_long_in_memory"] = sweep(*in_memory, tree=tree, folder=MEMORY_FOLDER) | {"folder": MEMORY_FOLDER}
    return out


if __name__ == "__main__":  # python -m repro.bench_sweep [--quick] [--tree DIR]
    args = sys.argv[1:]
    tree = Path(args[args.index("--tree") + 1]).resolve() if "--tree" in args else None
    print(json.dumps(sweep_figures("--quick" in args, tree), indent=1))
