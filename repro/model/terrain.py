"""Ground models: flat (a zero-amplitude heightfield), a MuJoCo plane, or a faithful port of Webots'
``UnevenTerrain`` PROTO. Flat and uneven ground share one contact model, the hfield collider.

Ported from cyberbotics/webots:

* ``projects/objects/floors/protos/UnevenTerrain.proto`` (R2023b, JavaScript template; the
  R2021c version is the same algorithm in Webots' old y-up frame and yields the same surface
  after the y-up -> z-up conversion, see ``_proto_height_sequence``);
* ``resources/javascript/modules/webots/wbrandom.js`` (the seeded LCG it draws from).

Things the source does that a quick reading misses, all reproduced here:

* The LCG runs in JavaScript doubles: ``1140671485 * seed`` exceeds 2**53 for most seeds, so the
  product is rounded before ``% 2**24``. From the second draw on the sequence differs from exact
  integer arithmetic (seed 1: 12640960, 8124036, ... not 8124035). We use Python floats, which are
  the same IEEE doubles, so the port is bit-exact in the generator.
* The permutation holds 1..256 (not 0..255): ``perm.splice(integer(i) - 1, 0, i)`` inserts ``i``
  at 0-based position ``seed % i``; the values are used both as indices (``perm[perm[x] + y]``) and,
  minus one, as direction indices, so the 1-offset changes the hash and is kept.
* Heights are *emitted* with ``i`` (noise x = i/xDimension) outer and descending, ``j`` (noise y =
  j/yDimension) inner, and Webots' ElevationGrid reads them as ``height[p + q*xDimension]`` at
  grid point (x index p, y index q). So the noise "x" coordinate runs along -y of the world and
  the noise "y" coordinate along +x (for non-square grids the rows even wrap). We reproduce the
  emission order and Webots' reading, not the names.
* The grid spans ``size`` with spacing ``size/(dim-1)`` but the noise is sampled at ``i/dim``.

MuJoCo notes. MuJoCo normalises hfield elevation data to [0, 1] at compile time and scales it by
``size[2]``. We keep absolute heights *without any post-compile step* by setting
``size[2] = hmax - hmin`` and placing the geom at ``z = hmin``: the surface is then
``hmin + (h - hmin)/(hmax - hmin) * (hmax - hmin) = h`` (up to float32 storage, ~1e-8 m).
The XML ``elevation`` list is read top row (y = +size) first, so it is written rows-reversed;
the compiled ``hfield_data`` (and our ``heights``) have row 0 at y = -size.
MuJoCo splits each cell along the (c, r)-(c+1, r+1) diagonal (``mj_rayHfield`` and the hfield
collider use the same two triangles); ``TerrainSurface.height_at`` interpolates on exactly those
triangles, so it agrees with ``mj_ray`` everywhere, not only at nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the builders below take dm_control's MJCF; the surface code runs without it
    from dm_control import mjcf

from repro.config.schema import FlatTerrain, PlaneTerrain, TerrainBase, UnevenTerrain
from repro.model import libm
from repro.registry import terrains

# Width of the smooth ramp between the flat start pad and the raw noise [m].
FLAT_PAD_BLEND = 0.5
# Thickness of the hfield's solid base below its lowest point [m] (collision slab only).
HFIELD_BASE = 0.5
# The fallback plane beyond a heightfield lies this far below the field's lowest point, so a foot on the
# field (sunk a few mm into it under load) never also touches the plane: at the same height as a flat
# field it doubled the contacts (about 3 per stance foot instead of 1).
FALLBACK_DROP = 0.02

_LCG_A = 1140671485.0
_LCG_C = 12820163.0
_LCG_M = 16777216.0  # 2**24
_PERLIN_SIZE = 128  # "perlinSize" of the PROTO: the noise period, never reached for x < 1

GROUND_RGBA = (0.55, 0.47, 0.36, 1.0)  # sandy brown, like the PROTO's SandyGround


# --------------------------------------------------------------------------------------------
# wbrandom.js
# --------------------------------------------------------------------------------------------


class WbRandom:
    """``wbrandom.js``: a 24-bit LCG (Visual Basic coefficients) evaluated in float64 like JS."""

    def __init__(self, seed: int) -> None:
        # JS stores the seed as a double; so do we (this is what makes the rounding identical).
        self.value = float(seed)

    def _update(self) -> float:
        self.value = (_LCG_A * self.value + _LCG_C) % _LCG_M
        return self.value

    def integer(self, lo: int, hi: int | None = None) -> int:
        """``integer(max)`` -> 1..max; ``integer(min, max)`` -> min..max (as in wbrandom.js)."""
        if hi is None:
            lo, hi = 1, lo
        self._update()
        return int(lo + self.value % (1 + hi - lo))


def webots_permutation(seed: int) -> np.ndarray:
    """The PROTO's ``perm``: 1..256 shuffled by insertion, then repeated (length 512)."""
    rng = WbRandom(seed)
    perm: list[int] = []
    for i in range(1, 257):
        pos = rng.integer(i) - 1
        perm.insert(pos, i)  # same as JS splice(pos, 0, i), pos <= len(perm) always
    return np.asarray(perm + perm, dtype=np.int64)


def webots_directions() -> np.ndarray:
    """256 unit gradients; same operation order as the JS so the angles round identically."""
    ang = np.array([a * 2.0 * math.pi / 256 for a in range(256)])
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)


# --------------------------------------------------------------------------------------------
# Perlin noise of the PROTO (vectorised, same arithmetic order as the JS)
# --------------------------------------------------------------------------------------------


AxisTerms = tuple[np.ndarray, np.ndarray, np.ndarray]  # per corner offset 0 and 1: v - g, falloff, hash index
# A faster twin of the corner sums of _noise on a grid (the sim layer passes repro.sim.native_loop's C one):
# (x's AxisTerms, y's, perm, dirs) -> the (n, m) sums, or None to leave them to _noise.
CornerSums = Callable[[AxisTerms, AxisTerms, np.ndarray, np.ndarray], "np.ndarray | None"]


def _axis_terms(v: np.ndarray, per: int) -> AxisTerms:
    """What the four corners share along one axis, per corner offset (0, 1), stacked on a first axis of 2:
    computed once per axis value, the same operations on the same values as per corner, so the same bits."""
    iv = np.floor(v)
    r, poly, hashed = [], [], []
    for o in (0, 1):
        g = iv + o
        dist = np.abs(v - g)
        r.append(v - g)
        poly.append(libm.quintic_falloff(dist))  # 1 - 6 d^5 + 15 d^4 - 10 d^3, the PROTO's "surflet" (the C library's pow)
        hashed.append(g.astype(np.int64) % per)
    return np.stack(r), np.stack(poly), np.stack(hashed)


def _noise(x: np.ndarray, y: np.ndarray, per: int, dirs: np.ndarray, perm: np.ndarray,
           corners: CornerSums | None = None) -> np.ndarray:  # fmt: skip
    """At the grid of x (a column, shape (n, 1)) by y (a row, (1, m)), or at points (x, y) of one shape:
    what depends on one axis is computed on that axis only, the rest element by element, broadcast (on a
    grid, the corner sums by `corners` where given: the transcendental part, the falloff, stays numpy's)."""
    (xr, xp, xh), (yr, yp, yh) = _axis_terms(x, per), _axis_terms(y, per)
    if corners is not None and x.ndim == y.ndim == 2 and x.shape[1] == 1 and y.shape[0] == 1:
        sums = corners((xr[:, :, 0], xp[:, :, 0], xh[:, :, 0]), (yr[:, 0], yp[:, 0], yh[:, 0]), perm, dirs)
        if sums is not None:
            return sums
    total = np.zeros(np.broadcast_shapes(x.shape, y.shape))
    # Corner order of the JS sum: (0,0) + (1,0) + (0,1) + (1,1).
    for ox, oy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        hashed = perm[perm[xh[ox]] + yh[oy]]
        d = dirs[hashed - 1]
        grad = xr[ox] * d[..., 0] + yr[oy] * d[..., 1]
        total = total + xp[ox] * yp[oy] * grad
    return total


def _fbm(x: np.ndarray, y: np.ndarray, per: int, octs: int, dirs: np.ndarray, perm: np.ndarray,
         corners: CornerSums | None = None) -> np.ndarray:  # fmt: skip
    val = np.zeros(np.broadcast_shapes(x.shape, y.shape))
    for o in range(octs):
        f = 2.0**o
        val = val + (0.5**o * _noise(x * f, y * f, int(per * f), dirs, perm, corners))
    return val


def _gaussian2d(x: np.ndarray, y: np.ndarray, amp: float, cx: float, cy: float, sx: float, sy: float) -> np.ndarray:
    return amp * libm.exp(-(((x - cx) ** 2 / (2.0 * sx**2)) + ((y - cy) ** 2 / (2.0 * sy**2))))


def _proto_height_sequence(
    x_dim: int,
    y_dim: int,
    size_z: float,
    octaves: int,
    seed: int,
    flat_center: bool = False,
    flat_bounds: bool = False,
    corners: CornerSums | None = None,
) -> np.ndarray:
    """The PROTO's ``height [...]`` list, in the order the template emits it (R2023b loops)."""
    return (_proto_unit_heights(x_dim, y_dim, octaves, seed, flat_center, flat_bounds, corners) * size_z).ravel()


@lru_cache(maxsize=64)
def _proto_unit_heights(x_dim: int, y_dim: int, octaves: int, seed: int, flat_center: bool, flat_bounds: bool,
                        corners: CornerSums | None = None) -> np.ndarray:  # fmt: skip
    """The PROTO's heights before its last step, the scaling by size.y: the noise of a seed, kept for the
    runs that differ in the amplitude only (a terrain-height sweep draws each seed's noise once)."""
    perm = webots_permutation(seed)
    dirs = webots_directions()
    i = np.arange(x_dim - 1, -1, -1, dtype=np.float64)  # for (i = xDimension-1; i >= 0; --i)
    j = np.arange(y_dim, dtype=np.float64)  # for (j = 0; j <= yDimension-1; ++j)
    # i outer, j inner -> ravel() is emission order: x a column, y a row, broadcast to the (i, j) grid
    # (the values of a meshgrid, element by element, without computing the per-axis terms per point)
    x = (i / x_dim)[:, None]
    y = (j / y_dim)[None, :]
    if octaves > 0:
        height = 0.5 * (1.0 + _fbm(x, y, _PERLIN_SIZE, octaves, dirs, perm, corners))
    else:
        height = np.ones((x_dim, y_dim))
    if flat_center:
        height = height * (1.0 - _gaussian2d(x - 0.5, y - 0.5, 1, 0, 0, 0.2, 0.2))
    if flat_bounds:
        height = height * _gaussian2d(x - 0.5, y - 0.5, 1, 0, 0, 0.2, 0.2)
    height.setflags(write=False)
    return height


def webots_raw_heights(cfg: UnevenTerrain, seed: int, corners: CornerSums | None = None) -> np.ndarray:
    """The unmodified PROTO surface, shape (y_dim, x_dim), rows along +y, columns along +x.

    ElevationGrid vertex (p, q) takes ``height[p + q*xDimension]``; that is exactly a row-major
    (y_dim, x_dim) reshape of the emitted list, which is also MuJoCo's hfield order.
    """
    seq = _proto_height_sequence(cfg.x_dim, cfg.y_dim, cfg.height, cfg.octaves, seed, corners=corners)
    return seq.reshape(cfg.y_dim, cfg.x_dim)


# --------------------------------------------------------------------------------------------
# Surface interpolation identical to MuJoCo's hfield triangulation
# --------------------------------------------------------------------------------------------


def _triangulated(heights: np.ndarray, size_x: float, size_y: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of MuJoCo's triangulated hfield surface; points are clamped to the patch."""
    nrow, ncol = heights.shape
    rx, ry = 0.5 * size_x, 0.5 * size_y
    dx = 2.0 * rx / (ncol - 1)
    dy = 2.0 * ry / (nrow - 1)
    fx = np.clip((np.asarray(x, dtype=float) + rx) / dx, 0.0, ncol - 1)
    fy = np.clip((np.asarray(y, dtype=float) + ry) / dy, 0.0, nrow - 1)
    c = np.clip(np.floor(fx).astype(np.int64), 0, ncol - 2)
    r = np.clip(np.floor(fy).astype(np.int64), 0, nrow - 2)
    u = fx - c
    v = fy - r
    h00 = heights[r, c]
    h10 = heights[r, c + 1]
    h01 = heights[r + 1, c]
    h11 = heights[r + 1, c + 1]
    # Triangle A = (c,r),(c+1,r+1),(c+1,r) covers u >= v; triangle B = (c,r),(c+1,r+1),(c,r+1).
    lower = h00 + u * (h10 - h00) + v * (h11 - h10)
    upper = h00 + v * (h01 - h00) + u * (h11 - h01)
    return np.where(u >= v, lower, upper)


def _grid_coords(n: int, extent: float) -> np.ndarray:
    return np.linspace(-0.5 * extent, 0.5 * extent, n)


def webots_uneven_heights(cfg: UnevenTerrain, seed: int, corners: CornerSums | None = None) -> np.ndarray:
    """Absolute heights [m], shape (y_dim, x_dim) (MuJoCo hfield order), grid centred on 0.

    With ``cfg.flat_start > 0`` nodes within ``flat_start`` of the origin (a square, Chebyshev
    distance) are set to the raw surface height at the origin, and a smoothstep over
    ``FLAT_PAD_BLEND`` metres joins the pad to the noise so the robot starts level without a step.
    """
    raw = webots_raw_heights(cfg, seed, corners)
    if cfg.flat_start <= 0.0:
        return raw
    h0 = float(_triangulated(raw, cfg.size_x, cfg.size_y, np.array(0.0), np.array(0.0)))
    xs = _grid_coords(cfg.x_dim, cfg.size_x)
    ys = _grid_coords(cfg.y_dim, cfg.size_y)
    dist = np.maximum(np.abs(xs)[None, :], np.abs(ys)[:, None])
    t = np.clip((dist - cfg.flat_start) / FLAT_PAD_BLEND, 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)
    return h0 + w * (raw - h0)


# --------------------------------------------------------------------------------------------
# MJCF
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TerrainSurface:
    """What the rest of the code needs to know about the ground (fall detection, logging).

    ``heights`` is None for flat ground. Outside the uneven patch the ground is the plane at
    ``plane_height``.
    """

    kind: str
    heights: np.ndarray | None
    size_x: float
    size_y: float
    plane_height: float
    start_height: float

    def height_at(self, x: float, y: float) -> float:
        """Ground height under (x, y), identical to MuJoCo's hfield triangles (see module doc).

        Scalar code (the control loop calls it every step); `heights_at` is the array version."""
        h = self.heights
        if h is None or abs(x) > 0.5 * self.size_x or abs(y) > 0.5 * self.size_y:
            return self.plane_height
        nrow, ncol = h.shape
        fx = min(max((x + 0.5 * self.size_x) * (ncol - 1) / self.size_x, 0.0), ncol - 1.0)
        fy = min(max((y + 0.5 * self.size_y) * (nrow - 1) / self.size_y, 0.0), nrow - 1.0)
        c, r = min(int(fx), ncol - 2), min(int(fy), nrow - 2)
        u, v = fx - c, fy - r
        h00, h10, h01, h11 = float(h[r, c]), float(h[r, c + 1]), float(h[r + 1, c]), float(h[r + 1, c + 1])
        if u >= v:
            return h00 + u * (h10 - h00) + v * (h11 - h10)
        return h00 + v * (h01 - h00) + u * (h11 - h01)

    def heights_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Vectorised ``height_at``."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.heights is None:
            return np.full(np.broadcast(x, y).shape, self.plane_height)
        inside = (np.abs(x) <= 0.5 * self.size_x) & (np.abs(y) <= 0.5 * self.size_y)
        patch = _triangulated(self.heights, self.size_x, self.size_y, x, y)
        return np.where(inside, patch, self.plane_height)

    @property
    def xs(self) -> np.ndarray | None:
        """x of the grid columns [m] (None for flat)."""
        return None if self.heights is None else _grid_coords(self.heights.shape[1], self.size_x)

    @property
    def ys(self) -> np.ndarray | None:
        """y of the grid rows [m] (None for flat)."""
        return None if self.heights is None else _grid_coords(self.heights.shape[0], self.size_y)


def _ground_geom_kwargs(friction: float) -> dict:
    # Torsional/rolling friction small but non-zero: MuJoCo's defaults, kept explicit.
    return dict(friction=[friction, 0.005, 0.0001], condim=3, group=0, contype=1, conaffinity=1)


def _add_ground_plane(root: mjcf.RootElement, z: float, friction: float) -> None:
    tex = root.asset.add(
        "texture",
        name="ground_tex",
        type="2d",
        builtin="checker",
        rgb1=[0.42, 0.40, 0.36],
        rgb2=[0.33, 0.31, 0.28],
        width=512,
        height=512,
        mark="edge",
        markrgb=[0.25, 0.24, 0.22],
    )
    mat = root.asset.add("material", name="ground_mat", texture=tex, texrepeat=[1, 1], texuniform=True, reflectance=0.0)
    # size 0 0: infinite plane (rendered to the far clip); 0.05 is only the grid spacing of the
    # rendering. Plane friction etc. as for every ground geom.
    root.worldbody.add(
        "geom", name="ground", type="plane", size=[0, 0, 0.05], pos=[0, 0, z], material=mat, **_ground_geom_kwargs(friction)
    )


def add_terrain(root: mjcf.RootElement, cfg: TerrainBase, seed: int, friction: float) -> TerrainSurface:
    """Add the ground to ``root.worldbody`` and return its surface description, by the builder its
    kind registers (repro.registry.terrains): build_plane, build_flat and build_uneven for the built-ins."""
    return terrains.build(cfg, root, seed, friction)


def build_plane(root: mjcf.RootElement, cfg: PlaneTerrain, seed: int, friction: float) -> TerrainSurface:
    """One infinite plane ``ground`` at z = 0."""
    _add_ground_plane(root, 0.0, friction)
    return terrain_surface(cfg, seed)


def build_flat(root: mjcf.RootElement, cfg: FlatTerrain, seed: int, friction: float) -> TerrainSurface:
    """The uneven ground's hfield and plane with every height 0 (one contact model for flat and uneven)."""
    return _add_hfield(root, terrain_surface(cfg, seed), friction)


def build_uneven(root: mjcf.RootElement, cfg: UnevenTerrain, seed: int, friction: float) -> TerrainSurface:
    return _add_hfield(root, terrain_surface(cfg, seed), friction)


def add_heightfield(root: mjcf.RootElement, kind: str, heights: np.ndarray, size_x: float, size_y: float,
                    friction: float) -> TerrainSurface:  # fmt: skip
    """A ground of absolute heights (rows along y from -size_y/2, columns along x from -size_x/2) as the
    built-in kinds make it: an hfield geom ``terrain`` and the fallback plane ``ground`` FALLBACK_DROP below
    its lowest point. Public for plug-in terrains that are height grids."""
    return _add_hfield(root, surface_from_heights(kind, heights, size_x, size_y), friction)


def _add_hfield(root: mjcf.RootElement, surface: TerrainSurface, friction: float) -> TerrainSurface:
    """The hfield geom ``terrain`` holding absolute heights (size z = hmax - hmin, geom at z = hmin, no
    post-compile step), plus the plane ``ground`` below it so that a robot leaving the patch lands on ground
    instead of falling forever (and never touches both)."""
    heights = surface.heights
    hmin, span = hfield_placement(heights)
    hfield_kwargs: dict = {}
    if float(heights.max()) - hmin > 1e-9:
        # MuJoCo reads the XML ``elevation`` list top row first (image convention, y = +size
        # first) and flips it into hfield_data, whose row 0 is y = -size; so we pass rows reversed.
        hfield_kwargs["elevation"] = heights[::-1].ravel().tolist()
    # else a constant field: MuJoCo would divide by a zero range; zero data at z = hmin is exact.
    ny, nx = heights.shape
    hfield = root.asset.add(
        "hfield",
        name="terrain_hfield",
        nrow=ny,
        ncol=nx,
        size=[0.5 * surface.size_x, 0.5 * surface.size_y, span, HFIELD_BASE],
        **hfield_kwargs,
    )
    mat = root.asset.add("material", name="terrain_mat", rgba=list(GROUND_RGBA), reflectance=0.0)
    root.worldbody.add(
        "geom", name="terrain", type="hfield", hfield=hfield, pos=[0, 0, hmin], material=mat, **_ground_geom_kwargs(friction)
    )
    _add_ground_plane(root, surface.plane_height, friction)
    return surface


def terrain_surface(cfg: FlatTerrain | PlaneTerrain | UnevenTerrain, seed: int,
                    corners: CornerSums | None = None) -> TerrainSurface:  # fmt: skip
    """A built-in ground's surface description alone (no MJCF): what its builder makes the geoms from
    (`corners`: a faster twin of the uneven ground's noise corner sums, the same bits)."""
    if isinstance(cfg, PlaneTerrain):
        return TerrainSurface("plane", None, math.inf, math.inf, 0.0, 0.0)
    if isinstance(cfg, FlatTerrain):
        heights = np.zeros((cfg.y_dim, cfg.x_dim))
    else:
        heights = webots_uneven_heights(cfg, seed, corners)
    return surface_from_heights(cfg.kind, heights, cfg.size_x, cfg.size_y)


def surface_from_heights(kind: str, heights: np.ndarray, size_x: float, size_y: float) -> TerrainSurface:
    frozen = np.array(heights, dtype=float)
    frozen.setflags(write=False)
    hmin = float(frozen.min())
    start = float(_triangulated(frozen, size_x, size_y, np.array(0.0), np.array(0.0)))
    return TerrainSurface(kind, frozen, float(size_x), float(size_y), hmin - FALLBACK_DROP, start)


def hfield_placement(heights: np.ndarray) -> tuple[float, float]:
    """(z of the hfield geom, size[2] of the hfield): absolute heights without a post-compile step."""
    hmin, hmax = float(heights.min()), float(heights.max())
    span = hmax - hmin
    return hmin, (span if span > 1e-9 else 1e-3)


def compiled_hfield_data(heights: np.ndarray) -> np.ndarray:
    """What MuJoCo's compiler makes of the hfield's elevation list: the heights as float32, normalised to
    [0, 1] in float32 (zeros for a constant field). Rows as `heights` (row 0 at y = -size).

    Written straight into a compiled model (repro.sim.models), so the compile need not be repeated; the
    tests compare it with a fresh compile, bit for bit."""
    h = np.asarray(heights).astype(np.float32)
    lo, hi = h.min(), h.max()
    if float(heights.max()) - float(heights.min()) <= 1e-9:
        return np.zeros(h.size, dtype=np.float32)
    return ((h - lo) / (hi - lo)).ravel()
