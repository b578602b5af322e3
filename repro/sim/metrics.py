"""summary.json metrics, computed from timeseries.parquet alone (so the report can recompute them).

Steady window: from `stats_start` (default one gait cycle, 1 s) to the end of the episode or the fall.
- mean_forward_speed_mps: trunk x displacement over the window / window length.
- distance_m: trunk x displacement over the whole episode.
- roll/pitch_rms_deg, *_max_abs_deg: over the window.
- yaw_drift_deg: yaw at the window's end minus yaw at its start (unwrapped).
- stance_slip_mps: mean horizontal speed of foot sites over consecutive control steps in which the
  foot touches the ground (a rolling foot reads ~0.02 m/s on flat ground).
- peak_touchdown_force_n: for each touchdown (contact 0 -> 1) the peak ground-force norm over the
  next 50 ms, averaged over touchdowns (sampled at the control rate).
- swing_tracking_rms_m: RMS distance between planned and measured swing foot (hip frame).
- max_abs_torque_nm: over the window, after the actuator limit.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from repro.control.gait import LEG_NAMES
from repro.sim.timeseries import joint_cols, leg_cols

TOUCHDOWN_WINDOW_S = 0.05

SUMMARY_KEYS = (
    "run_id", "experiment", "controller", "gait", "terrain", "seed", "duration_s", "sim_time_s", "fell",
    "fall_time_s", "mean_forward_speed_mps", "distance_m", "roll_rms_deg", "pitch_rms_deg",
    "roll_max_abs_deg", "pitch_max_abs_deg", "yaw_drift_deg", "stance_slip_mps", "peak_touchdown_force_n",
    "swing_tracking_rms_m", "max_abs_torque_nm", "wall_time_s", "real_time_factor",
)  # fmt: skip


def _nan_to_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def episode_metrics(ts: pd.DataFrame, stats_start: float) -> dict[str, float | None]:
    """The metric part of summary.json. Values that cannot be measured (empty window) are None."""
    if len(ts) < 2:
        return {k: None for k in _METRIC_KEYS}
    dt = float(ts.t_s.iloc[1] - ts.t_s.iloc[0])
    w = ts[ts.t_s >= stats_start]
    out: dict[str, float | None] = {"distance_m": float(ts.trunk_x_m.iloc[-1] - ts.trunk_x_m.iloc[0])}
    if len(w) < 2:
        out.update({k: None for k in _METRIC_KEYS if k != "distance_m"})
        return out
    span = float(w.t_s.iloc[-1] - w.t_s.iloc[0])
    roll, pitch = np.degrees(w.roll_rad.to_numpy()), np.degrees(w.pitch_rad.to_numpy())
    yaw = np.unwrap(w.yaw_rad.to_numpy())
    out.update(
        mean_forward_speed_mps=float(w.trunk_x_m.iloc[-1] - w.trunk_x_m.iloc[0]) / span,
        roll_rms_deg=float(np.sqrt(np.mean(roll**2))),
        pitch_rms_deg=float(np.sqrt(np.mean(pitch**2))),
        roll_max_abs_deg=float(np.max(np.abs(roll))),
        pitch_max_abs_deg=float(np.max(np.abs(pitch))),
        yaw_drift_deg=float(np.degrees(yaw[-1] - yaw[0])),
        stance_slip_mps=_stance_slip(w, dt),
        peak_touchdown_force_n=_touchdown_peak(w, dt),
        swing_tracking_rms_m=_swing_tracking(w),
        max_abs_torque_nm=float(np.max(np.abs(w[joint_cols("tau")].to_numpy()))),
    )
    return {k: _nan_to_none(v) for k, v in out.items()}


def _stance_slip(w: pd.DataFrame, dt: float) -> float:
    speeds = []
    for leg in LEG_NAMES:
        c = w[f"contact_{leg}"].to_numpy().astype(bool)
        xy = w[[f"footw_{leg}_x_m", f"footw_{leg}_y_m"]].to_numpy()
        both = c[1:] & c[:-1]
        v = np.linalg.norm(np.diff(xy, axis=0), axis=1) / dt
        speeds.append(v[both])
    allv = np.concatenate(speeds)
    return float(np.mean(allv)) if allv.size else float("nan")


def _touchdown_peak(w: pd.DataFrame, dt: float) -> float:
    n_after = max(1, int(round(TOUCHDOWN_WINDOW_S / dt)))
    peaks = []
    for leg in LEG_NAMES:
        c = w[f"contact_{leg}"].to_numpy().astype(bool)
        f = np.linalg.norm(w[[f"force_{leg}_{a}_n" for a in "xyz"]].to_numpy(), axis=1)
        for i in np.flatnonzero(c[1:] & ~c[:-1]) + 1:
            peaks.append(f[i : i + n_after].max())
    return float(np.mean(peaks)) if peaks else float("nan")


def _swing_tracking(w: pd.DataFrame) -> float:
    sw = w[leg_cols("swing")].to_numpy().astype(bool)
    plan_x, plan_z = w[leg_cols("plan", "_x_m")].to_numpy(), w[leg_cols("plan", "_z_m")].to_numpy()
    foot_x, foot_z = w[leg_cols("foot", "_x_m")].to_numpy(), w[leg_cols("foot", "_z_m")].to_numpy()
    err2 = (plan_x - foot_x) ** 2 + (plan_z - foot_z) ** 2
    err2 = err2[sw & np.isfinite(err2)]
    return float(np.sqrt(np.mean(err2))) if err2.size else float("nan")


_METRIC_KEYS = (
    "distance_m", "mean_forward_speed_mps", "roll_rms_deg", "pitch_rms_deg", "roll_max_abs_deg",
    "pitch_max_abs_deg", "yaw_drift_deg", "stance_slip_mps", "peak_touchdown_force_n", "swing_tracking_rms_m",
    "max_abs_torque_nm",
)  # fmt: skip
