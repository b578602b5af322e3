"""Gait scheduler: which legs swing, and how far into their phase they are (Sec. 4.1).

Legs are ordered {0, 1, 2, 3} = {LF, RF, LH, RH}. Trot pairs diagonals (0, 3), (1, 2); pace pairs
ipsilateral legs (0, 2), (1, 3). (Sec. 4.1 calls leg 2 "right hind"; with that the trot pairs would
not be diagonal, so we read it as a slip: 2 = LH, 3 = RH.)
The schedule is open loop in time, as in the paper (contact feedback is its future work);
`StanceOnContact` is the optional exception (gait.stance_on_contact): a late touchdown ends a swing.
"""

from __future__ import annotations

from typing import NamedTuple

from repro.config.schema import GaitConfig
from repro.control import native_table

LEG_NAMES = ("LF", "RF", "LH", "RH")
EPS = native_table.EPS  # eq. 10: +1 front, -1 hind (shared with the C step)
SIDE = (1.0, -1.0, 1.0, -1.0)  # +y left, -y right
PAIRS = {"trot": ((0, 3), (1, 2)), "pace": ((0, 2), (1, 3))}


class GaitState(NamedTuple):
    swing: tuple[bool, ...]  # leg is in swing
    swing_time: tuple[float, ...]  # seconds since lift-off (valid in swing)
    stance_time: tuple[float, ...]  # seconds since touchdown (valid in stance)
    phase: tuple[float, ...]  # in [0, 1): 0 = lift-off, 1 - duty = touchdown


class StanceOnContact:
    """A swing leg whose foot is in contact after `contact_switch_after` of its swing enters stance for
    the rest of its scheduled swing (latched), so the swing's stop segment (eq. 3) can meet the ground."""

    def __init__(self, cfg: GaitConfig):
        self.t_min = cfg.contact_switch_after * cfg.swing_period
        self.latched = [False] * 4

    def __call__(self, g: GaitState, contact: tuple[bool, ...]) -> GaitState:
        swing = list(g.swing)
        for i in range(4):
            if not g.swing[i]:
                self.latched[i] = False
            elif self.latched[i] or (contact[i] and g.swing_time[i] >= self.t_min):
                self.latched[i] = True
                swing[i] = False
        return g._replace(swing=tuple(swing))


class GaitScheduler:
    def __init__(self, cfg: GaitConfig):
        self.cycle = cfg.cycle_period
        self.swing_fraction = cfg.swing_period / cfg.cycle_period
        second = PAIRS[cfg.name][1]
        # the second pair lifts off half a cycle later
        self.offsets = tuple(0.5 if leg in second else 0.0 for leg in range(4))

    def __call__(self, t: float) -> GaitState:
        cyc, frac, c = self.cycle, self.swing_fraction, t / self.cycle
        phase = ((c - self.offsets[0]) % 1.0, (c - self.offsets[1]) % 1.0,
                 (c - self.offsets[2]) % 1.0, (c - self.offsets[3]) % 1.0)  # fmt: skip
        return GaitState(
            tuple([p < frac for p in phase]),
            tuple([p * cyc for p in phase]),
            tuple([(p - frac) * cyc for p in phase]),
            phase,
        )
