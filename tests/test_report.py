"""The report: built from a few short real runs; figures have the right panels and series; claims
give the known verdict on synthetic summaries; two builds on the same runs are identical."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from repro.config.schema import RunConfig
from repro.report import figures as F
from repro.report.build import build_report
from repro.report.claims import (
    INCONCLUSIVE, NO_DATA_VERDICT, REFUTED, SUPPORTED, ClaimError, evaluate_claims, load_claims,
)  # fmt: skip
from repro.report.data import CONTROLLERS, load_runs
from repro.report.stats import bootstrap_ci, bootstrap_diff
from repro.store.execute import execute_run, write_experiment_summary
from repro.store.runstore import RunStore, run_id

CTRLS = list(CONTROLLERS)
DURATION, STATS_START = 2.0, 0.5


def _run(store: RunStore, experiment: str, axes: dict, **cfg) -> str:
    c = RunConfig.model_validate({"duration": DURATION, "stats_start": STATS_START, **cfg})
    s = execute_run(experiment, c.model_dump(mode="json"), str(store.root), axes)
    assert s["status"] in ("ok", "fell"), s.get("error")
    return run_id(c)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    store = RunStore(root)
    ids: dict[str, set[str]] = {"controller-comparison": set(), "terrain-sweep": set()}
    for ctrl in CTRLS:
        for terrain in ("flat", "uneven"):
            ids["controller-comparison"].add(_run(
                store, "controller-comparison", {"controller.name": ctrl, "terrain": terrain, "seed": 0},
                controller={"name": ctrl}, terrain=terrain, seed=0,
            ))  # fmt: skip
        for h in (0.20, 0.30):
            ids["terrain-sweep"].add(_run(
                store, "terrain-sweep", {"controller.name": ctrl, "terrain.height": h, "seed": 0},
                controller={"name": ctrl}, terrain={"kind": "uneven", "height": h}, seed=0,
            ))  # fmt: skip
    for exp, expected in ids.items():
        write_experiment_summary(store, exp, expected)
    return root


@pytest.fixture(scope="module")
def data(runs):
    return load_runs(runs)


def _labels(ax) -> list[str]:
    return [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def test_data_lists_missing_with_command(data, runs):
    assert data.has("controller-comparison") and data.has("terrain-sweep")
    missing = {m.command for m in data.missing}
    assert f"repro run stop-time --out {runs}" in missing
    assert any("terrain-sweep" in n and "sweep points" in n for n in data.notes)


def test_fig6_panels_and_one_series_per_controller(data):
    fr = F.fig6_orientation(data, seed=0)
    axes = np.asarray(fr.fig.axes).reshape(4, 3)
    for ax in axes[:, :2].flat:
        names = [lab for lab in _labels(ax) if lab in CONTROLLERS.values()]
        assert sorted(names) == sorted(CONTROLLERS.values())
    assert [a.get_ylabel() for a in axes[:, 0]] == ["roll [deg]", "pitch [deg]", "yaw [deg]", "forward velocity [m/s]"]
    assert "flat" in axes[0, 0].get_title() and "uneven" in axes[0, 1].get_title() and "seed 0" in axes[0, 0].get_title()
    # (c) every run: one dot per run at its summary value, and a mean with its CI per terrain x controller
    df = data.summary("controller-comparison")
    for ax, (metric, _) in zip(axes[:, 2], F.EVERY_RUN_ROWS):
        dots = np.concatenate([c.get_offsets()[:, 1] for c in ax.collections if c.get_label() == "_run"])
        expected = df[metric].dropna().to_numpy(dtype=float)
        assert sorted(dots) == pytest.approx(sorted(expected))
        assert len(ax.containers) == df.groupby(["terrain_kind", "controller"])[metric].count().gt(0).sum()
    plt.close(fr.fig)


def test_sweep_figure_panels_and_series(data):
    fr = F.fig_sweep(data)
    assert len(fr.fig.axes) == 4
    df = data.summary("terrain-sweep")
    for ax, (metric, _) in zip(fr.fig.axes, F.SWEEP_METRICS):
        assert len(ax.containers) == len(CTRLS)  # one errorbar series per controller
        dots = [c.get_offsets()[:, 1] for c in ax.collections if c.get_label() == "_run"]
        from repro.report.stats import metric_values

        v = metric_values(df, metric)
        assert sorted(np.concatenate(dots)) == pytest.approx(sorted(v[np.isfinite(v)]))  # every run drawn
        assert sorted(c.get_label() for c in ax.containers) == sorted(CONTROLLERS.values())
        assert "[" in ax.get_ylabel()
        x = ax.containers[0].lines[0].get_xdata()
        assert min(x) == pytest.approx(0.20, abs=0.03) and max(x) == pytest.approx(0.30, abs=0.03)  # controllers offset
    est = F.sweep_estimates(data)
    assert set(est.controller) == set(CTRLS) and len(est) == 6
    plt.close(fr.fig)


def test_fig4_analytic_and_measured(data):
    fr = F.fig4_swing(data)
    axes = fr.fig.axes
    assert len(axes) == 7
    labels = _labels(axes[0])
    assert any("1/20" in lab for lab in labels) and any("μ = 0" in lab for lab in labels)
    assert any("measured" in lab for lab in labels)  # overlay from the stored run
    # the analytic mu = 1/20 curve: x velocity is zero in the stop time
    vel = next(ln for ln in axes[3].get_lines() if "1/20" in ln.get_label())
    t, v = vel.get_xdata(), vel.get_ydata()
    assert np.all(v[t < 0.5 * 0.05 * 0.5] == 0.0)
    plt.close(fr.fig)


def test_fig5_snapshots_or_a_note(data):
    fr = F.fig5_snapshots(data)
    if fr.fig is None:
        assert fr.notes and "OpenGL" in fr.notes[0]
        return
    assert len(fr.fig.axes) == 2
    for ax in fr.fig.axes:
        img = ax.get_images()[0].get_array()
        assert img.shape[2] == 3 and np.asarray(img).std() > 1.0  # a picture, not a blank frame
    plt.close(fr.fig)


def test_build_twice_identical(runs, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    ra = build_report(runs, a)
    rb = build_report(runs, b)
    assert ra.report.is_file() and set(F_NAMES) <= set(ra.figures)  # + fig5_snapshots where GL works
    for sub in ("tables",):
        files = sorted(p.relative_to(a) for p in (a / sub).iterdir())
        assert files and files == sorted(p.relative_to(b) for p in (b / sub).iterdir())
        for f in files:
            assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert ra.report.read_text() == rb.report.read_text()
    for name in F_NAMES:
        for ext in ("png", "svg"):
            assert (a / "figures" / f"{name}.{ext}").read_bytes() == (b / "figures" / f"{name}.{ext}").read_bytes()
    md = ra.report.read_text()
    assert "## Missing runs" in md and "repro run stop-time" in md
    assert "A-foot" in md  # assumptions register
    assert "no data" in {c.verdict for c in ra.claims}
    assert "### Verdict by foot half-width" in md and (a / "tables" / "claims_by_foot.csv").is_file()
    assert "margin (reason)" in md and "not supported" not in md


def test_comparison_table_counts_modes():
    from repro.report.data import RunsData
    from repro.report.tables import comparison_table

    roll = {"proposed": [0.14, 0.15, 0.13, 0.14, 0.16], "trajectory": [0.14, 0.2, 0.33, 5.6, 5.75]}
    rows = [{"controller": c, "terrain_kind": "flat", "terrain_height": np.nan, "seed": s, "roll_rms_deg": v,
             "fell": False} for c, vs in roll.items() for s, v in enumerate(vs)]
    data = RunsData(Path("."), summaries={"controller-comparison": pd.DataFrame(rows)})
    df, md = comparison_table(data)
    line = next(ln for ln in md.splitlines() if ln.startswith("| roll RMS"))
    assert "2 modes: 3 runs ≈0.22, 2 runs ≈5.7" in line and line.count("modes") == 1
    cell = df[(df.metric == "roll_rms_deg") & (df.controller == "trajectory")].iloc[0]
    assert cell.modes == "2 modes: 3 runs ≈0.22, 2 runs ≈5.7"


F_NAMES = ("fig4_swing_trajectory", "fig6_orientation_velocity", "fig_terrain_sweep")


# --- claims on synthetic summaries ---


def _synthetic() -> dict[str, pd.DataFrame]:
    rows = []
    for seed in range(5):
        e = 0.002 * (seed - 2)
        rows += [
            dict(controller="proposed", terrain_kind="flat", seed=seed, speed=0.40 + e, roll=1.00 + e, fell=False),
            dict(controller="trajectory", terrain_kind="flat", seed=seed, speed=0.30 + e, roll=1.10 + e, fell=False),
            # overlaps with proposed in speed: spread larger than the difference
            dict(controller="vmc_fixed_swing", terrain_kind="flat", seed=seed, speed=0.41 + 10 * e, roll=1.002 + e,
                 fell=seed < 3),
        ]  # fmt: skip
    df = pd.DataFrame(rows)
    return {"cmp": df}


def _claim(kind: str, metric: str, b: dict | None = None, **extra) -> dict:
    check = {"experiment": "cmp", "metric": metric, "kind": kind, "where": {"terrain_kind": "flat"},
             "a": {"controller": "proposed"}, **extra}  # fmt: skip
    if b is not None:
        check["b"] = b
    return {"id": f"{kind}-{metric}", "checks": [check]}


@pytest.mark.parametrize(
    "claim, verdict",
    [
        (_claim("greater", "speed", {"controller": "trajectory"}, margin_rel=0.05), SUPPORTED),
        (_claim("less", "speed", {"controller": "trajectory"}, margin_rel=0.05), REFUTED),  # the opposite
        # paired differences -0.01 - 9e: mean -0.01, interval [-0.045, 0.025] straddles the 0.0205 margin
        (_claim("greater", "speed", {"controller": "vmc_fixed_swing"}, margin_rel=0.05), INCONCLUSIVE),
        (_claim("less", "roll", {"controller": "trajectory"}, margin_rel=0.05), SUPPORTED),
        (_claim("similar", "roll", {"controller": "vmc_fixed_swing"}, margin=0.05), SUPPORTED),
        (_claim("similar", "roll", {"controller": "trajectory"}, margin=0.05), REFUTED),
        (_claim("similar", "roll", {"controller": "trajectory"}, margin_rel=0.5), SUPPORTED),
        (_claim("at_most", "fell", value=0.0), INCONCLUSIVE),  # 0/5 falls: Wilson [0, 0.43] reaches above 0
        (_claim("at_most", "fell", value=0.5), SUPPORTED),
        (_claim("at_least", "speed", value=0.5), REFUTED),
        (_claim("greater", "speed", {"controller": "nobody"}), NO_DATA_VERDICT),
        (_claim("less", "speed", {"axis_swing.mu": 0.0}), NO_DATA_VERDICT),  # column not in the runs
    ],
)
def test_claim_verdicts(claim, verdict):
    [r] = evaluate_claims([claim], _synthetic())
    assert r.verdict == verdict, r.checks[0].detail


def test_claim_combination_and_missing_experiment():
    both = {"id": "c", "checks": [_claim("greater", "speed", {"controller": "trajectory"})["checks"][0],
                                  _claim("greater", "speed", {"controller": "vmc_fixed_swing"})["checks"][0]]}
    [r] = evaluate_claims([both], _synthetic())
    assert r.verdict == INCONCLUSIVE and [c.verdict for c in r.checks] == [SUPPORTED, INCONCLUSIVE]
    fall = {"id": "f", "checks": [{"experiment": "cmp", "metric": "fell", "kind": "greater",
                                   "a": {"controller": "vmc_fixed_swing"}, "b": {"controller": "proposed"}}]}
    [r] = evaluate_claims([fall], _synthetic())
    assert r.checks[0].a.mean == pytest.approx(0.6) and r.checks[0].verdict in (SUPPORTED, INCONCLUSIVE)
    gone = {"id": "g", "checks": [{**_claim("less", "speed", {"controller": "trajectory"})["checks"][0],
                                   "experiment": "stop-time"}]}
    [r] = evaluate_claims([gone], _synthetic(), {"stop-time": "repro run stop-time --out X"})
    assert r.verdict == NO_DATA_VERDICT and "repro run stop-time --out X" in r.checks[0].detail


def test_single_run_is_inconclusive():
    df = _synthetic()["cmp"]
    one = {"cmp": df[df.seed == 0]}
    [r] = evaluate_claims([_claim("greater", "speed", {"controller": "trajectory"})], one)
    assert r.verdict == INCONCLUSIVE


def test_claims_file_is_valid_and_rejects_bad(tmp_path):
    from repro.report.build import DEFAULT_CLAIMS

    claims = load_claims(DEFAULT_CLAIMS)
    assert len(claims) >= 10 and any(c["id"] == "stop-time-impact" for c in claims)
    bad = tmp_path / "bad.yaml"
    bad.write_text("claims:\n  - id: x\n    checks:\n      - {experiment: e, metric: m, kind: bigger, a: {}}\n")
    with pytest.raises(ClaimError, match="bigger"):
        load_claims(bad)


def test_bootstrap_deterministic_and_order_free():
    v = [0.3, 0.1, 0.5, 0.2, 0.4]
    a, b = bootstrap_ci(v), bootstrap_ci(v[::-1])
    assert a == b and a.lo < a.mean < a.hi and a.n == 5
    assert bootstrap_ci([1.0]).n == 1 and not bootstrap_ci([1.0]).has_ci
    c = bootstrap_ci([2.0] * 4)
    assert c.lo == c.hi == 2.0
    d = bootstrap_diff([1.0, 1.1, 0.9], [0.0, 0.1, -0.1])
    assert d.mean == pytest.approx(1.0) and d.lo > 0.5


def test_margin_rel_effect_smaller_than_the_margin_is_refuted(tmp_path):
    # proposed 0.40 vs trajectory 0.30: +0.1 at every seed -> supported under a 5 % margin (0.015), and
    # refuted under a 50 % margin (0.15): the whole interval is short of the minimum effect
    [r] = evaluate_claims([_claim("greater", "speed", {"controller": "trajectory"}, margin_rel=0.05)], _synthetic())
    assert r.verdict == SUPPORTED
    strict = _claim("greater", "speed", {"controller": "trajectory"}, margin_rel=0.5)
    [r] = evaluate_claims([strict], _synthetic())
    assert r.verdict == REFUTED and "equivalent within ±0.15" in r.checks[0].detail
    assert r.checks[0].margin == pytest.approx(0.15) and "50 % of |mean(b)|" in r.checks[0].margin_label
    # the file-level default applies to every greater/less check that does not set its own
    path = tmp_path / "c.yaml"
    path.write_text(
        "defaults: {margin_rel: 0.5, margin_reason: test}\nclaims:\n  - id: x\n    checks:\n"
        "      - {experiment: cmp, metric: speed, kind: greater, where: {terrain_kind: flat},"
        " a: {controller: proposed}, b: {controller: trajectory}}\n"
    )
    [r] = evaluate_claims(load_claims(path), _synthetic())
    assert r.verdict == REFUTED and r.checks[0].margin_reason == "test"


def test_report_into_an_unwritable_folder_is_a_one_line_error(tmp_path):
    from typer.testing import CliRunner

    from repro.cli import app

    (tmp_path / "runs").mkdir()
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = CliRunner().invoke(app, ["report", "--runs", str(tmp_path / "runs"), "--out", str(blocker)])
    assert res.exit_code == 2 and res.output.strip().splitlines()[-1].startswith(f"error: --out {blocker}")
