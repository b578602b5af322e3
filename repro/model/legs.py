"""The robot's leg layout, one definition for the model, the controllers, the recording and the report.

Legs are ordered {0, 1, 2, 3} = {LF, RF, LH, RH} (Sec. 4.1; see repro.control.gait for the reading of
its leg numbering). Their kinematics (eqs. 6-10) are in repro.model.kinematics.
"""

from __future__ import annotations

from repro.native_table import EPS  # eq. 10: +1 front, -1 hind (one definition, generated into the C step too)

__all__ = ["EPS", "JOINT_NAMES", "LEG_NAMES", "ROBOT_PREFIX", "SIDE"]
ROBOT_PREFIX = "quadruped/"  # the robot's names in the compiled scene (repro.model.scene attaches it under it)
LEG_NAMES = ("LF", "RF", "LH", "RH")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEG_NAMES for j in ("hip", "knee"))  # the actuators' order too
SIDE = (1.0, -1.0, 1.0, -1.0)  # +y left, -y right
