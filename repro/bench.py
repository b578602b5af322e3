"""`repro bench`: the speed and scale measurements of the project, as ratios measured in one run.

Benchmarks, not tests: nothing here asserts a speed. `quick=True` shrinks every measurement so CI
can check that the command works.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from repro.config.schema import RunConfig
from repro.sim.episode import initial_state, make_physics, run_episode
from repro.metrics.summary import episode_metrics
from repro.store.runstore import RECORDING_FILE

CONVERGENCE_METRICS = ("mean_forward_speed_mps", "roll_rms_deg", "pitch_rms_deg", "foot_centre_speed_in_stance_mps")
CONVERGENCE_TOL = 0.05
TIMESTEPS_MS = (5.0, 2.5, 1.25, 1.0, 0.5)  # each divides the 5 ms control period, and so does its half


def bare_physics(cfg: RunConfig, steps: int) -> float:
    """mj_step calls per second with no controller (the robot collapses, contacts included)."""
    physics, terrain = make_physics(cfg)
    initial_state(physics, cfg, terrain, np.random.default_rng(0))
    m, d = physics.model.ptr, physics.data.ptr
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return steps / (time.perf_counter() - t0)


def loop_overhead(cfg: RunConfig, backend: str | None = None) -> dict[str, float]:
    """One episode, timed in-loop: loop wall time / time inside mj_step (same contacts on both sides)."""
    r = run_episode(cfg, backend=backend)
    n_ctrl = len(r.timeseries)
    return {
        "terrain": cfg.terrain.kind,
        "backend": r.backend,
        "status": r.status,
        "sim_time_s": n_ctrl / cfg.physics.control_hz,
        "loop_s": r.loop_time_s,
        "mj_step_s": r.physics_time_s,
        "episode_wall_s": r.wall_time_s,
        "overhead_ratio": r.loop_time_s / r.physics_time_s,
        "physics_steps_per_s": n_ctrl * cfg.physics.substeps / r.physics_time_s,
        "control_steps_per_s": n_ctrl / r.loop_time_s,
        "real_time_factor": n_ctrl / cfg.physics.control_hz / r.wall_time_s,
    }


def recording_overhead(cfg: RunConfig, pairs: int = 20) -> dict[str, Any]:
    """What recording adds to a run (`execute_run`: episode, summary, run folder), in pairs of the same
    run with and without its recording, in alternating order; the median over the pairs, of wall time
    and of CPU time (all threads: the sink encodes on its own). Also the write alone, in a warm process."""
    from repro.record.recording import open_recording, recording_parts, robot_model, run_blueprint, send_part, write_recording
    from repro.store.execute import build_summary, execute_run

    def timed(root: str, c: dict, record: bool) -> tuple[float, float, dict]:
        cpu0, t0 = _cpu_s(), time.perf_counter()
        summary = execute_run("bench", c, root, {}, write_recording if record else None)
        return time.perf_counter() - t0, _cpu_s() - cpu0, summary

    wall, cpu, added, added_cpu, size = [], [], [], [], 0
    with tempfile.TemporaryDirectory() as plain, tempfile.TemporaryDirectory() as recorded:
        for root, record in ((plain, False), (recorded, True)):  # warm: imports, caches, Rerun's start-up
            timed(root, cfg.model_copy(update={"seed": 10**6}).model_dump(mode="json"), record)
        for i in range(pairs):
            c = cfg.model_copy(update={"seed": 1000 + i}).model_dump(mode="json")
            order = ((plain, False), (recorded, True)) if i % 2 else ((recorded, True), (plain, False))
            t = {record: timed(root, c, record) for root, record in order}
            wall.append(t[False][0])
            cpu.append(t[False][1])
            added.append(t[True][0] - t[False][0])
            added_cpu.append(t[True][1] - t[False][1])
            rrd = Path(recorded) / "bench" / t[True][2]["run_id"] / RECORDING_FILE
            size = rrd.stat().st_size
        r = run_episode(cfg)
        summary = build_summary("bench", cfg, r, {})
        writes, builds, sends, kinematics = [], [], [], []
        for i in range(4):
            t0 = time.perf_counter()
            write_recording(r, summary, Path(plain) / f"alone{i}.rrd")
            writes.append(time.perf_counter() - t0)
        for i in range(4):  # the same recording in two halves: building its parts, then Rerun's part alone
            t0 = time.perf_counter()
            blueprint, parts = run_blueprint(r), list(recording_parts(r, summary))
            t1 = time.perf_counter()
            rec = open_recording(summary, Path(plain) / f"parts{i}.rrd", blueprint)  # Rerun encodes the blueprint
            for part in parts:
                send_part(rec, part)
            rec.disconnect()
            builds.append(t1 - t0)
            sends.append(time.perf_counter() - t1)
            t0 = time.perf_counter()
            robot_model(cfg.robot).body_poses(r.timeseries)  # mj_kinematics on every row (part of building)
            kinematics.append(time.perf_counter() - t0)
    ratio = np.array(added) / np.array(wall)
    return {"terrain": cfg.terrain.kind, "pairs": pairs, "run_wall_s": float(np.median(wall)),
            "added_s": float(np.median(added)), "overhead_pct": float(100 * np.median(ratio)),
            "overhead_pct_quartiles": [float(100 * q) for q in np.percentile(ratio, [25, 75])],
            "run_cpu_s": float(np.median(cpu)), "added_cpu_s": float(np.median(added_cpu)),
            "cpu_overhead_pct": float(100 * np.median(np.array(added_cpu) / np.array(cpu))),
            "write_alone_s": float(np.median(writes[1:])), "first_write_s": writes[0], "file_mb": size / 1e6,
            # the write's two halves, one after the other: our Python (the parts), Rerun's (send, encode, write)
            "build_parts_s": float(np.median(builds)), "rerun_alone_s": float(np.median(sends)),
            "kinematics_s": float(np.median(kinematics)),
            "rerun_alone_pct": float(100 * np.median(sends) / np.median(wall))}  # fmt: skip


def _cpu_s() -> float:
    """CPU time of this process, every thread (finished ones too)."""
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def timestep_study(duration: float, timesteps_ms: tuple[float, ...] = TIMESTEPS_MS) -> list[dict[str, Any]]:
    """Key metrics at dt and dt/2, flat and uneven; the chosen dt is the largest that agrees within 5 %."""
    rows = []
    for terrain in ("flat", "uneven"):
        cache: dict[float, dict] = {}

        def metrics(dt_ms: float) -> dict:
            if dt_ms not in cache:
                cfg = RunConfig.model_validate({"terrain": terrain, "duration": duration, "stats_start": duration / 4,
                                                "physics": {"timestep": dt_ms / 1000}})  # fmt: skip
                r = run_episode(cfg)
                cache[dt_ms] = episode_metrics(r.timeseries, r.contacts, cfg, r.fall_time_s) | {"fell": r.status == "fell"}
            return cache[dt_ms]

        for dt in timesteps_ms:
            a, b = metrics(dt), metrics(dt / 2)
            diffs = {k: _rel(a[k], b[k]) for k in CONVERGENCE_METRICS}
            rows.append({
                "terrain": terrain, "dt_ms": dt, "fell_dt": a["fell"], "fell_half": b["fell"],
                **{f"d_{k}": v for k, v in diffs.items()},
                "converged": a["fell"] == b["fell"] and all(v <= CONVERGENCE_TOL for v in diffs.values()),
            })  # fmt: skip
    return rows


def _rel(a: float | None, b: float | None) -> float:
    if a is None or b is None:
        return float("inf")
    return abs(a - b) / max(abs(b), 1e-9)


def chosen_timestep(rows: list[dict[str, Any]]) -> float | None:
    """Largest dt converged on every terrain."""
    ok = [dt for dt in {r["dt_ms"] for r in rows} if all(r["converged"] for r in rows if r["dt_ms"] == dt)]
    return max(ok) if ok else None


class WorkerPeakRss(threading.Thread):
    """The largest RSS of any process below this one (the workers, the fork server), polled every 0.1 s:
    a worker's own peak (VmHWM) goes with it when the pool replaces it. Linux only (/proc)."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.peak_mb, self._stop_event = 0.0, threading.Event()

    def run(self) -> None:
        me = os.getpid()
        while not self._stop_event.wait(0.1):
            parents = {}
            for pid in filter(str.isdigit, os.listdir("/proc")):
                try:  # field 4 of /proc/PID/stat, after the parenthesised name
                    parents[int(pid)] = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    pass
            below, frontier = set(), {me}
            while frontier:
                frontier = {p for p, pp in parents.items() if pp in frontier} - below
                below |= frontier
            for pid in below:
                try:
                    rss = [l for l in Path(f"/proc/{pid}/status").read_text().splitlines() if l.startswith("VmRSS:")]
                except OSError:
                    continue
                if rss:  # none for a zombie
                    self.peak_mb = max(self.peak_mb, int(rss[0].split()[1]) / 1024)

    def stop(self) -> float:
        self._stop_event.set()
        self.join()
        return self.peak_mb


def _sweep_in_subprocess(n_runs: int, jobs: int, duration: float, record: bool = False) -> dict[str, float]:
    """A fresh driver process runs an n-run sweep; returns its wall time, its peak RSS and its workers'."""
    with tempfile.TemporaryDirectory() as tmp:
        exp = Path(tmp) / "bench.yaml"
        exp.write_text(
            f"name: bench\nbase:\n  duration: {duration}\n  stats_start: {duration / 2}\n"
            f"sweep:\n  seed: {list(range(n_runs))}\n"
        )
        code = (
            "import json, resource, sys, time\n"
            "from pathlib import Path\n"
            "from rich.console import Console\n"
            "from repro.api import run_experiment\n"
            "from repro.bench import WorkerPeakRss\n"
            "workers = WorkerPeakRss()\n"
            "workers.start()\n"
            "t0 = time.perf_counter()\n"
            f"run_experiment({str(exp)!r}, Path({str(Path(tmp) / 'runs')!r}), {jobs}, record={record},"
            " console=Console(file=open('/dev/null', 'w')))\n"
            "wall = time.perf_counter() - t0\n"
            # when each run finished: its summary.json is the last file the store writes for it
            f"done = sorted(p.stat().st_mtime for p in Path({str(Path(tmp) / 'runs' / 'bench')!r}).glob('*/summary.json'))\n"
            # VmHWM, not ru_maxrss: Linux keeps the forking parent's peak in ru_maxrss across exec
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')] if sys.platform == 'linux' else []\n"
            "peak = int(hwm[0].split()[1]) / 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
            "print(json.dumps({'wall_s': wall, 'done_s': [t - done[0] for t in done], 'peak_rss_mb': peak,\n"
            "                  'worker_peak_rss_mb': workers.stop()}))\n"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])


def _throughput(done_s: list[float]) -> float | None:
    """Runs per second between the first and the last finished run: the sweep's steady rate, without
    the one-time start-up (a worker pool imports the simulation once, ~1 s here)."""
    return (len(done_s) - 1) / done_s[-1] if len(done_s) > 1 and done_s[-1] > 0 else None


def scaling(n_runs: int, duration: float) -> dict[str, float]:
    one = _sweep_in_subprocess(n_runs, 1, duration)
    two = _sweep_in_subprocess(n_runs, 2, duration)
    # The same 2-worker sweep with recordings: both cores are busy, so a recording costs its CPU time.
    recorded = _sweep_in_subprocess(n_runs, 2, duration, record=True)
    rate_1, rate_2 = _throughput(one["done_s"]), _throughput(two["done_s"])
    return {"runs": n_runs, "wall_1_s": one["wall_s"], "wall_2_s": two["wall_s"], "speedup": one["wall_s"] / two["wall_s"],
            "runs_per_s_1": rate_1, "runs_per_s_2": rate_2,
            "throughput_ratio": rate_2 / rate_1 if rate_1 and rate_2 else None,
            "wall_2_recorded_s": recorded["wall_s"], "recorded_sweep_pct": 100 * (recorded["wall_s"] / two["wall_s"] - 1)}  # fmt: skip


def driver_memory(small: int, large: int, duration: float) -> dict[str, float]:
    a = _sweep_in_subprocess(small, 2, duration)
    b = _sweep_in_subprocess(large, 2, duration)
    return {"runs_small": small, "rss_small_mb": a["peak_rss_mb"], "runs_large": large,
            "rss_large_mb": b["peak_rss_mb"], "growth_pct": 100 * (b["peak_rss_mb"] / a["peak_rss_mb"] - 1)}  # fmt: skip


def worker_memory(small: int, large: int, duration: float) -> dict[str, float]:
    """Peak worker RSS of 2-worker recorded sweeps: the smaller gives each worker the runs of one worker
    lifetime (repro.store.execute.RECORDED_RUNS_PER_WORKER), the larger ten lifetimes."""
    a = _sweep_in_subprocess(small, 2, duration, record=True)
    b = _sweep_in_subprocess(large, 2, duration, record=True)
    return {"runs_small": small, "worker_rss_small_mb": a["worker_peak_rss_mb"], "runs_large": large,
            "worker_rss_large_mb": b["worker_peak_rss_mb"],
            "growth_pct": 100 * (b["worker_peak_rss_mb"] / a["worker_peak_rss_mb"] - 1)}  # fmt: skip


def run_bench(quick: bool = False) -> dict[str, Any]:
    duration = 2.0 if quick else 20.0
    flat = RunConfig.model_validate({"duration": duration, "stats_start": duration / 4})
    uneven = flat.model_copy(update={"terrain": RunConfig.model_validate({"terrain": "uneven"}).terrain})
    out: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "platform": sys.platform, "python": sys.version.split()[0],
                    "mujoco": mujoco.__version__},  # fmt: skip
        "bare_mj_step_per_s": {"flat": bare_physics(flat, 2000 if quick else 20000),
                               "uneven": bare_physics(uneven, 2000 if quick else 20000)},  # fmt: skip
        # the default step (C where built), then the Python reference it is bit-identical to
        "loop": [loop_overhead(flat), loop_overhead(uneven), loop_overhead(flat, "python"),
                 loop_overhead(uneven, "python")],
        "recording": [recording_overhead(flat, 2 if quick else 20), recording_overhead(uneven, 2 if quick else 20)],
        "timestep_study": timestep_study(1.0 if quick else 10.0, (5.0, 1.0) if quick else TIMESTEPS_MS),
        "scaling": scaling(4 if quick else 40, 0.5 if quick else 20.0),
        "driver_memory": driver_memory(2 if quick else 10, 4 if quick else 200, 0.2),
        "worker_memory": worker_memory(2 if quick else 40, 4 if quick else 200, 0.5 if quick else 20.0),
    }
    out["chosen_timestep_ms"] = chosen_timestep(out["timestep_study"])
    from repro.bench_sweep import sweep_figures

    out["sweep"] = sweep_figures(quick)  # issue 20: mj_step's share of a sweep, per-run overhead, one run
    return out
