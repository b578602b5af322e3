"""Metrics on cases whose answer is known: bodies rolling, sliding and dropped in MuJoCo (contact
slip, touchdown speed and impulse), a run that falls (survival), synthetic touchdowns (impact and the
stop-time fraction), and metric changes that recompute summaries without re-simulating."""

import json
import math
import warnings

import mujoco
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from repro.cli import app
from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES
from repro.metrics import metrics_version
from repro.metrics.events import IMPACT_WINDOW_S, first_contacts, impulse
from repro.metrics.summary import METRICS, RunData, episode_metrics, median
from repro.model.terrain import TerrainSurface
from repro.sim.contacts import COLUMNS, contact_cols, contact_table
from repro.sim.episode import run_episode
from repro.sim.physics import FootSensors

DT, G, R, V = 0.0025, 9.81, 0.03, 0.5
DROP_LH, DROP_RH = 0.10, 0.25  # heights of the bottoms of the dropped bodies [m]
FRICTION = 0.05
BOX_MASS = 2.0


def _bodies_xml() -> str:
    """LF a cylinder rolling across the body axis, RF a box pushed to slide, LH and RH dropped."""
    def sensors(leg: str) -> str:
        return (f'<contact name="{leg}_contact" geom1="{leg}" data="found force pos" reduce="netforce"/>'
                + "".join(f'<{k} name="{leg}_foot_{k}" objtype="site" objname="{leg}"/>'
                          for k in ("framepos", "framelinvel", "frameangvel")))
    cyl = f'type="cylinder" size="{R} 0.08" zaxis="0 1 0" mass="1"'
    return f"""<mujoco><option timestep="{DT}" integrator="implicitfast"/>
      <default><geom friction="{FRICTION} 0.005 0.0001" condim="3"/></default>
      <worldbody><geom type="plane" size="20 20 0.1"/>
        <body name="LF" pos="0 0 {R}"><freejoint/><geom name="LF" {cyl}/><site name="LF"/></body>
        <body name="RF" pos="0 1 0.05"><freejoint/><geom name="RF" type="box" size="0.05 0.05 0.05" mass="{BOX_MASS}"/>
          <site name="RF"/></body>
        <body name="LH" pos="0 2 {R + DROP_LH}"><freejoint/><geom name="LH" {cyl}/><site name="LH"/></body>
        <body name="RH" pos="0 3 {R + DROP_RH}"><freejoint/><geom name="RH" type="sphere" size="{R}" mass="1"/>
          <site name="RH"/></body>
      </worldbody><sensor>{"".join(sensors(leg) for leg in LEG_NAMES)}</sensor></mujoco>"""


@pytest.fixture(scope="module")
def bodies():
    """(contacts table, qvel per row, model): 0.5 s, a row per physics step, as the episode logs them."""
    m = mujoco.MjModel.from_xml_string(_bodies_xml())
    d = mujoco.MjData(m)
    d.qvel[0], d.qvel[4] = V, V / R  # LF: rolling without slip (omega_y = v / r)
    d.qvel[6] = V  # RF: sliding at V
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "RF")
    d.xfrc_applied[box, 0] = FRICTION * BOX_MASS * G  # the push that balances sliding friction
    rows, qvel = [], []
    for _ in range(200):
        qvel.append(d.qvel.copy())  # the state at the start of the step ...
        mujoco.mj_step(m, d)
        rows.append(d.sensordata.copy())  # ... whose sensors mj_step computed before integrating
    flat = TerrainSurface(kind="flat", heights=None, size_x=0.0, size_y=0.0, plane_height=0.0, start_height=0.0)
    return contact_table(np.array(rows), FootSensors(m), flat, DT), np.array(qvel), m


def test_contact_table_layout(bodies):
    table, _, _ = bodies
    assert list(table.columns) == COLUMNS and len(table) == 200
    np.testing.assert_allclose(table.t_s.to_numpy(), np.arange(200) * DT)


def test_a_rolling_cylinder_does_not_slip_while_its_centre_moves(bodies):
    table, qvel, _ = bodies
    rows = slice(20, 200)
    centre = np.abs(qvel[rows, 0])
    assert np.all(table.n_LF.to_numpy()[rows] > 0)
    assert np.mean(centre) == pytest.approx(V, rel=0.05)
    assert np.mean(table.slip_LF_mps.to_numpy()[rows]) < 0.05 * V


def test_a_sliding_box_slips_at_its_speed(bodies):
    table, qvel, _ = bodies
    rows = slice(20, 200)
    speed = np.hypot(qvel[rows, 6], qvel[rows, 7])  # MuJoCo's own velocity of the box
    slip = table.slip_RF_mps.to_numpy()[rows]
    touching = table.n_RF.to_numpy()[rows] > 0  # a box on a plane chatters: some steps have no contact
    assert touching.mean() > 0.7
    assert np.mean(speed) == pytest.approx(V, rel=0.05)
    np.testing.assert_allclose(slip[touching], speed[touching], rtol=0.05)


@pytest.mark.parametrize("leg, height, vz_index", [("LH", DROP_LH, 14), ("RH", DROP_RH, 20)])
def test_a_dropped_foot_touches_down_at_free_fall_speed_and_its_impulse_is_m_dv(bodies, leg, height, vz_index):
    table, qvel, m = bodies
    touch = first_contacts(table[f"n_{leg}"].to_numpy())
    assert touch.size >= 1
    j = int(touch[0])
    assert abs(table[f"vz_{leg}_mps"].iloc[j]) == pytest.approx(math.sqrt(2 * G * height), rel=0.03)
    # The normal force over the impact window, above the weight, is the body's momentum change.
    n = int(round(IMPACT_WINDOW_S / DT))
    mass = float(m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, leg)])
    j_end = min(j + n, len(qvel) - 1)
    dv = qvel[j_end, vz_index] - qvel[j, vz_index]
    assert impulse(table[f"fn_{leg}_n"].to_numpy(), DT, j, j_end - j, mass * G) == pytest.approx(mass * dv, rel=0.10)


def _synthetic_run(touch_after_liftoff: dict[int, float], cfg: RunConfig, load: float = 400.0, peak: float = 600.0):
    """A 4 s run: timeseries with no motion, contacts in which leg i touches down touch_after_liftoff[i]
    seconds after each scheduled lift-off (peak force `peak` for the impact window, then `load`)."""
    dt = cfg.physics.timestep
    t = np.arange(int(round(4.0 / dt))) * dt
    data = {c: np.zeros(len(t)) for c in COLUMNS}
    data["t_s"] = t
    cycle, frac = cfg.gait.cycle_period, cfg.gait.swing_period / cfg.gait.cycle_period
    offsets = (0.0, 0.5, 0.5, 0.0)
    for leg in range(4):
        since_liftoff = ((t / cycle - offsets[leg]) % 1.0) * cycle
        air = (since_liftoff > 0.01) & (since_liftoff < touch_after_liftoff[leg])
        n = np.where(air, 0, 2)
        fn = np.where(air, 0.0, load)
        impact = (since_liftoff >= touch_after_liftoff[leg]) & (since_liftoff < touch_after_liftoff[leg] + 0.01)
        fn = np.where(impact, peak, fn)
        data[contact_cols("n")[leg]], data[contact_cols("fn")[leg]] = n, fn
        data[contact_cols("vz")[leg]] = np.where(air | impact, -0.2, 0.0)  # still falling at the first contact
        data[contact_cols("slip")[leg]] = np.where(n > 0, 0.01 * (leg + 1), np.nan)
        assert frac == 0.5
    contacts = pd.DataFrame(data)
    ts_t = np.arange(int(round(4.0 / 0.005))) * 0.005
    ts = pd.DataFrame({"t_s": ts_t, "trunk_x_m": 0.4 * ts_t, "roll_rad": np.zeros_like(ts_t),
                       "pitch_rad": np.full_like(ts_t, math.radians(1.0)), "yaw_rad": np.zeros_like(ts_t)})
    return ts, contacts


def test_touchdown_metrics_on_synthetic_touchdowns():
    cfg = RunConfig.model_validate({"duration": 4.0, "swing": {"mu": 0.05}})  # stop segment from 0.475 s
    ts, contacts = _synthetic_run({0: 0.49, 1: 0.45, 2: 0.45, 3: 0.52}, cfg)
    r = RunData(ts, contacts, cfg, None)
    td = r.touchdowns
    assert len(td.row) == 4 * 3  # lift-offs at 1, 2, 3 s (or 1.5, 2.5, 3.5 s) per leg in [1, 4)
    # legs 0 and 3 touch down at or after 0.475 s: half of the touchdowns are in the stop segment
    assert np.mean(td.time_in_swing >= 0.475 - 1e-9) == pytest.approx(0.5)
    np.testing.assert_allclose(td.peak, 600.0)
    np.testing.assert_allclose(td.steady_load, 400.0)
    np.testing.assert_allclose(td.speed, 0.2)


def test_summary_metrics_on_a_synthetic_run():
    cfg = RunConfig.model_validate({"duration": 4.0, "swing": {"mu": 0.05}})
    ts, contacts = _synthetic_run({0: 0.49, 1: 0.45, 2: 0.45, 3: 0.52}, cfg)
    r = RunData(ts, contacts, cfg, None)
    value = {name: METRICS[name].compute(r) for name in
             ("touchdown_in_stop_fraction", "touchdown_impact_n", "touchdown_speed_mps", "contact_slip_mps",
              "pitch_mean_deg", "pitch_std_deg", "pitch_rms_deg", "mean_forward_speed_mps")}
    assert value["touchdown_in_stop_fraction"] == pytest.approx(0.5)
    assert value["touchdown_impact_n"] == pytest.approx(200.0)
    assert value["touchdown_speed_mps"] == pytest.approx(0.2)
    assert value["contact_slip_mps"] == pytest.approx(np.mean([0.01, 0.02, 0.03, 0.04]), rel=0.05)
    assert value["pitch_mean_deg"] == pytest.approx(1.0) and value["pitch_std_deg"] == pytest.approx(0.0, abs=1e-9)
    assert value["pitch_rms_deg"] == pytest.approx(1.0)
    assert value["mean_forward_speed_mps"] == pytest.approx(0.4)


def test_a_run_that_falls_reports_its_survival_time_and_no_survivor_speed():
    cfg = RunConfig.model_validate({"duration": 5.0, "robot": {"foot": {"shape": "sphere"}}})
    result = run_episode(cfg)
    assert result.status == "fell"
    m = episode_metrics(result.timeseries, result.contacts, cfg, result.fall_time_s)
    assert m["survival_time_s"] == result.fall_time_s < 5.0
    assert m["mean_forward_speed_mps"] is None
    assert m["speed_until_end_mps"] is not None
    ok = run_episode(RunConfig.model_validate({"duration": 2.0}))
    m_ok = episode_metrics(ok.timeseries, ok.contacts, ok.config, ok.fall_time_s)
    assert ok.status == "ok" and m_ok["survival_time_s"] == pytest.approx(2.0)
    assert m_ok["mean_forward_speed_mps"] == m_ok["speed_until_end_mps"]


def test_episode_logs_every_physics_step():
    cfg = RunConfig.model_validate({"duration": 1.5})
    r = run_episode(cfg)
    assert len(r.contacts) == round(1.5 / cfg.physics.timestep)
    # its control-rate rows agree with the contact flags of the timeseries (same sensors, read later)
    c = r.contacts[contact_cols("n")].to_numpy()[cfg.physics.substeps - 1 :: cfg.physics.substeps] > 0
    ts = r.timeseries[[f"contact_{leg}" for leg in LEG_NAMES]].to_numpy()[1:] > 0
    np.testing.assert_array_equal(c[: len(ts)], ts)


runner = CliRunner()


def _as_written_by_older_metrics(run, summary: dict) -> None:
    """A summary.json of an older metric version, in an intact run (its manifest updated by the store)."""
    from repro.store.runstore import RunStore

    RunStore(run.parent.parent).replace_files(run.parent.name, run.name, {"summary.json": json.dumps(summary).encode()})


def test_a_metric_change_recomputes_summaries_without_simulating(tmp_path):
    args = ["run", "flat-trot", "--duration", "2", "--out", str(tmp_path), "--no-record", "-j", "1"]
    assert runner.invoke(app, args).exit_code == 0
    (run,) = [p for p in (tmp_path / "flat-trot").iterdir() if p.is_dir()]
    summary_path = run / "summary.json"
    good = json.loads(summary_path.read_text())
    assert good["metrics_version"] == metrics_version()
    tables = {name: (run / name).read_bytes() for name in ("timeseries.parquet", "contacts.parquet", "config.yaml")}
    _as_written_by_older_metrics(run, good | {"metrics_version": "older", "roll_rms_deg": 999.0})

    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "0 simulated, 1 reused, 1 with metrics recomputed" in res.output
    fresh = json.loads(summary_path.read_text())
    assert fresh["roll_rms_deg"] == good["roll_rms_deg"] and fresh["metrics_version"] == metrics_version()
    assert fresh["run_id"] == run.name and fresh["wall_time_s"] == good["wall_time_s"]
    assert {name: (run / name).read_bytes() for name in tables} == tables
    assert pd.read_csv(tmp_path / "flat-trot" / "summary.csv").roll_rms_deg.iloc[0] == pytest.approx(good["roll_rms_deg"])
    assert "recomputed" not in runner.invoke(app, args).output  # nothing stale any more


def test_the_report_recomputes_a_stale_store_first(tmp_path):
    from repro.store.refresh import refresh_store

    args = ["run", "flat-trot", "--duration", "2", "--out", str(tmp_path), "--no-record", "-j", "1"]
    assert runner.invoke(app, args).exit_code == 0
    (run,) = [p for p in (tmp_path / "flat-trot").iterdir() if p.is_dir()]
    good = json.loads((run / "summary.json").read_text())
    _as_written_by_older_metrics(run, good | {"metrics_version": "older", "pitch_std_deg": -1.0})
    assert refresh_store(tmp_path) == 1
    assert json.loads((run / "summary.json").read_text())["pitch_std_deg"] == good["pitch_std_deg"]
    table = pd.read_parquet(tmp_path / "flat-trot" / "summary.parquet")
    assert table.pitch_std_deg.iloc[0] == pytest.approx(good["pitch_std_deg"])
    assert refresh_store(tmp_path) == 0


def test_stance_on_contact_works_with_sensor_noise():
    cfg = RunConfig.model_validate({"duration": 3.0, "gait": {"stance_on_contact": True}, "noise": {"encoder_rad": 1e-9}})
    r = run_episode(cfg)
    t = r.timeseries.t_s.to_numpy()
    scheduled = ((t[:, None] - np.array([0.0, 0.5, 0.5, 0.0])) % 1.0) < 0.5
    swing = r.timeseries[[f"swing_{leg}" for leg in LEG_NAMES]].to_numpy().astype(bool)
    assert (scheduled & ~swing).sum() > 0  # the noisy observation still carries the contacts


def test_stance_on_contact_ends_a_swing_at_a_late_touchdown():
    base = {"duration": 3.0}
    timed = run_episode(RunConfig.model_validate(base))
    switch = run_episode(RunConfig.model_validate(base | {"gait": {"stance_on_contact": True}}))
    assert switch.backend == "python"
    cols = [f"swing_{leg}" for leg in LEG_NAMES]
    t = timed.timeseries.t_s.to_numpy()
    scheduled = ((t[:, None] / 1.0 - np.array([0.0, 0.5, 0.5, 0.0])) % 1.0) < 0.5
    np.testing.assert_array_equal(timed.timeseries[cols].to_numpy().astype(bool), scheduled)
    early = scheduled & ~switch.timeseries[cols].to_numpy().astype(bool)
    assert early.sum() > 0  # some swings ended early, ...
    since_liftoff = (t[:, None] - np.array([0.0, 0.5, 0.5, 0.0])) % 1.0
    assert since_liftoff[early].min() >= 0.25 - 1e-9  # ... never before contact_switch_after (0.5 of 0.5 s)


def _touchdown_indices_loop(count, starts, ends):
    """touchdown_indices' definition, interval by interval (the loop it was before it was vectorised)."""
    in_air = count == 0
    out = np.full(len(starts), -1)
    for i, (a, b) in enumerate(zip(starts, ends)):
        air = np.flatnonzero(in_air[a:b])
        if air.size:
            touch = np.flatnonzero(~in_air[a + air[0] : b])
            if touch.size:
                out[i] = a + air[0] + touch[0]
    return out


def _window_peaks_loop(force, rows, n_window):
    peaks, rises = np.empty(len(rows)), np.empty(len(rows))
    for i, j in enumerate(rows):
        f = force[max(j - 1, 0) : j + n_window]
        peaks[i] = f[1:].max() if j > 0 else f.max()
        rises[i] = np.diff(f).max() if len(f) > 1 else np.nan
    return peaks, rises


def test_touchdowns_and_impact_windows_equal_their_loop_definitions():
    """The vectorised touchdown_indices and window_peaks against their definitions written as loops, on
    random contact counts and forces: intervals with no air, air but no contact after it, empty and cut
    by the data's end, touchdowns at row 0 and windows reaching the last row, NaN forces, windows of 1."""
    from repro.metrics.events import touchdown_indices, window_peaks

    rng = np.random.default_rng(4)
    for trial in range(300):
        n = int(rng.integers(1, 400))
        count = (rng.random(n) < rng.uniform(0.05, 0.95)) * rng.integers(1, 4, n)
        starts = np.sort(rng.integers(0, n + 1, int(rng.integers(0, 30))))
        ends = np.minimum(starts + rng.integers(0, 80, len(starts)), n + int(rng.integers(0, 2)) * 5)
        got, want = touchdown_indices(count, starts, ends), _touchdown_indices_loop(count, starts, ends)
        assert got.dtype == want.dtype and np.array_equal(got, want), trial
        force = rng.standard_normal(n) * 100
        force[rng.random(n) < 0.02] = np.nan
        n_window = int(rng.integers(1, 15))
        rows = rng.integers(0, n, int(rng.integers(0, 20)))
        rows = np.concatenate([rows, [0, n - 1, max(n - n_window, 0)]])
        for a, b in zip(window_peaks(force, rows, n_window), _window_peaks_loop(force, rows, n_window)):
            assert a.tobytes() == b.tobytes(), (trial, rows, n_window)


def test_median_is_numpy_s_median_bit_for_bit():
    """The stance-load median (summary.median, which avoids numpy.ma's import) against np.median itself on
    odd and even counts, ties, signed zeros, infinities and NaNs of both signs."""
    rng = np.random.default_rng(7)
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 1e-310, 5.0, 5.0])
    cases = [np.array([x]) for x in special] + [np.array([0.0, -0.0]), np.array([-0.0, 0.0]), np.array([np.inf, -np.inf])]
    for n in list(range(1, 40)) + [255, 256, 1001]:
        for _ in range(20):
            values = rng.choice([rng.normal(size=n), rng.integers(-3, 3, size=n).astype(float) * 0.0 + rng.integers(0, 3, size=n)])
            if rng.random() < 0.5:
                values[rng.random(n) < 0.2] = rng.choice(special)
            cases.append(values)
    for x in cases:
        with np.errstate(invalid="ignore"), warnings.catch_warnings():  # inf - inf: both warn, both give NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            want, got = np.float64(np.median(x)), np.float64(median(x))
        assert want.tobytes() == got.tobytes(), (x, want, got)
