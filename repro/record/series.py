"""The parts a recording is made of (`Static`, `Temporal`: Rerun's public `log` and `send_columns`), and
the plots: which timeseries columns are plotted, in which unit, and the gait diagram.

Every entity costs a chunk with its own time and row-id columns, so related plot series share one
entity: a multi-valued `Scalars` column whose series are named by `SeriesLines.names`. Angles are
plotted in degrees (the paper's and the summaries' unit); the timeseries keeps radians.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr

from repro.control.gait import LEG_NAMES
from repro.model.robot import JOINT_NAMES

TIMELINE = "sim_time"  # simulation time t_s [s], one row per control step
PLOTS = "plots"  # + "/<group>" (PLOT_GROUPS): one multi-series Scalars entity per group
GAIT = f"{PLOTS}/gait"  # + "/<leg>": the leg's lane value at every step it is in contact (SeriesPoints)
GAIT_LANES = {leg: float(len(LEG_NAMES) - i) for i, leg in enumerate(LEG_NAMES)}  # LF on top
DEG = 180.0 / np.pi


@dataclass(frozen=True)
class Series:
    column: str  # the timeseries.parquet column
    name: str  # its name in the plot
    scale: float = 1.0  # plotted value = scale * column (radians -> degrees)


def _deg(column: str, name: str) -> Series:
    return Series(column, name, DEG)


# Plot group (entity under PLOTS) -> its series, all plotted together.
PLOT_GROUPS: dict[str, list[Series]] = {
    "roll": [_deg("roll_rad", "roll")],  # Fig. 6
    "pitch": [_deg("pitch_rad", "pitch")],  # Fig. 6
    "yaw": [_deg("yaw_rad", "yaw")],
    "velocity": [Series("vel_heading_x_mps", "forward velocity"), Series("target_speed_mps", "target")],  # Fig. 6
    "trunk_height": [Series("trunk_height_m", "trunk height")],
    "joints/q": [_deg(f"q_{j}_rad", j.replace("_", " ")) for j in JOINT_NAMES],
    "joints/tau": [Series(f"tau_{j}_nm", j.replace("_", " ")) for j in JOINT_NAMES],
    "vmc/force": [Series("vmc_fx_n", "Fx"), Series("vmc_fz_n", "Fz")],  # eq. 23
    "vmc/torque": [Series(f"vmc_t{a}_nm", f"T{a}") for a in "xyz"],  # eq. 23
}
PLOT_COLUMNS = [s.column for series in PLOT_GROUPS.values() for s in series]

LEG_RGB = {"LF": (230, 80, 60), "RF": (60, 160, 230), "LH": (240, 180, 40), "RH": (120, 200, 90)}
_XYZ_RGB = [(230, 70, 70), (70, 190, 70), (70, 110, 230)]
_JOINT_RGB = [c for leg in LEG_NAMES for c in (LEG_RGB[leg], tuple(int(0.5 * v + 127) for v in LEG_RGB[leg]))]
_SERIES_RGB = {
    "roll": [_XYZ_RGB[0]], "pitch": [_XYZ_RGB[1]], "yaw": [_XYZ_RGB[2]],
    "velocity": [(60, 160, 230), (150, 150, 150)], "trunk_height": [(200, 200, 200)],
    "joints/q": _JOINT_RGB, "joints/tau": _JOINT_RGB,  # per leg: hip in the leg's colour, knee paler
    "vmc/force": [(250, 250, 250), (160, 160, 160)], "vmc/torque": _XYZ_RGB,
}  # fmt: skip


def plot_path(group: str, prefix: str = "") -> str:
    """Entity path of a plot group (a key of PLOT_GROUPS)."""
    return f"{prefix}{PLOTS}/{group}"


def plot_series(column: str) -> tuple[str, int, float]:
    """(entity path, series index, scale) of a plotted timeseries column in the recording."""
    for group, series in PLOT_GROUPS.items():
        for i, s in enumerate(series):
            if s.column == column:
                return plot_path(group), i, s.scale
    raise KeyError(column)


# --- the parts ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Static:
    """Static archetypes of one entity: `rec.log(entity, *archetypes, static=True)`."""

    entity: str
    archetypes: tuple[Any, ...]


@dataclass(frozen=True)
class Temporal:
    """Columns of one entity on the sim_time index: `rr.send_columns(entity, [time], columns)`."""

    entity: str
    time: rr.TimeColumn
    columns: Sequence[Any]


def send(rec: rr.RecordingStream, part: Static | Temporal) -> None:
    if isinstance(part, Temporal):
        rr.send_columns(part.entity, indexes=[part.time], columns=part.columns, recording=rec)
    else:
        rec.log(part.entity, *part.archetypes, static=True)


def time_column(t_s: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=np.float64))


class Frame:
    """The timeseries as numpy: `ts["a"]` is one column, `ts["a", "b", ...]` the (n, k) stack."""

    def __init__(self, df: pd.DataFrame) -> None:
        # One conversion of the whole frame: pandas column access costs ~0.3 ms a call here.
        self._data = df.to_numpy(dtype=np.float64)
        self._index = {c: i for i, c in enumerate(df.columns)}
        self.n = len(df)

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key: str | tuple[str, ...] | list[str]) -> np.ndarray:
        if isinstance(key, str):
            return self._data[:, self._index[key]]
        return self._data[:, [self._index[k] for k in key]]


# --- plots --------------------------------------------------------------------------------------


def plot_parts(ts: Frame, time: rr.TimeColumn, prefix: str = "", styles: bool = True) -> Iterator[Static | Temporal]:
    """One multi-series Scalars entity per plot group (styles: named, coloured series), and the gait lanes."""
    for group, series in PLOT_GROUPS.items():
        entity = plot_path(group, prefix)
        if styles:
            yield Static(entity, (_plot_style(group),))
        values = ts[[s.column for s in series]] * np.array([s.scale for s in series])
        yield Temporal(entity, time, rr.Scalars.columns(scalars=values))
    yield from gait_parts(ts, prefix)


def gait_parts(ts: Frame, prefix: str = "") -> Iterator[Static | Temporal]:
    """The gait diagram: per leg, a point at its lane at every step in contact (a bar per stance)."""
    t = ts["t_s"]
    for leg, lane in GAIT_LANES.items():
        entity = f"{prefix}{GAIT}/{leg}"
        yield Static(entity, (_gait_style(leg),))
        on = ts[f"contact_{leg}"] > 0.5
        if on.any():
            yield Temporal(entity, time_column(t[on]), rr.Scalars.columns(scalars=np.full(int(on.sum()), lane)))


@functools.cache
def _plot_style(group: str) -> rr.SeriesLines:
    series = PLOT_GROUPS[group]
    return rr.SeriesLines(names=[s.name for s in series], colors=_SERIES_RGB[group], widths=[1.5] * len(series))


@functools.cache
def _gait_style(leg: str) -> rr.SeriesPoints:
    return rr.SeriesPoints(names=[leg], colors=[LEG_RGB[leg]], markers=["square"], marker_sizes=[3.0])
