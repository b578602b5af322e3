"""Issue 19: the zip and one-at-a-time sweep forms, composed with the product sweep; the folded
gain-sensitivity and terrain-scale experiments define the same runs as the files they replace."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from repro.config.experiment import expand, grid_size, load_experiment, with_overrides
from repro.config.files import ConfigError
from repro.config.schema import RunConfig
from repro.store.runstore import run_id

DEFAULTS = RunConfig().controller  # the schema's gains: the reference of the gain sensitivity
GAIN_PATHS = ("vmc.k_vx", "vmc.k_h", "vmc.k_vz", "vmc.k_psi_y", "vmc.k_omega_y", "vmc.k_omega_z", "swing_pd.kp",
              "swing_pd.kd")


def _gain(controller, path: str) -> float:
    section, name = path.split(".")
    return getattr(getattr(controller, section), name)


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_zip_varies_paths_together_and_composes_with_the_sweep(tmp_path):
    exp = load_experiment(str(_write(tmp_path, "zipped", (
        "name: zipped\nbase: {terrain: {kind: uneven}}\n"
        "zip: {terrain.size_x: [10.0, 20.0, 30.0], terrain.size_y: [11.0, 21.0, 31.0]}\n"
        "sweep: {seed: [0, 1]}\n"))))
    runs = expand(exp)
    assert grid_size(exp) == len(runs) == 3 * 2
    pairs = {(r.config.terrain.size_x, r.config.terrain.size_y, r.config.seed) for r in runs}
    assert pairs == {(x, x + 1.0, s) for x, s in itertools.product((10.0, 20.0, 30.0), (0, 1))}
    assert all(set(r.axes) == {"seed", "terrain.size_x", "terrain.size_y"} for r in runs)


def test_one_at_a_time_varies_each_path_alone_with_the_base_once(tmp_path):
    exp = load_experiment(str(_write(tmp_path, "oat", (
        "name: oat\nsweep: {seed: [0, 1, 2]}\n"
        "one_at_a_time: {controller.vmc.k_vx: [100.0, 200.0], controller.swing_pd.kd: {times: [0.25]}}\n"))))
    runs = expand(exp)
    assert grid_size(exp) == len(runs) == 3 * (1 + 2 + 1)
    k_vx, kd = DEFAULTS.vmc.k_vx, DEFAULTS.swing_pd.kd
    seen = sorted((r.config.controller.vmc.k_vx, r.config.controller.swing_pd.kd) for r in runs if r.config.seed == 0)
    assert seen == sorted([(k_vx, kd), (100.0, kd), (200.0, kd), (k_vx, kd * 0.25)])
    # every run reports every one-at-a-time path, at the base value where it does not vary it
    ref = [r for r in runs if r.config.seed == 1 and r.config.controller == DEFAULTS]
    assert len(ref) == 1 and ref[0].axes == {"seed": 1, "controller.vmc.k_vx": k_vx, "controller.swing_pd.kd": kd}


def test_all_three_forms_are_one_product(tmp_path):
    exp = load_experiment(str(_write(tmp_path, "all-forms", (
        "name: all-forms\nsweep: {seed: [0, 1], terrain: [flat, uneven]}\n"
        "zip: {swing.mu: [0.0, 0.05], swing.step_length: [0.2, 0.25]}\n"
        "one_at_a_time: {controller.vmc.k_h: {times: [0.5, 2]}}\n"))))
    runs = expand(exp)
    assert grid_size(exp) == len(runs) == (2 * 2) * 2 * 3
    assert len({run_id(r.config) for r in runs}) == len(runs)


def test_overrides_reach_every_form():
    exp = with_overrides(load_experiment("gain-sensitivity"), seeds=2,
                         sets=["one_at_a_time.controller.vmc.k_h={times: [3]}", "sweep.terrain=[flat]"])
    assert grid_size(exp) == len(expand(exp)) == 2 * (1 + 2 * 7 + 1)
    assert {r.config.controller.vmc.k_h for r in expand(exp)} == {DEFAULTS.vmc.k_h, 3 * DEFAULTS.vmc.k_h}
    exp = with_overrides(load_experiment("terrain-scale"), sets=["zip.terrain.size_x=[8.0, 9.0]",
                                                                 "zip.terrain.size_y=[8.0, 9.0]"])
    assert {r.config.terrain.size_x for r in expand(exp)} == {8.0, 9.0}
    with pytest.raises(ConfigError, match="zip: every zip axis needs the same number of values"):
        with_overrides(load_experiment("terrain-scale"), sets=["zip.terrain.size_x=[8.0]"])


def test_gain_sensitivity_is_one_gain_at_a_time_around_the_schema_defaults():
    runs = expand(load_experiment("gain-sensitivity"))
    assert len(runs) == 2 * 5 * (1 + 2 * len(GAIN_PATHS))
    variants: dict[str, set[float]] = {p: set() for p in GAIN_PATHS}
    for r in runs:
        changed = [p for p in GAIN_PATHS if _gain(r.config.controller, p) != _gain(DEFAULTS, p)]
        assert len(changed) <= 1
        for p in changed:
            variants[p].add(_gain(r.config.controller, p) / _gain(DEFAULTS, p))
    assert variants == {p: {0.5, 2.0} for p in GAIN_PATHS}


# The files the folded experiments replace (as they were before issue 19), two of them: the same
# resolved configs give the same run ids.
OLD_K_H = """name: old-gain-sensitivity-k_h
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  controller.vmc.k_h: [2000, 8000]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
"""
OLD_SCALE_10 = """name: old-terrain-scale-10
base:
  duration: 20.0
  controller: {name: proposed}
  terrain: {kind: uneven, size_x: 10.0, size_y: 10.0}
sweep:
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  seed: [0, 1, 2]
"""


def test_folded_experiments_keep_the_run_ids(tmp_path):
    gains = {run_id(r.config) for r in expand(load_experiment("gain-sensitivity"))}
    old = {run_id(r.config) for r in expand(load_experiment(str(_write(tmp_path, "old-k-h", OLD_K_H))))}
    assert len(old) == 20 and old <= gains
    scale = {run_id(r.config) for r in expand(load_experiment("terrain-scale"))}
    old = {run_id(r.config) for r in expand(load_experiment(str(_write(tmp_path, "old-10", OLD_SCALE_10))))}
    assert len(old) == 18 and old <= scale
    assert len(scale) == 4 * 18


def test_the_run_limit_counts_every_form(tmp_path):
    path = _write(tmp_path, "big", "name: big\nsweep: {seed: [0, 1, 2]}\n"
                                   "one_at_a_time: {controller.vmc.k_vx: [1.0, 2.0, 3.0]}\n")
    with pytest.raises(ConfigError, match=r":2: sweep: 12 runs \(3 seed x 4 one-at-a-time points\), more than the "
                                          r"limit of 10"):
        load_experiment(str(path), max_runs=10)
    assert len(expand(load_experiment(str(path), max_runs=12), max_runs=12)) == 12


def _validated_in_full(exp) -> list[RunConfig]:
    """The reference of _expand's seed path: every point's config validated from its own data."""
    import json

    from repro.config.experiment import set_dotted, sweep_points
    from repro.config.randomize import with_drawn_conditions

    base = json.dumps(exp.base.model_dump(mode="json"))
    out = []
    for point in sweep_points(exp):
        data = json.loads(base)
        for axis, value in point.items():
            set_dotted(data, axis, value)
        out.append(with_drawn_conditions(RunConfig.model_validate(data)))
    return out


def test_points_that_differ_in_their_seed_are_the_fully_validated_configs(tmp_path):
    """_expand validates a point once per rest of it and sets the seed on a copy: on every shipped
    experiment (seeds with controllers, heights, gains, engines, pushes), a seed sweep with --seeds and
    --set, a seed in a zip, and seeds that are not plain (refused or coerced as full validation does),
    the same configs, dumps and run ids as validating each point."""
    import repro.config.experiment as experiment
    from repro.config.files import EXPERIMENTS_DIR

    exps = [load_experiment(str(p)) for p in sorted(EXPERIMENTS_DIR.glob("*.yaml"))]
    exps.append(with_overrides(load_experiment("terrain-sweep"), seeds=7, sets=["swing.step_length=0.15"]))
    exps.append(load_experiment(str(_write(tmp_path, "zipped", "name: zipped\nbase: {randomize: nominal, duration: 2.0, terrain: {kind: uneven}}\n"
                                           "zip: {seed: [3, 4, 5], terrain.height: [0.2, 0.25, 0.3]}\n"
                                           "sweep: {controller.name: [proposed, trajectory]}\n"))))
    exps.append(load_experiment(str(_write(tmp_path, "floats", "name: floats\nbase: {duration: 2.0}\nsweep: {seed: [1.0, 2, 3]}\n"))))
    n = 0
    for exp in exps:
        experiment._EXPANDED.clear()
        fast, full = [r.config for r in expand(exp)], _validated_in_full(exp)
        assert len(fast) == len(full) > 0, exp.name
        for a, b in zip(fast, full):
            assert repr(a) == repr(b) and a.model_dump(mode="json") == b.model_dump(mode="json"), exp.name
            assert run_id(a) == run_id(b)
        n += len(fast)
    assert n > 3000
    with pytest.raises(ConfigError, match="seed"):  # a boolean is not a seed, as full validation says
        expand(load_experiment(str(_write(tmp_path, "bad", "name: bad\nbase: {duration: 2.0}\nsweep: {seed: [1, true]}\n"))))


@pytest.mark.parametrize("forms, message", [
    ("sweep: {seed: [1, 2], duration: [2.0, -1.0]}", r"sweep point \(seed=1, duration=-1.0\): duration"),  # the first bad point
    ("sweep: {seed: [1, 2], duration: [2020-01-01]}", r"sweep point \(seed=1, duration=datetime.date"),  # a YAML date
    ("sweep: {seed: [1], duration: [2, 2.0]}", "are the same run"),  # two rests, one resolved config
    ("sweep: {seed: [999999], duration: [2.0]}", "is a training seed"),
])  # fmt: skip
def test_a_point_with_a_plain_seed_is_refused_as_validating_it_whole_refuses_it(tmp_path, forms, message):
    """The seed path's errors: a bad rest of a point, a value JSON cannot write (validated whole), two
    points that are one run, a seed of `repro tune`'s: each a one-line ConfigError naming the point."""
    with pytest.raises(ConfigError, match=message):
        expand(load_experiment(str(_write(tmp_path, "bad", f"name: bad\nbase: {{duration: 4.0}}\n{forms}\n"))))
