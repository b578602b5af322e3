"""The metrics of summary.json: one registry, each metric defined once with its unit and meaning.

Every metric is a function of a run's stored tables (timeseries.parquet at the control rate,
contacts.parquet at the physics rate), its config and its outcome, so a metric change recomputes
summaries from the store (repro.store.refresh) and never re-simulates.

Steady window: from `stats_start` (default one gait cycle, 1 s) to the end of the episode or the fall.
The gait schedule (lift-off times, swing and stance phases) is the open-loop one of the config
(repro.control.gait); with `gait.stance_on_contact` a leg may enter stance before its scheduled end
of swing, which the touchdown metrics see as a touchdown in the swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable

import numpy as np

from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES, GaitScheduler
from repro.control.swing import stop_time
from repro.metrics.events import IMPACT_WINDOW_S, touchdown_indices, window_peaks
from repro.sim.contacts import contact_cols
from repro.sim.timeseries import joint_cols, leg_cols

STEADY_LOAD_STANCE = (0.25, 0.75)  # part of the scheduled stance whose normal force is the steady load


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str
    digits: int  # for tables
    description: str
    compute: Callable[["RunData"], float | None]


METRICS: dict[str, Metric] = {}


def metric(name: str, unit: str, digits: int, description: str):
    def register(fn: Callable[["RunData"], float | None]) -> Callable[["RunData"], float | None]:
        if name in METRICS:
            raise ValueError(f"metric '{name}' registered twice")
        METRICS[name] = Metric(name, unit, digits, description, fn)
        return fn

    return register


@dataclass
class Touchdowns:
    """One entry per touchdown in the steady window (all legs)."""

    leg: np.ndarray
    row: np.ndarray  # row of contacts.parquet
    time_in_swing: np.ndarray  # since the scheduled lift-off [s]
    speed: np.ndarray  # |vertical foot velocity| at the first step of contact [m/s]
    peak: np.ndarray  # peak normal force in the impact window [N]
    rise: np.ndarray  # peak force rate in the impact window [N/s]
    steady_load: np.ndarray  # the leg's steady stance load [N]


class Columns:
    """A table's columns by name as numpy arrays, read once each: from a DataFrame (a stored run's
    tables) or a dict of column arrays (the episode's, repro.sim.timeseries), optionally the rows of a
    mask. The metrics compute on these arrays alone, so an episode's summary needs no DataFrame (the
    values are those of the DataFrame's columns: the same arrays, the same numpy operations)."""

    def __init__(self, source: Any, mask: np.ndarray | None = None) -> None:
        self._source, self._mask, self._cache = source, mask, {}

    def __getitem__(self, name: str) -> np.ndarray:
        col = self._cache.get(name)
        if col is None:
            col = self._source[name]
            col = col.to_numpy() if hasattr(col, "to_numpy") else np.asarray(col)
            if self._mask is not None:
                col = col[self._mask]
            self._cache[name] = col
        return col

    def stack(self, names: list[str]) -> np.ndarray:
        """Columns side by side, one row per table row."""
        return np.column_stack([self[n] for n in names])

    def rows(self, mask: np.ndarray) -> "Columns":
        return Columns(self, mask)

    def __len__(self) -> int:
        return len(self["t_s"])


def columns(table: Any) -> Columns | None:
    return None if table is None else table if isinstance(table, Columns) else Columns(table)


class RunData:
    """A stored run as the metrics see it; shared intermediate results are computed once.

    `ts`, `contacts`: DataFrames or dicts of column arrays (read through `Columns`)."""

    def __init__(self, ts: Any, contacts: Any, cfg: RunConfig, fall_time_s: float | None):
        self.ts, self.contacts, self.cfg = columns(ts), columns(contacts), cfg
        self.fall_time_s, self.fell = fall_time_s, fall_time_s is not None
        self.gait = GaitScheduler(cfg.gait)
        self.dt_ctrl = cfg.physics.substeps * cfg.physics.timestep

    @cached_property
    def window(self) -> Columns:
        return self.ts.rows(self.ts["t_s"] >= self.cfg.stats_start)

    @cached_property
    def span(self) -> float:
        t = self.window["t_s"]
        return float(t[-1] - t[0]) if len(t) >= 2 else float("nan")

    def degrees(self, col: str) -> np.ndarray:
        return np.degrees(self.window[col])

    def phase(self, t: np.ndarray, leg: int) -> np.ndarray:
        """Scheduled gait phase in [0, 1) at times t (0 = lift-off)."""
        return (t / self.gait.cycle - self.gait.offsets[leg]) % 1.0

    @cached_property
    def contact_window(self) -> Columns | None:
        c = self.contacts
        return None if c is None else c.rows(c["t_s"] >= self.cfg.stats_start)

    @cached_property
    def _contact_phase(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per leg, over contact_window: the scheduled phase and the fraction of stance (stance_rows reads
        them for every metric that needs them: computed once)."""
        c, frac = self.contact_window, self.gait.swing_fraction
        phases = [self.phase(c["t_s"], leg) for leg in range(4)]
        return [(p, (p - frac) / (1.0 - frac)) for p in phases]

    def stance_rows(self, leg: int, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
        """Mask over contact_window: scheduled stance between fractions lo..hi of it, foot in contact."""
        p, s = self._contact_phase[leg]
        frac = self.gait.swing_fraction
        return (p >= frac) & (s >= lo) & (s <= hi) & (self.contact_window[contact_cols("n")[leg]] > 0)

    @cached_property
    def touchdowns(self) -> Touchdowns | None:
        c = self.contacts
        if c is None or len(c) < 2:
            return None
        t = c["t_s"]
        dt = float(t[1] - t[0])
        n_window = max(1, int(round(IMPACT_WINDOW_S / dt)))
        cyc, start, end = self.gait.cycle, self.cfg.stats_start, t[-1] + dt
        parts: list[tuple] = []
        for leg in range(4):
            first = math.ceil((start / cyc) - self.gait.offsets[leg] - 1e-9)
            lift = (np.arange(first, math.floor(end / cyc) + 2) + self.gait.offsets[leg]) * cyc
            lift = lift[(lift >= start - 1e-9) & (lift < end)]
            rows_a = np.searchsorted(t, lift - 1e-9)
            rows_b = np.searchsorted(t, lift + cyc - 1e-9)
            td = touchdown_indices(c[contact_cols("n")[leg]], rows_a, rows_b)
            keep = (td >= 0) & (td + n_window <= len(c))  # a whole impact window inside the data
            td, lo_t = td[keep], lift[keep]
            fn = c[contact_cols("fn")[leg]]
            peaks, rises = window_peaks(fn, td, n_window)
            mask = self.stance_rows(leg, *STEADY_LOAD_STANCE)
            load = median(self.contact_window[contact_cols("fn")[leg]][mask]) if mask.any() else np.nan
            vz = np.abs(c[contact_cols("vz")[leg]][td])
            parts.append((np.full(len(td), leg), td, t[td] - lo_t, vz, peaks, rises / dt, np.full(len(td), load)))
        return Touchdowns(*(np.concatenate([p[i] for p in parts]) for i in range(7)))


def median(x: np.ndarray) -> float:
    """np.median of a non-empty 1-D float array, the way np.median computes it (the same partition, the
    middle value, or the two middle ones' mean, as np.mean sums and divides; the last value after the
    partition if it is NaN), without the import of numpy.ma that np.median's NaN check makes (~8 ms a process)."""
    n = x.size
    part = np.partition(x, [n // 2, -1] if n % 2 else [n // 2 - 1, n // 2, -1])
    if np.isnan(part[-1]):
        return float(part[-1])
    m = n // 2
    # np.mean's sum starts from 0.0 (so -0.0 comes out +0.0), then divides by the count
    return float(0.0 + part[m]) if n % 2 else float((0.0 + part[m - 1] + part[m]) / 2)


def _mean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def _td(field: str) -> Callable[[RunData], float]:
    def compute(r: RunData) -> float:
        td = r.touchdowns
        return float("nan") if td is None or not len(td.row) else _mean(getattr(td, field))

    return compute


# --- progress and survival ---------------------------------------------------------------------------
@metric("distance_m", "m", 2, "trunk x displacement over the whole episode (to the end or the fall)")
def _distance(r: RunData) -> float:
    x = r.ts["trunk_x_m"]
    return float(x[-1] - x[0])


@metric("survival_time_s", "s", 2, "time to the fall, or the simulated time of a run that did not fall")
def _survival(r: RunData) -> float:
    return r.fall_time_s if r.fell else float(r.ts["t_s"][-1] + r.dt_ctrl)


@metric("mean_forward_speed_mps", "m/s", 3,
        "survivors only: trunk x displacement over the steady window / its length; absent for a run that fell")  # fmt: skip
def _speed_survivors(r: RunData) -> float | None:
    return None if r.fell else _speed_until_end(r)


@metric("speed_until_end_mps", "m/s", 3,
        "every run: trunk x displacement over the steady window up to the end or the fall (collapse included)")  # fmt: skip
def _speed_until_end(r: RunData) -> float:
    x = r.window["trunk_x_m"]
    return float(x[-1] - x[0]) / r.span


# --- attitude --------------------------------------------------------------------------------------------
@metric("roll_rms_deg", "deg", 2, "RMS of roll about 0 over the steady window")
def _roll_rms(r: RunData) -> float:
    return float(np.sqrt(np.mean(r.degrees("roll_rad") ** 2)))


@metric("roll_std_deg", "deg", 2, "standard deviation of roll over the steady window (fluctuation, bias removed)")
def _roll_std(r: RunData) -> float:
    return float(np.std(r.degrees("roll_rad")))


@metric("pitch_rms_deg", "deg", 2, "RMS of pitch about 0 over the steady window (bias and fluctuation)")
def _pitch_rms(r: RunData) -> float:
    return float(np.sqrt(np.mean(r.degrees("pitch_rad") ** 2)))


@metric("pitch_mean_deg", "deg", 3, "mean pitch over the steady window (> 0 nose down)")
def _pitch_mean(r: RunData) -> float:
    return float(np.mean(r.degrees("pitch_rad")))


@metric("pitch_std_deg", "deg", 2, "standard deviation of pitch over the steady window (fluctuation)")
def _pitch_std(r: RunData) -> float:
    return float(np.std(r.degrees("pitch_rad")))


@metric("roll_max_abs_deg", "deg", 2, "largest |roll| over the steady window")
def _roll_max(r: RunData) -> float:
    return float(np.max(np.abs(r.degrees("roll_rad"))))


@metric("pitch_max_abs_deg", "deg", 2, "largest |pitch| over the steady window")
def _pitch_max(r: RunData) -> float:
    return float(np.max(np.abs(r.degrees("pitch_rad"))))


@metric("yaw_drift_deg", "deg", 2, "yaw at the window's end minus at its start (unwrapped)")
def _yaw_drift(r: RunData) -> float:
    yaw = np.unwrap(r.window["yaw_rad"])
    return float(np.degrees(yaw[-1] - yaw[0]))


# --- contacts (physics rate) ---------------------------------------------------------------------------
@metric("contact_slip_mps", "m/s", 4,
        "mean tangential speed of the stance feet's contact points (material point of the foot at the "
        "force-weighted contact point), over physics steps in scheduled stance with the foot in contact")  # fmt: skip
def _contact_slip(r: RunData) -> float:
    if r.contact_window is None:
        return float("nan")
    slips = [r.contact_window[contact_cols("slip")[leg]][r.stance_rows(leg)] for leg in range(4)]
    return _mean(np.concatenate(slips))


@metric("contacts_per_stance_foot", "-", 2, "mean number of MuJoCo contact points of a stance foot in contact")
def _contacts_per_foot(r: RunData) -> float:
    if r.contact_window is None:
        return float("nan")
    counts = [r.contact_window[contact_cols("n")[leg]][r.stance_rows(leg)] for leg in range(4)]
    return _mean(np.concatenate(counts))


@metric("touchdowns", "-", 0, "number of touchdowns in the steady window (all legs)")
def _n_touchdowns(r: RunData) -> float:
    return float("nan") if r.touchdowns is None else float(len(r.touchdowns.row))


@metric("touchdown_speed_mps", "m/s", 3, "|vertical speed| of the foot at the first physics step of contact, mean over touchdowns")
def _td_speed(r: RunData) -> float:
    return _td("speed")(r)


@metric("touchdown_peak_n", "N", 0, f"peak normal force over {IMPACT_WINDOW_S * 1e3:.0f} ms from a touchdown, mean over touchdowns")
def _td_peak(r: RunData) -> float:
    return _td("peak")(r)


@metric("stance_load_n", "N", 0,
        f"steady stance load: median normal force of a leg over {STEADY_LOAD_STANCE[0]:g}-{STEADY_LOAD_STANCE[1]:g} "
        "of its scheduled stance (foot in contact), mean over touchdowns")  # fmt: skip
def _stance_load(r: RunData) -> float:
    return _td("steady_load")(r)


@metric("touchdown_impact_n", "N", 0,
        "touchdown peak minus that leg's steady stance load, mean over touchdowns (< 0: the touchdown "
        "force never exceeds the stance load)")  # fmt: skip
def _td_impact(r: RunData) -> float:
    td = r.touchdowns
    return float("nan") if td is None or not len(td.row) else _mean(td.peak - td.steady_load)


@metric("touchdown_force_rate_n_per_s", "N/s", 0, f"largest normal-force rise per second over the impact window (from the step before contact), mean over touchdowns")
def _td_rate(r: RunData) -> float:
    return _td("rise")(r)


@metric("touchdown_in_stop_fraction", "-", 2,
        "fraction of touchdowns at or after the start of the swing's final stop segment (T_y - T_p, eq. 3), "
        "where the stop time can act")  # fmt: skip
def _td_in_stop(r: RunData) -> float:
    td = r.touchdowns
    if td is None or not len(td.row):
        return float("nan")
    t_stop = r.cfg.gait.swing_period - stop_time(r.cfg.swing.mu, r.cfg.gait.swing_period)
    return float(np.mean(td.time_in_swing >= t_stop - 1e-9))


# --- control-rate feet and effort ----------------------------------------------------------------------
@metric("foot_centre_speed_in_stance_mps", "m/s", 4,
        "mean horizontal speed of the foot centres (sites) over consecutive control steps in contact: "
        "includes rolling (not slip; see contact_slip_mps)")  # fmt: skip
def _foot_centre_speed(r: RunData) -> float:
    w, speeds = r.window, []
    for leg in LEG_NAMES:
        c = w[f"contact_{leg}"].astype(bool)
        xy = w.stack([f"footw_{leg}_x_m", f"footw_{leg}_y_m"])
        v = np.linalg.norm(np.diff(xy, axis=0), axis=1) / r.dt_ctrl
        speeds.append(v[c[1:] & c[:-1]])
    return _mean(np.concatenate(speeds))


@metric("swing_tracking_rms_m", "m", 4, "RMS distance between planned and measured swing foot (hip frame)")
def _swing_tracking(r: RunData) -> float:
    w = r.window
    sw = w.stack(leg_cols("swing")).astype(bool)
    plan_x, plan_z = w.stack(leg_cols("plan", "_x_m")), w.stack(leg_cols("plan", "_z_m"))
    foot_x, foot_z = w.stack(leg_cols("foot", "_x_m")), w.stack(leg_cols("foot", "_z_m"))
    err2 = (plan_x - foot_x) ** 2 + (plan_z - foot_z) ** 2
    err2 = err2[sw & np.isfinite(err2)]
    return float(np.sqrt(np.mean(err2))) if err2.size else float("nan")


@metric("max_abs_torque_nm", "N m", 0, "largest |joint torque| over the steady window, after the actuator limit")
def _max_torque(r: RunData) -> float:
    return float(np.max(np.abs(r.window.stack(joint_cols("tau")))))


def _clean(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def episode_metrics(ts: Any, contacts: Any, cfg: RunConfig,
                    fall_time_s: float | None) -> dict[str, float | None]:  # fmt: skip
    """Every registered metric; a value that cannot be measured (empty window, no touchdown) is None.

    `ts`, `contacts`: the run's tables, as DataFrames or dicts of column arrays (the same values)."""
    ts = columns(ts)
    if len(ts) < 2:
        return {name: None for name in METRICS}
    r = RunData(ts, contacts, cfg, fall_time_s)
    if len(r.window) < 2:
        keep = ("distance_m", "survival_time_s")
        return {name: (_clean(m.compute(r)) if name in keep else None) for name, m in METRICS.items()}
    return {name: _clean(m.compute(r)) for name, m in METRICS.items()}
