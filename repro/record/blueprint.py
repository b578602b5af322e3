"""The default blueprint of a recording: which views the viewer opens, and what each shows.

Logging a blueprint costs ~40 archetype logs (~4 ms of Python) per recording, for the same views every
time: only the 3D eye depends on the run. So the views are logged once per process into a recorder and
kept as chunks (on the blueprint timeline, as a blueprint stream logs them); each recording sends them
and its own eye (`RecordingBlueprint`). This hooks into how Rerun 0.41 turns a blueprint into its
stream (`Blueprint._log_to_stream`): tests/test_recording.py checks the result against the real thing.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from repro.record.scene import WORLD
from repro.record.series import _metadata, _StaticBatch, plot_path

_BLUEPRINT_TIMELINE = "blueprint"  # the sequence timeline a blueprint stream logs on (at 0)


def default_blueprint(path_min: tuple[float, float] = (0.0, 0.0), path_max: tuple[float, float] = (1.0, 0.0)) -> rrb.Blueprint:
    """3D view beside the Fig. 6 quantities (attitude, forward velocity), joints and gait in tabs.

    The 3D eye looks at the trunk's path (x, y bounds) from the right side and above, far enough to
    see all of it (a tracking eye would zoom onto the trunk's bounding box and lose the terrain).
    """

    def series(name: str, *groups: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, contents=[plot_path(g) for g in groups])

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="robot", origin=WORLD, eye_controls=_eye(path_min, path_max)),
            rrb.Vertical(
                series("Fig. 6: roll, pitch, yaw [rad]", "attitude"),
                series("Fig. 6: forward velocity [m/s]", "velocity"),
                rrb.Tabs(
                    series("joint angles [rad]", "joints/q"),
                    series("joint torques [N m]", "joints/tau"),
                    series("gait phase", "legs/phase"),
                    series("contact", "legs/contact"),
                    series("trunk height [m]", "trunk_height"),
                    series("virtual wrench (eq. 23)", "vmc_wrench"),
                    name="joints and gait",
                ),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=True,
    )


def _eye(path_min: tuple[float, float], path_max: tuple[float, float]) -> rrb.EyeControls3D:
    (x0, y0), (x1, y1) = path_min, path_max
    span = max(x1 - x0, y1 - y0, 1.0)
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.3)
    eye = (centre[0] - 0.15 * span, centre[1] - 0.8 * span - 1.5, 0.35 * span + 1.0)
    return rrb.EyeControls3D(position=eye, look_target=centre)


class _Recorder:
    """Stands in for a blueprint stream: keeps what the blueprint logs, as (path, archetype)."""

    def __init__(self) -> None:
        self.logs: list[tuple[str, Any]] = []

    def log(self, path: str, entity: Any, *args: Any, **kwargs: Any) -> None:
        assert not args and not kwargs, (path, args, kwargs)
        self.logs.append((path, entity))


@functools.cache
def _cached_views() -> tuple[tuple[rr.chunk.Chunk, ...], str]:
    """The default blueprint's chunks without the 3D eye, and the eye's entity path."""
    recorder = _Recorder()
    default_blueprint()._log_to_stream(recorder)  # type: ignore[arg-type]
    columns: dict[str, tuple[pa.Field, pa.Array]] = {}  # by column name: a later log overrides
    eye_path = None
    for path, archetype in recorder.logs:
        if isinstance(archetype, rrb.EyeControls3D):
            eye_path = path
            continue
        batches = archetype if isinstance(archetype, list) else archetype.as_component_batches()
        one = _StaticBatch()
        for batch in batches:
            one.add_array(path, _metadata(batch.component_descriptor()), batch.as_arrow_array())
        columns |= {field.name: (field, col) for field, col in one.columns}
    assert eye_path is not None
    # Sent again in every recording (each a blueprint store of its own): same chunk ids are fine.
    return tuple(rr.chunk.Chunk.from_record_batch(_blueprint_batch(list(columns.values())))), eye_path


def _blueprint_batch(columns: list[tuple[pa.Field, pa.Array]]) -> pa.RecordBatch:
    """One-row columns as a record batch at sequence 0 of the blueprint timeline (as a blueprint logs)."""
    index = pa.field(_BLUEPRINT_TIMELINE, pa.int64(), nullable=False,
                     metadata={"rerun:kind": "index", "rerun:index_name": _BLUEPRINT_TIMELINE})  # fmt: skip
    fields, arrays = zip(*columns)
    return pa.RecordBatch.from_arrays([pa.array(np.zeros(1, np.int64)), *arrays], schema=pa.schema([index, *fields]))


class RecordingBlueprint(rrb.Blueprint):
    """`default_blueprint(path_min, path_max)`, sent from the cache: give it to `send_blueprint`.

    Rerun turns a blueprint into its stream by `to_blueprint()._log_to_stream(stream)`; this sends the
    cached views' chunks, then the run's eye as one more.
    """

    def __init__(self, path_min: tuple[float, float], path_max: tuple[float, float]) -> None:
        self.eye = _eye(path_min, path_max)  # no super().__init__: the views come from the cache

    def to_blueprint(self) -> rrb.Blueprint:
        return self

    def _log_to_stream(self, stream: rr.RecordingStream) -> None:  # type: ignore[override]
        chunks, eye_path = _cached_views()
        rr.send_chunks(chunks, recording=stream)
        eye = _StaticBatch()  # one-row columns, as the cached ones
        eye.add(eye_path, self.eye)
        stream.send_record_batch(_blueprint_batch(eye.columns))
