"""Contact events at the physics rate: pure functions of arrays (no config, no DataFrames).

A touchdown of a leg is the first physics step of contact after the foot has been in the air since
its scheduled lift-off: one touchdown at most per gait cycle and leg, wherever it falls (in the
swing, or late, in the scheduled stance). A foot that never leaves the ground in a cycle has none.
"""

from __future__ import annotations

import numpy as np

# Impact window after a touchdown: 1.5 x MuJoCo's default contact time constant (solref 0.02 s), the
# time over which a soft contact's force responds to an impact. Fixed before the runs it is used on.
IMPACT_WINDOW_S = 0.03


def touchdown_indices(count: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Per interval [starts[i], ends[i]) of row indices (one gait cycle from a lift-off): the first row
    of contact after the first row in the air, or -1. Rows are indices from 0 (as searchsorted gives them);
    an end past the data is the data's end. (Vectorised: tests/test_metrics.py holds the loop over intervals
    this replaces, and compares the two.)"""
    in_air = np.asarray(count) == 0
    n = len(in_air)
    starts, ends = np.asarray(starts, dtype=np.int64), np.asarray(ends, dtype=np.int64)
    if (starts < 0).any() or (ends < 0).any():
        raise ValueError("touchdown_indices: interval bounds are row indices from 0")
    ends = np.minimum(ends, n)
    # the first row at or after each row that is in the air / in contact (n: none), n + 1 entries
    rows = np.arange(n + 1)
    next_air = np.minimum.accumulate(np.where(np.append(in_air, True), rows, n)[::-1])[::-1]
    next_touch = np.minimum.accumulate(np.where(np.append(~in_air, True), rows, n)[::-1])[::-1]
    air = next_air[np.minimum(starts, n)]  # <= n: next_touch has its entry
    touch = next_touch[air]
    found = (starts < ends) & (air < ends) & (touch < ends)
    return np.where(found, touch, -1)


def first_contacts(count: np.ndarray) -> np.ndarray:
    """Rows where contact begins (air -> contact), without a gait: for a body dropped or bouncing."""
    c = count > 0
    return np.flatnonzero(c[1:] & ~c[:-1]) + 1


def window_peaks(force: np.ndarray, rows: np.ndarray, n_window: int) -> tuple[np.ndarray, np.ndarray]:
    """Peak force and peak rise per step over rows[i] .. rows[i] + n_window - 1, per touchdown row.

    The rise includes the step into contact (the force one row before a touchdown is 0). Windows that
    end inside the data are gathered at once (a maximum is exact: the same values as window by window, but
    for the sign of a zero rise when a rise of -0.0 ties one of +0.0, which needs a -0.0 force: contacts.parquet
    holds none); one cut short by the data's end, or starting before row 0, is taken on its own."""
    force, rows = np.asarray(force), np.asarray(rows, dtype=np.int64)
    peaks, rises = np.empty(len(rows)), np.empty(len(rows))
    whole = (rows >= 0) & (rows + n_window <= len(force)) & (n_window >= 1)
    if whole.any():
        j = rows[whole]
        window = force[j[:, None] + np.arange(n_window)]  # rows j .. j + n_window - 1
        before = force[np.maximum(j - 1, 0)]
        steps = np.diff(window, axis=1)
        peaks[whole] = window.max(axis=1)
        into = np.where(j > 0, window[:, 0] - before, -np.inf)  # the step into contact, where there is a row before
        rise = np.maximum(into, steps.max(axis=1)) if n_window > 1 else into
        rises[whole] = np.where((j == 0) & (n_window == 1), np.nan, rise)
    for i in np.flatnonzero(~whole):
        j = int(rows[i])
        f = force[max(j - 1, 0) : j + n_window]
        peaks[i] = f[1:].max() if j > 0 else f.max()
        rises[i] = np.diff(f).max() if len(f) > 1 else np.nan
    return peaks, rises


def impulse(force: np.ndarray, dt: float, start: int, n_window: int, baseline: float = 0.0) -> float:
    """Integral of (force - baseline) over rows start .. start + n_window - 1 (rectangle rule, as MuJoCo
    integrates: the force at a row acts over that step)."""
    return float(np.sum(force[start : start + n_window] - baseline) * dt)
