"""Column layout of timeseries.parquet: one row per control step, units in the names.

Angles in rad, lengths in m, velocities in m/s or rad/s, forces in N, torques in N m. Foot positions
`foot_*`/`plan_*` are (x, z) in the hip frame (trunk axes, origin at the hip joint); `footw_*` are
world positions of the foot sites. `force_*` is the total ground force on a foot, world axes.
`phase_*` runs over [0, 1) per gait cycle (0 = lift-off); `swing_*`, `contact_*` are 0/1.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from repro.control.gait import LEG_NAMES
from repro.model.robot import JOINT_NAMES

TRUNK = [
    "t_s",
    "trunk_x_m", "trunk_y_m", "trunk_z_m",
    "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz",
    "roll_rad", "pitch_rad", "yaw_rad",
    "vel_world_x_mps", "vel_world_y_mps", "vel_world_z_mps",
    "vel_heading_x_mps", "vel_heading_y_mps", "vel_heading_z_mps",
    "angvel_body_x_radps", "angvel_body_y_radps", "angvel_body_z_radps",
    "target_speed_mps", "trunk_height_m",
    "vmc_fx_n", "vmc_fz_n", "vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm",
]  # fmt: skip
JOINTS = [f"{kind}_{j}_{unit}" for j in JOINT_NAMES for kind, unit in (("q", "rad"), ("dq", "radps"), ("tau", "nm"))]
LEGS = [
    f"{name}_{leg}{suffix}"
    for leg in LEG_NAMES
    for name, suffix in (
        ("phase", ""), ("swing", ""), ("contact", ""),
        ("force", "_x_n"), ("force", "_y_n"), ("force", "_z_n"),
        ("plan", "_x_m"), ("plan", "_z_m"), ("foot", "_x_m"), ("foot", "_z_m"),
        ("footw", "_x_m"), ("footw", "_y_m"), ("footw", "_z_m"),
    )
]  # fmt: skip
COLUMNS = TRUNK + JOINTS + LEGS
INDEX = {name: i for i, name in enumerate(COLUMNS)}


def joint_cols(kind: str) -> list[str]:
    unit = {"q": "rad", "dq": "radps", "tau": "nm"}[kind]
    return [f"{kind}_{j}_{unit}" for j in JOINT_NAMES]


def leg_cols(name: str, suffix: str = "") -> list[str]:
    return [f"{name}_{leg}{suffix}" for leg in LEG_NAMES]


class TimeseriesBuffer:
    """A preallocated float array filled row by row in the loop, turned into a DataFrame at the end."""

    def __init__(self, n_rows: int):
        self.data = np.full((n_rows, len(COLUMNS)), np.nan)
        self.n = 0
        # Column blocks as slices, so the loop writes whole blocks at once.
        self.s_trunk = slice(0, len(TRUNK))
        j0 = len(TRUNK)
        self.s_joints = slice(j0, j0 + len(JOINTS))
        self.s_legs = slice(j0 + len(JOINTS), len(COLUMNS))

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.data[: self.n], columns=COLUMNS)
        for col in leg_cols("swing") + leg_cols("contact"):
            df[col] = df[col].astype(np.int8)
        return df
