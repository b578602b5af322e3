"""Gait scheduler: which legs swing, and how far into their phase they are (Sec. 4.1).

Legs are ordered {0, 1, 2, 3} = {LF, RF, LH, RH}. Trot pairs diagonals (0, 3), (1, 2); pace pairs
ipsilateral legs (0, 2), (1, 3). (Sec. 4.1 calls leg 2 "right hind"; with that the trot pairs would
not be diagonal, so we read it as a slip: 2 = LH, 3 = RH.)
The schedule is open loop in time, as in the paper (contact feedback is its future work).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repro.config.schema import GaitConfig

LEG_NAMES = ("LF", "RF", "LH", "RH")
EPS = np.array([1.0, 1.0, -1.0, -1.0])  # eq. 10: +1 front, -1 hind
SIDE = np.array([1.0, -1.0, 1.0, -1.0])  # +y left, -y right
PAIRS = {"trot": ((0, 3), (1, 2)), "pace": ((0, 2), (1, 3))}


@dataclass(frozen=True)
class GaitState:
    swing: np.ndarray  # bool (4,): leg is in swing
    swing_time: np.ndarray  # (4,) seconds since lift-off (valid in swing)
    stance_time: np.ndarray  # (4,) seconds since touchdown (valid in stance)
    phase: np.ndarray  # (4,) in [0, 1): 0 = lift-off, 1 - duty = touchdown


class GaitScheduler:
    def __init__(self, cfg: GaitConfig):
        self.cycle = cfg.cycle_period
        self.swing_period = cfg.swing_period
        self.swing_fraction = cfg.swing_period / cfg.cycle_period
        offsets = np.zeros(4)
        for leg in PAIRS[cfg.name][1]:
            offsets[leg] = 0.5  # the second pair lifts off half a cycle later
        self.offsets = offsets

    def __call__(self, t: float) -> GaitState:
        phase = np.mod(t / self.cycle - self.offsets, 1.0)
        swing = phase < self.swing_fraction
        return GaitState(
            swing=swing,
            swing_time=phase * self.cycle,
            stance_time=(phase - self.swing_fraction) * self.cycle,
            phase=phase,
        )
