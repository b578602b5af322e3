"""A run's drawn conditions (RunConfig.conditions, drawn by repro.config.randomize) applied to MuJoCo.

Model changes are written into the compiled model (masses, inertias, centre of mass, friction,
motor gears), then `mj_setConst` recomputes what depends on them; the controller keeps the nominal
model (its M of eq. 21 stays the nominal mass): a mismatch it must cope with, as a real robot's.
Latency and pushes act in the episode loop (repro.sim.episode) through `latency_steps`/`push_forces`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repro.config.schema import Conditions, RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.legs import ROBOT_PREFIX


def _body(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + name)
    if i < 0:
        raise ValueError(f"model has no body '{name}'")
    return i


def is_nominal(c: Conditions) -> bool:
    return c == Conditions()


def apply_to_model(m: mujoco.MjModel, d: mujoco.MjData, c: Conditions) -> None:
    """Write the drawn model changes into the compiled model (nothing to do for nominal conditions)."""
    if is_nominal(c):
        return
    trunk = _body(m, "trunk")
    m.body_mass[trunk] *= c.trunk_mass_scale
    m.body_inertia[trunk] *= c.trunk_mass_scale
    m.body_ipos[trunk, 0:2] += c.com_offset_m
    links = [_body(m, f"{leg}_{part}") for leg in LEG_NAMES for part in ("thigh", "shin")]
    for body, scale in zip(links, c.link_mass_scale):
        m.body_mass[body] *= scale
        m.body_inertia[body] *= scale
    m.actuator_gear[:, 0] *= np.asarray(c.motor_strength_scale)  # actuators in JOINT_NAMES order
    # every colliding geom (the ground and the feet): a contact takes the larger friction of its pair
    m.geom_friction[m.geom_contype > 0, 0] *= c.friction_scale
    mujoco.mj_setConst(m, d)


def latency_steps(cfg: RunConfig) -> int:
    """Physics steps of a control period that still run on the previous command (0 = none)."""
    return int(round(cfg.conditions.latency_s / cfg.physics.timestep))


def push_forces(cfg: RunConfig, n_steps: int) -> np.ndarray | None:
    """(n_steps, 3) world force on the trunk per control step (impulse / duration), or None."""
    if not cfg.conditions.pushes:
        return None
    dt_ctrl = cfg.physics.substeps * cfg.physics.timestep
    f = np.zeros((n_steps, 3))
    for p in cfg.conditions.pushes:
        k0, k1 = int(round(p.time_s / dt_ctrl)), int(round((p.time_s + p.duration_s) / dt_ctrl))
        acting = (k1 - k0) * dt_ctrl  # whole control periods: the impulse is delivered exactly
        f[k0:k1, 0] += p.impulse_x_ns / acting
        f[k0:k1, 1] += p.impulse_y_ns / acting
    return f
