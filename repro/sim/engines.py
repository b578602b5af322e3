"""The engine seam: what the episode loop needs from a physics engine, and the engines by name.

The controllers, the fall test, the timeseries and the metrics read the run's MjData (qpos, qvel,
sensordata in the model's layout) and write its ctrl and xfrc_applied. An engine takes over the initial
state from MjData (`start`), advances one physics step from it and writes the state it reached back
(`step(m, d)`, the signature of mujoco.mj_step, which is the MuJoCo engine's step itself: runs through the
seam are bit-identical to runs without one), and says what it was (`settings`, into provenance.json).

- `mujoco`: the reference.
- `bullet`: PyBullet (repro.sim.bullet; `pip install -e '.[bullet]'`).
"""

from __future__ import annotations

from typing import Any, Callable, Protocol

import mujoco
import numpy as np

from repro.config.schema import missing_engine
from repro.model.terrain import TerrainSurface

class Engine(Protocol):
    name: str
    step: Callable[[mujoco.MjModel, mujoco.MjData], None]

    def start(self) -> None:
        """Take over the state in MjData (after the initial state is set there)."""

    def settings(self) -> dict[str, Any]:
        """What provenance.json records of the engine."""

    def close(self) -> None: ...


class MuJoCoEngine:
    name = "mujoco"
    step = staticmethod(mujoco.mj_step)

    def start(self) -> None:
        pass

    def settings(self) -> dict[str, Any]:
        return {"engine": "mujoco", "mujoco": mujoco.__version__}

    def close(self) -> None:
        pass


class EngineUnavailable(RuntimeError):
    """The engine a run names is not installed (one line, names the extra to install)."""


def _bullet(m: mujoco.MjModel, d: mujoco.MjData, terrain: TerrainSurface, contact_sensors: np.ndarray) -> Engine:
    from repro.sim.bullet import BulletEngine  # imported here: pybullet's banner is silenced there

    return BulletEngine(m, d, terrain, contact_sensors)


# The engines by the name `physics.engine` takes, each a factory on the run's compiled model and data.
ENGINES: dict[str, Callable[..., Engine]] = {"mujoco": lambda *_: MuJoCoEngine(), "bullet": _bullet}


def make_engine(name: str, m: mujoco.MjModel, d: mujoco.MjData, terrain: TerrainSurface,
                contact_sensors: np.ndarray) -> Engine:  # fmt: skip
    """The engine `physics.engine` names, on the run's compiled model and data."""
    if name not in ENGINES:
        raise ValueError(f"physics.engine: unknown engine '{name}' (known: {', '.join(ENGINES)})")
    if (missing := missing_engine(name)) is not None:  # checked without importing the engine's package
        raise EngineUnavailable(f"physics.engine '{name}' {missing}")
    return ENGINES[name](m, d, terrain, contact_sensors)
