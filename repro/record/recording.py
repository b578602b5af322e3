"""One episode as a Rerun recording (.rrd): the robot and terrain in 3D, the time series as plots.

Everything is sent column-wise after the episode: per-frame `log` calls would cost ~0.1 ms each,
more than the whole recording. The per-step columns go out as a few Arrow record batches
(`series._TemporalBatch`; Rerun splits each into one chunk per entity), the static parts as one-row
batches or as chunks built once per process. The robot is not re-simulated: its geoms' poses are
replayed from the recorded state (`replay`).

What a recording costs (a 20 s run: 4000 steps): the file sink encodes and writes on its own thread,
at a cost per byte (~3-4 ms per MB of Arrow data: LZ4, IPC, the write) and per chunk (~0.1 ms: one
per entity and send). So the layout has few entities (the whole robot is one), every part is sent as
soon as it is ready (the sink encodes it while the next is computed), nothing is sent twice, and what
is the same in every run (shapes, styles, most of the blueprint) is built once per process.

The recording is a pure function of the run: its recording_id is derived from the run_id, it has no
start-time property, and machine timings are left out of the properties, so recording a run twice
gives data that `rerun rrd compare` finds equal.

The parts: `series` (plot groups, the Arrow batches), `replay` (the robot), `scene` (ground, feet,
forces) and `blueprint` (the views).
"""

from __future__ import annotations

import functools
import json
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import rerun as rr

from repro.model.robot import JOINT_NAMES
from repro.record.blueprint import RecordingBlueprint, default_blueprint
from repro.record.replay import ROBOT, RobotReplay, geom_poses, log_robot, robot_replay
from repro.record.scene import (
    CONTACT_FORCES, FEET_MEASURED, FEET_MEASURED_PATH, FEET_PLANNED, FEET_PLANNED_PATH, FORCE_SCALE_M_PER_N, TERRAIN,
    TORQUE_SCALE_M_PER_NM, VMC_WRENCH, WORLD, log_feet, log_forces, log_terrain, scene_styles,
)
from repro.record.series import (
    PLOT_COLUMNS, PLOT_GROUPS, PLOTS, TIMELINE, _Columns, _log_plots, _plot_styles, _StaticBatch, _TemporalBatch,
    plot_path, plot_series,
)
from repro.sim.episode import EpisodeResult

__all__ = [  # write_recording, and the names of the recording's layout that its readers use
    "APPLICATION_ID", "CONTACT_FORCES", "FEET_MEASURED", "FEET_MEASURED_PATH", "FEET_PLANNED", "FEET_PLANNED_PATH",
    "FORCE_SCALE_M_PER_N", "JOINT_NAMES", "PLOTS", "PLOT_COLUMNS", "PLOT_GROUPS", "PROVENANCE_KEYS", "ROBOT",
    "RobotReplay", "TERRAIN", "TIMELINE", "TIMING_KEYS", "TORQUE_SCALE_M_PER_NM", "VMC_WRENCH", "WORLD",
    "default_blueprint", "geom_poses", "open_recording", "plot_path", "plot_series", "recording_parts", "robot_replay",
    "send_part", "write_recording",
]

APPLICATION_ID = "repro"
PROPERTIES = "/__properties"  # recording properties: one entity per property under it

# Summary keys that depend on the machine, not on the run: kept out so recordings are reproducible.
TIMING_KEYS = ("wall_time_s", "physics_wall_time_s", "real_time_factor")
PROVENANCE_KEYS = ("code_version", "repro", "mujoco", "dm_control", "numpy", "python", "git_commit")


def write_recording(result: EpisodeResult, summary: dict, path: Path) -> None:
    """Write the episode as an .rrd file at `path` (no viewer, no global stream); complete on return."""
    rec = open_recording(summary, path)
    for part in recording_parts(result, summary):  # each sent as soon as it is built
        send_part(rec, part)
    rec.disconnect()  # waits for the sink: flushes, writes the footer and closes the file


def open_recording(summary: dict, path: Path) -> rr.RecordingStream:
    """The run's stream, saving to `path`: its recording_id is derived from the run_id."""
    rec = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/{summary['run_id']}"),
        send_properties=False,  # the automatic properties hold the wall-clock start time
    )
    rec.save(path)
    return rec


@dataclass(frozen=True)
class RecordingName:
    name: str


# What a recording is made of, in the order it is sent: the default blueprint, the recording's name,
# static chunks, and per-step record batches on the sim_time index.
Part = RecordingBlueprint | RecordingName | tuple[rr.chunk.Chunk, ...] | pa.RecordBatch


def recording_parts(result: EpisodeResult, summary: dict) -> Iterator[Part | None]:
    """The recording's contents, each part built when asked for (so the sink encodes one while the next
    is computed). Nothing here touches a stream: `send_part` does."""
    cfg = result.config
    # The parts kept between recordings (as chunks) first: a recording's chunks are then ordered the
    # same way (by chunk id, as `rerun rrd compare` orders them) whether or not they were just built.
    robot, styles = robot_replay(cfg.robot), _plot_styles() + scene_styles()
    x, y = result.timeseries["trunk_x_m"], result.timeseries["trunk_y_m"]
    yield RecordingBlueprint((float(x.min()), float(y.min())), (float(x.max()), float(y.max())))
    yield robot.static + styles
    ts = _Columns(result.timeseries)
    static = _StaticBatch()
    log_terrain(static, cfg, ts, result.terrain)
    yield RecordingName(f"{summary.get('experiment', '?')}/{cfg.controller.name}/{cfg.terrain.kind}/seed{cfg.seed}")
    _log_properties(static, result, summary)
    yield static.take()
    times = _TemporalBatch(ts["t_s"])
    _log_plots(times, ts)
    yield times.take()
    log_robot(times, robot, ts)
    yield times.take()
    log_feet(static, times, cfg, ts)
    log_forces(times, ts)
    yield times.take()
    yield static.take()


def send_part(rec: rr.RecordingStream, part: Part | None) -> None:
    """Send one part (None or no chunks: nothing) to the stream, whose sink encodes it on its own thread."""
    if isinstance(part, RecordingBlueprint):
        # The default blueprint (not active), as `save(path, default_blueprint=...)` would send it first,
        # but encoded on the sink's thread (`save` encodes it on this one).
        rec.send_blueprint(part, make_active=False, make_default=True)
    elif isinstance(part, RecordingName):
        rec.send_recording_name(part.name)
    elif isinstance(part, pa.RecordBatch):
        rec.send_record_batch(part, index=TIMELINE)
    elif part:
        rr.send_chunks(part, recording=rec)


# --- properties ---------------------------------------------------------------------------------


def _log_properties(static: _StaticBatch, result: EpisodeResult, summary: dict) -> None:
    """The run's config, summary and provenance as recording properties (static, /__properties)."""
    cfg = result.config
    # The config as one exact JSON value (its ~80 leaves as separate values cost more than the rest).
    _add_property(static, "config", {"json": json.dumps(cfg.model_dump(mode="json"), sort_keys=True)})
    _add_property(static, "summary", _any_values({k: v for k, v in summary.items() if k not in TIMING_KEYS}))
    _add_property(static, "provenance", _provenance())


@functools.cache
def _provenance() -> dict[str, Any]:
    """The provenance keys that do not change within a process (the store caches the git state too)."""
    from repro.store.runstore import now, provenance  # late: keeps the store out of this module's imports

    prov = provenance(now())
    return _any_values({k: prov.get(k) for k in PROVENANCE_KEYS} | {"rerun": rr.__version__})


def _add_property(static: _StaticBatch, name: str, values: dict[str, Any]) -> None:
    """A property as `send_property(name, rr.AnyValues(**values))` logs it: one component per key,
    typed as pyarrow infers it from the one value (built here directly: AnyValues costs ~40 us a key)."""
    for key, value in values.items():
        static.add_array(f"{PROPERTIES}/{name}", {"rerun:kind": "data", "rerun:component": key}, pa.array([value]))


def _any_values(data: dict[str, Any]) -> dict[str, Any]:
    """A nested dict as dotted scalar keys, plus the whole dict as JSON (the exact round trip)."""
    flat: dict[str, Any] = {"json": json.dumps(data, sort_keys=True)}

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                visit(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, (list, tuple)):
            flat[prefix] = json.dumps(value)
        elif value is not None:
            flat[prefix] = value

    visit("", data)
    return flat
