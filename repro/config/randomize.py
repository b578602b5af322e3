"""Randomized conditions: what a run's seed draws from its `randomize:` distributions.

Each entry draws from its own generator, seeded with (run seed, the entry's fixed stream number), so
the draws depend on the seed and the distribution only: every controller, gain and terrain height
of a sweep sees the same conditions for a seed (common random numbers: comparisons are paired), and
changing one entry's distribution leaves the others' draws as they were. The drawn values go into
the run's `conditions` (and `noise`), so `config.yaml` records them and the run id hashes them.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from repro.config.schema import Conditions, Dist, NoiseConfig, Push, Randomize, RunConfig

# One stream per entry; a new entry takes a new number (never reuse one: old draws would change).
STREAMS = {
    "friction_scale": 1, "trunk_mass_scale": 2, "com_offset_m": 3, "link_mass_scale": 4,
    "motor_strength_scale": 5, "imu_angle_deg": 6, "gyro_rad_s": 7, "encoder_rad": 8, "latency_s": 9,
    "init_tilt_deg": 10, "init_velocity_mps": 11, "push_time": 12, "push_impulse": 13, "push_direction": 14,
}  # fmt: skip

# The registered nominal dispersion (reasons: repro.assumptions, A-dispersion). No sensor noise and no
# pushes: the paper mentions neither, and noise runs on the 2.5x slower Python control step.
NOMINAL: dict[str, Any] = {
    "friction_scale": {"dist": "uniform", "low": 0.8, "high": 1.2},
    "trunk_mass_scale": {"dist": "normal", "mean": 1.0, "std": 0.05, "low": 0.9, "high": 1.1},
    "com_offset_m": {"dist": "uniform", "low": -0.02, "high": 0.02},
    "link_mass_scale": {"dist": "normal", "mean": 1.0, "std": 0.05, "low": 0.9, "high": 1.1},
    "motor_strength_scale": {"dist": "uniform", "low": 0.9, "high": 1.1},
    "latency_s": {"dist": "uniform", "low": 0.0, "high": 0.0025},  # 0 or 1 physics step: see A-dispersion
    "init_tilt_deg": {"dist": "normal", "mean": 0.0, "std": 0.5, "low": -2.0, "high": 2.0},
    "init_velocity_mps": {"dist": "normal", "mean": 0.0, "std": 0.05, "low": -0.15, "high": 0.15},
}
PRESETS: dict[str, dict[str, Any] | None] = {"nominal": NOMINAL, "none": None}


def _rng(seed: int, entry: str) -> np.random.Generator:
    return np.random.default_rng([seed, STREAMS[entry]])


def _drawn(d: Dist, seed: int, entry: str, n: int | None = None) -> float | tuple[float, ...]:
    """draw(d, _rng(seed, entry), n), kept per (distribution, seed, entry): a sweep's runs of one seed (its
    controllers, gains, heights) draw the same values, and a generator costs ~35 us to seed."""
    signs = tuple(math.copysign(1.0, v) for v in (d.low, d.high, d.mean, d.std) if v is not None)  # -0.0 == 0.0
    return _drawn_once(d, signs, seed, entry, n)


@lru_cache(maxsize=4096)
def _drawn_once(d: Dist, signs: tuple[float, ...], seed: int, entry: str, n: int | None) -> float | tuple[float, ...]:
    return draw(d, _rng(seed, entry), n)


def draw(d: Dist, rng: np.random.Generator, n: int | None = None) -> float | tuple[float, ...]:
    """n values (or one) from the distribution: uniform, or normal clipped to [low, high]."""
    size = 1 if n is None else n
    if d.dist == "uniform":
        x = rng.uniform(d.low, d.high, size)
    else:
        x = rng.normal(d.mean, d.std, size).clip(d.low, d.high)  # np.clip's ufunc, without its wrapper
    values = tuple(x.tolist())  # Python floats of the same values
    return values[0] if n is None else values


def drawn_fields(spec: Randomize, cfg: RunConfig) -> dict[str, Conditions | NoiseConfig]:
    """The run config's changes, validated: `conditions` and, if drawn, `noise`."""
    seed = cfg.seed
    c: dict[str, Any] = {}
    noise: dict[str, float] = {}
    for entry, n in (("friction_scale", None), ("trunk_mass_scale", None), ("com_offset_m", 2),
                     ("link_mass_scale", 8), ("motor_strength_scale", 8), ("init_tilt_deg", 3),
                     ("init_velocity_mps", 2)):  # fmt: skip
        d = getattr(spec, entry)
        if d is not None:
            c[entry] = _drawn(d, seed, entry, n)
    if spec.latency_s is not None:
        dt = cfg.physics.timestep  # whole physics steps: what the loop can apply
        c["latency_s"] = round(_drawn(spec.latency_s, seed, "latency_s") / dt) * dt
    for entry in ("imu_angle_deg", "gyro_rad_s", "encoder_rad"):
        d = getattr(spec, entry)
        if d is not None:
            noise[entry] = max(0.0, _drawn(d, seed, entry))
    if spec.push is not None:
        p = spec.push
        t = _drawn(p.time_s, seed, "push_time")
        size = _drawn(p.impulse_ns, seed, "push_impulse")
        u = float(_rng(seed, "push_direction").uniform())  # one draw, read per direction mode
        if p.direction == "any":
            angle = 2 * math.pi * u
        else:
            angle = (0.0 if p.direction == "sagittal" else 0.5 * math.pi) + (math.pi if u < 0.5 else 0.0)
        period = cfg.physics.substeps * cfg.physics.timestep  # pushes act on whole control periods
        push = Push(time_s=round(t / period) * period,
                    impulse_x_ns=size * math.cos(angle), impulse_y_ns=size * math.sin(angle),
                    duration_s=p.duration_s)  # fmt: skip
        c["pushes"] = [push.model_dump()]
    # drawn entries replace the config's own; entries not drawn keep what the config set by hand
    out: dict[str, Conditions | NoiseConfig] = {"conditions": Conditions.model_validate(cfg.conditions.model_dump() | c)}
    if noise:
        out["noise"] = NoiseConfig.model_validate(cfg.noise.model_dump() | noise)
    return out


def draw_conditions(spec: Randomize, cfg: RunConfig) -> dict[str, Any]:
    """The run config's changes as JSON data (for model_validate): `conditions` and, if drawn, `noise`."""
    return {name: value.model_dump(mode="json") for name, value in drawn_fields(spec, cfg).items()}


def with_drawn_conditions(cfg: RunConfig) -> RunConfig:
    """The run config with its `randomize:` draws filled in (unchanged without `randomize:`).

    What validating the changed config would give, the same values, dump and run id (tests/test_randomize.py
    compares the two on every experiment's runs; only pydantic's record of which fields were given differs,
    which repro never reads), without validating the rest again (~0.2 ms a run, a third of a sweep's planning):
    the drawn fields are validated by their own models, then RunConfig's cross-field checks (_consistent,
    its one after-validator; no field validator reads these fields) run on the copy. Where they refuse it,
    the changed config is validated, to raise the ValidationError a sweep reports."""
    if cfg.randomize is None:
        return cfg
    drawn = cfg.model_copy(update=drawn_fields(cfg.randomize, cfg))
    try:
        return drawn._consistent()
    except ValueError:
        return RunConfig.model_validate(cfg.model_dump(mode="json") | draw_conditions(cfg.randomize, cfg))
