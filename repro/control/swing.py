"""Swing foot trajectory, eqs. 3-5 of the paper (foot frame O_F: x forward, z up from the ground).

Pure functions of time; `t` runs from 0 (lift-off) to T_y (touchdown). mu = 0 gives the composite
cycloid of ref. [12] (no stop time).
"""

from __future__ import annotations

import math


def stop_time(mu: float, swing_period: float) -> float:
    """Eq. 3: T_p = mu T_y."""
    return mu * swing_period


def swing_x(t: float, step_length: float, swing_period: float, mu: float) -> tuple[float, float, float]:
    """Eq. 4: x, dx/dt, d2x/dt2. The foot rests at -S_o/2 for T_p, sweeps, rests at +S_o/2 for T_p."""
    tp = stop_time(mu, swing_period)
    span = swing_period - 2.0 * tp
    if t < tp:
        return -0.5 * step_length, 0.0, 0.0
    if t >= swing_period - tp:
        return 0.5 * step_length, 0.0, 0.0
    s = (t - tp) / span
    w = 2.0 * math.pi
    x = step_length * (s - math.sin(w * s) / w) - 0.5 * step_length
    dx = step_length * (1.0 - math.cos(w * s)) / span
    ddx = step_length * w * math.sin(w * s) / span**2
    return x, dx, ddx


def swing_z(t: float, step_height: float, swing_period: float) -> tuple[float, float, float]:
    """Eq. 5: z, dz/dt, d2z/dt2 (height above the ground; apex H_o at T_y/2)."""
    s = t / swing_period
    w = 4.0 * math.pi
    if t < 0.5 * swing_period:
        z = 2.0 * step_height * (s - math.sin(w * s) / w)
        dz = 2.0 * step_height * (1.0 - math.cos(w * s)) / swing_period
        ddz = 2.0 * step_height * w * math.sin(w * s) / swing_period**2
    else:
        z = 2.0 * step_height * (1.0 - s + math.sin(w * s) / w)
        dz = 2.0 * step_height * (-1.0 + math.cos(w * s)) / swing_period
        ddz = -2.0 * step_height * w * math.sin(w * s) / swing_period**2
    return z, dz, ddz


def sample_trajectory(
    step_length: float, step_height: float, swing_period: float, mu: float, n: int = 501
) -> dict[str, list[float]]:
    """Eqs. 4-5 sampled on [0, T_y): for Fig. 4 and tests."""
    out: dict[str, list[float]] = {k: [] for k in ("t", "x", "dx", "ddx", "z", "dz", "ddz")}
    for i in range(n):
        t = swing_period * i / n
        x, dx, ddx = swing_x(t, step_length, swing_period, mu)
        z, dz, ddz = swing_z(t, step_height, swing_period)
        for key, val in zip(out, (t, x, dx, ddx, z, dz, ddz)):
            out[key].append(val)
    return out
