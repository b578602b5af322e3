"""One episode as a Rerun recording (.rrd): the robot and terrain in 3D, the time series as plots.

Everything is sent column-wise after the episode with Rerun's public API (`send_columns` with the
archetypes' `columns()`, static `log`s): per-frame `log` calls would cost ~0.1 ms each, more than the
whole recording. The robot is not re-simulated: MuJoCo's `mj_kinematics` poses its bodies from the
recorded state (`robot`).

The file holds the default blueprint first (`save(path, default_blueprint=...)`), then the data: the
viewer applies the project's layout on every load.

The recording is a pure function of the run: its recording_id is derived from the run_id, it has no
start-time property, and machine timings are left out of the properties, so recording a run twice
gives data that `rerun rrd compare` finds equal.

The parts: `series` (plots, gait diagram, the part types), `robot` (the bodies), `scene` (ground,
feet, forces, the follow camera) and `blueprint` (the views); `compare` puts several runs into one.
"""

from __future__ import annotations

import functools
import json
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr

from repro.config.schema import RunConfig
from repro.model.robot import JOINT_NAMES
from repro.model.terrain import TerrainSurface
from repro.record.blueprint import default_blueprint
from repro.record.robot import ROBOT, TRUNK, RobotModel, robot_model
from repro.record.scene import (
    CONTACT_FORCES, FEET_MEASURED, FEET_MEASURED_PATH, FEET_PLANNED, FEET_PLANNED_PATH, FORCE_SCALE_M_PER_N, TERRAIN,
    VMC_FORCE_SCALE_M_PER_N, VMC_TORQUE_SCALE_M_PER_NM, VMC_WRENCH, WORLD, camera_parts, contour_step, feet_parts, force_parts,
    ground_bounds, has_relief, scene_styles, terrain_parts, terrain_surface,
)
from repro.record.series import (
    GAIT, GAIT_LANES, PLOT_COLUMNS, PLOT_GROUPS, PLOTS, TIMELINE, Static, Temporal, plot_parts, plot_path, plot_series,
    Frame, send, time_column,
)
from repro.sim.episode import EpisodeResult

__all__ = [  # write_recording, and the names of the recording's layout that its readers use
    "APPLICATION_ID", "CONTACT_FORCES", "FEET_MEASURED", "FEET_MEASURED_PATH", "FEET_PLANNED", "FEET_PLANNED_PATH",
    "FORCE_SCALE_M_PER_N", "GAIT", "GAIT_LANES", "JOINT_NAMES", "PLOTS", "PLOT_COLUMNS", "PLOT_GROUPS",
    "PROVENANCE_KEYS", "ROBOT", "RobotModel", "TERRAIN", "TIMELINE", "TIMING_KEYS", "TRUNK", "VMC_FORCE_SCALE_M_PER_N",
    "VMC_TORQUE_SCALE_M_PER_NM", "VMC_WRENCH", "WORLD", "default_blueprint", "open_recording", "plot_path",
    "plot_series", "recording_name", "recording_parts", "robot_model", "run_blueprint", "run_parts", "send_part",
    "write_recording",
]

APPLICATION_ID = "repro"

# Summary keys that depend on the machine, not on the run: kept out so recordings are reproducible.
TIMING_KEYS = ("wall_time_s", "physics_wall_time_s", "real_time_factor")
PROVENANCE_KEYS = ("code_version", "repro", "mujoco", "dm_control", "numpy", "python", "git_commit")


def write_recording(result: EpisodeResult, summary: dict, path: Path) -> None:
    """Write the episode as an .rrd file at `path` (no viewer, no global stream); complete on return."""
    rec = open_recording(summary, path, run_blueprint(result))
    for part in recording_parts(result, summary):  # each sent as soon as it is built
        send_part(rec, part)
    rec.disconnect()  # waits for the sink: flushes, writes the footer and closes the file


def open_recording(summary: dict, path: Path, blueprint) -> rr.RecordingStream:
    """The run's stream, saving to `path` with `blueprint` as the default blueprint, written first;
    its recording_id is derived from the run_id."""
    rec = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/{summary['run_id']}"),
        send_properties=False,  # the automatic properties hold the wall-clock start time
    )
    rec.save(path, default_blueprint=blueprint)
    return rec


def run_blueprint(result: EpisodeResult):
    """The default blueprint of a run: the whole path's eye sees the trunk's path; the contour step named."""
    ts = Frame(result.timeseries)
    x, y = ts["trunk_x_m"], ts["trunk_y_m"]
    terrain = terrain_surface(result.config, result.terrain)
    contours = contour_step(terrain, *ground_bounds(ts)) if has_relief(terrain) else None
    lo, hi = (np.floor(np.array([x.min(), y.min()]) * 2) / 2, np.ceil(np.array([x.max(), y.max()]) * 2) / 2)  # 0.5 m
    return default_blueprint((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), contours)


@dataclass(frozen=True)
class RecordingName:
    name: str


@dataclass(frozen=True)
class Property:
    name: str
    values: rr.AnyValues


Part = Static | Temporal | RecordingName | Property


def terrain_label(cfg: RunConfig) -> str:
    return cfg.terrain.label()


def recording_name(cfg: RunConfig, experiment: str) -> str:
    """What tells runs apart first (controller, terrain, seed), the experiment last: the viewer's list
    of sources cuts long names."""
    engine = "" if cfg.physics.engine == "mujoco" else f" · {cfg.physics.engine}"  # the reference engine unnamed
    return f"{cfg.controller.name} · {terrain_label(cfg)} · seed {cfg.seed}{engine} · {experiment}"


def recording_parts(result: EpisodeResult, summary: dict) -> Iterator[Part]:
    """The recording's contents, each part built when asked for. Nothing here touches a stream: `send_part` does."""
    cfg = result.config
    yield RecordingName(recording_name(cfg, summary.get("experiment", "?")))
    yield from run_parts(cfg, result.timeseries, result.terrain)
    yield from _properties(result, summary)


def run_parts(cfg: RunConfig, ts: pd.DataFrame, terrain: TerrainSurface | None = None, prefix: str = "",
              plots: bool = True) -> Iterator[Static | Temporal]:  # fmt: skip
    """A run's entities under `prefix`: the world (ground, robot, feet, forces), and its plots."""
    ts = Frame(ts)
    time = time_column(ts["t_s"])
    robot = robot_model(cfg.robot)
    yield from scene_styles(prefix)
    yield from terrain_parts(terrain_surface(cfg, terrain), ts, prefix)
    yield from robot_parts(robot, ts, time, prefix)
    yield from camera_parts(ts, time, prefix)
    if plots:
        yield from plot_parts(ts, time, prefix)
    yield from feet_parts(cfg, ts, time, prefix)
    yield from force_parts(robot, ts, time, prefix)


def robot_parts(robot: RobotModel, ts: Frame, time: rr.TimeColumn, prefix: str = "") -> Iterator[Static | Temporal]:
    """Every body's shapes (static, in its frame) and its world pose at every step (MuJoCo's)."""
    for entity, shape in robot.shapes:
        yield Static(f"{prefix}{entity}", (shape,))
    pos, quat = robot.body_poses(ts)
    for i, entity in enumerate(robot.entities):
        yield Temporal(f"{prefix}{entity}", time, rr.Transform3D.columns(translation=pos[:, i], quaternion=quat[:, i, [1, 2, 3, 0]]))


def send_part(rec: rr.RecordingStream, part: Part) -> None:
    """Send one part to the stream, whose sink encodes it on its own thread."""
    if isinstance(part, RecordingName):
        rec.send_recording_name(part.name)
    elif isinstance(part, Property):
        rec.send_property(part.name, part.values)
    else:
        send(rec, part)


# --- properties ---------------------------------------------------------------------------------


def _properties(result: EpisodeResult, summary: dict) -> Iterator[Property]:
    """The run's config, summary and provenance as recording properties (/__properties/<name>)."""
    cfg = result.config
    # The config as one exact JSON value (its ~80 leaves as separate values cost more than the rest).
    yield Property("config", rr.AnyValues(json=json.dumps(cfg.model_dump(mode="json"), sort_keys=True)))
    yield Property("summary", rr.AnyValues(**_any_values({k: v for k, v in summary.items() if k not in TIMING_KEYS})))
    yield Property("provenance", rr.AnyValues(**_provenance()))
    if result.engine:  # which physics engine ran it, with its settings (repro.sim.engines)
        yield Property("engine", rr.AnyValues(**_any_values(result.engine)))


@functools.cache
def _provenance() -> dict[str, Any]:
    """The provenance keys that do not change within a process (the store caches the git state too)."""
    from repro.store.runstore import now, provenance  # late: keeps the store out of this module's imports

    prov = provenance(now())
    return _any_values({k: prov.get(k) for k in PROVENANCE_KEYS} | {"rerun": rr.__version__})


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
