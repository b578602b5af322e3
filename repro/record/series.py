"""The per-step columns of a recording: the plot groups and their series, and the Arrow record batch
that carries every entity's per-step column in one send.

Every entity costs a chunk with its own time and row-id columns, so related plot series share one
entity: a multi-valued `Scalars` column whose series are named (`SeriesLines.names`) after their
timeseries.parquet columns.
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd
import pyarrow as pa
import rerun as rr

from repro.control.gait import LEG_NAMES
from repro.sim.timeseries import joint_cols, leg_cols

TIMELINE = "sim_time"  # simulation time t_s [s], one row per control step
PLOTS = "plots"  # + "/<group>" (PLOT_GROUPS): one multi-series Scalars entity per group

DEG_COLUMNS = {"roll_deg": "roll_rad", "pitch_deg": "pitch_rad", "yaw_deg": "yaw_rad"}
# Plot entity (under PLOTS) -> its series, each named after its timeseries column (the *_deg series
# are the *_rad columns in degrees). One entity per group: the series of a group are plotted together.
PLOT_GROUPS: dict[str, list[str]] = {
    "attitude": list(DEG_COLUMNS),  # Fig. 6
    "attitude_rad": list(DEG_COLUMNS.values()),
    "velocity": ["vel_heading_x_mps", "target_speed_mps"],  # Fig. 6
    "trunk_height": ["trunk_height_m"],
    "joints/q": joint_cols("q"),
    "joints/tau": joint_cols("tau"),
    "legs/phase": leg_cols("phase"),
    "legs/contact": leg_cols("contact"),
    "vmc_wrench": ["vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"],  # eq. 23
}
PLOT_COLUMNS = [c for cols in PLOT_GROUPS.values() for c in cols if c not in DEG_COLUMNS]  # as in timeseries

_LEG_RGB = {"LF": (230, 80, 60), "RF": (60, 160, 230), "LH": (240, 180, 40), "RH": (120, 200, 90)}
_XYZ_RGB = [(230, 70, 70), (70, 190, 70), (70, 110, 230)]
_SERIES_RGB = {
    "attitude": _XYZ_RGB,
    "attitude_rad": _XYZ_RGB,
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
    """(entity path, series index) of a timeseries column (or *_deg series) in the recording."""
    for group, cols in PLOT_GROUPS.items():
        if column in cols:
            return plot_path(group), cols.index(column)
    raise KeyError(column)


_ARCHETYPES = {"Transform3D": rr.Transform3D, "Points3D": rr.Points3D, "Arrows3D": rr.Arrows3D, "Scalars": rr.Scalars}
_SAMPLES = {"translation": [[0.0, 0.0, 0.0]], "quaternion": [[0.0, 0.0, 0.0, 1.0]], "positions": [[0.0, 0.0, 0.0]],
            "origins": [[0.0, 0.0, 0.0]], "vectors": [[0.0, 0.0, 0.0]], "class_ids": [0], "scalars": [0.0]}  # fmt: skip


@functools.cache
def _component(archetype: str, field: str) -> tuple[dict[str, str], pa.DataType]:
    """Rerun's column metadata and Arrow type of one archetype field, from its `columns()` on one row."""
    (col,) = _ARCHETYPES[archetype].columns(**{field: _SAMPLES[field]})
    d = col.component_descriptor()
    meta = {"rerun:kind": "data", "rerun:component": d.component}
    meta |= {"rerun:archetype": d.archetype} if d.archetype else {}
    meta |= {"rerun:component_type": d.component_type} if d.component_type else {}
    return meta, col.as_arrow_array().type


class _TemporalBatch:
    """The per-step columns of all entities as one Arrow record batch on the sim_time index.

    One `send_record_batch` at the end, which Rerun splits into one chunk per entity: the same
    chunks as a `send_columns` per entity, without the Python cost of an archetype `columns()` and a
    send per entity (~0.5 ms each). Each column is a list array (one list of instances per row),
    typed and described exactly as the archetype's `columns()` would make it.
    """

    def __init__(self, t_s: np.ndarray) -> None:
        self.n = len(t_s)
        t_ns = np.round(np.asarray(t_s) * 1e9).astype(np.int64)
        self.fields = [pa.field(TIMELINE, pa.duration("ns"), nullable=False,
                                metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})]  # fmt: skip
        self.arrays = [pa.array(t_ns, pa.duration("ns"))]
        self._unit = np.arange(self.n + 1, dtype=np.int32)

    def add(self, entity: str, archetype: str, field: str, values: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """values: all instances of all rows, (m, k) or (m,); lengths: instances per row (default 1)."""
        meta, list_type = _component(archetype, field)
        inner = list_type.value_type
        if pa.types.is_fixed_size_list(inner):
            flat = np.ascontiguousarray(values, dtype=inner.value_type.to_pandas_dtype()).ravel()
            items = pa.FixedSizeListArray.from_arrays(pa.array(flat), type=inner)
        else:
            items = pa.array(np.ascontiguousarray(values, dtype=inner.to_pandas_dtype()).ravel(), type=inner)
        if lengths is None:
            assert len(items) % self.n == 0, (entity, field)
            offsets = self._unit * (len(items) // self.n)
        else:
            offsets = np.zeros(self.n + 1, dtype=np.int32)
            np.cumsum(lengths, out=offsets[1:])
        col = pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), items, type=list_type)
        self.fields.append(pa.field(f"{entity}:{meta['rerun:component']}", list_type, metadata=meta | {"rerun:entity_path": entity}))
        self.arrays.append(col)

    def send(self, rec: rr.RecordingStream) -> None:
        rec.send_record_batch(pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields)), index=TIMELINE)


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


def _log_plots(rec: rr.RecordingStream, ts: _Columns, times: _TemporalBatch) -> None:
    """One multi-series scalar entity per plot group; the series are named after their timeseries columns."""
    for group, columns in PLOT_GROUPS.items():
        values = np.stack([np.degrees(ts[DEG_COLUMNS[c]]) if c in DEG_COLUMNS else ts[c] for c in columns], axis=1)
        rec.log(
            plot_path(group),
            rr.SeriesLines(names=columns, colors=_SERIES_RGB[group], widths=[1.5] * len(columns)),
            static=True,
        )
        times.add(plot_path(group), "Scalars", "scalars", values)  # (n, k): k series per row
