"""One episode: build the scene, run the controller at control_hz on MuJoCo, record every step.

The loop uses raw `mujoco` calls (mj_step with nstep, array views) and records only raw arrays
(qpos, qvel, torques, contact sensors, the controller's plan) at the control rate, and the foot
sensors at the physics rate; the timeseries and contacts columns are derived from them after the
episode (repro.sim.timeseries, repro.sim.contacts). A fall ends the episode cleanly; NaNs or MuJoCo
instability warnings end it as `diverged` with the reason. Nothing here raises for a bad episode.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import mujoco
import numpy as np

if TYPE_CHECKING:
    import pandas as pd  # the tables' DataFrames are built on first use (EpisodeResult)

    from repro.sim.physics import QuadrupedPhysics

from repro.config.schema import RunConfig
from repro.control.controllers import make_controller
from repro.model.robot import foot_clearance, nominal_joint_angles
from repro.model.terrain import TerrainSurface
from repro.sim.conditions import apply_to_model, latency_steps, push_forces
from repro.sim.models import compile_scene, give_back, scene_model, structure_key, take_data
from repro.sim.contacts import ContactLog, episode_contact_arrays
from repro.sim.engines import make_engine
from repro.sim.native_loop import DIVERGED, DONE, FELL, PYTHON, NativeLoop
from repro.sim.native_loop import applies as native_loop_applies
from repro.sim.physics import EpisodePhysics
from repro.sim.steppers import UNSTABLE, FallTest, make_step
from repro.sim.timeseries import FrameOf, StepLog, timeseries_arrays

@dataclass
class EpisodeResult:
    config: RunConfig
    # the two tables as DataFrames, built from their arrays (below) on first use (repro.sim.timeseries.FrameOf)
    timeseries: pd.DataFrame = field(default=FrameOf("timeseries_arrays"), kw_only=True, repr=False)
    contacts: pd.DataFrame = field(default=FrameOf("contacts_arrays"), kw_only=True, repr=False)  # per physics step
    status: str  # "ok" | "fell" | "diverged"
    reason: str  # empty when ok
    fall_time_s: float | None
    wall_time_s: float  # build + loop + timeseries
    loop_time_s: float  # the control loop alone (controller, readout, recording, physics)
    physics_time_s: float  # wall time spent inside the engine's step (mj_step on MuJoCo)
    backend: str = "python"  # which control step ran (repro.sim.steppers); results are identical
    backend_reason: str = ""  # why the Python step ran where the C step was not asked against ("" otherwise)
    engine: dict | None = None  # the physics engine and its settings (repro.sim.engines), for provenance.json
    terrain: TerrainSurface | None = None  # the ground it ran on (the recording draws it, not rebuilt)
    # the two tables' columns, one contiguous array each (the store writes parquet from them directly)
    timeseries_arrays: dict[str, np.ndarray] | None = None
    contacts_arrays: dict[str, np.ndarray] | None = None


def make_physics(cfg: RunConfig, textures: bool = False) -> tuple["QuadrupedPhysics", TerrainSurface]:
    """The compiled scene with the run's drawn conditions written into the model: a copy of the model
    this process compiled for the run's structure, with the run's ground written in (repro.sim.models);
    with `textures` (to render it), a compile of its own with the scene's textures."""
    from dm_control.mujoco import wrapper  # here: an episode itself never imports dm_control

    from repro.sim.physics import QuadrupedPhysics

    model, terrain = compile_scene(cfg, textures=True) if textures else scene_model(cfg)
    physics = QuadrupedPhysics.from_model(wrapper.MjModel(model))
    apply_to_model(physics.model.ptr, physics.data.ptr, cfg.conditions)
    return physics, terrain


def episode_physics(cfg: RunConfig) -> tuple[EpisodePhysics, TerrainSurface]:
    """As make_physics, on the loop's light physics (no dm_control wrappers), with a data of the structure
    that an earlier episode gave back, reset (repro.sim.models.take_data): run_episode gives it back."""
    key = structure_key(cfg)
    model, terrain = scene_model(cfg, key)
    physics = EpisodePhysics(model, take_data(key, model), key)
    apply_to_model(model, physics.data.ptr, cfg.conditions)
    return physics, terrain


def initial_state(physics: "QuadrupedPhysics | EpisodePhysics", cfg: RunConfig, terrain: TerrainSurface, rng: np.random.Generator) -> None:
    """Balance pose over the start pad, with a small random trunk tilt drawn from the run seed (or the
    drawn conditions' tilt and velocity)."""
    d = physics.data
    z0 = terrain.start_height + cfg.robot.hip_height + foot_clearance(cfg.robot) + cfg.init.height_offset
    d.qpos[0:3] = [0.0, 0.0, z0]
    angles = np.radians(cfg.init.perturbation_deg) * rng.standard_normal(3)
    if cfg.conditions.init_tilt_deg is not None:
        angles = np.radians(cfg.conditions.init_tilt_deg)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, angles, "XYZ")
    d.qpos[3:7] = quat
    physics.set_joint_angles(nominal_joint_angles(cfg.robot))
    d.qvel[:] = 0.0
    d.qvel[0:2] = cfg.conditions.init_velocity_mps
    mujoco.mj_forward(physics.model.ptr, d.ptr)


def run_episode(cfg: RunConfig, on_step: Callable[[float], None] | None = None, backend: str | None = None) -> EpisodeResult:
    """`backend`: the control step's implementation (repro.sim.steppers; None = $REPRO_BACKEND or auto)."""
    wall0 = time.perf_counter()
    physics, terrain = episode_physics(cfg)
    rng = np.random.default_rng(cfg.seed)
    initial_state(physics, cfg, terrain, rng)
    m, d = physics.model.ptr, physics.data.ptr
    substeps = cfg.physics.substeps
    dt_ctrl = substeps * cfg.physics.timestep
    n_steps = int(round(cfg.duration / dt_ctrl))
    log = StepLog(n_steps, m.nq, m.nv, m.nsensordata)
    clog = ContactLog(n_steps, substeps, m.nsensordata)
    inner_rows, sensordata = clog.buffer, d.sensordata
    # A latency of L physics steps: the period's first L steps still run on the previous command.
    late = latency_steps(cfg)
    switch, inner = (late if late else -1), clog.inner  # switch: the substep at which the new command acts
    ctrl, previous, command = d.ctrl, np.zeros(m.nu), np.zeros(m.nu)
    pushes, trunk_force = push_forces(cfg, n_steps), d.xfrc_applied[physics.ids.trunk_body, 0:3]
    step = make_step(cfg, physics, terrain, make_controller(cfg), rng, log, backend)
    diverged = step.diverged
    engine = make_engine(cfg.physics.engine, m, d, terrain, physics.ids.contact_sensors)
    # the C loop where the C step runs on MuJoCo (repro.sim.native_loop); this file's loop is its reference
    native = None
    if native_loop_applies(step, engine, m):
        native = NativeLoop(step, m, d, substeps, inner_rows, inner, switch, late, pushes, trunk_force,
                            physics.ids.trunk_body)  # fmt: skip
    physics_time = 0.0
    perf_counter, physics_step = time.perf_counter, engine.step  # MuJoCo's engine: mujoco.mj_step itself

    def period(k: int) -> int:
        """Control period k in Python: DONE, FELL (at its control step) or DIVERGED (after its physics)."""
        nonlocal physics_time
        if late:
            previous[:] = ctrl
        if step(k):  # observe, control, set ctrl, record row k, fall test
            return FELL
        if pushes is not None:
            trunk_force[:] = pushes[k]
        if late:
            command[:] = ctrl
            ctrl[:] = previous
        t0 = perf_counter()
        for s in range(substeps):
            if s == switch:
                ctrl[:] = command
            physics_step(m, d)
            if s < inner:  # all but the period's last physics step: their sensors for contacts.parquet
                inner_rows[k, s] = sensordata
        physics_time += perf_counter() - t0
        if late:
            ctrl[:] = command  # a latency of a whole period: the command acts from the next one
        return DIVERGED if diverged() else DONE

    try:  # an engine with a world of its own (Bullet) is closed whatever happens
        engine.start()
        loop0 = perf_counter()
        k, code = 0, DONE
        while k < n_steps and code == DONE:
            if native is not None:  # up to the next progress report (every 200 steps), or to the end
                end = n_steps if on_step is None else min(n_steps, (k + 199) // 200 * 200 + 1)
                k, code, seconds = native.run(k, end)
                physics_time += seconds
                if code == DONE:
                    if on_step is not None and (k - 1) % 200 == 0:
                        on_step((k - 1) * dt_ctrl)
                    continue
                if code == PYTHON:  # the C step hands this one to the Python step
                    code = period(k)
            else:
                code = period(k)
            if code == DONE and on_step is not None and k % 200 == 0:
                on_step(k * dt_ctrl)
            k += 1
        log.n = k  # rows recorded: a period that fell or diverged recorded its row
        status, reason, fall_time = "ok", "", None
        if code == FELL:
            t = (k - 1) * dt_ctrl
            status, fall_time = "fell", t
            reason = f"fell at t={t:.3f} s ({FallTest(cfg, terrain).reason(log.buffer[k - 1, : m.nq].tolist())})"
        elif code == DIVERGED:
            status = "diverged"
            bad = [mujoco.mjtWarning(w).name for w in UNSTABLE if d.warning[w].number > 0]
            reason = f"simulation diverged at t={k * dt_ctrl:.3f} s ({', '.join(bad) or 'non-finite state'})"
        loop_time = perf_counter() - loop0
        engine_settings = engine.settings()
    finally:
        engine.close()
    clog.periods = log.n - (status == "fell")  # a fall ends the loop before its period's physics steps
    clog.tail = sensordata.copy()

    ts_arrays = timeseries_arrays(log, physics, terrain, cfg, native, scratch=d)  # the loop is done with d
    _, _, control_sensordata, _ = log.arrays()
    contact_columns = episode_contact_arrays(control_sensordata, clog, physics.ids, terrain, cfg.physics.timestep,
                                             native=native is not None)  # fmt: skip
    give_back(physics.structure, d)  # every table is built: the next episode of this structure may reset it
    return EpisodeResult(
        config=cfg,
        status=status,
        reason=reason,
        fall_time_s=fall_time,
        wall_time_s=time.perf_counter() - wall0,
        loop_time_s=loop_time,
        physics_time_s=physics_time,
        backend=step.backend,
        backend_reason=step.reason,
        engine=engine_settings,
        terrain=terrain,
        timeseries_arrays=ts_arrays,
        contacts_arrays=contact_columns,
    )
