"""The Arrow side of a recording: record batches of per-step and of static columns (each sent in one
call, which Rerun splits into one chunk per entity), and the plot groups with their series.

Every entity costs a chunk with its own time and row-id columns, so related plot series share one
entity: a multi-valued `Scalars` column whose series are named (`SeriesLines.names`) after their
timeseries.parquet columns.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable

import numpy as np
import pandas as pd
import pyarrow as pa
import rerun as rr

from repro.control.gait import LEG_NAMES
from repro.sim.timeseries import joint_cols, leg_cols

TIMELINE = "sim_time"  # simulation time t_s [s], one row per control step
PLOTS = "plots"  # + "/<group>" (PLOT_GROUPS): one multi-series Scalars entity per group

# Plot entity (under PLOTS) -> its series, each named after its timeseries column (SI units, as there:
# a copy in degrees would cost a tenth of the file). One entity per group: its series are plotted together.
PLOT_GROUPS: dict[str, list[str]] = {
    "attitude": ["roll_rad", "pitch_rad", "yaw_rad"],  # Fig. 6
    "velocity": ["vel_heading_x_mps", "target_speed_mps"],  # Fig. 6
    "trunk_height": ["trunk_height_m"],
    "joints/q": joint_cols("q"),
    "joints/tau": joint_cols("tau"),
    "legs/phase": leg_cols("phase"),
    "legs/contact": leg_cols("contact"),
    "vmc_wrench": ["vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"],  # eq. 23
}
PLOT_COLUMNS = [c for cols in PLOT_GROUPS.values() for c in cols]  # timeseries columns

_LEG_RGB = {"LF": (230, 80, 60), "RF": (60, 160, 230), "LH": (240, 180, 40), "RH": (120, 200, 90)}
_XYZ_RGB = [(230, 70, 70), (70, 190, 70), (70, 110, 230)]
_SERIES_RGB = {
    "attitude": _XYZ_RGB,
    "velocity": [(60, 160, 230), (150, 150, 150)],
    "trunk_height": [(200, 200, 200)],
    # Per leg: hip in the leg's color, knee paler.
    "joints/q": [c for leg in LEG_NAMES for c in (_LEG_RGB[leg], tuple(int(0.5 * v + 127) for v in _LEG_RGB[leg]))],
    "legs/phase": [_LEG_RGB[leg] for leg in LEG_NAMES],
    "vmc_wrench": [(250, 250, 250), (160, 160, 160)] + _XYZ_RGB,
}
_SERIES_RGB["joints/tau"] = _SERIES_RGB["joints/q"]
_SERIES_RGB["legs/contact"] = _SERIES_RGB["legs/phase"]


def plot_path(group: str) -> str:
    """Entity path of a plot group (a key of PLOT_GROUPS)."""
    return f"{PLOTS}/{group}"


def plot_series(column: str) -> tuple[str, int]:
    """(entity path, series index) of a timeseries column in the recording."""
    for group, cols in PLOT_GROUPS.items():
        if column in cols:
            return plot_path(group), cols.index(column)
    raise KeyError(column)


_ARCHETYPES = {"Transform3D": rr.Transform3D, "Points3D": rr.Points3D, "Arrows3D": rr.Arrows3D, "Scalars": rr.Scalars,
               "Capsules3D": rr.Capsules3D, "Cylinders3D": rr.Cylinders3D, "Ellipsoids3D": rr.Ellipsoids3D,
               "LineStrips3D": rr.LineStrips3D}  # fmt: skip
_P3, _Q4 = [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0, 1.0]]
_SAMPLES = {"translation": _P3, "quaternion": _Q4, "positions": _P3, "origins": _P3, "vectors": _P3, "centers": _P3,
            "translations": _P3, "quaternions": _Q4, "class_ids": [0], "scalars": [0.0], "strips": [_P3]}  # fmt: skip


@functools.cache
def _component(archetype: str, field: str) -> tuple[dict[str, str], pa.DataType]:
    """Rerun's column metadata and Arrow type of one archetype field, from its `columns()` on one row."""
    (col,) = _ARCHETYPES[archetype].columns(**{field: _SAMPLES[field]})
    return _metadata(col.component_descriptor()), col.as_arrow_array().type


def _metadata(d) -> dict[str, str]:
    """The Arrow field metadata by which Rerun reads a column as a component (from its descriptor)."""
    meta = {"rerun:kind": "data", "rerun:component": d.component}
    meta |= {"rerun:archetype": d.archetype} if d.archetype else {}
    meta |= {"rerun:component_type": d.component_type} if d.component_type else {}
    return meta


def _flat(values: np.ndarray, inner: pa.DataType) -> pa.Array:
    """The instances (m, k) or (m,) as the Arrow array of a component's instances."""
    if pa.types.is_fixed_size_list(inner):
        flat = np.ascontiguousarray(values, dtype=inner.value_type.to_pandas_dtype()).ravel()
        return pa.FixedSizeListArray.from_arrays(pa.array(flat), type=inner)
    return pa.array(np.ascontiguousarray(values, dtype=inner.to_pandas_dtype()).ravel(), type=inner)


class _TemporalBatch:
    """The per-step columns of entities as one Arrow record batch on the sim_time index.

    One `send_record_batch`, which Rerun splits into one chunk per entity: the same chunks as a
    `send_columns` per entity, without the Python cost of an archetype `columns()` and a send per
    entity (~0.5 ms each). Each column is a list array (one list of instances per row), typed and
    described exactly as the archetype's `columns()` would make it.
    """

    def __init__(self, t_s: np.ndarray) -> None:
        self.n = len(t_s)
        self._time = pa.field(TIMELINE, pa.duration("ns"), nullable=False,
                              metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})  # fmt: skip
        self._t = pa.array(np.round(np.asarray(t_s) * 1e9).astype(np.int64), pa.duration("ns"))
        self._unit = np.arange(self.n + 1, dtype=np.int32)
        self.fields: list[pa.Field] = []
        self.arrays: list[pa.Array] = []

    def add(self, entity: str, archetype: str, field: str, values: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """values: all instances of all rows, (m, k) or (m,); lengths: instances per row (default: equal)."""
        meta, list_type = _component(archetype, field)
        items = _flat(values, list_type.value_type)
        if lengths is None:
            assert len(items) % self.n == 0, (entity, field)
            offsets = self._unit * (len(items) // self.n)
        else:
            offsets = np.zeros(self.n + 1, dtype=np.int32)
            np.cumsum(lengths, out=offsets[1:])
        col = pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), items, type=list_type)
        self.fields.append(_field(entity, meta, list_type))
        self.arrays.append(col)

    def take(self) -> pa.RecordBatch | None:
        """The columns added so far as one record batch (None if there are none), then start afresh."""
        batch = None
        if self.arrays:
            schema = pa.schema([self._time, *self.fields])
            batch = pa.RecordBatch.from_arrays([self._t, *self.arrays], schema=schema)
        self.fields, self.arrays = [], []
        return batch


class _StaticBatch:
    """Static components of many entities as one-row columns, sent as one record batch.

    A `log(..., static=True)` costs ~0.1 ms of Python per call and the batcher then merges the rows
    per entity; one batch gives the same one static chunk per entity. What does not change between
    runs (robot shapes, plot styles) is built once, as chunks (`_static_chunks`), and added as such.
    """

    def __init__(self) -> None:
        self.columns: list[tuple[pa.Field, pa.Array]] = []
        self.chunks: list[rr.chunk.Chunk] = []  # parts built once, sent as they are

    def add(self, entity: str, *archetypes: rr.AsComponents) -> None:
        for archetype in archetypes:
            for batch in archetype.as_component_batches():
                self.add_array(entity, _metadata(batch.component_descriptor()), batch.as_arrow_array())

    def add_array(self, entity: str, meta: dict[str, str], instances: pa.Array) -> None:
        """One component given as its instances: one row holding them all."""
        col = pa.ListArray.from_arrays(pa.array([0, len(instances)], pa.int32()), instances)
        self.columns.append((_field(entity, meta, col.type), col))

    def add_values(self, entity: str, archetype: str, field: str, values: np.ndarray) -> None:
        """One archetype field from numpy, typed as the archetype's `columns()` would make it."""
        meta, list_type = _component(archetype, field)
        self.add_array(entity, meta, _flat(values, list_type.value_type))

    def extend(self, columns: Iterable[tuple[pa.Field, pa.Array]]) -> None:
        self.columns.extend(columns)

    def take(self) -> tuple[rr.chunk.Chunk, ...]:
        """What was added so far as static chunks, then start afresh."""
        chunks = tuple(self.chunks) + (_static_chunks(self.columns) if self.columns else ())
        self.columns, self.chunks = [], []
        return chunks


def _static_chunks(columns: Iterable[tuple[pa.Field, pa.Array]]) -> tuple[rr.chunk.Chunk, ...]:
    """One-row columns as static chunks, one per entity (a chunk can be sent to any number of recordings)."""
    fields, arrays = zip(*columns)
    batch = pa.RecordBatch.from_arrays(list(arrays), schema=pa.schema(fields))
    return tuple(rr.chunk.Chunk.from_record_batch(batch, index=None))


def _field(entity: str, meta: dict[str, str], dtype: pa.DataType) -> pa.Field:
    return pa.field(f"{entity}:{meta['rerun:component']}", dtype, metadata=meta | {"rerun:entity_path": entity})


class _Columns:
    """The timeseries as numpy: `ts["a"]` is one column, `ts["a", "b", ...]` the (n, k) stack."""

    def __init__(self, df: pd.DataFrame) -> None:
        # One conversion of the whole frame: pandas column access costs ~0.5 ms a call here.
        self._data = df.to_numpy(dtype=np.float64)
        self._index = {c: i for i, c in enumerate(df.columns)}
        self.n = len(df)

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key: str | tuple[str, ...]) -> np.ndarray:
        if isinstance(key, tuple):
            return self._data[:, [self._index[k] for k in key]]
        return self._data[:, self._index[key]]


# --- plots --------------------------------------------------------------------------------------


@functools.cache
def _plot_styles() -> tuple[rr.chunk.Chunk, ...]:
    """The static SeriesLines (names, colors, widths) of every plot group, built once."""
    static = _StaticBatch()
    for group, cols in PLOT_GROUPS.items():
        static.add(plot_path(group), rr.SeriesLines(names=cols, colors=_SERIES_RGB[group], widths=[1.5] * len(cols)))
    return _static_chunks(static.columns)


def _log_plots(times: _TemporalBatch, ts: _Columns) -> None:
    """One multi-series scalar entity per plot group; the series are named after their timeseries columns
    (static, in `_plot_styles`)."""
    for group, columns in PLOT_GROUPS.items():
        times.add(plot_path(group), "Scalars", "scalars", ts[tuple(columns)])  # (n, k): k series per row
