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
    of contact after the first row in the air, or -1."""
    in_air = count == 0
    out = np.full(len(starts), -1)
    for i, (a, b) in enumerate(zip(starts, ends)):
        air = np.flatnonzero(in_air[a:b])
        if air.size:
            touch = np.flatnonzero(~in_air[a + air[0] : b])
            if touch.size:
                out[i] = a + air[0] + touch[0]
    return out


def first_contacts(count: np.ndarray) -> np.ndarray:
    """Rows where contact begins (air -> contact), without a gait: for a body dropped or bouncing."""
    c = count > 0
    return np.flatnonzero(c[1:] & ~c[:-1]) + 1


def window_peaks(force: np.ndarray, rows: np.ndarray, n_window: int) -> tuple[np.ndarray, np.ndarray]:
    """Peak force and peak rise per step over rows[i] .. rows[i] + n_window - 1, per touchdown row.

    The rise includes the step into contact (the force one row before a touchdown is 0)."""
    peaks, rises = np.empty(len(rows)), np.empty(len(rows))
    for i, j in enumerate(rows):
        f = force[max(j - 1, 0) : j + n_window]
        peaks[i] = f[1:].max() if j > 0 else f.max()
        rises[i] = np.diff(f).max() if len(f) > 1 else np.nan
    return peaks, rises


def impulse(force: np.ndarray, dt: float, start: int, n_window: int, baseline: float = 0.0) -> float:
    """Integral of (force - baseline) over rows start .. start + n_window - 1 (rectangle rule, as MuJoCo
    integrates: the force at a row acts over that step)."""
    return float(np.sum(force[start : start + n_window] - baseline) * dt)
