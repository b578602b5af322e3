"""repro: reproduction of Sun, 'A Combined Cycloid Foot Trajectory and Virtual Model Control for Quadruped Robots'."""

__version__ = "0.1.0"

import os as _os

# Offscreen rendering without a display (EGL works on CPU-only machines); set before dm_control loads.
_os.environ.setdefault("MUJOCO_GL", "egl")
