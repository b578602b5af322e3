"""contacts.parquet: the feet's contact state at every physics step (not only every control step).

Touchdown impacts last a few physics steps, so the touchdown metrics (repro.metrics) need the
physics rate. One row per physics step, time `t_s` = j * timestep, the state at the start of step j
(MuJoCo computes sensors in mj_forward, before it integrates). Per leg (LF, RF, LH, RH):

- `n_<leg>`: number of contact points between the foot and the ground (0 = in the air);
- `fn_<leg>_n`: normal ground force on the foot [N] (the net force along the surface normal);
- `ft_<leg>_n`: magnitude of its tangential (friction) part [N];
- `vz_<leg>_mps`: vertical velocity of the foot site (the foot's centre) [m/s], world z;
- `slip_<leg>_mps`: tangential speed of the foot's material point at the force-weighted contact point
  [m/s] (NaN in the air). For a foot rolling without slipping it is 0 while the centre moves.

The surface normal is the terrain's at the contact point (z on flat ground).

How it is captured cheaply: a control period is `substeps` physics steps. The control log already
holds the sensors of each period's last step (it reads them at the next control step), so the loop
copies sensordata only after the other substeps (`ContactLog.inner`, ~3 % of the loop's time).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from repro.control.gait import LEG_NAMES

PER_LEG = (("n", ""), ("fn", "_n"), ("ft", "_n"), ("vz", "_mps"), ("slip", "_mps"))
COLUMNS = ["t_s"] + [f"{name}_{leg}{suffix}" for name, suffix in PER_LEG for leg in LEG_NAMES]
SLOPE_STEP_M = 1e-3  # finite-difference step of the terrain normal


def contact_cols(name: str) -> list[str]:
    suffix = dict(PER_LEG)[name]
    return [f"{name}_{leg}{suffix}" for leg in LEG_NAMES]


class ContactLog:
    """Sensordata after each inner physics step of every control period (all but the last)."""

    def __init__(self, n_periods: int, substeps: int, nsensor: int) -> None:
        self.inner = substeps - 1
        self.buffer = np.full((n_periods, self.inner, nsensor), np.nan)
        self.periods = 0  # control periods whose physics steps all ran; set after the episode loop
        self.tail: np.ndarray | None = None  # sensordata after the loop (the last period's last step)


def physics_rate_sensordata(control_sensordata: np.ndarray, clog: ContactLog) -> np.ndarray:
    """(periods * substeps, nsensor): sensordata of every physics step, in time order.

    Control row k+1 holds the sensors of period k's last physics step; the last period's come from
    `tail`."""
    p = clog.periods
    last = np.vstack([control_sensordata[1:], clog.tail[None, :]])[:p]
    steps = np.concatenate([clog.buffer[:p], last[:, None, :]], axis=1)
    return steps.reshape(-1, steps.shape[-1])


def surface_normals(terrain, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(..., 3) unit normals of the ground surface under (x, y) (central differences)."""
    from repro.sim.native_loop import heights_at  # C where built: the same arithmetic as terrain.heights_at

    e = SLOPE_STEP_M
    gx = (heights_at(terrain, x + e, y) - heights_at(terrain, x - e, y)) / (2 * e)
    gy = (heights_at(terrain, x, y + e) - heights_at(terrain, x, y - e)) / (2 * e)
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    return n / _norm3(n)[:, None] if n.ndim == 2 else n / np.linalg.norm(n, axis=-1, keepdims=True)


# Sums of three products, written out as numpy summed them when the golden values were made
# (tests/test_speed_identity.py), on x86 (numpy's SSE baseline, no fused multiply-add): einsum("ni,ni->n") as
# 0 + ((0 + 2) + 1) (two lanes started at zero, summed, added into a zeroed output: the leading 0 + turns a
# -0.0 sum into +0.0, as for a foot in contact with no force), np.linalg.norm along the last axis as
# (0 + 1) + 2. Written out, they no longer depend on numpy's SIMD width, and the C table
# (_native.contact_table: dot3, norm3) does the same operations (tests/test_native_kernels.py compares all
# three with einsum, norm and cross on zeros of both signs, infinities, NaN and subnormals).
def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 0.0 + ((a[:, 0] * b[:, 0] + a[:, 2] * b[:, 2]) + a[:, 1] * b[:, 1])


def _norm3(a: np.ndarray) -> np.ndarray:
    return np.sqrt((a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1]) + a[:, 2] * a[:, 2])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross of (n, 3) rows, its operations (without its broadcasting machinery: a third of the table's time)."""
    out = np.empty(a.shape)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def contact_table(sensordata: np.ndarray, ids, terrain, timestep: float) -> pd.DataFrame:
    """The table of `contact_arrays` as a DataFrame."""
    from repro.sim.timeseries import frame

    return frame(contact_arrays(sensordata, ids, terrain, timestep))


def contact_arrays(sensordata: np.ndarray, ids, terrain, timestep: float) -> dict[str, np.ndarray]:
    """The columns above from physics-rate sensordata rows (n, nsensordata): one contiguous array each.
    The reference of the C table (episode_contact_arrays), tests/test_native_kernels.py."""
    n = len(sensordata)
    count = sensordata[:, ids.contact_sensors]
    touching = count > 0
    # the forces, normals and slip of the (row, leg) pairs in contact only (the others are 0, 0 and NaN),
    # gathered from sensordata directly: the pairs in the row-major order of a (rows, legs) mask
    rows, legs = np.nonzero(touching)
    xyz = np.arange(3)

    def at(adr: np.ndarray, first: int = 0) -> np.ndarray:  # (pairs, 3): 3 values from adr + first of each leg
        return sensordata[rows[:, None], (np.asarray(adr)[legs] + first)[:, None] + xyz]

    force, point = -at(ids.contact_sensors, 1), at(ids.contact_sensors, 4)
    normal = surface_normals(terrain, point[:, 0], point[:, 1])
    fn_t = _dot3(force, normal)
    ft_t = _norm3(force - fn_t[:, None] * normal)
    # velocity of the foot's material point at the contact point: v_site + omega x (p_c - p_site)
    v_point = at(ids.foot_linvel_sensors) + _cross(at(ids.foot_angvel_sensors), point - at(ids.foot_pos_sensors))
    v_normal = _dot3(v_point, normal)
    fn, ft, slip = np.zeros(count.shape), np.zeros(count.shape), np.full(count.shape, np.nan)
    fn[touching], ft[touching] = fn_t, ft_t
    slip[touching] = _norm3(v_point - v_normal[:, None] * normal)
    vz = sensordata[:, np.asarray(ids.foot_linvel_sensors) + 2]
    data = np.empty((len(COLUMNS), n))  # (columns, rows): each block written once into its rows
    data[0] = np.arange(n) * timestep
    for k, block in enumerate((count, fn, ft, vz, slip)):
        data[1 + 4 * k : 5 + 4 * k] = block.T
    return named_columns(data)


def named_columns(data: np.ndarray) -> dict[str, np.ndarray]:
    """(columns, rows) in COLUMNS order -> the table's arrays by name (the contact counts as int8)."""
    arrays = dict(zip(COLUMNS, data))
    for col in contact_cols("n"):
        arrays[col] = arrays[col].astype(np.int8)
    return arrays


def episode_contact_arrays(control_sensordata: np.ndarray, clog: ContactLog, ids, terrain, timestep: float,
                           native: bool = False) -> dict[str, np.ndarray]:  # fmt: skip
    """contact_arrays(physics_rate_sensordata(...)). `native` (the episode ran the C loop): in C where the
    ground is a heightfield whose heights C computes (repro.sim.native_loop.contact_table: the same
    operations, read straight from the episode's buffers), else in numpy, the reference (so the Python
    loop's episodes, which tests/test_native.py compares with the C loop's, make their table in numpy)."""
    from repro.sim.native_loop import contact_table

    data = contact_table(control_sensordata, clog, ids, terrain, timestep, SLOPE_STEP_M) if native else None
    if data is None:
        return contact_arrays(physics_rate_sensordata(control_sensordata, clog), ids, terrain, timestep)
    return named_columns(data)
