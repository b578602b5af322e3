"""The Rerun recording of a run: read back with Rerun's own reader and checked against timeseries.parquet."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun as rr
from typer.testing import CliRunner

from repro.cli import app
from repro.config.files import ConfigError
from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES
from repro.record import recording as rec
from repro.record import replay
from repro.record.view import resolve_recordings, viewer_command
from repro.store.execute import execute_run
from repro.store.runstore import RECORDING_FILE, TIMESERIES_FILE

EXPERIMENT = "rec-test"
CFG = RunConfig(duration=1.0, stats_start=0.5)


def _run(root: Path, record: bool = True) -> Path:
    summary = execute_run(EXPERIMENT, CFG.model_dump(mode="json"), str(root), {}, record)
    assert summary["status"] == "ok", summary.get("traceback") or summary
    return root / EXPERIMENT / summary["run_id"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rr.set_strict_mode(True)  # logging mistakes raise instead of warning
    return _run(tmp_path_factory.mktemp("store"))


@pytest.fixture(scope="module")
def store(run_dir: Path):
    return rr.chunk.RrdReader(run_dir / RECORDING_FILE).store()


@pytest.fixture(scope="module")
def ts(run_dir: Path) -> pd.DataFrame:
    return pd.read_parquet(run_dir / TIMESERIES_FILE)


def _column(store, entity: str, component: str) -> tuple[np.ndarray, list]:
    """All temporal rows of one component of one entity, sorted by sim_time (ns, values)."""
    times, values = [], []
    for chunk in store.stream().filter(content=entity, is_static=False, components=component).to_chunks():
        batch = chunk.to_record_batch()
        times.append(batch.column(rec.TIMELINE).cast("int64").to_numpy())
        values.extend(batch.column(component).to_pylist())
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def test_expected_entities_exist(store) -> None:
    summary = store.summary()
    expected = (
        [f"/{rec.ROBOT}", f"/{rec.TERRAIN}/ground", f"/{rec.FEET_PLANNED}", f"/{rec.FEET_MEASURED}"]
        + [f"/{rec.FEET_PLANNED_PATH}", f"/{rec.FEET_MEASURED_PATH}", f"/{rec.CONTACT_FORCES}", f"/{rec.VMC_WRENCH}"]
        + [f"/{rec.plot_path(g)}" for g in rec.PLOT_GROUPS]
        + ["/__properties/config", "/__properties/summary", "/__properties/provenance"]
    )
    missing = [p for p in expected if f"{p} rows=" not in summary]
    assert not missing
    # Every robot geom is an instance of the robot entity, named by its label.
    geoms = ["trunk"] + [f"{leg}_{part}" for leg in LEG_NAMES for part in ("thigh", "shin", "foot")]
    labels = [
        *_static(store, f"/{rec.ROBOT}", "Boxes3D:labels"),
        *_static(store, f"/{rec.ROBOT}", "Capsules3D:labels"),
        *_static(store, f"/{rec.ROBOT}", "Cylinders3D:labels"),
    ]
    assert sorted(name for row in labels for name in row) == sorted(geoms)


def _static(store, entity: str, component: str) -> list:
    chunks = store.stream().filter(content=entity, is_static=True, components=component).to_chunks()
    return [v for chunk in chunks for v in chunk.to_record_batch().column(component).to_pylist()]


def test_plots_equal_timeseries(store, ts: pd.DataFrame) -> None:
    t_ns = np.round(ts.t_s.to_numpy() * 1e9).astype(np.int64)
    assert sorted(rec.PLOT_COLUMNS) == sorted(set(rec.PLOT_COLUMNS))  # every column in one group only
    for group, columns in rec.PLOT_GROUPS.items():
        entity = f"/{rec.plot_path(group)}"
        assert _static(store, entity, "SeriesLines:names") == [columns], group  # series named after the columns
        times, values = _column(store, entity, "Scalars:scalars")
        assert np.array_equal(times, t_ns), group  # one row per control step, at t_s
        assert np.array(values).shape == (len(ts), len(columns)), group
    for col in rec.PLOT_COLUMNS:
        entity, i = rec.plot_series(col)
        _, values = _column(store, f"/{entity}", "Scalars:scalars")
        np.testing.assert_array_equal(np.array(values, dtype=float)[:, i], ts[col].to_numpy(dtype=float), err_msg=col)


def test_blueprint_shows_recorded_plots() -> None:
    # The default blueprint's time series views name plot entities that the recording writes.
    def views(item) -> list:
        return [v for c in item.contents for v in views(c)] if isinstance(item, rr.blueprint.Container) else [item]

    all_views = views(rec.default_blueprint().root_container)
    assert any(isinstance(v, rr.blueprint.Spatial3DView) for v in all_views)
    shown = {str(c) for v in all_views if isinstance(v, rr.blueprint.TimeSeriesView) for c in v.contents}
    assert {rec.plot_path("attitude"), rec.plot_path("velocity"), rec.plot_path("joints/q")} <= shown
    assert shown <= {rec.plot_path(g) for g in rec.PLOT_GROUPS}


def test_blueprint_in_recording(run_dir: Path, tmp_path: Path) -> None:
    # The recording's default blueprint (sent from a cache) is what logging default_blueprint() gives.
    def layout(path: Path) -> list[str]:
        reader = rr.chunk.RrdReader(path)
        (bp,) = reader.blueprints()
        store = reader.store(store=bp)
        lines = store.summary().replace(", 'log_time'", "").replace("'log_time', ", "").splitlines()
        return sorted(re.sub(r"[0-9a-f]{8}-[0-9a-f-]{27}", "<id>", line) for line in lines)

    stream = rr.RecordingStream(rec.APPLICATION_ID, recording_id="blueprint-test", send_properties=False)
    stream.save(tmp_path / "reference.rrd", default_blueprint=rec.default_blueprint())
    stream.disconnect()
    assert layout(run_dir / RECORDING_FILE) == layout(tmp_path / "reference.rrd")


def test_numpy_kinematics_equals_mujoco(ts: pd.DataFrame) -> None:
    # The vectorised replay gives MuJoCo's geom poses (mj_kinematics on the full scene) on any row.
    import mujoco

    from repro.sim.episode import make_physics

    robot = rec.robot_replay(CFG.robot)
    pos, quat = rec.geom_poses(robot.model, robot.qpos(ts), robot.geoms)
    physics, _ = make_physics(CFG)
    m, d = physics.model.ptr, physics.data.ptr
    names = [mujoco.mj_id2name(robot.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in robot.geoms]
    scene_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]
    assert min(scene_geoms) >= 0
    for k in (0, 1, len(ts) // 2, len(ts) - 1):
        d.qpos[0:7] = ts.loc[k, ["trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]]
        d.qpos[physics.ids.qpos] = ts.loc[k, [f"q_{j}_rad" for j in rec.JOINT_NAMES]]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(pos[k], d.geom_xpos[scene_geoms], atol=1e-12)
        mats = np.zeros((len(names), 9))
        for i in range(len(names)):
            mujoco.mju_quat2Mat(mats[i], quat[k, i])
        np.testing.assert_allclose(mats, d.geom_xmat[scene_geoms], atol=1e-12)


@pytest.mark.skipif(replay._kinematics is None, reason="repro.record._kinematics not built")
def test_c_kinematics_equals_the_numpy_reference() -> None:
    # The C kernel (_kinematics.c) gives the numpy reference's float32 poses, on states far from a gait.
    robot = rec.robot_replay(CFG.robot)
    rng = np.random.default_rng(7)
    qpos = np.tile(robot.model.qpos0, (500, 1))
    qpos[:, robot.joint_qpos] = rng.uniform(-3.0, 3.0, (500, len(robot.joint_qpos)))
    fast, reference = replay.group_poses(robot, qpos), replay.group_poses(robot, qpos, native=False)
    assert len(fast) == len(reference) == len(robot.groups)
    for (pos, quat), (ref_pos, ref_quat) in zip(fast, reference):
        assert pos.dtype == np.float32 and pos.shape == ref_pos.shape
        np.testing.assert_allclose(pos, ref_pos, atol=2e-7)
        assert (quat is None) == (ref_quat is None)
        if quat is not None:
            np.testing.assert_allclose(quat, ref_quat, atol=2e-7)
    with pytest.raises(ValueError, match="qpos must be"):  # a wrong array is refused, not read out of bounds
        replay._kinematics.frame_poses(*_kernel_args(robot, qpos[:, :5]))


def _kernel_args(robot, qpos: np.ndarray) -> tuple:
    m = robot.model
    n, k = len(qpos), len(robot.frame_bodies)
    return (m.body_parentid, m.body_pos, m.body_quat, m.body_jntadr, m.body_jntnum, m.jnt_type, m.jnt_qposadr,
            m.jnt_pos, m.jnt_axis, m.qpos0, np.ascontiguousarray(qpos), robot.frame_bodies, robot.frame_pos,
            robot.frame_quat, np.empty((n, k, 3), np.float32), None)  # fmt: skip


def test_geom_poses_replay_the_recorded_state(store, ts: pd.DataFrame) -> None:
    # Trunk: the robot entity's transform, translation and orientation (xyzw), is the recorded free joint.
    times, trans = _column(store, f"/{rec.ROBOT}", "Transform3D:translation")
    assert len(times) == len(ts)
    np.testing.assert_allclose(np.array(trans)[:, 0], ts[["trunk_x_m", "trunk_y_m", "trunk_z_m"]], atol=1e-6)
    _, quat = _column(store, f"/{rec.ROBOT}", "Transform3D:quaternion")
    q = np.array(quat)[:, 0]
    q_ts = ts[["trunk_qx", "trunk_qy", "trunk_qz", "trunk_qw"]].to_numpy()
    np.testing.assert_allclose(np.abs(np.sum(q * q_ts, axis=1)), 1.0, atol=1e-5)
    # Legs and feet: every geom at every step is the replayed geom, in trunk axes (the entity's frame).
    robot = rec.robot_replay(CFG.robot)
    qpos = robot.qpos(ts)
    qpos[:, robot.free_qpos : robot.free_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]  # the trunk frame
    legs = [g for g in robot.groups if g.archetype == "Capsules3D"][0]
    pos, quat = rec.geom_poses(robot.model, qpos, legs.geoms)
    half = robot.model.geom_size[legs.geoms, 1]
    axis = np.stack([2 * (quat[..., 1] * quat[..., 3] + quat[..., 0] * quat[..., 2]),
                     2 * (quat[..., 2] * quat[..., 3] - quat[..., 0] * quat[..., 1]),
                     1 - 2 * (quat[..., 1] ** 2 + quat[..., 2] ** 2)], axis=-1)  # local z in the trunk frame  # fmt: skip
    times, start = _column(store, f"/{rec.ROBOT}", "Capsules3D:translations")
    assert len(times) == len(ts) and np.array(start).shape == (len(ts), len(legs.geoms), 3)
    np.testing.assert_allclose(np.array(start), pos - half[:, None] * axis, atol=1e-5)  # a Rerun capsule's start
    _, xyzw = _column(store, f"/{rec.ROBOT}", "Capsules3D:quaternions")
    np.testing.assert_allclose(np.abs(np.sum(np.array(xyzw) * quat[..., [1, 2, 3, 0]], axis=-1)), 1.0, atol=1e-5)
    # Feet: the replayed foot geoms sit on the foot sites the episode measured (same point of the shin).
    # A foot cylinder turns about its own axis only (the hinges' axis): one rotation for every step.
    _, feet = _column(store, f"/{rec.FEET_MEASURED}", "Cylinders3D:centers")
    trunk = ts[["trunk_x_m", "trunk_y_m", "trunk_z_m"]].to_numpy()
    world = trunk[:, None] + _rotate(q_ts[:, [3, 0, 1, 2]], np.array(feet))
    for i, leg in enumerate(LEG_NAMES):
        footw = ts[[f"footw_{leg}_x_m", f"footw_{leg}_y_m", f"footw_{leg}_z_m"]].to_numpy()
        np.testing.assert_allclose(world[:, i], footw, atol=1e-5, err_msg=leg)
    (foot_quat,) = _static(store, f"/{rec.FEET_MEASURED}", "Cylinders3D:quaternions")
    feet_group = [g for g in robot.groups if g.archetype == "Cylinders3D"][0]
    _, foot_q = rec.geom_poses(robot.model, qpos, feet_group.geoms)
    z = np.array([0.0, 0.0, 1.0])
    static_axis = _rotate(np.array(foot_quat)[:, [3, 0, 1, 2]], z)
    np.testing.assert_allclose(np.broadcast_to(static_axis, foot_q.shape[:-1] + (3,)), _rotate(foot_q, z), atol=1e-9)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4) (numpy broadcasting)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, u = q[..., :1], q[..., 1:]
    if u.ndim < np.ndim(v):
        w, u = w[..., None, :], u[..., None, :]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _per_leg(store, entity: str, component: str, n_legs: int, missing: float = 0.0) -> np.ndarray:
    """(n, legs, 3) of an entity whose rows list some legs (its class ids), `missing` for the others."""
    _, values = _column(store, entity, component)
    _, legs = _column(store, entity, component.split(":")[0] + ":class_ids")
    out = np.full((len(values), n_legs, 3), missing)
    for k, (row, ids) in enumerate(zip(values, legs)):
        out[k, ids] = row
    return out


def test_feet_and_forces_per_step(store, ts: pd.DataFrame) -> None:
    _, planned = _column(store, f"/{rec.FEET_PLANNED}", "Points3D:positions")
    n_plan = [len(row) for row in planned]
    assert n_plan == list(np.isfinite(ts[[f"plan_{leg}_x_m" for leg in LEG_NAMES]]).sum(axis=1))
    planned = _per_leg(store, f"/{rec.FEET_PLANNED}", "Points3D:positions", 4, np.nan)
    assert (np.isfinite(planned[..., 0]) == np.isfinite(ts[[f"plan_{leg}_x_m" for leg in LEG_NAMES]])).all().all()
    # Ground forces: an arrow at each foot with a force (none where it is zero), in world axes.
    force = _per_leg(store, f"/{rec.CONTACT_FORCES}", "Arrows3D:vectors", 4) / rec.FORCE_SCALE_M_PER_N
    for i, leg in enumerate(LEG_NAMES):
        f_ts = ts[[f"force_{leg}_x_n", f"force_{leg}_y_n", f"force_{leg}_z_n"]].to_numpy()
        np.testing.assert_allclose(force[:, i], f_ts, rtol=1e-5, atol=1e-2, err_msg=leg)
    origins = _per_leg(store, f"/{rec.CONTACT_FORCES}", "Arrows3D:origins", 4, np.nan)
    on = np.isfinite(origins[..., 0])
    footw = np.stack([ts[[f"footw_{leg}_x_m", f"footw_{leg}_y_m", f"footw_{leg}_z_m"]] for leg in LEG_NAMES], axis=1)
    np.testing.assert_allclose(origins[on], footw[on], atol=1e-5)
    # The virtual wrench (eq. 23) in trunk axes: class 0 the force (fx, 0, fz), class 1 the torque.
    wrench = _per_leg(store, f"/{rec.VMC_WRENCH}", "Arrows3D:vectors", 2, np.nan)
    force, torque = wrench[:, 0] / rec.FORCE_SCALE_M_PER_N, wrench[:, 1] / rec.TORQUE_SCALE_M_PER_NM
    np.testing.assert_allclose(force[:, [0, 2]], ts[["vmc_fx_n", "vmc_fz_n"]], rtol=1e-5, atol=1e-2)
    np.testing.assert_allclose(torque, ts[["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]], rtol=1e-5, atol=1e-3)
    # The foot paths: the measured one per leg over the whole run, every planned swing beside it.
    (measured,) = _static(store, f"/{rec.FEET_MEASURED_PATH}", "LineStrips3D:strips")
    assert len(measured) == 4 and all(len(strip) == len(ts) for strip in measured)
    (swings,) = _static(store, f"/{rec.FEET_PLANNED_PATH}", "LineStrips3D:strips")
    assert sum(len(strip) for strip in swings) <= np.isfinite(planned[..., 0]).sum() and len(swings) > 0


def test_rrd_verify(run_dir: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(run_dir / RECORDING_FILE)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_same_run_twice_gives_equal_recordings(run_dir: Path, tmp_path: Path) -> None:
    again = _run(tmp_path)
    assert again.name == run_dir.name
    done = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "compare", str(run_dir / RECORDING_FILE), str(again / RECORDING_FILE)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]


def test_resolve_targets(run_dir: Path) -> None:
    root = run_dir.parents[1]
    rrd = run_dir / RECORDING_FILE
    assert resolve_recordings(str(run_dir), root) == [rrd]
    assert resolve_recordings(f"{EXPERIMENT}/{run_dir.name}", root) == [rrd]
    assert resolve_recordings(run_dir.name[:6], root) == [rrd]
    assert resolve_recordings(EXPERIMENT, root) == [rrd]
    assert viewer_command([rrd], web=True)[-4:] == ["--web-viewer", "--bind", "127.0.0.1", str(rrd)]


def _output(result) -> str:
    try:
        return result.output + (result.stderr or "")
    except ValueError:  # older click: stderr not captured separately
        return result.output


def test_view_missing_run_is_a_clear_error(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["view", "nope", "--runs", str(tmp_path)])
    assert result.exit_code == 2
    assert "no run or experiment 'nope'" in _output(result)


def test_view_run_without_recording_names_the_command(tmp_path: Path) -> None:
    run = _run(tmp_path, record=False)
    with pytest.raises(ConfigError, match=r"no recording for .*'repro run rec-test --force --out "):
        resolve_recordings(str(run), tmp_path)
    result = CliRunner().invoke(app, ["view", run.name, "--runs", str(tmp_path)])
    assert result.exit_code == 2
    assert "no recording for" in _output(result)
