"""One episode as a Rerun recording (.rrd): the robot and terrain in 3D, the time series as plots.

Everything is sent column-wise after the episode: per-frame `log` calls would cost ~0.1 ms each,
more than the whole recording. The per-step columns of all entities go out as one Arrow record
batch (`series._TemporalBatch`, one send; Rerun splits it into one chunk per entity). The robot is
not re-simulated: its geoms' world poses are replayed from the recorded state (`replay.geom_poses`).

The recording is a pure function of the run: its recording_id is derived from the run_id, it has no
start-time property, and machine timings are left out of the properties, so recording a run twice
gives data that `rerun rrd compare` finds equal.

The parts: `series` (plot groups, the Arrow batch of per-step columns), `scene` (ground, robot geoms,
feet, forces), `replay` (the robot's geom poses from the recorded state) and `blueprint` (the views).
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import rerun as rr

from repro.model.robot import JOINT_NAMES
from repro.record.blueprint import default_blueprint
from repro.record.replay import ROBOT, RobotReplay, geom_poses, robot_replay
from repro.record.scene import (
    CONTACT_FORCES, FEET_MEASURED, FEET_MEASURED_PATH, FEET_PLANNED, FEET_PLANNED_PATH, FORCE_SCALE_M_PER_N, TERRAIN,
    TORQUE_SCALE_M_PER_NM, VMC_FORCE, VMC_TORQUE, WORLD, _log_feet, _log_forces, _log_robot, _log_terrain,
    _terrain_surface,
)
from repro.record.series import (
    DEG_COLUMNS, PLOT_COLUMNS, PLOT_GROUPS, PLOTS, TIMELINE, _Columns, _log_plots, _TemporalBatch, plot_path,
    plot_series,
)
from repro.sim.episode import EpisodeResult

__all__ = [  # write_recording, and the names of the recording's layout that its readers use
    "APPLICATION_ID", "CONTACT_FORCES", "DEG_COLUMNS", "FEET_MEASURED", "FEET_MEASURED_PATH", "FEET_PLANNED",
    "FEET_PLANNED_PATH", "FORCE_SCALE_M_PER_N", "JOINT_NAMES", "PLOTS", "PLOT_COLUMNS", "PLOT_GROUPS",
    "PROVENANCE_KEYS", "ROBOT", "RobotReplay", "TERRAIN", "TIMELINE", "TIMING_KEYS", "TORQUE_SCALE_M_PER_NM",
    "VMC_FORCE", "VMC_TORQUE", "WORLD", "default_blueprint", "geom_poses", "plot_path", "plot_series", "robot_replay",
    "write_recording",
]

APPLICATION_ID = "repro"

# Summary keys that depend on the machine, not on the run: kept out so recordings are reproducible.
TIMING_KEYS = ("wall_time_s", "physics_wall_time_s", "real_time_factor")
PROVENANCE_KEYS = ("code_version", "repro", "mujoco", "dm_control", "numpy", "python", "git_commit")


def write_recording(result: EpisodeResult, summary: dict, path: Path) -> None:
    """Write the episode as an .rrd file at `path` (no viewer, no global stream)."""
    cfg = result.config
    ts = _Columns(result.timeseries)
    run_id = str(summary["run_id"])
    rec = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/{run_id}"),
        send_properties=False,  # the automatic properties hold the wall-clock start time
    )
    xy = ts["trunk_x_m", "trunk_y_m"]
    rec.save(path, default_blueprint=default_blueprint(tuple(xy.min(axis=0)), tuple(xy.max(axis=0))))
    times = _TemporalBatch(ts["t_s"])

    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_properties(rec, result, summary)
    _log_terrain(rec, _terrain_surface(cfg), ts)
    _log_robot(rec, robot_replay(cfg.robot), ts, times)
    _log_feet(rec, cfg, ts, times)
    _log_forces(rec, ts, times)
    _log_plots(rec, ts, times)
    times.send(rec)
    rec.disconnect()  # flushes, closes the file sink and writes the footer


# --- properties ---------------------------------------------------------------------------------


def _log_properties(rec: rr.RecordingStream, result: EpisodeResult, summary: dict) -> None:
    cfg = result.config.model_dump(mode="json")
    name = f"{summary.get('experiment', '?')}/{result.config.controller.name}/{result.config.terrain.kind}/seed{result.config.seed}"
    rec.send_recording_name(name)
    # The config as one exact JSON value (its ~80 leaves as separate values cost more than the rest).
    rec.send_property("config", rr.AnyValues(json=json.dumps(cfg, sort_keys=True)))
    rec.send_property("summary", _any_values({k: v for k, v in summary.items() if k not in TIMING_KEYS}))
    from repro.store.runstore import now, provenance  # late: keeps the store out of this module's imports

    prov = provenance(now())
    rec.send_property("provenance", _any_values({k: prov.get(k) for k in PROVENANCE_KEYS} | {"rerun": rr.__version__}))


def _any_values(data: dict[str, Any]) -> rr.AnyValues:
    """A nested dict as dotted scalar keys, plus the whole dict as JSON (the exact round trip)."""
    flat: dict[str, Any] = {}

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                visit(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, (list, tuple)):
            flat[prefix] = json.dumps(value)
        elif value is not None:
            flat[prefix] = value

    visit("", data)
    return rr.AnyValues(json=json.dumps(data, sort_keys=True), **flat)
