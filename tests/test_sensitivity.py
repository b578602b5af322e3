"""Sensitivity sections (issue 7) from small synthetic summaries: figures have the expected panels and
series, the numbers in each finding equal the data, missing experiments are listed with their command."""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from repro.report import sensitivity as S
from repro.report.build import build_report
from repro.config.schema import RunConfig
from repro.report.data import CONTROLLERS, load_runs

CTRLS = list(CONTROLLERS)
BASE = {"gait": "trot", "status": "ok", "fell": False, "fall_time_s": np.nan, "distance_m": 7.5, "duration_s": 20.0,
        "mean_forward_speed_mps": 0.38, "roll_rms_deg": 0.2, "pitch_rms_deg": 0.1, "contact_slip_mps": 0.02,
        "touchdown_impact_n": -300.0, "touchdown_speed_mps": 0.1, "touchdown_in_stop_fraction": 0.0,
        "touchdown_force_rate_n_per_s": 3e4, "terrain_kind": "flat", "terrain_height": np.nan, "terrain_size_x": np.nan,
        "terrain_size_y": np.nan, "controller": "proposed"}


def _write(root: Path, exp: str, rows: list[dict]) -> None:
    df = pd.DataFrame([{**BASE, "experiment": exp, "run_id": f"{exp}-{i:04d}", **r} for i, r in enumerate(rows)])
    (root / exp).mkdir(parents=True, exist_ok=True)
    df.to_csv(root / exp / "summary.csv", index=False)


def _uneven(h: float = 0.2, size: float = 50.0) -> dict:
    return {"terrain_kind": "uneven", "terrain_height": h, "terrain_size_x": size, "terrain_size_y": size}


def _terrain(kind: str) -> dict:
    return {"terrain_kind": "flat"} if kind == "flat" else _uneven()


def _gain_rows(gains: dict, speed_gain: str = "k_vx", fall_gain: str = "swing_kd") -> list[dict]:
    """Summaries of a one-at-a-time run set: every gain's axis column in every row, at its default except
    for the one gain a variant changes (as repro.config.experiment.expand writes them)."""
    defaults = {f"axis_{g.path}": g.default for g in gains.values()}
    rows = [{"seed": s, "axis_terrain": t, "axis_seed": s, **defaults, **_terrain(t)}
            for t, s in itertools.product(("flat", "uneven"), range(3))]
    for name, g in gains.items():
        for value, t, s in itertools.product(g.values, ("flat", "uneven"), range(3)):
            r = {"seed": s, **defaults, f"axis_{g.path}": value, "axis_terrain": t, "axis_seed": s, **_terrain(t)}
            if name == speed_gain and value > g.default:
                r["mean_forward_speed_mps"] = 0.48
            if name == fall_gain and value > g.default and t == "flat":
                r.update(fell=True, fall_time_s=4.0)
            rows.append(r)
    return rows


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("sens")
    # foot shape: sphere feet, proposed falls in 3/5 on flat and 5/5 on uneven; cylinders 0.03 fall, rest walk
    rows = []
    for c, t, s in itertools.product(CTRLS, ("flat", "uneven"), range(5)):
        fell = c == "proposed" and (t == "uneven" or s < 3)
        rows.append({"controller": c, "seed": s, "fell": fell, "fall_time_s": 2.0 + s if fell else np.nan,
                     "axis_controller.name": c, "axis_terrain": t, "axis_seed": s, **_terrain(t)})
    _write(root, "foot-shape-sphere", rows)
    rows = []
    for w, c, t, s in itertools.product((0.03, 0.05, 0.08, 0.12, 0.20), CTRLS, ("flat", "uneven"), range(3)):
        fell = w == 0.03 and c != "trajectory"
        rows.append({"controller": c, "seed": s, "fell": fell, "fall_time_s": 3.0 if fell else np.nan,
                     "mean_forward_speed_mps": 0.3 + w, "axis_robot.foot.half_width": w, "axis_controller.name": c,
                     "axis_terrain": t, "axis_seed": s, **_terrain(t)})
    _write(root, "foot-shape", rows)
    # stop time: impact falls with mu in the timed gait, rises with it with stance on contact
    _write(root, "stop-time", [{"seed": s, "touchdown_impact_n": (-300.0 - 1000 * mu if not on else -100 + 1000 * mu) + s,
                                "touchdown_in_stop_fraction": float(mu >= 0.1), "axis_swing.mu": mu,
                                "axis_gait.stance_on_contact": on, "axis_controller.name": "proposed", "axis_seed": s}
                               for on, mu, s in itertools.product((False, True), (0.0, 0.05, 0.1, 0.2), range(3))])
    # roll gains: no effect at all
    _write(root, "roll-gains", [{"seed": s, "roll_rms_deg": 0.2 + 0.01 * s, "axis_controller.vmc.k_phi_x": kp,
                                 "axis_controller.vmc.k_omega_x": kw, "axis_terrain": t, "axis_seed": s, **_terrain(t)}
                                for kp, kw, t, s in itertools.product((0.0, 600.0, 1800.0), (0.0, 60.0, 180.0),
                                                                      ("flat", "uneven"), range(3))])
    # mass model: trunk 0.1 m/s slower
    _write(root, "mass-model", [{"controller": c, "seed": s, "axis_controller.vmc.mass_model": m,
                                 "mean_forward_speed_mps": 0.38 - (0.1 if m == "trunk" else 0.0) + 0.001 * s,
                                 "axis_controller.name": c, "axis_terrain": t, "axis_seed": s, **_terrain(t)}
                                for m, c, t, s in itertools.product(("whole_robot", "trunk"), ("proposed", "vmc_fixed_swing"),
                                                                    ("flat", "uneven"), range(3))])
    # terrain scale: the 5 m patch: walked 7.5 m past its 2.5 m edge; 1 fall per height on 10 m (one experiment,
    # the patch sizes a zip axis)
    _write(root, "terrain-scale", [{"seed": s, "fell": size == 10.0 and s == 0,
                                    "fall_time_s": 5.0 if size == 10.0 and s == 0 else np.nan,
                                    "axis_terrain.size_x": size, "axis_terrain.size_y": size, "axis_terrain.height": h,
                                    "axis_seed": s, **_uneven(h, size)}
                                   for size, h, s in itertools.product((50.0, 20.0, 10.0, 5.0),
                                                                       (0.20, 0.22, 0.24, 0.26, 0.28, 0.30), range(3))])
    # gain sensitivity (one experiment, one gain at a time): K_vx x2 +0.1 m/s, swing kd x2 falls always on flat
    _write(root, "gain-sensitivity", _gain_rows(S.gains()))
    # robustness map: trajectory always succeeds; the others fail at 0.03 m and, for (ii), at 0.05 m above 0.24 m
    rows = []
    for h, w, c, s in itertools.product((0.20, 0.22, 0.24, 0.26, 0.28, 0.30), (0.03, 0.05, 0.08, 0.12, 0.20), CTRLS,
                                        range(3)):
        fell = c != "trajectory" and (w == 0.03 or (c == "vmc_fixed_swing" and w == 0.05 and h > 0.245))
        rows.append({"controller": c, "seed": s, "fell": fell, "fall_time_s": 3.0 if fell else np.nan,
                     "axis_terrain.height": h, "axis_robot.foot.half_width": w, "axis_controller.name": c,
                     "axis_seed": s, **_uneven(h)})
    _write(root, "robustness-map", rows)
    # pace: falls in 4/5
    _write(root, "pace-gait", [{"gait": g, "seed": s, "fell": g == "pace" and s < 4,
                                "fall_time_s": 1.5 if g == "pace" and s < 4 else np.nan, "axis_gait.name": g,
                                "axis_seed": s} for g, s in itertools.product(("trot", "pace"), range(5))])
    return root


@pytest.fixture(scope="module")
def data(store):
    return load_runs(store, S.EXPERIMENTS)


def _containers(ax) -> list[str]:
    return [c.get_label() for c in ax.containers if not c.get_label().startswith("_")]


def test_foot_shape(data):
    sec = S.foot_shape(data)
    assert sec.numbers["sphere_fall_flat"] == pytest.approx(0.6) and sec.numbers["sphere_fall_uneven"] == 1.0
    assert "fell in 3/5 runs on flat ground and 5/5 on uneven ground" in sec.finding
    assert "mean fall time 3.0 s on flat" in sec.finding  # (2 + 3 + 4) / 3
    assert sec.numbers["proposed_smallest_safe_width"] == pytest.approx(0.05)
    assert sec.numbers["default_speed_flat"] == pytest.approx(0.38)
    axes = sec.figure.fig.axes
    assert len(axes) == 6 and [a.get_ylabel() for a in axes[:3]] == ["fall rate [-]", "forward speed [m/s]",
                                                                      "roll RMS [deg]"]
    assert sorted(_containers(axes[0])) == sorted(CONTROLLERS.values())
    assert [t.get_text() for t in axes[3].get_xticklabels()][:2] == ["sphere", "0.03"]
    plt.close(sec.figure.fig)


def test_stop_time(data):
    sec = S.stop_time(data)
    assert sec.numbers["impact_mu0_timed"] == pytest.approx(-299.0) and sec.numbers["impact_mu005_timed"] == pytest.approx(-349.0)
    assert sec.numbers["impact_mu0_contact"] == pytest.approx(-99.0) and sec.numbers["impact_mu005_contact"] == pytest.approx(-49.0)
    assert sec.numbers["in_stop_mu005_timed"] == 0.0
    assert "(difference -50 [" in sec.finding
    assert len(sec.figure.fig.axes) == 4 and all(len(_containers(a)) == 2 for a in sec.figure.fig.axes)
    plt.close(sec.figure.fig)


def test_roll_gains_no_effect(data):
    sec = S.roll_gains(data)
    assert sec.numbers["max_abs_d"] == 0.0 and sec.numbers["max_paired"] == 0.0
    assert "within the ±0.05 deg" in sec.finding and "0 of 54 runs fell" in sec.finding
    axes = sec.figure.fig.axes
    assert len(axes) == 2 and all(len(_containers(a)) == 3 for a in axes)
    plt.close(sec.figure.fig)


def test_mass_model(data):
    sec = S.mass_model(data)
    assert sec.numbers["speed_whole_flat"] == pytest.approx(0.381) and sec.numbers["speed_trunk_flat"] == pytest.approx(0.281)
    assert "0.281 [" in sec.finding and "Δ -0.100" in sec.finding
    assert len(sec.figure.fig.axes) == 8
    plt.close(sec.figure.fig)


def test_terrain_scale_reports_leaving_the_patch(data):
    sec = S.terrain_scale(data)
    # no timeseries: a run left the patch when it walked past the edge (distance 7.5 m > 2.5 m - 0.5 m)
    assert sec.numbers["left_5"] == 18 and sec.numbers["left_50"] == 0 and sec.numbers["left_20"] == 0
    assert sec.numbers["fall_rate_10"] == pytest.approx(6 / 18) and sec.numbers["fall_rate_50"] == 0.0
    assert "10 m: falls 6/18" in sec.finding and "left the patch in 18/18 runs" in sec.finding
    axes = sec.figure.fig.axes
    assert len(axes) == 3 and all(len(_containers(axes[0])) == 4 for _ in axes)
    plt.close(sec.figure.fig)


def test_gain_tornado(data):
    sec = S.gain_sensitivity(data)
    assert sec.numbers["max_d_speed"] == pytest.approx(0.1)
    assert "+0.100 m/s (K_vx x2" in sec.finding
    assert "swing kd x2 flat 3/3" in sec.finding and sec.numbers["n_variants_with_falls"] == 1
    axes = sec.figure.fig.axes
    assert len(axes) == 6
    for ax in axes:
        bars = [c for c in ax.containers if c.get_label().startswith("gain")]
        assert len(bars) == 2 and all(len(b) == len(S.gains()) for b in bars)
    labels = [t.get_text() for t in axes[0].get_yticklabels()]
    assert labels[-1].startswith(("K_vx", "swing kd"))  # most influential on top
    plt.close(sec.figure.fig)


def test_robustness_map(data):
    sec = S.robustness_map(data)
    assert sec.numbers["success_trajectory"] == 1.0
    assert sec.numbers["success_proposed"] == pytest.approx(4 / 5)
    assert sec.numbers["success_vmc_fixed_swing"] == pytest.approx(1 - (18 + 9) / 90)
    assert "(ii) VMC + fixed swing [15] succeeded in 63/90 runs (in every run from half-width 0.08 m up" in sec.finding
    axes = [a for a in sec.figure.fig.axes if a.get_images()]
    assert len(axes) == 3
    grid = np.asarray(axes[2].get_images()[0].get_array())
    assert grid.shape == (5, 6) and grid[0].max() == 0.0 and list(grid[1]) == [1, 1, 1, 0, 0, 0]
    plt.close(sec.figure.fig)


def test_pace_gait(data):
    sec = S.pace_gait(data)
    assert sec.numbers["fall_rate_pace"] == pytest.approx(0.8) and sec.numbers["fall_rate_trot"] == 0.0
    assert "pace fell in 4/5 runs (mean fall time 1.5 s)" in sec.finding
    plt.close(sec.figure.fig)


def test_missing_experiments_listed_with_command(tmp_path):
    res = S.build_sensitivity(tmp_path / "empty", tmp_path / "f", tmp_path / "t")
    assert not any(s.has_data for s in res.sections)
    cmds = {m.command for m in res.missing}
    for exp in ("foot-shape", "roll-gains", "terrain-scale", "gain-sensitivity", "robustness-map", "pace-gait"):
        assert f"repro run {exp} --out {tmp_path / 'empty'}" in cmds
    md = S.sections_markdown(res)
    assert "not built" in md and f"repro run pace-gait --out {tmp_path / 'empty'}" in md
    _, fmd = S.findings_markdown(res)
    assert fmd.count("no data: `repro run") == len(S.SECTIONS)


def test_report_has_sections_findings_and_claims(store, tmp_path, monkeypatch):
    from repro.report import figures as F

    def quick_save(fig, folder, name):  # rendering PNG + SVG is the slow part, and is tested elsewhere
        folder.mkdir(parents=True, exist_ok=True)
        paths = [folder / f"{name}.png", folder / f"{name}.svg"]
        for p in paths:
            p.write_bytes(b"")
        return paths

    monkeypatch.setattr(F, "save", quick_save)
    res = build_report(store, tmp_path / "report")
    text = res.report.read_text()
    assert "## Sensitivity: what the results depend on" in text and "### Findings: what the results depend on" in text
    for name in ("fig_sens_foot_shape", "fig_sens_gain_tornado", "fig_sens_robustness_map", "fig_sens_pace_gait"):
        assert (tmp_path / "report" / "figures" / f"{name}.png").is_file() and name in text
    assert (tmp_path / "report" / "tables" / "findings.csv").is_file()
    verdicts = {c.id: c.verdict for c in res.claims}
    assert verdicts["finding-roll-gains-no-effect"] == "supported"
    assert verdicts["finding-point-feet-fall"] == "inconclusive"  # 3/5: CI reaches below 0.5
    assert verdicts["finding-trunk-mass-slower"] == "supported"
    assert verdicts["pace-keeps-balance"] == "inconclusive"  # 4/5 falls: Wilson [0.38, 0.96] straddles 0.5


def test_gain_section_reads_gains_from_the_experiment_and_schema(tmp_path):
    """Change an experiment value (K_vx's base) and the factors: the section finds the runs at the new values
    and its labels follow; the gains the experiment leaves alone keep the schema's defaults."""
    from repro.config.schema import ExperimentConfig, RunConfig

    exp = ExperimentConfig.model_validate({
        "name": "gain-sensitivity", "base": {"controller": {"vmc": {"k_vx": 400.0}}},
        "sweep": {"terrain": ["flat", "uneven"], "seed": [0, 1, 2]},
        "one_at_a_time": {"controller.vmc.k_vx": {"times": [0.5, 3]}, "controller.swing_pd.kd": {"times": [0.5, 3]}}})
    named = S.gains(exp)
    assert list(named) == ["k_vx", "swing_kd"]
    assert named["k_vx"].default == 400.0 and named["k_vx"].values == (200.0, 1200.0)
    kd = RunConfig().controller.swing_pd.kd
    assert named["swing_kd"].default == kd and named["swing_kd"].values == (0.5 * kd, 3 * kd)
    _write(tmp_path, "gain-sensitivity", _gain_rows(named))
    sec = S.gain_sensitivity(load_runs(tmp_path, S.EXPERIMENTS), exp)
    assert "K_vx x3 (1200)" in sec.table[1] and f"swing kd x0.5 ({0.5 * kd:g})" in sec.table[1]
    assert set(sec.table[0].value) == {200.0, 1200.0, 0.5 * kd, 3 * kd} and set(sec.table[0].runs) == {3}
    assert "+0.100 m/s (K_vx x3" in sec.finding and "swing kd x3 flat 3/3" in sec.finding
    assert "multiplied by 0.5 or 3" in sec.figure.caption and "over 3 seeds" in sec.figure.caption
    ticks = [t.get_text() for t in sec.figure.fig.axes[0].get_yticklabels()]
    assert sorted(ticks) == sorted(["K_vx (400)", f"swing kd ({kd:g})"])
    plt.close(sec.figure.fig)


def test_captions_take_terrain_patch_and_duration_from_the_runs(data):
    from repro.config.schema import UnevenTerrain
    from repro.report.sensitivity.common import durations_words, patch_words, terrains

    df = pd.DataFrame([{**BASE, **_uneven(0.25, 20.0), "duration_s": 12.0}, {**BASE, "duration_s": 12.0}])
    assert terrains(df) == (("flat", "flat"), ("uneven", "uneven 0.25 m"))
    assert patch_words(df) == "20 m patch" and durations_words(df) == "12"
    default = UnevenTerrain.model_fields["size_x"].default
    df = pd.DataFrame([{**BASE, **_uneven(0.2, default)}])
    assert patch_words(df) == f"{default:g} m patch, the Webots default"
    sec = S.robustness_map(data)  # the fixture: 20 s runs on the default patch
    assert f"{default:g} m patch, the Webots default" in sec.figure.caption and "in the 20 s run" in sec.figure.caption
    plt.close(sec.figure.fig)
    sec = S.roll_gains(data)  # the default of the grid comes from the schema
    vmc = RunConfig().controller.vmc
    assert f"(default {vmc.k_phi_x:g} / {vmc.k_omega_x:g})" in sec.figure.caption and "3 x 3 grid" in sec.figure.caption
    plt.close(sec.figure.fig)


def test_coverage_counts_the_one_at_a_time_points(tmp_path):
    """A store with only the reference runs of gain-sensitivity: the note counts the experiment's points
    (sweep grid x one-at-a-time variants) and names the values without runs."""
    from repro.config.experiment import expand, load_experiment

    named = S.gains()
    rows = [dict(r, seed=s, axis_seed=s) for r in _gain_rows(named) for s in range(5) if r["seed"] == 0]
    _write(tmp_path, "gain-sensitivity", [r for r in rows if all(r[f"axis_{g.path}"] == g.default
                                                                 for g in named.values())])
    notes = [n for n in load_runs(tmp_path, S.EXPERIMENTS).notes if n.startswith("gain-sensitivity:")]
    total = len(expand(load_experiment("gain-sensitivity")))
    k_vx = named["k_vx"]
    assert len(notes) == 1 and f"10 of the {total} sweep points" in notes[0]
    assert f"controller.vmc.k_vx = {k_vx.values[0]}, {k_vx.values[1]}" in notes[0]
