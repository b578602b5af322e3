"""Tests of the Webots UnevenTerrain port and of its MuJoCo hfield (repro.model.terrain)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from repro.config.files import load_terrain_file
from repro.config.schema import FlatTerrain, PlaneTerrain, UnevenTerrain
from repro.model.terrain import (
    FALLBACK_DROP,
    WbRandom,
    _proto_height_sequence,
    add_terrain,
    webots_permutation,
    webots_raw_heights,
    webots_uneven_heights,
)


def _raw(**kw) -> UnevenTerrain:
    return UnevenTerrain(**{"flat_start": 0.0, **kw})


# ---------------------------------------------------------------- literal transliteration
# Line-by-line copy of the PROTO's JavaScript (scalar, lists, 1-based perm, JS loop order); the
# vectorised port must reproduce it to the last bits.


def _js_proto_heights(x_dim: int, y_dim: int, size_z: float, n_octave: int, seed: int) -> list[float]:
    seed_value = float(seed)

    def integer(mx: int) -> int:
        nonlocal seed_value
        seed_value = (1140671485 * seed_value + 12820163) % math.pow(2, 24)
        return int(1 + seed_value % (1 + mx - 1))

    perm: list[int] = []
    for i in range(1, 257):
        perm.insert(integer(i) - 1, i)
    for i in range(256):
        perm.append(perm[i])
    dirs = [[math.cos(a * 2.0 * math.pi / 256), math.sin(a * 2.0 * math.pi / 256)] for a in range(256)]

    def noise(x: float, y: float, per: float) -> float:
        def surflet(grid_x: float, grid_y: float) -> float:
            dist_x = abs(x - grid_x)
            dist_y = abs(y - grid_y)
            poly_x = 1 - 6 * math.pow(dist_x, 5) + 15 * math.pow(dist_x, 4) - 10 * math.pow(dist_x, 3)
            poly_y = 1 - 6 * math.pow(dist_y, 5) + 15 * math.pow(dist_y, 4) - 10 * math.pow(dist_y, 3)
            hashed = perm[int(perm[int(math.floor(grid_x) % per)] + math.floor(grid_y) % per)]
            grad = (x - grid_x) * dirs[hashed - 1][0] + (y - grid_y) * dirs[hashed - 1][1]
            return poly_x * poly_y * grad

        int_x = math.floor(x)
        int_y = math.floor(y)
        return surflet(int_x + 0, int_y + 0) + surflet(int_x + 1, int_y + 0) + surflet(int_x + 0, int_y + 1) + surflet(int_x + 1, int_y + 1)

    def fbm(x: float, y: float, per: float, octs: int) -> float:
        val = 0.0
        for o in range(octs):
            val = val + (math.pow(0.5, o) * noise(x * math.pow(2, o), y * math.pow(2, o), per * math.pow(2, o)))
        return val

    out: list[float] = []
    for i in range(x_dim - 1, -1, -1):
        for j in range(y_dim):
            height = 1.0
            x = i / x_dim
            y = j / y_dim
            if n_octave > 0:
                height = 0.5 * (1.0 + fbm(x, y, 128, n_octave))
            out.append(height * size_z)
    return out


# ---------------------------------------------------------------- generator facts


def test_lcg_sequence_seed1_is_double_precision_js() -> None:
    rng = WbRandom(1)
    seq = [rng._update() for _ in range(3)]
    # (1140671485*1 + 12820163) mod 2^24, exact (product < 2^53).
    assert seq[0] == (1140671485 + 12820163) % 2**24 == 12640960
    # 1140671485*12640960 + 12820163 > 2^53: JS rounds it to even before the modulo, so the
    # second value is 8124036, one more than exact integer arithmetic gives.
    exact = (1140671485 * 12640960 + 12820163) % 2**24
    assert exact == 8124035
    assert seq[1] == 8124036
    assert seq[2] == 4115256


def test_permutation_is_1_to_256_repeated() -> None:
    perm = webots_permutation(1)
    assert perm.shape == (512,)
    assert sorted(perm[:256].tolist()) == list(range(1, 257))
    assert np.array_equal(perm[:256], perm[256:])
    # The first insertion (i=1) goes to position 0; i=2 goes to position seed%2 of the 2nd draw.
    assert perm[:10].tolist() == [121, 127, 220, 175, 162, 218, 198, 203, 42, 51]


def test_port_matches_literal_js_transliteration() -> None:
    for x_dim, y_dim, octaves, seed in ((12, 12, 3, 1), (9, 13, 4, 7), (10, 10, 1, 123456)):
        ref = np.array(_js_proto_heights(x_dim, y_dim, 0.2, octaves, seed))
        got = _proto_height_sequence(x_dim, y_dim, 0.2, octaves, seed)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)


def test_default_field_range() -> None:
    h = webots_uneven_heights(_raw(height=0.2), seed=1)
    assert h.shape == (50, 50)
    assert 0.0630 < h.min() < 0.0640 and 0.1570 < h.max() < 0.1580


def test_layout_follows_webots_elevation_grid() -> None:
    # Node (x index p, y index q) holds noise(x=(N-1-q)/N, y=p/N): check one off-diagonal node.
    n = 8
    cfg = _raw(x_dim=n, y_dim=n, size_x=8.0, size_y=8.0)
    h = webots_raw_heights(cfg, 3)
    seq = _js_proto_heights(n, n, cfg.height, cfg.octaves, 3)
    p, q = 2, 5
    i, j = n - 1 - q, p
    assert h[q, p] == pytest.approx(seq[(n - 1 - i) * n + j], abs=1e-15)
    assert h[q, p] == pytest.approx(seq[p + q * n], abs=1e-15)


def test_heights_scale_linearly_with_height() -> None:
    a = webots_uneven_heights(_raw(height=0.2), seed=5)
    b = webots_uneven_heights(_raw(height=0.3), seed=5)
    np.testing.assert_allclose(b / a, 1.5, rtol=1e-12)


def test_deterministic_and_seed_dependent() -> None:
    cfg = _raw()
    assert np.array_equal(webots_uneven_heights(cfg, 1), webots_uneven_heights(cfg, 1))
    assert not np.allclose(webots_uneven_heights(cfg, 1), webots_uneven_heights(cfg, 2))


def test_flat_start_pad() -> None:
    cfg = UnevenTerrain(size_x=10.0, size_y=10.0, x_dim=41, y_dim=41, flat_start=1.0)
    padded = webots_uneven_heights(cfg, 1)
    raw = webots_uneven_heights(cfg.model_copy(update={"flat_start": 0.0}), 1)
    xs = np.linspace(-5, 5, 41)
    dist = np.maximum(np.abs(xs)[None, :], np.abs(xs)[:, None])
    inside = dist <= 1.0
    assert np.ptp(padded[inside]) == 0.0
    assert padded[20, 20] == raw[20, 20]  # node at the origin: pad height = raw origin height
    far = dist >= 1.0 + 0.5
    np.testing.assert_array_equal(padded[far], raw[far])
    # No cliff: neighbouring nodes differ no more than in the raw field plus the pad's ramp.
    step = np.abs(np.diff(padded, axis=1)).max()
    assert step <= np.abs(np.diff(raw, axis=1)).max() + 0.5 * np.ptp(raw)


def test_yaml_files_validate() -> None:
    assert FlatTerrain.model_validate(load_terrain_file("flat")) == FlatTerrain()
    u = UnevenTerrain.model_validate(load_terrain_file("uneven"))
    # Webots' grid and extent; the seed follows the run seed (null), so seed sweeps vary the terrain
    assert (u.x_dim, u.y_dim, u.octaves, u.seed, u.size_x, u.size_y) == (50, 50, 3, None, 50.0, 50.0)


# ---------------------------------------------------------------- MuJoCo agreement


def _ray_down(physics: mjcf.Physics, x: float, y: float, top: float) -> tuple[float, int]:
    geomid = np.array([-1], dtype=np.int32)
    pnt = np.array([x, y, top])
    vec = np.array([0.0, 0.0, -1.0])
    dist = mujoco.mj_ray(physics.model.ptr, physics.data.ptr, pnt, vec, None, 1, -1, geomid)
    return top - dist, int(geomid[0])


def _build(cfg, seed: int = 1, friction: float = 0.8):
    root = mjcf.RootElement(model="terrain_test")
    surface = add_terrain(root, cfg, seed, friction)
    physics = mjcf.Physics.from_mjcf_model(root)
    return root, surface, physics


def test_hfield_matches_mj_ray() -> None:
    cfg = UnevenTerrain(size_x=10.0, size_y=10.0, x_dim=20, y_dim=20, height=0.3, flat_start=1.0)
    _, surface, physics = _build(cfg, seed=4)
    heights = webots_uneven_heights(cfg, 4)
    np.testing.assert_array_equal(surface.heights, heights)
    model = physics.model
    terrain = model.name2id("terrain", "geom")
    ground = model.name2id("ground", "geom")
    np.testing.assert_allclose(model.geom_friction[terrain], [0.8, 0.005, 0.0001])
    assert model.geom_condim[terrain] == 3 and model.geom_contype[terrain] == 1

    xs, ys = surface.xs, surface.ys
    rng = np.random.default_rng(0)
    for _ in range(60):  # grid nodes, edges included
        p, q = int(rng.integers(0, 20)), int(rng.integers(0, 20))
        z, gid = _ray_down(physics, xs[p], ys[q], 5.0)
        assert gid in (terrain, ground)
        assert abs(z - heights[q, p]) < 1e-6
    for _ in range(200):  # off-node points: height_at must follow MuJoCo's triangles
        x, y = rng.uniform(-4.99, 4.99, size=2)
        z, gid = _ray_down(physics, x, y, 5.0)
        assert gid == terrain
        assert abs(z - surface.height_at(x, y)) < 1e-6
    # Beyond the patch the plane sits FALLBACK_DROP below the lowest terrain height (never touched with it).
    z, gid = _ray_down(physics, 7.0, -8.0, 5.0)
    assert gid == ground and z == pytest.approx(heights.min() - FALLBACK_DROP, abs=1e-9)
    assert surface.height_at(7.0, -8.0) == pytest.approx(heights.min() - FALLBACK_DROP)
    assert surface.start_height == pytest.approx(_ray_down(physics, 0.0, 0.0, 5.0)[0], abs=1e-6)


def test_constant_field_guard() -> None:
    cfg = UnevenTerrain(size_x=4.0, size_y=4.0, x_dim=5, y_dim=5, octaves=1, flat_start=10.0)
    _, surface, physics = _build(cfg)
    z, _ = _ray_down(physics, 0.3, -0.7, 5.0)
    assert np.ptp(surface.heights) == 0.0
    assert z == pytest.approx(surface.start_height, abs=1e-9)


def test_flat_ground_is_a_zero_heightfield() -> None:
    root, surface, physics = _build(FlatTerrain(), friction=1.0)
    assert root.find("geom", "terrain").type == "hfield"
    assert surface.kind == "flat" and np.ptp(surface.heights) == 0.0 and surface.height_at(3.0, -2.0) == 0.0
    z, gid = _ray_down(physics, 1.0, 2.0, 1.0)
    assert gid == physics.model.name2id("terrain", "geom") and z == pytest.approx(0.0, abs=1e-9)


def test_plane() -> None:
    root, surface, physics = _build(PlaneTerrain(), friction=1.0)
    geom = root.find("geom", "ground")
    assert geom is not None and geom.type == "plane"
    assert surface.heights is None and surface.height_at(3.0, -2.0) == 0.0 and surface.start_height == 0.0
    z, gid = _ray_down(physics, 1.0, 2.0, 1.0)
    assert gid == physics.model.name2id("ground", "geom") and z == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(physics.model.geom_friction[gid], [1.0, 0.005, 0.0001])
