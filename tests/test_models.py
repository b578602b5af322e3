"""A compiled model reused across runs (repro.sim.models), from memory or from the disk cache, equals a
fresh compile, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from repro.config.experiment import expand, load_experiment
from repro.config.schema import RunConfig
from repro.sim import models
from repro.sim.episode import run_episode


def _fields(m) -> dict[str, np.ndarray]:
    """Every array of the model, and of its options, statistics and visual settings."""
    out = {}
    for owner, prefix in ((m, ""), (m.opt, "opt."), (m.stat, "stat."), (m.vis, "vis.")):
        for name in dir(owner):
            if name.startswith("_"):
                continue
            try:
                value = getattr(owner, name)
            except Exception:  # properties that need arguments or are not readable
                continue
            if isinstance(value, (np.ndarray, float, int)):
                out[prefix + name] = np.asarray(value)
    return out


@pytest.fixture(autouse=True)
def model_folder(tmp_path, monkeypatch):
    """Each test its own disk cache: a structure's first use compiles."""
    monkeypatch.setenv("REPRO_MODEL_CACHE", str(tmp_path / "models"))
    models.clear_cache()
    return tmp_path / "models"


def _differ(a, b) -> list[str]:
    fa, fb = _fields(a), _fields(b)
    assert fa.keys() == fb.keys()
    return [k for k in fb if not np.array_equal(fa[k], fb[k], equal_nan=fa[k].dtype.kind == "f")]


def _cfg(terrain, seed: int = 0, **extra) -> RunConfig:
    return RunConfig.model_validate({"terrain": terrain, "seed": seed, "duration": 1.0, "stats_start": 0.25} | extra)


# one structure, heights changing from run to run (flat is the uneven grid at zero amplitude); a 1.5 m
# field, whose z range exceeds the hfield base (the bounding sphere takes the other branch); the plane
SEQUENCE = [
    _cfg({"kind": "uneven"}, 0), _cfg({"kind": "uneven", "height": 0.3}, 7), _cfg("flat", 3),
    _cfg({"kind": "uneven", "height": 1.5, "flat_start": 0.0}, 2), _cfg({"kind": "uneven", "height": 0.22}, 11),
    _cfg("flat", 5), _cfg("plane", 1), _cfg("plane", 2),
]  # fmt: skip


def test_reused_model_equals_a_fresh_compile_in_every_array():
    models.clear_cache()
    for cfg in SEQUENCE:
        reused, terrain = models.scene_model(cfg)
        fresh, fresh_terrain = models.compile_scene(cfg)
        differ = _differ(reused, fresh)
        assert differ == [], f"{cfg.terrain.kind} seed {cfg.seed}: {differ}"
        if fresh_terrain.heights is not None:
            assert np.array_equal(terrain.heights, fresh_terrain.heights)
        assert (terrain.plane_height, terrain.start_height) == (fresh_terrain.plane_height, fresh_terrain.start_height)


def test_the_copy_is_private_and_the_cache_is_bounded():
    models.clear_cache()
    cfg = SEQUENCE[0]
    m1, _ = models.scene_model(cfg)
    m1.body_mass[:] *= 2.0  # what the drawn conditions do to a run's model
    m2, _ = models.scene_model(cfg)
    assert not np.array_equal(m1.body_mass, m2.body_mass)
    for k in range(models.CACHE_SIZE + 2):  # more structures than the cache keeps (PGS iterations: no compile cost)
        physics = cfg.physics.model_copy(update={"solver": "PGS", "iterations": 1 + k})
        models.scene_model(cfg.model_copy(update={"physics": physics}))
    assert len(models._cache) == models.CACHE_SIZE


def _randomized() -> list[RunConfig]:
    """Runs with drawn conditions (friction, masses, centre of mass, motors, latency, start pose), uneven and flat."""
    out = []
    for name in ("terrain-sweep", "latency"):
        runs = expand(load_experiment(name))
        out += [r.config.model_copy(update={"duration": 1.0, "stats_start": 0.25}) for r in runs[:: len(runs) // 2][:2]]
    assert all(c.randomize is not None for c in out)
    return out


@pytest.mark.parametrize("cfg", [SEQUENCE[0], SEQUENCE[1], SEQUENCE[2], SEQUENCE[6], *_randomized()],
                         ids=lambda c: f"{c.terrain.kind}-{c.seed}-{'randomized' if c.randomize else 'nominal'}")  # fmt: skip
def test_an_episode_on_a_reused_model_equals_one_on_a_fresh_build(cfg):
    models.clear_cache()
    fresh = run_episode(cfg)  # compiles the structure
    other = cfg.model_copy(update={"seed": cfg.seed + 100})  # same structure, other heights and start
    run_episode(other)
    models._cache[models.structure_key(cfg)] = models._entry(*models.compile_scene(other))  # pristine: other's
    reused = run_episode(cfg)
    assert fresh.status == reused.status and fresh.reason == reused.reason
    for a, b in ((fresh.timeseries, reused.timeseries), (fresh.contacts, reused.contacts)):
        assert list(a.columns) == list(b.columns) and list(a.dtypes) == list(b.dtypes)
        np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())  # NaN where NaN, every other value exact


def test_the_structure_key_holds_every_physics_option_and_a_plugin_ground_whole():
    """Two runs that compile differently never share a compiled model: every physics field (the contact and
    solver settings of the physics-sensitivity experiment too) is in the key."""
    base = _cfg("flat")
    for field, value in (("cone", "elliptic"), ("condim", 6), ("impratio", 10.0), ("solref", (0.04, 1.0)),
                         ("solimp", (0.8, 0.9, 0.001, 0.5, 2.0)), ("solver", "PGS"), ("iterations", 10),
                         ("integrator", "RK4"), ("friction", 0.8)):
        other = base.model_copy(update={"physics": base.physics.model_copy(update={field: value})})
        assert models.structure_key(other) != models.structure_key(base), field
    assert models.structure_key(_cfg("uneven", 3)) == models.structure_key(_cfg("uneven", 4))  # heights only


def test_a_model_loaded_from_disk_equals_a_fresh_compile_in_every_array(model_folder):
    for cfg in SEQUENCE:  # each structure compiled once and written
        models.scene_model(cfg)
    assert len(list(model_folder.glob("*/*.mjb"))) == len({models.structure_key(c) for c in SEQUENCE})
    for cfg in SEQUENCE:
        models.clear_cache()  # a new process: what it knows is on disk
        loaded, terrain = models.scene_model(cfg)
        fresh, fresh_terrain = models.compile_scene(cfg)
        # but the compiler's signature, which a .mjb does not hold (MuJoCo loads it as 0; no step reads it)
        assert _differ(loaded, fresh) == ["signature"] and loaded.signature == 0, f"{cfg.terrain.kind} seed {cfg.seed}"
        if fresh_terrain.heights is not None:
            assert np.array_equal(terrain.heights, fresh_terrain.heights)
        assert (terrain.plane_height, terrain.start_height) == (fresh_terrain.plane_height, fresh_terrain.start_height)


def test_a_damaged_model_file_is_compiled_again_and_replaced(model_folder):
    cfg = SEQUENCE[1]
    models.scene_model(cfg)
    (path,) = model_folder.glob("*/*.mjb")
    path.write_bytes(b"not a model")
    models.clear_cache()
    model, _ = models.scene_model(cfg)
    assert _differ(model, models.compile_scene(cfg)[0]) == []  # compiled
    models.clear_cache()
    assert _differ(models.scene_model(cfg)[0], model) == ["signature"]  # loaded: the file was replaced


def test_an_episode_on_a_model_from_disk_equals_one_without_the_cache(monkeypatch):
    cfg = _randomized()[0]
    run_episode(cfg.model_copy(update={"seed": cfg.seed + 1}))  # writes the structure (another run's heights)
    models.clear_cache()
    from_disk = run_episode(cfg)
    monkeypatch.setenv("REPRO_MODEL_CACHE", "off")
    models.clear_cache()
    fresh = run_episode(cfg)
    assert (fresh.status, fresh.reason) == (from_disk.status, from_disk.reason)
    for a, b in ((fresh.timeseries, from_disk.timeseries), (fresh.contacts, from_disk.contacts)):
        np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())


def _tables(result) -> dict[str, bytes]:
    return {f"{name}/{col}": v.tobytes() for name, arrays in (("ts", result.timeseries_arrays), ("ct", result.contacts_arrays))
            for col, v in arrays.items()}  # fmt: skip


def test_an_episode_on_a_spare_data_equals_one_on_a_new_data():
    """An episode's MjData is reset and reused by the next episode of its structure (models.take_data): the
    same tables to the bit as on a new MjData, after episodes that left it fallen, diverged (NaN state and
    warnings) and pushed, with other drawn conditions; two episodes at once get two data."""
    randomized = {"terrain": "uneven", "seed": 4, "duration": 2.0, "randomize": "nominal"}
    models.clear_cache()
    fresh = _tables(run_episode(RunConfig.model_validate(randomized)))
    for dirty in ({"terrain": "uneven", "seed": 9, "duration": 1.0, "stats_start": 0.5, "robot": {"torque_limit": 1e12},
                   "controller": {"swing_pd": {"kp": 1e10, "kd": 1e8}}},
                  {"terrain": "uneven", "seed": 1, "duration": 1.0, "stats_start": 0.5, "conditions": {"init_tilt_deg": [170.0, 0.0, 0.0]}},
                  {"terrain": "uneven", "seed": 2, "duration": 1.0, "stats_start": 0.5,
                   "conditions": {"pushes": [{"time_s": 0.2, "duration_s": 0.1, "impulse_x_ns": 40.0, "impulse_y_ns": 9.0}]}}):  # fmt: skip
        status = run_episode(RunConfig.model_validate(dirty)).status
        assert status in ("diverged", "fell", "ok")
        cfg = RunConfig.model_validate(randomized)
        key = models.structure_key(cfg)
        assert models._spare.get(key), "the episode gave its data back"
        assert _tables(run_episode(cfg)) == fresh
    model, _ = models.scene_model(cfg)
    a, b = models.take_data(key, model), models.take_data(key, model)
    assert a is not b


def test_a_simulation_model_is_the_rendered_one_without_its_textures():
    """compile_scene drops the textures (drawn only; 1.97 MB every run would copy) unless asked: the two
    compiles differ in the textures, the materials' references to them and the names' layout (the
    textures' names are gone), nothing else; the textured one is what Fig. 5 renders."""
    texture_fields = {"ntex", "ntexdata", "mat_texid", "nbuffer", "signature"}
    names = {"nnames", "nnames_map", "names_map"}
    for terrain in ("flat", {"kind": "uneven", "height": 0.3}, "plane"):
        cfg = _cfg(terrain, 3)
        plain, _ = models.compile_scene(cfg)
        drawn, _ = models.compile_scene(cfg, textures=True)
        assert plain.ntex == 0 and drawn.ntex == 2 and drawn.ntexdata > 1_900_000 > 40 * plain.nbuffer
        differ = set(_differ(plain, drawn))
        assert texture_fields <= differ  # the textures are gone
        unexpected = {k for k in differ - texture_fields - names if not k.startswith(("tex_", "name_"))}
        assert unexpected == set(), unexpected
        # the names that moved, by name: every object that has one is found the same
        import mujoco

        for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, plain.nbody), (mujoco.mjtObj.mjOBJ_GEOM, plain.ngeom),
                           (mujoco.mjtObj.mjOBJ_ACTUATOR, plain.nu), (mujoco.mjtObj.mjOBJ_SENSOR, plain.nsensor),
                           (mujoco.mjtObj.mjOBJ_MATERIAL, plain.nmat), (mujoco.mjtObj.mjOBJ_SITE, plain.nsite)):  # fmt: skip
            assert [mujoco.mj_id2name(plain, obj, i) for i in range(count)] == [mujoco.mj_id2name(drawn, obj, i) for i in range(count)]
