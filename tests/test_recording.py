"""The Rerun recording of a run: read back with Rerun's own reader and checked against timeseries.parquet
and against MuJoCo; the blueprint stored first; `repro view`'s targets."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import mujoco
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
from repro.record.view import resolve_recordings, viewer_command
from repro.store.execute import execute_run
from repro.store.runstore import RECORDING_FILE, TIMESERIES_FILE

EXPERIMENT = "rec-test"
CFG = RunConfig(duration=1.0, stats_start=0.5)


def _run(root: Path, record: bool = True, cfg: RunConfig = CFG) -> Path:
    summary = execute_run(EXPERIMENT, cfg.model_dump(mode="json"), str(root), {}, rec.write_recording if record else None)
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


def _static(store, entity: str, component: str) -> list:
    chunks = store.stream().filter(content=entity, is_static=True, components=component).to_chunks()
    return [v for chunk in chunks for v in chunk.to_record_batch().column(component).to_pylist()]


BODIES = ["trunk"] + [f"{leg}_{part}" for leg in LEG_NAMES for part in ("thigh", "shin")]


def test_expected_entities_exist(store) -> None:
    summary = store.summary()
    expected = (
        [f"/{rec.ROBOT}/{b}" for b in BODIES] + [f"/{rec.TERRAIN}/ground", f"/{rec.FEET_PLANNED}"]
        + [f"/{rec.FEET_PLANNED_PATH}", f"/{rec.FEET_MEASURED_PATH}", f"/{rec.CONTACT_FORCES}", f"/{rec.VMC_WRENCH}"]
        + [f"/{rec.plot_path(g)}" for g in rec.PLOT_GROUPS] + [f"/{rec.GAIT}/{leg}" for leg in LEG_NAMES]
        + ["/__properties/config", "/__properties/summary", "/__properties/provenance", "/__properties/engine"]
    )
    missing = [p for p in expected if f"{p} rows=" not in summary]
    assert not missing
    # Every robot geom is an instance of its body's entity, named by its label.
    geoms = ["trunk"] + [f"{leg}_{part}" for leg in LEG_NAMES for part in ("thigh", "shin", "foot")]
    labels = [name for b in BODIES for kind in ("Boxes3D", "Capsules3D", "Cylinders3D")
              for row in _static(store, f"/{rec.ROBOT}/{b}", f"{kind}:labels") for name in row]  # fmt: skip
    assert sorted(labels) == sorted(geoms)


def test_plots_equal_timeseries(store, ts: pd.DataFrame) -> None:
    # Every plotted column, in its plotted unit (angles in degrees), one row per control step at t_s.
    t_ns = np.round(ts.t_s.to_numpy() * 1e9).astype(np.int64)
    assert len(rec.PLOT_COLUMNS) == len(set(rec.PLOT_COLUMNS))  # every column in one group only
    for group, series in rec.PLOT_GROUPS.items():
        entity = f"/{rec.plot_path(group)}"
        assert _static(store, entity, "SeriesLines:names") == [[s.name for s in series]], group
        times, values = _column(store, entity, "Scalars:scalars")
        assert np.array_equal(times, t_ns), group
        assert np.array(values).shape == (len(ts), len(series)), group
    for col in rec.PLOT_COLUMNS:
        entity, i, scale = rec.plot_series(col)
        _, values = _column(store, f"/{entity}", "Scalars:scalars")
        np.testing.assert_allclose(np.array(values, dtype=float)[:, i], scale * ts[col].to_numpy(dtype=float), rtol=1e-12, err_msg=col)
    assert rec.plot_series("roll_rad")[2] == pytest.approx(180 / np.pi)  # the attitude in degrees
    assert all(s.scale != 1.0 for s in rec.PLOT_GROUPS["joints/q"])


def test_gait_lanes_are_the_contacts(store, ts: pd.DataFrame) -> None:
    # The gait diagram: a point at the leg's lane at every step (and only those) in which it is in contact.
    for leg, lane in rec.GAIT_LANES.items():
        times, values = _column(store, f"/{rec.GAIT}/{leg}", "Scalars:scalars")
        on = ts[f"contact_{leg}"].to_numpy() > 0.5
        assert on.any() and not on.all(), leg
        assert np.array_equal(times, np.round(ts.t_s.to_numpy()[on] * 1e9).astype(np.int64)), leg
        assert np.all(np.array(values) == lane), leg
    assert sorted(rec.GAIT_LANES.values()) == [1.0, 2.0, 3.0, 4.0]


def test_default_blueprint_is_stored_first(run_dir: Path) -> None:
    # The file holds the blueprint, made the default, before anything of the recording's data.
    reader = rr.chunk.RrdReader(run_dir / RECORDING_FILE)
    (bp,) = reader.blueprints()
    assert reader.store(store=bp).summary().count("/view/") >= 10
    done = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(run_dir / RECORDING_FILE)],
                          capture_output=True, text=True, check=True)  # fmt: skip
    lines = done.stdout.splitlines()
    kinds = [(i, m.group(1)) for i, line in enumerate(lines) if (m := re.match(r"\s+(Blueprint|Recording),$", line))]
    first_recording = next(i for i, kind in kinds if kind == "Recording")
    assert kinds[0][1] == "Blueprint"
    activation = [i for i, line in enumerate(lines) if line.startswith("BlueprintActivationCommand")]
    assert len(activation) == 1 and "make_default: true" in lines[activation[0]]
    assert activation[0] < first_recording
    chunks = [i for i, line in enumerate(lines) if line.startswith("Chunk(")]
    recording_chunks = [i for i in chunks if re.search(r" - /(world|plots|__properties)", lines[i])]
    assert recording_chunks and min(recording_chunks) > activation[0]
    assert all(i < first_recording for i in chunks if " - /view/" in lines[i] or " - /container/" in lines[i])


def _views(item) -> list:
    return [v for c in item.contents for v in _views(c)] if isinstance(item, rr.blueprint.Container) else [item]


def test_blueprint_shows_recorded_plots_and_follows_the_trunk() -> None:
    views = _views(rec.default_blueprint().root_container)
    spatial = [v for v in views if isinstance(v, rr.blueprint.Spatial3DView)]
    assert len(spatial) == 2  # following the trunk, and the whole path
    shown = {str(c) for v in views if isinstance(v, rr.blueprint.TimeSeriesView) for c in v.contents}
    assert {rec.plot_path("roll"), rec.plot_path("pitch"), rec.plot_path("velocity"), f"{rec.GAIT}/**"} <= shown
    assert shown <= {rec.plot_path(g) for g in rec.PLOT_GROUPS} | {f"{rec.GAIT}/**"}
    names = [v.name for v in views if isinstance(v, rr.blueprint.TimeSeriesView)]
    assert all("deg" in n for n in names if any(a in n for a in ("roll", "pitch", "yaw", "joints")))


def test_body_poses_are_mujocos(store, ts: pd.DataFrame) -> None:
    # Each body entity's transform at each step is the body's pose in the full scene (mj_kinematics).
    from repro.sim.episode import make_physics

    physics, _ = make_physics(CFG)
    m, d = physics.model.ptr, physics.data.ptr
    ids = {b: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"quadruped/{b}") for b in BODIES}
    assert min(ids.values()) >= 0
    logged = {}
    for b in BODIES:
        _, pos = _column(store, f"/{rec.ROBOT}/{b}", "Transform3D:translation")
        _, quat = _column(store, f"/{rec.ROBOT}/{b}", "Transform3D:quaternion")
        logged[b] = np.array(pos)[:, 0], np.array(quat)[:, 0]
        assert len(pos) == len(ts)
    for k in (0, 1, len(ts) // 2, len(ts) - 1):
        d.qpos[0:7] = ts.loc[k, ["trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]]
        d.qpos[physics.ids.qpos] = ts.loc[k, [f"q_{j}_rad" for j in rec.JOINT_NAMES]]
        mujoco.mj_kinematics(m, d)
        for b, i in ids.items():
            pos, xyzw = logged[b][0][k], logged[b][1][k]
            np.testing.assert_allclose(pos, d.xpos[i], atol=1e-6, err_msg=b)
            assert abs(np.dot(xyzw, d.xquat[i][[1, 2, 3, 0]])) == pytest.approx(1.0, abs=1e-6), b


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4) (numpy broadcasting)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, u = q[..., :1], q[..., 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def test_feet_sit_on_the_measured_foot_sites(store, ts: pd.DataFrame) -> None:
    # A foot cylinder (static in its shin's frame) posed by the shin's transform is the measured foot site.
    for leg in LEG_NAMES:
        shin = f"/{rec.ROBOT}/{leg}_shin"
        (centers,) = _static(store, shin, "Cylinders3D:centers")
        _, pos = _column(store, shin, "Transform3D:translation")
        _, xyzw = _column(store, shin, "Transform3D:quaternion")
        world = np.array(pos)[:, 0] + _rotate(np.array(xyzw)[:, 0][:, [3, 0, 1, 2]], np.array(centers[0]))
        footw = ts[[f"footw_{leg}_x_m", f"footw_{leg}_y_m", f"footw_{leg}_z_m"]].to_numpy()
        np.testing.assert_allclose(world, footw, atol=1e-5, err_msg=leg)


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
    assert [len(row) for row in planned] == list(np.isfinite(ts[[f"plan_{leg}_x_m" for leg in LEG_NAMES]]).sum(axis=1))
    planned = _per_leg(store, f"/{rec.FEET_PLANNED}", "Points3D:positions", 4, np.nan)
    assert (np.isfinite(planned[..., 0]) == np.isfinite(ts[[f"plan_{leg}_x_m" for leg in LEG_NAMES]])).all().all()
    assert _static(store, f"/{rec.FEET_PLANNED}", "Points3D:show_labels") == [[False]]  # no label over the feet
    # Ground forces: an arrow at each foot with a force (none where it is zero), in world axes.
    force = _per_leg(store, f"/{rec.CONTACT_FORCES}", "Arrows3D:vectors", 4) / rec.FORCE_SCALE_M_PER_N
    for i, leg in enumerate(LEG_NAMES):
        f_ts = ts[[f"force_{leg}_x_n", f"force_{leg}_y_n", f"force_{leg}_z_n"]].to_numpy()
        np.testing.assert_allclose(force[:, i], f_ts, rtol=1e-5, atol=1e-2, err_msg=leg)
    origins = _per_leg(store, f"/{rec.CONTACT_FORCES}", "Arrows3D:origins", 4, np.nan)
    on = np.isfinite(origins[..., 0])
    footw = np.stack([ts[[f"footw_{leg}_x_m", f"footw_{leg}_y_m", f"footw_{leg}_z_m"]] for leg in LEG_NAMES], axis=1)
    np.testing.assert_allclose(origins[on], footw[on], atol=1e-5)
    # The virtual wrench (eq. 23) in trunk axes: class 0 the force (fx, 0, fz), class 1 the torque,
    # each ending at one point above the trunk's top face (outside the trunk box).
    wrench = _per_leg(store, f"/{rec.VMC_WRENCH}", "Arrows3D:vectors", 2, np.nan)
    force, torque = wrench[:, 0] / rec.VMC_FORCE_SCALE_M_PER_N, wrench[:, 1] / rec.VMC_TORQUE_SCALE_M_PER_NM
    np.testing.assert_allclose(force[:, [0, 2]], ts[["vmc_fx_n", "vmc_fz_n"]], rtol=1e-5, atol=1e-2)
    np.testing.assert_allclose(torque, ts[["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]], rtol=1e-5, atol=1e-3)
    tips = _per_leg(store, f"/{rec.VMC_WRENCH}", "Arrows3D:origins", 2, np.nan) + wrench
    top = rec.robot_model(CFG.robot).trunk_half_height
    assert np.allclose(tips[..., :2], 0.0, atol=1e-6) and np.all(tips[..., 2] > top)
    assert np.median(np.linalg.norm(wrench[:, 0], axis=1)) > 0.15  # a visible length (m)
    # The foot paths: the measured one per leg over the whole run, every planned swing beside it.
    (measured,) = _static(store, f"/{rec.FEET_MEASURED_PATH}", "LineStrips3D:strips")
    assert len(measured) == 4 and all(len(strip) == len(ts) for strip in measured)
    (swings,) = _static(store, f"/{rec.FEET_PLANNED_PATH}", "LineStrips3D:strips")
    assert sum(len(strip) for strip in swings) <= np.isfinite(planned[..., 0]).sum() and len(swings) > 0


def test_recording_name_begins_with_what_differs(store) -> None:
    (name,) = _static(store, "/__properties", "RecordingInfo:name")
    assert name[0].startswith(f"{CFG.controller.name} · flat · seed {CFG.seed}") and name[0].endswith(EXPERIMENT)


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


def test_a_second_engine_is_named_in_the_recording_name() -> None:
    from repro.config.schema import RunConfig

    assert "bullet" not in rec.recording_name(RunConfig(), "flat-trot")
    assert " · seed 0 · bullet · flat-trot" in rec.recording_name(RunConfig.model_validate({"physics": {"engine": "bullet"}, "robot": {"armature": 0.0}}), "flat-trot")
