"""How `repro bench` prints its figures (one rich table per measurement)."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from repro.bench import CONVERGENCE_METRICS


def _f(x: Any, digits: int = 3) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e5 else f"{x:,.0f}"
    return str(x)


def print_bench(r: dict[str, Any], console: Console) -> None:
    m = r["machine"]
    console.print(f"machine: {m['cpus']} cpus, {m['platform']}, python {m['python']}, mujoco {m['mujoco']}")
    t = Table("terrain", "control step", "bare mj_step/s", "in-loop mj_step/s", "control steps/s", "real-time x",
              "loop / mj_step", title="control loop (one episode each; ratio measured in that episode)")  # fmt: skip
    for row in r["loop"]:
        t.add_row(row["terrain"], row["backend"], _f(r["bare_mj_step_per_s"][row["terrain"]]), _f(row["physics_steps_per_s"]),
                  _f(row["control_steps_per_s"]), _f(row["real_time_factor"]), _f(row["overhead_ratio"]))  # fmt: skip
    console.print(t)
    t = Table("terrain", "run", "+wall", "quartiles", "+CPU", "file",
              title="recording: a run with vs without its .rrd (median of pairs; CPU: all threads)")  # fmt: skip
    for row in r["recording"]:
        lo, hi = row["overhead_pct_quartiles"]
        t.add_row(row["terrain"], f"{row['run_wall_s']:.3f} s", f"{row['overhead_pct']:+.1f} %", f"{lo:+.0f}..{hi:+.0f} %",
                  f"{row['cpu_overhead_pct']:+.1f} %", f"{row['file_mb']:.1f} MB")  # fmt: skip
    console.print(t)
    t = Table("terrain", "write", "its parts", "of which poses", "Rerun's part", "Rerun's part / run",
              title="recording: the write alone, then in two halves: building its parts (poses: mj_kinematics on "
                    "every row), Rerun sending them (the SDK calls, encoding, LZ4, the file)")  # fmt: skip
    for row in r["recording"]:
        t.add_row(row["terrain"], f"{1000 * row['write_alone_s']:.1f} ms", f"{1000 * row['build_parts_s']:.1f} ms",
                  f"{1000 * row.get('kinematics_s', float('nan')):.1f} ms", f"{1000 * row['rerun_alone_s']:.1f} ms",
                  f"{row['rerun_alone_pct']:.1f} %")  # fmt: skip
    console.print(t)
    t = Table("terrain", "dt [ms]", "fell dt/dt÷2", "Δspeed", "Δroll rms", "Δpitch rms", "Δfoot centre speed", "converged",
              title="timestep study: metrics at dt vs dt/2 (relative differences)")  # fmt: skip
    for row in r["timestep_study"]:
        t.add_row(row["terrain"], _f(row["dt_ms"]), f"{_f(row['fell_dt'])}/{_f(row['fell_half'])}",
                  *(f"{100 * row['d_' + k]:.1f} %" for k in CONVERGENCE_METRICS),
                  _f(row["converged"]))  # fmt: skip
    console.print(t)
    console.print(f"chosen timestep (largest converged on both terrains): {r['chosen_timestep_ms']} ms")
    s = r["scaling"]
    console.print(f"workers: {s['runs']} runs, 1 worker {s['wall_1_s']:.2f} s, 2 workers {s['wall_2_s']:.2f} s "
                  f"-> {s['speedup']:.2f}x end to end (the 2-worker pool's start-up included); steady throughput "
                  f"{_f(s['runs_per_s_1'])} vs {_f(s['runs_per_s_2'])} runs/s -> {_f(s['throughput_ratio'])}x; "
                  f"2 workers with recordings {s['wall_2_recorded_s']:.2f} s ({s['recorded_sweep_pct']:+.1f} %)")  # fmt: skip
    d = r["driver_memory"]
    console.print(f"driver peak RSS: {d['runs_small']} runs {d['rss_small_mb']:.0f} MB, {d['runs_large']} runs "
                  f"{d['rss_large_mb']:.0f} MB ({d['growth_pct']:+.1f} %)")  # fmt: skip
    w = r["worker_memory"]
    console.print(f"worker peak RSS, recorded runs on 2 workers: {w['runs_small']} runs {w['worker_rss_small_mb']:.0f} MB, "
                  f"{w['runs_large']} runs {w['worker_rss_large_mb']:.0f} MB ({w['growth_pct']:+.1f} %)")  # fmt: skip

    if "sweep" in r:
        print_sweep(r["sweep"], console)


def print_sweep(s: dict[str, Any], console: Console) -> None:
    """Issue 20's figures (repro.bench_sweep): CPU-seconds are what a busy machine does not distort."""
    t = Table("sweep", "mj_step / CPU", "mj_step / workers' wall", "CPU per run", "runs/s", "runs per CPU-s",
              "core per worker", "start-up", "start-up CPU",
              title="sweeps, 2 workers, no recording, steady state (first to last finished run); "
                    "mj_step's CPU estimated from its wall time by the workers' share of a core")  # fmt: skip
    pct = lambda v: "-" if v is None else f"{v:.0f} %"  # noqa: E731 (a window too short to measure)
    for key in ("sweep_long", "sweep_short"):
        row = s[key]
        t.add_row(f"{row['runs']} x {row['duration_s']:g} s", pct(row["mj_step_share_pct"]),
                  pct(row["mj_step_share_of_worker_wall_pct"]), f"{row['cpu_per_run_ms']:.1f} ms",
                  _f(row["runs_per_s"]), _f(row["runs_per_cpu_s"]), _f(row["core_share"]),
                  f"{row['startup_s']:.2f} s", f"{row['startup_cpu_s']:.2f} s")  # fmt: skip
    console.print(t)
    if (m := s.get("sweep_long_in_memory")) is not None:  # where the system has a folder in memory (tmpfs)
        console.print(f"store in {m['folder']} (in memory), {m['runs']} x {m['duration_s']:g} s: mj_step / CPU "
                      f"{pct(m['mj_step_share_pct'])}, CPU per run {m['cpu_per_run_ms']:.1f} ms")  # fmt: skip
    p, o = s["per_run"], s["one_run"]
    console.print(f"per-run overhead outside mj_step ({p['runs']} runs of {p['duration_s']:g} s, one process, median): "
                  f"{p['overhead_cpu_ms']:.1f} ms CPU, {p['overhead_wall_ms']:.1f} ms wall (run {p['run_cpu_ms']:.1f} ms "
                  f"CPU, mj_step {p['mj_step_ms']:.1f} ms wall)")  # fmt: skip
    if (pl := s.get("planning")) is not None:
        console.print(f"a sweep driver's planning of {pl['runs']} runs (fresh process, median): imports {pl['imports_s']:.2f} s, "
                      f"load and expand {pl['expand_s']:.2f} s, store check {pl['store_check_s']:.2f} s "
                      f"({pl['per_run_ms']:.2f} ms a run)")  # fmt: skip
    console.print(f"one run as a process (repro run flat-trot --no-record, median of {o['repeats']}): "
                  f"{o['warm_wall_s']:.2f} s wall, {o['warm_cpu_s']:.2f} s CPU with its compiled model on disk; "
                  f"{o['cold_wall_s']:.2f} s wall, {o['cold_cpu_s']:.2f} s CPU compiling it")  # fmt: skip
    if "libraries_wall_s" in o:
        console.print(f"  the floor under it: the libraries' imports alone {o['libraries_wall_s']:.2f} s, its mj_step "
                      f"{o['physics_s']:.2f} s; beyond them (repro and what it calls) {o['beyond_floor_wall_s']:.2f} s; with repro's modules "
                      f"compiled from source {o['warm_from_source_wall_s']:.2f} s (bytecode for "
                      f"{o['bytecode_modules']} of {o['modules']} modules)")  # fmt: skip
