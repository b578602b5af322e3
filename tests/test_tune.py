"""`repro tune` (issue 15): bad specs, deterministic suggestions, resume after a kill, overlays."""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from repro.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _spec(**over) -> dict:
    spec = {
        "name": "tiny", "controller": "proposed", "sampler_seed": 3, "trials": 6, "batch": 1,
        "training": {"duration": 1.0, "stats_start": 0.5, "randomize": "nominal", "terrains": ["flat"],
                     "seeds": [10000, 10001]},
        "objective": {"terms": [{"metric": "distance_m", "weight": 1.0}, {"metric": "fell", "weight": -2.0}]},
        "space": {"controller.vmc.k_vx": {"low": 75, "high": 1200},
                  "controller.swing_pd.kd": {"low": 4, "high": 64},
                  "controller.vmc.mass_model": {"choices": ["whole_robot", "trunk"]}},
    }
    for k, v in over.items():
        spec[k] = v
    return spec


def _write(tmp_path: Path, spec: dict, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


# ------------------------------------------------------------------ bad specs: one line, exit 2

BAD = {
    "unknown parameter": ({"space": {"controller.vmc.k_vy": {"low": 1, "high": 2}}},
                          "space: controller.vmc.k_vy: unknown RunConfig field 'k_vy'"),
    "empty range": ({"space": {"controller.vmc.k_vx": {"low": 300, "high": 300}}},
                    "empty range: low 300.0 is not below high 300.0"),
    "unknown controller": ({"controller": "walker"}, "controller: Input should be 'proposed'"),
    "bound outside the field": ({"space": {"controller.vmc.k_vx": {"low": -1, "high": 2, "log": False}}},
                                "controller.vmc.k_vx: -1.0 is not a valid value"),
    "evaluated seed": ({"training": {**_spec()["training"], "seeds": [5, 10000]}}, "seed 5 is below 1000"),
    "unknown metric": ({"objective": {"terms": [{"metric": "speed", "weight": 1}]}}, "unknown metric 'speed'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_one_line_exit_2(tmp_path, case):
    over, fragment = BAD[case]
    path = _write(tmp_path, _spec(**over))
    res = runner.invoke(app, ["tune", str(path), "--out", str(tmp_path / "runs")])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.strip()]
    assert len(lines) == 1, res.output
    assert lines[0].startswith(f"error: {path}") and fragment in lines[0], lines[0]
    assert not (tmp_path / "runs").exists()  # refused before anything is made


def test_unknown_spec_name():
    res = runner.invoke(app, ["tune", "no-such-spec"])
    assert res.exit_code == 2 and "unknown tuning spec 'no-such-spec' (known: " in res.output
    assert "proposed" in res.output and "vmc_fixed_swing" in res.output


def test_shipped_specs_have_the_same_budget():
    from repro.tune.spec import load_spec

    specs = [load_spec(c) for c in ("proposed", "trajectory", "vmc_fixed_swing")]
    assert len({(s.trials, s.runs_per_trial, s.batch, s.training.model_dump_json(), s.objective.model_dump_json())
                for s in specs}) == 1
    assert [s.controller for s in specs] == ["proposed", "trajectory", "vmc_fixed_swing"]
    for s in specs:  # training seeds never evaluated: experiments use seeds below 1000
        assert min(s.training.seeds) >= 1000


# ------------------------------------------------------------------ deterministic suggestions


def _suggestions(tmp_path: Path, spec_data: dict, n: int, db: str, stop_after: int | None = None) -> list[dict]:
    """n trials asked and told with a fixed function of the parameters (no simulation); with stop_after
    the study object is dropped and reloaded from the database midway, as a resumed process would."""
    from repro.tune.spec import TuneSpec
    from repro.tune.study import ask, open_study

    spec = TuneSpec.model_validate(spec_data)
    study = open_study(spec, tmp_path / db)
    out = []
    for i in range(n):
        if stop_after is not None and i == stop_after:
            study = open_study(spec, tmp_path / db)
        t = ask(study, spec)
        out.append(dict(t.params))
        study.tell(t, -abs(math.log(t.params["controller.vmc.k_vx"] / 300.0))
                   - abs(math.log(t.params["controller.swing_pd.kd"] / 16.0)))
    return out


def test_same_spec_and_seed_same_sequence(tmp_path):
    n = 14  # past the 10 random startup trials: the TPE model's suggestions too
    a = _suggestions(tmp_path, _spec(), n, "a")
    b = _suggestions(tmp_path, _spec(), n, "b")
    assert a == b
    resumed = _suggestions(tmp_path, _spec(), n, "c", stop_after=12)
    assert resumed == a  # the sampler is seeded per trial: a reloaded study continues the same sequence
    other = _suggestions(tmp_path, _spec(sampler_seed=4), n, "d")
    assert other[0] != a[0] and other[-1] != a[-1]


def test_changed_spec_refuses_the_old_study(tmp_path):
    from repro.config.files import ConfigError
    from repro.tune.spec import TuneSpec
    from repro.tune.study import open_study

    open_study(TuneSpec.model_validate(_spec()), tmp_path)
    open_study(TuneSpec.model_validate(_spec(trials=50)), tmp_path)  # more trials extend the same study
    with pytest.raises(ConfigError, match="made from another version of the spec"):
        open_study(TuneSpec.model_validate(_spec(sampler_seed=9)), tmp_path)


# ------------------------------------------------------------------ resume after a kill


def _states(db: Path) -> list[tuple[int, str]]:
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT number, state FROM trials ORDER BY number").fetchall()
    except sqlite3.OperationalError:  # the database is being created
        return []
    finally:
        con.close()


def _running_with_params(db: Path) -> bool:
    con = sqlite3.connect(db)
    try:
        return bool(con.execute("SELECT COUNT(*) FROM trials t JOIN trial_params p ON p.trial_id = t.trial_id "
                                "WHERE t.state = 'RUNNING'").fetchone()[0] == 3)
    except sqlite3.OperationalError:
        return False
    finally:
        con.close()


def _complete(db: Path) -> dict[int, tuple]:
    import optuna

    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{db}")
    return {t.number: (t.value, t.params) for t in study.trials if t.state.name == "COMPLETE"}


def test_killed_study_resumes_without_losing_or_duplicating_trials(tmp_path):
    spec = _write(tmp_path, _spec())
    runs, gains = tmp_path / "runs", tmp_path / "gains"
    cmd = [sys.executable, "-m", "repro.cli", "tune", str(spec), "--out", str(runs), "--gains-dir", str(gains), "-j", "1"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    db = runs / ".tune" / "tiny.db"
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:  # kill once 2 trials are complete and the next one runs
            states = _states(db) if db.is_file() else []
            if sum(s == "COMPLETE" for _, s in states) >= 2 and _running_with_params(db):
                break
            if proc.poll() is not None:
                pytest.fail("the study finished before it could be killed")
            time.sleep(0.05)
        else:
            pytest.fail("no running trial after 2 completed ones")
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    states = _states(db)
    killed = [n for n, s in states if s == "RUNNING"]
    before = _complete(db)
    assert len(killed) == 1 and len(before) >= 2 and len(before) < 6

    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "1 interrupted trials retried" in res.stdout
    after = _complete(db)
    assert len(after) == 6  # the requested trials, no more
    assert {n: after[n] for n in before} == before  # completed trials kept as they were
    states = dict(_states(db))
    assert states[killed[0]] == "FAIL" and "RUNNING" not in states.values()
    import optuna

    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{db}")
    retry = [t for t in study.trials if t.user_attrs.get("retry_of") == killed[0]]
    assert len(retry) == 1 and retry[0].state.name == "COMPLETE"
    killed_params = next(t.params for t in study.trials if t.number == killed[0])
    assert retry[0].params == killed_params  # the interrupted point is asked again, not skipped
    # every completed trial's runs are ordinary runs in the store; the overlay is the best trial's parameters
    table = (gains / "tuned-tiny.trials.csv").read_text().splitlines()
    assert len(table) == 1 + 6
    overlay = yaml.safe_load((gains / "tuned-tiny.yaml").read_text())
    best = study.best_trial.params
    assert overlay["controller"]["vmc"]["k_vx"] == best["controller.vmc.k_vx"]
    assert overlay["controller"]["vmc"]["mass_model"] == best["controller.vmc.mass_model"]
    assert overlay["controller"]["swing_pd"] == {"kd": best["controller.swing_pd.kd"]}
    n_runs = len([p for p in (runs / "tune-tiny").iterdir() if p.is_dir() and not p.name.startswith(".")])
    points = {tuple(sorted(t.params.items())) for t in study.trials if t.state.name == "COMPLETE"}
    assert n_runs == 2 * (len(points) + 1)  # + the hand-picked gains on the same 2 training runs
    # the hand-picked objective is that of the schema defaults, recomputed here from their run summaries
    from repro.tune.objective import trial_runs
    from repro.tune.spec import load_spec
    from repro.store.runstore import run_id

    s = load_spec(str(spec))
    summaries = [yaml.safe_load((runs / "tune-tiny" / run_id(r.config) / "summary.json").read_text())
                 for r in trial_runs(s, {})]
    expected = sum(x["distance_m"] - 2.0 * x["fell"] for x in summaries) / 2
    assert all(abs(float(row.split(",")[3]) - expected) < 1e-9 for row in table[1:])


# ------------------------------------------------------------------ overlays in experiments


def test_overlay_is_merged_into_the_experiment_base(tmp_path, monkeypatch):
    from repro.config import experiment as E
    from repro.config import files

    gains = tmp_path / "gains"
    gains.mkdir()
    (gains / "g.yaml").write_text("controller:\n  vmc: {k_vx: 123.0}\n  fixed_swing_foot: [0.01, 0.06]\n")
    monkeypatch.setattr(files, "GAINS_DIR", gains)
    exp = tmp_path / "exp.yaml"
    exp.write_text("name: overlay-test\noverlays: [g]\nbase: {duration: 2.0, controller: {name: vmc_fixed_swing, "
                   "vmc: {k_h: 5000.0}}}\nsweep: {seed: [0]}\n")
    cfg = E.expand(E.load_experiment(str(exp)))[0].config
    assert cfg.controller.vmc.k_vx == 123.0 and cfg.controller.vmc.k_h == 5000.0  # merged, not replaced
    assert cfg.controller.fixed_swing_foot == (0.01, 0.06) and cfg.controller.name == "vmc_fixed_swing"
    exp.write_text("name: overlay-test\noverlays: [nope]\nsweep: {seed: [0]}\n")
    res = runner.invoke(app, ["validate", str(exp)])
    assert res.exit_code == 2 and f"{exp}:2: overlays: unknown overlay 'nope' (known: g)" in res.output


def test_overlay_data_writes_whole_lists():
    from repro.tune.overlay import overlay_data

    d = overlay_data({"controller.fixed_swing_foot.0": 0.02, "controller.stance_pd.kp": 900.0})
    assert d == {"controller": {"fixed_swing_foot": [0.02, 0.05], "stance_pd": {"kp": 900.0}}}


# ------------------------------------------------------------------ the report's side-by-side verdicts


def _comparison(speed: dict[str, float], experiment: str) -> "pd.DataFrame":
    import numpy as np
    import pandas as pd

    rng = np.random.default_rng(0)
    rows = []
    for c, v in speed.items():
        for kind in ("flat", "uneven"):
            for seed in range(10):
                rows.append({"run_id": f"{c}-{kind}-{seed}", "experiment": experiment, "controller": c,
                             "terrain_kind": kind, "seed": seed, "axis_seed": seed, "axis_terrain": kind,
                             "status": "ok", "fell": False, "mean_forward_speed_mps": v + 0.002 * rng.standard_normal(),
                             "roll_rms_deg": 1.0 + 0.01 * rng.standard_normal(),
                             "pitch_rms_deg": 1.0 + 0.01 * rng.standard_normal()})
    return pd.DataFrame(rows)


def test_verdicts_side_by_side_follow_the_runs():
    from repro.report.sensitivity.tuning import compare_verdicts

    hand = _comparison({"proposed": 0.40, "trajectory": 0.30, "vmc_fixed_swing": 0.30}, "controller-comparison")
    tuned = _comparison({"proposed": 0.30, "trajectory": 0.40, "vmc_fixed_swing": 0.30}, "tuned-proposed")
    pairs = {h.id: (h.verdict, t.verdict) for h, t in compare_verdicts(hand, tuned)}
    # proposed 0.10 m/s faster than (i) at hand-picked gains (margin 5 %), 0.10 m/s slower at tuned gains
    assert pairs["flat-speed-vs-i"] == ("supported", "refuted")
    assert pairs["uneven-speed-vs-i"] == ("supported", "refuted")
    # (ii) is 0.10 slower at hand-picked gains and equal at tuned gains: an effect below the margin is refuted
    assert pairs["flat-speed-vs-ii"] == ("supported", "refuted")
    # roll and pitch within 0.03 deg of each other in both: "similar orientation" (band 0.5 deg) supported
    assert pairs["flat-orientation-similar-to-ii"] == ("supported", "supported")


@pytest.mark.parametrize("controller", ["proposed", "trajectory", "vmc_fixed_swing"])
def test_committed_overlay_is_the_best_trial_and_reaches_the_evaluation(controller):
    import pandas as pd

    from repro.config.experiment import expand, load_experiment
    from repro.tune.spec import get_path, load_spec

    gains = ROOT / "experiments" / "gains"
    trials = pd.read_csv(gains / f"tuned-{controller}.trials.csv")
    spec = load_spec(controller)
    assert len(trials) == spec.trials and trials.number.is_unique
    best = trials.loc[trials.value.idxmax()]
    runs = expand(load_experiment(f"tuned-{controller}"))
    assert len(runs) == 60 and {r.config.seed for r in runs} == set(range(30))  # held out: no training seed
    data = runs[0].config.model_dump(mode="json")
    assert data["controller"]["name"] == controller
    for path in spec.space:
        assert get_path(data, path) == best[f"param:{path}"], path
    imp = pd.read_csv(gains / f"tuned-{controller}.importance.csv")
    assert set(imp.param) == set(spec.space) and abs(imp.importance.sum() - 1.0) < 1e-6


def test_an_overlay_applies_to_its_own_controller_only(tmp_path):
    """A tuned overlay names its controller: over another controller's base, or in an experiment that varies the
    controller (every point would get these gains), it is one error line naming the overlay."""
    from repro.config.experiment import load_experiment
    from repro.config.files import ConfigError

    cases = {
        "other-base": "name: other-base\noverlays: [tuned-proposed]\nbase: {controller: {name: trajectory}}\n",
        "swept": "name: swept\noverlays: [tuned-proposed]\nsweep: {controller.name: [proposed, trajectory]}\n",
    }
    for name, text in cases.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match="'tuned-proposed' is for controller proposed"):
            load_experiment(str(path))
    ok = tmp_path / "ok.yaml"
    ok.write_text("name: ok\noverlays: [tuned-proposed]\nsweep: {seed: [0, 1]}\n")
    assert load_experiment(str(ok)).base.controller.name == "proposed"  # the overlay names it
