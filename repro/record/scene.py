"""The 3D part of a recording besides the robot (`robot`): the ground (checkered plane, height-field
mesh coloured by height with a grid on its surface), the planned feet and the foot paths, and the
contact forces and virtual wrench as arrows.

The ground parts are built once per terrain and path bounds (sweeps repeat them), the styles once per
process; everything is logged with Rerun's archetypes.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from collections.abc import Iterator

import mujoco
import numpy as np
import rerun as rr
from dm_control import mjcf

from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.robot import hip_offsets
from repro.model.terrain import TerrainSurface, add_terrain
from repro.registry import terrains
from repro.record.robot import ROBOT, TRUNK, TRUNK_POSE, RobotModel, rotate
from repro.record.series import LEG_RGB, Frame, Static, Temporal

# Entity paths.
WORLD = "world"
TERRAIN = "world/terrain"
FEET_PLANNED = "world/feet/planned"  # the cycloid swing target of each swinging leg, per step
FEET_MEASURED = ROBOT  # the measured feet per step are the robot's foot geoms (on the shin bodies)
FEET_PLANNED_PATH = "world/feet/planned_path"  # static: every planned swing, one strip each
FEET_MEASURED_PATH = "world/feet/measured_path"  # static: the whole foot path, one strip per leg
CONTACT_FORCES = "world/forces/contact"  # ground force on each foot, at the foot, world axes
VMC_WRENCH = f"{TRUNK}/vmc_wrench"  # virtual force and torque (eq. 23), trunk axes, from the trunk's top
FOLLOW_CAMERA = "world/follow_camera"  # a pinhole camera behind the trunk: the following 3D view looks through it

# Arrow scales: contact forces of a 91 kg robot are ~450 N per stance foot -> ~0.45 m arrows. The
# virtual wrench is ~15 N forward, ~-75 N vertical, 1-12 N m: drawn larger, from above the trunk.
FORCE_SCALE_M_PER_N = 0.001
VMC_FORCE_SCALE_M_PER_N = 0.004
VMC_TORQUE_SCALE_M_PER_NM = 0.05
WRENCH_ABOVE_TRUNK_M = 0.02  # the wrench arrows end this far above the trunk's top face
ARROW_SCALES = (f"ground force {1000 * FORCE_SCALE_M_PER_N:g} mm/N, virtual force {1000 * VMC_FORCE_SCALE_M_PER_N:g} mm/N "
                f"and torque {1000 * VMC_TORQUE_SCALE_M_PER_NM:g} mm/(N m)")  # fmt: skip
CHECKER_TILE_M = 0.5  # ground tiles (motion cue on flat ground)
GRID_M = 0.5  # lines on the uneven ground's surface, this far apart (motion and relief cue)
GROUND_MARGIN_M = 3.0  # ground drawn this far around the trunk's path

_LEG_COLORS = np.array([LEG_RGB[leg] for leg in LEG_NAMES], dtype=np.uint8)
_PALE = (0.5 * _LEG_COLORS + 127).astype(np.uint8)  # planned feet and swings
# The follow camera: this far from the trunk (smoothed over FOLLOW_SMOOTHING_S), looking at it.
FOLLOW_OFFSET_M = (-1.5, -2.6, 1.0)
FOLLOW_SMOOTHING_S = 1.0
# Height colours of the uneven ground, low to high (the range of its heights).
_RAMP = np.array([[55, 85, 70], [120, 130, 85], [185, 160, 110], [240, 225, 190]], dtype=float)
_TERRAINS: OrderedDict[str, TerrainSurface] = OrderedDict()  # the last few grounds (sweeps repeat them)


def terrain_surface(cfg: RunConfig, terrain: TerrainSurface | None = None) -> TerrainSurface:
    """The episode's ground (`terrain`, else built as the scene builds it, into a throwaway MJCF root:
    nothing is compiled)."""
    seed = cfg.terrain_seed if terrains.get(cfg.terrain.kind).seeded else 0  # unseeded ground: one per config
    key = f"{cfg.terrain.model_dump_json()}/{seed}"
    if key not in _TERRAINS:
        if terrain is None:
            terrain = add_terrain(mjcf.RootElement(), cfg.terrain, cfg.terrain_seed, cfg.physics.friction)
        _TERRAINS[key] = terrain
        while len(_TERRAINS) > 4:
            _TERRAINS.popitem(last=False)
    _TERRAINS.move_to_end(key)
    return _TERRAINS[key]


def terrain_parts(terrain: TerrainSurface, ts: Frame, prefix: str = "") -> Iterator[Static]:
    """Static ground: a checkered plane around the path; the uneven patch as a height mesh coloured by
    the heights around the path, with contour lines there and a grid on its surface."""
    lo, hi = ground_bounds(ts)
    if not has_relief(terrain):
        yield Static(f"{prefix}{TERRAIN}/ground", (_checker_mesh(lo, hi, terrain.plane_height),))
        return
    mesh, contours, grid = _uneven_ground(terrain, lo, hi)
    yield Static(f"{prefix}{TERRAIN}/hfield", (mesh,))
    yield Static(f"{prefix}{TERRAIN}/contours", (contours,))
    yield Static(f"{prefix}{TERRAIN}/grid", (grid,))
    inside = (np.abs(np.r_[lo, hi]) <= 0.5 * np.r_[terrain.size_x, terrain.size_y, terrain.size_x, terrain.size_y]).all()
    if not inside:  # the robot reaches the plane around the patch
        yield Static(f"{prefix}{TERRAIN}/ground", (_checker_mesh(lo, hi, terrain.plane_height - 1e-3),))


def ground_bounds(ts: Frame) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ground drawn around the trunk's path: (x, y) low and high corners, on whole tiles."""
    x, y = ts["trunk_x_m"], ts["trunk_y_m"]
    lo = np.floor((np.array([x.min(), y.min()]) - GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    hi = np.ceil((np.array([x.max(), y.max()]) + GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def has_relief(terrain: TerrainSurface) -> bool:
    """Uneven ground: not a plane, nor flat ground's zero-amplitude heightfield (drawn as a checkered plane)."""
    return terrain.heights is not None and bool(np.ptp(terrain.heights) > 0)


def contour_step(terrain: TerrainSurface, lo: tuple[float, float], hi: tuple[float, float]) -> float:
    """The height between contour lines [m]: 1, 2 or 5 x 10^k, about 8 lines over the heights around the path."""
    _, _, z = _sampled(terrain, lo, hi)
    span = max(float(z.max() - z.min()), 1e-4)
    k = np.floor(np.log10(span / 8))
    return float(min((f * 10**k for f in (1, 2, 5, 10)), key=lambda s: abs(span / s - 8)))


@functools.lru_cache(maxsize=8)
def _sampled(terrain: TerrainSurface, lo: tuple[float, float], hi: tuple[float, float]):
    xs = np.arange(lo[0], hi[0] + 1e-9, 0.1)
    ys = np.arange(lo[1], hi[1] + 1e-9, 0.1)
    return xs, ys, terrain.heights_at(xs[None, :], ys[:, None])


@functools.lru_cache(maxsize=16)
def _checker_mesh(lo: tuple[float, float], hi: tuple[float, float], z: float) -> rr.Mesh3D:
    """The plane's tiles on whole multiples of the tile size, so runs often share them."""
    lo_, hi_ = np.array(lo), np.array(hi)
    nx, ny = np.round((hi_ - lo_) / CHECKER_TILE_M).astype(int)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    xy = lo_ + CHECKER_TILE_M * (np.stack([i, j], axis=1)[:, None, :] + corners[None])  # (tiles, 4, 2)
    verts = np.concatenate([xy, np.full((*xy.shape[:2], 1), z)], axis=2).reshape(-1, 3)
    base = 4 * np.arange(len(i))[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    dark = ((i + j) % 2 == 0)[:, None].repeat(4, axis=1).ravel()
    colors = np.where(dark[:, None], [95, 90, 82], [130, 124, 114]).astype(np.uint8)
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colors,
                     vertex_normals=np.tile([0.0, 0.0, 1.0], (len(verts), 1)))  # fmt: skip


def contour_lines(terrain: TerrainSurface, lo: tuple[float, float], hi: tuple[float, float]) -> tuple[float, list[np.ndarray]]:
    """The ground's contour lines between the corners lo and hi, `contour_step` apart: (step, [(k, 3) points
    on the surface])."""
    import contourpy  # matplotlib's contouring (a dependency of it)

    xs, ys, z = _sampled(terrain, lo, hi)
    step = contour_step(terrain, lo, hi)
    levels = np.arange(np.ceil(float(z.min()) / step), np.floor(float(z.max()) / step) + 1) * step
    gen = contourpy.contour_generator(xs, ys, z)
    lines = [line for level in levels for line in gen.lines(level) if len(line) > 1]
    return step, [np.c_[line, terrain.heights_at(line[:, 0], line[:, 1])] for line in lines]


@functools.lru_cache(maxsize=8)
def _uneven_ground(terrain: TerrainSurface, lo: tuple[float, float], hi: tuple[float, float]) -> tuple:
    """The hfield mesh, its contour lines and its surface grid around the path (built once per terrain and bounds).

    The relief of the paper's terrain is gentle where the robot walks (~1 cm over its path at 0.20 m):
    the colours span the heights around the path (dark green low, light sand high), the contour lines
    are `contour_step` apart, and the grid, GRID_M apart, lies on the surface (it moves under the robot)."""
    xs, ys, z = _sampled(terrain, lo, hi)
    lift = np.array([0.0, 0.0, 0.004])  # above the surface, so the lines are not hidden in it
    contours = rr.LineStrips3D([line + lift for line in contour_lines(terrain, lo, hi)[1]], colors=[(60, 45, 30)],
                               radii=[rr.Radius.ui_points(1.5)])  # fmt: skip
    strips = [np.c_[xs, np.full_like(xs, y), z[i]] + lift for i, y in enumerate(ys) if _on_grid(y)]
    strips += [np.c_[np.full_like(ys, x), ys, z[:, j]] + lift for j, x in enumerate(xs) if _on_grid(x)]
    grid = rr.LineStrips3D(strips, colors=[(235, 235, 225)], radii=[rr.Radius.ui_points(0.75)])
    return _height_mesh(terrain, float(z.min()), float(z.max())), contours, grid


def _on_grid(v: float) -> bool:
    return abs(v / GRID_M - round(v / GRID_M)) < 1e-6


def _height_mesh(terrain: TerrainSurface, zlo: float, zhi: float) -> rr.Mesh3D:
    """The hfield's triangles (rows along y, row 0 at y = -size), split like MuJoCo's collider, coloured
    by height on [zlo, zhi]."""
    h = terrain.heights
    nrow, ncol = h.shape
    xx, yy = np.meshgrid(terrain.xs, terrain.ys)
    verts = np.stack([xx, yy, h], axis=-1).reshape(-1, 3)
    r, c = np.meshgrid(np.arange(nrow - 1), np.arange(ncol - 1), indexing="ij")
    v00 = (r * ncol + c).ravel()
    v10, v01, v11 = v00 + 1, v00 + ncol, v00 + ncol + 1  # +1 along x (column), +ncol along y (row)
    tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    dhdy, dhdx = np.gradient(h, terrain.ys, terrain.xs)
    normals = np.stack([-dhdx, -dhdy, np.ones_like(h)], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_normals=normals,
                     vertex_colors=height_colors(h.ravel(), zlo, zhi))  # fmt: skip


def height_colors(h: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """RGB of heights on [lo, hi] (clipped): dark green low, light sand high."""
    u = np.clip((h - lo) / max(hi - lo, 1e-9), 0.0, 1.0) * (len(_RAMP) - 1)
    k = np.minimum(u.astype(int), len(_RAMP) - 2)
    f = (u - k)[:, None]
    return ((1 - f) * _RAMP[k] + f * _RAMP[k + 1]).astype(np.uint8)


def feet_parts(cfg: RunConfig, ts: Frame, time: rr.TimeColumn, prefix: str = "") -> Iterator[Static | Temporal]:
    """Planned (cycloid) feet per step, and the planned and measured foot paths as static strips.

    The measured foot per step is the robot's foot geom. The planned feet of the four legs are one
    entity, coloured by class id (leg): a row lists only the legs with a plan.
    """
    px = ts[[f"plan_{l}_x_m" for l in LEG_NAMES]]
    pz = ts[[f"plan_{l}_z_m" for l in LEG_NAMES]]
    has_plan = np.isfinite(px) & np.isfinite(pz)  # (n, 4): no plan in VMC stance
    rows, legs = np.nonzero(has_plan)  # row by row, as the instances are listed
    # Hip-frame (x, z) -> world: p = trunk + R (hip + [x, 0, z]) (pitch-only legs), planned rows only.
    local = hip_offsets(cfg.robot)[legs] + np.stack([px[rows, legs], np.zeros(len(rows)), pz[rows, legs]], 1)
    trunk = ts[TRUNK_POSE][rows]
    trunk[:, 3:] /= np.linalg.norm(trunk[:, 3:], axis=1, keepdims=True)
    planned = trunk[:, :3] + rotate(trunk[:, 3:], local)
    per_row = has_plan.sum(1)
    yield Temporal(f"{prefix}{FEET_PLANNED}", time,
                   rr.Points3D.columns(positions=planned, class_ids=legs).partition(per_row))  # fmt: skip

    # Every planned swing as one strip, leg after leg: the runs of planned rows (single rows dropped).
    keep = has_plan & (np.r_[has_plan[1:], [[False] * 4]] | np.r_[[[False] * 4], has_plan[:-1]])
    strips, colors = [], []
    kept = keep[rows, legs]
    for i in range(4):
        points = planned[kept & (legs == i)]  # the leg's, in time order
        run_bounds = np.flatnonzero(np.diff(np.r_[0, keep[:, i].astype(np.int8), 0]))
        strips += np.split(points, np.cumsum(run_bounds[1::2] - run_bounds[::2])[:-1]) if len(points) else []
        colors += [_PALE[i]] * (len(run_bounds) // 2 if len(points) else 0)
    if strips:
        yield Static(f"{prefix}{FEET_PLANNED_PATH}", (rr.LineStrips3D(strips, colors=colors, radii=[0.004]),))
    yield Static(f"{prefix}{FEET_MEASURED_PATH}", (rr.LineStrips3D(list(np.swapaxes(_feet(ts), 0, 1)), colors=_LEG_COLORS,
                                                                   radii=[0.003]),))  # fmt: skip


def _feet(ts: Frame) -> np.ndarray:
    """(n, 4, 3) measured world positions of the foot sites."""
    return np.stack([ts[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"] for l in LEG_NAMES], axis=1)


def force_parts(robot: RobotModel, ts: Frame, time: rr.TimeColumn, prefix: str = "") -> Iterator[Temporal]:
    """Ground forces at the feet (world axes), and the virtual wrench of eq. 23 (trunk axes, from above
    the trunk's top)."""
    # Only the feet with a force (about half): a zero arrow draws nothing. Coloured by class id (leg).
    force = np.stack([ts[f"force_{l}_x_n", f"force_{l}_y_n", f"force_{l}_z_n"] for l in LEG_NAMES], axis=1)
    on = (force != 0).any(axis=2)
    yield Temporal(f"{prefix}{CONTACT_FORCES}", time, rr.Arrows3D.columns(
        origins=_feet(ts)[on], vectors=FORCE_SCALE_M_PER_N * force[on], class_ids=np.nonzero(on)[1]).partition(on.sum(1)))  # fmt: skip

    # NaN for the trajectory controller -> no arrow.
    wrench = np.stack([ts[["vmc_fx_n"]] * [1.0, 0.0, 0.0] + ts[["vmc_fz_n"]] * [0.0, 0.0, 1.0],
                       ts["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]], axis=1)  # fmt: skip
    wrench *= np.array([VMC_FORCE_SCALE_M_PER_N, VMC_TORQUE_SCALE_M_PER_NM])[None, :, None]
    ok = np.isfinite(wrench).all(axis=2)  # (n, 2): force, torque
    # Each arrow ends at a point above the trunk's top (the downward force then points onto the trunk).
    anchor = np.array([0.0, 0.0, robot.trunk_half_height + WRENCH_ABOVE_TRUNK_M])
    yield Temporal(f"{prefix}{VMC_WRENCH}", time, rr.Arrows3D.columns(
        origins=anchor - wrench[ok], vectors=wrench[ok], class_ids=np.nonzero(ok)[1]).partition(ok.sum(1)))  # fmt: skip


@functools.cache
def scene_styles(prefix: str = "") -> tuple[Static, ...]:
    """The static styles of the world, feet and force entities (the same in every run)."""
    legs = rr.AnnotationContext([(i, leg, tuple(_PALE[i])) for i, leg in enumerate(LEG_NAMES)])
    forces = rr.AnnotationContext([(i, leg, tuple(_LEG_COLORS[i])) for i, leg in enumerate(LEG_NAMES)])
    wrench = rr.AnnotationContext([(0, f"virtual force ({1000 * VMC_FORCE_SCALE_M_PER_N:g} mm/N)", (250, 250, 250)),
                                   (1, f"virtual torque ({1000 * VMC_TORQUE_SCALE_M_PER_NM:g} mm/(N m))", (200, 80, 220))])  # fmt: skip
    # Labels hidden: the class ids only colour (hovering names the leg); a label would cover the foot.
    return (
        Static(f"{prefix}{WORLD}", (rr.ViewCoordinates.RIGHT_HAND_Z_UP,)),
        Static(f"{prefix}{FEET_PLANNED}", (legs, rr.Points3D.from_fields(radii=[0.02], show_labels=False))),
        Static(f"{prefix}{CONTACT_FORCES}", (forces, rr.Arrows3D.from_fields(radii=[0.008], show_labels=False))),
        Static(f"{prefix}{VMC_WRENCH}", (wrench, rr.Arrows3D.from_fields(radii=[0.012], show_labels=False))),
    )


def camera_parts(ts: Frame, time: rr.TimeColumn, prefix: str = "") -> Iterator[Static | Temporal]:
    """The follow camera: at FOLLOW_OFFSET_M from the trunk's smoothed path (the trot's sway left out),
    looking at it; a view tracking it shows the robot at one size all along the run."""
    trunk = ts["trunk_x_m", "trunk_y_m", "trunk_z_m"]
    k = max(1, min(len(trunk), int(round(FOLLOW_SMOOTHING_S / max(float(np.median(np.diff(ts["t_s"]))), 1e-9)))
                   if len(trunk) > 1 else 1))  # fmt: skip
    padded = np.concatenate([np.repeat(trunk[:1], k // 2, 0), trunk, np.repeat(trunk[-1:], k - 1 - k // 2, 0)])
    c = np.cumsum(np.r_[np.zeros((1, 3)), padded], axis=0)
    target = (c[k:] - c[:-k]) / k  # centred moving average, as long as the run
    offset = np.array(FOLLOW_OFFSET_M)
    forward = -offset / np.linalg.norm(offset)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    xyzw = _matrix_quat(np.stack([right, down, forward], axis=1))  # camera axes (right, down, forward) in world
    # Its frustum transparent: it shows (a thin line) while the viewer moves the eye onto the camera.
    yield Static(f"{prefix}{FOLLOW_CAMERA}", (rr.Pinhole(fov_y=0.9, aspect_ratio=1.4, image_plane_distance=0.05,
                                                         camera_xyz=rr.ViewCoordinates.RDF, color=(0, 0, 0, 0),
                                                         line_width=0.0),))  # fmt: skip
    yield Temporal(f"{prefix}{FOLLOW_CAMERA}", time,
                   rr.Transform3D.columns(translation=target + offset, quaternion=np.tile(xyzw, (len(target), 1))))


def _matrix_quat(r: np.ndarray) -> np.ndarray:
    """xyzw quaternion of a rotation matrix."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r).ravel())
    return q[[1, 2, 3, 0]]
