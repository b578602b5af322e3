"""The 3D part of a recording besides the robot (`replay`): the ground (checkered plane, height-field
mesh), the planned feet and the foot paths, and the contact forces and virtual wrench as arrows.

Static parts go into static batches (`series._StaticBatch`); what is the same in every run (styles,
annotation contexts) is built once per process, the ground meshes once per terrain (and path bounds).
"""

from __future__ import annotations

import functools
from collections import OrderedDict

import numpy as np
import pyarrow as pa
import rerun as rr
from dm_control import mjcf

from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.robot import hip_offsets
from repro.model.terrain import GROUND_RGBA, TerrainSurface, add_terrain
from repro.record.replay import ROBOT, _rotate
from repro.record.series import _LEG_RGB, _Columns, _component, _static_chunks, _StaticBatch, _TemporalBatch

# Entity paths.
WORLD = "world"
TERRAIN = "world/terrain"
FEET_PLANNED = "world/feet/planned"  # the cycloid swing target of each swinging leg, per step
FEET_MEASURED = ROBOT  # the measured feet per step are the robot's foot geoms (at the foot sites)
FEET_PLANNED_PATH = "world/feet/planned_path"  # static: every planned swing, one strip each
FEET_MEASURED_PATH = "world/feet/measured_path"  # static: the whole foot path, one strip per leg
CONTACT_FORCES = "world/forces/contact"  # ground force on each foot, at the foot, world axes
VMC_WRENCH = f"{ROBOT}/vmc_wrench"  # virtual force and torque (eq. 23), trunk axes: class 0 and 1

# Arrow scales: contact forces of a 91 kg robot are ~450 N per stance foot -> ~0.45 m arrows.
FORCE_SCALE_M_PER_N = 0.001
TORQUE_SCALE_M_PER_NM = 0.01
CHECKER_TILE_M = 0.5  # ground tiles (motion cue on flat ground)
GROUND_MARGIN_M = 3.0  # ground drawn this far around the trunk's path

_LEG_COLORS = np.array([_LEG_RGB[leg] for leg in LEG_NAMES], dtype=np.uint8)
_PALE = (0.5 * _LEG_COLORS + 127).astype(np.uint8)  # planned feet and swings
_TERRAINS: OrderedDict[str, tuple[TerrainSurface, tuple]] = OrderedDict()  # the last few grounds (sweeps repeat them)


def _terrain_surface(cfg: RunConfig, terrain: TerrainSurface | None = None) -> tuple[TerrainSurface, tuple]:
    """The episode's ground (`terrain`, else built as the scene builds it, into a throwaway MJCF root:
    nothing is compiled), with the static columns of its height-field mesh (none on flat ground)."""
    seed = 0 if cfg.terrain.kind == "flat" else cfg.terrain_seed  # flat ground has no seed
    key = f"{cfg.terrain.model_dump_json()}/{seed}"
    if key not in _TERRAINS:
        if terrain is None:
            terrain = add_terrain(mjcf.RootElement(), cfg.terrain, cfg.terrain_seed, cfg.physics.friction)
        mesh = _StaticBatch()
        if terrain.heights is not None:
            mesh.add(f"{TERRAIN}/hfield", _height_mesh(terrain))
        _TERRAINS[key] = terrain, tuple(mesh.columns)
        while len(_TERRAINS) > 4:
            _TERRAINS.popitem(last=False)
    _TERRAINS.move_to_end(key)
    return _TERRAINS[key]


def log_terrain(static: _StaticBatch, cfg: RunConfig, ts: _Columns, ground: TerrainSurface | None = None) -> None:
    """Static ground: a checkered plane around the path, and the uneven patch as a height mesh.
    ground: the episode's terrain, if at hand (else rebuilt from the config)."""
    terrain, mesh = _terrain_surface(cfg, ground)
    x, y = ts["trunk_x_m"], ts["trunk_y_m"]
    lo = np.floor((np.array([x.min(), y.min()]) - GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    hi = np.ceil((np.array([x.max(), y.max()]) + GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    if terrain.heights is None:
        static.extend(_checker_mesh(tuple(lo), tuple(hi), terrain.plane_height))
        return
    static.extend(mesh)
    inside = (np.abs(np.r_[lo, hi]) <= 0.5 * np.r_[terrain.size_x, terrain.size_y, terrain.size_x, terrain.size_y]).all()
    if not inside:  # the robot reaches the plane around the patch
        static.extend(_checker_mesh(tuple(lo), tuple(hi), terrain.plane_height - 1e-3))


@functools.lru_cache(maxsize=16)
def _checker_mesh(lo: tuple[float, float], hi: tuple[float, float], z: float) -> tuple:
    """The ground's static columns: tiles on whole multiples of the tile size, so runs often share them."""
    lo, hi = np.array(lo), np.array(hi)
    nx, ny = np.round((hi - lo) / CHECKER_TILE_M).astype(int)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    xy = lo + CHECKER_TILE_M * (np.stack([i, j], axis=1)[:, None, :] + corners[None])  # (tiles, 4, 2)
    verts = np.concatenate([xy, np.full((*xy.shape[:2], 1), z)], axis=2).reshape(-1, 3)
    base = 4 * np.arange(len(i))[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    dark = ((i + j) % 2 == 0)[:, None].repeat(4, axis=1).ravel()
    colors = np.where(dark[:, None], [95, 90, 82], [130, 124, 114]).astype(np.uint8)
    ground = _StaticBatch()
    ground.add(f"{TERRAIN}/ground", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colors,
                                               vertex_normals=np.tile([0.0, 0.0, 1.0], (len(verts), 1))))  # fmt: skip
    return tuple(ground.columns)


def _height_mesh(terrain: TerrainSurface) -> rr.Mesh3D:
    """The hfield's triangles (rows along y, row 0 at y = -size), split like MuJoCo's collider."""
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
    # Shade by height (darker low, lighter high) so the relief reads without a texture.
    span = max(float(h.max() - h.min()), 1e-9)
    shade = 0.75 + 0.4 * ((h - h.min()) / span).reshape(-1, 1)
    colors = np.clip(np.array(GROUND_RGBA[:3]) * 255 * shade, 0, 255).astype(np.uint8)
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_normals=normals, vertex_colors=colors)


def log_feet(static: _StaticBatch, times: _TemporalBatch, cfg: RunConfig, ts: _Columns) -> None:
    """Planned (cycloid) feet per step, and the planned and measured foot paths as static strips.

    The measured foot per step is the robot's foot geom (FEET_MEASURED). The planned feet of the four
    legs are one entity, colored by class id (leg): a row lists only the legs with a plan.
    """
    px = ts[tuple(f"plan_{l}_x_m" for l in LEG_NAMES)]
    pz = ts[tuple(f"plan_{l}_z_m" for l in LEG_NAMES)]
    has_plan = np.isfinite(px) & np.isfinite(pz)  # (n, 4): no plan in VMC stance
    rows, legs = np.nonzero(has_plan)  # row by row, as the instances are listed
    # Hip-frame (x, z) -> world: p = trunk + R (hip + [x, 0, z]) (pitch-only legs), planned rows only.
    local = hip_offsets(cfg.robot)[legs] + np.stack([px[rows, legs], np.zeros(len(rows)), pz[rows, legs]], 1)
    trunk = ts["trunk_x_m", "trunk_y_m", "trunk_z_m", "trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"][rows]
    planned = trunk[:, :3] + _rotate(trunk[:, 3:], local)
    per_row = has_plan.sum(1)
    times.add(FEET_PLANNED, "Points3D", "positions", planned, per_row)
    times.add(FEET_PLANNED, "Points3D", "class_ids", legs, per_row)

    # Every planned swing as one strip, leg after leg: the runs of planned rows (single rows dropped).
    keep = has_plan & (np.r_[has_plan[1:], [[False] * 4]] | np.r_[[[False] * 4], has_plan[:-1]])
    runs = [np.flatnonzero(np.diff(np.r_[0, keep[:, i].astype(np.int8), 0])) for i in range(4)]
    lengths = [r[1::2] - r[::2] for r in runs]
    static.extend(_path_styles())  # in the paths' own chunks (each chunk costs the file sink)
    if sum(len(n) for n in lengths):
        kept = keep[rows, legs]
        points = np.concatenate([planned[kept & (legs == i)] for i in range(4)])  # each leg's in time order
        colors = np.repeat(_PALE, [len(n) for n in lengths], axis=0)
        static.add(FEET_PLANNED_PATH, rr.LineStrips3D.from_fields(colors=colors))
        _add_strips(static, FEET_PLANNED_PATH, points, np.concatenate(lengths))
    _add_strips(static, FEET_MEASURED_PATH, np.swapaxes(_feet(ts), 0, 1).reshape(-1, 3), np.full(4, len(ts)))


def _add_strips(static: _StaticBatch, entity: str, points: np.ndarray, lengths: np.ndarray) -> None:
    """LineStrips3D strips from their points end to end (p, 3) and the number of points of each."""
    meta, column_type = _component("LineStrips3D", "strips")
    strip_type = column_type.value_type  # a strip: list<[f32; 3]>
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).ravel())
    offsets = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    items = pa.FixedSizeListArray.from_arrays(flat, type=strip_type.value_type)
    static.add_array(entity, meta, pa.ListArray.from_arrays(pa.array(offsets), items, type=strip_type))


def _feet(ts: _Columns) -> np.ndarray:
    """(n, 4, 3) measured world positions of the foot sites."""
    return np.stack([ts[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"] for l in LEG_NAMES], axis=1)


def log_forces(times: _TemporalBatch, ts: _Columns) -> None:
    """Ground forces at the feet (world axes), and the virtual wrench of eq. 23 on the trunk (trunk axes)."""
    # Only the feet with a force (about half): a zero arrow draws nothing. Colored by class id (leg).
    force = np.stack([ts[f"force_{l}_x_n", f"force_{l}_y_n", f"force_{l}_z_n"] for l in LEG_NAMES], axis=1)
    on = (force != 0).any(axis=2)
    per_row = on.sum(1)
    times.add(CONTACT_FORCES, "Arrows3D", "origins", _feet(ts)[on], per_row)
    times.add(CONTACT_FORCES, "Arrows3D", "vectors", FORCE_SCALE_M_PER_N * force[on], per_row)
    times.add(CONTACT_FORCES, "Arrows3D", "class_ids", np.nonzero(on)[1], per_row)

    # Drawn in the trunk entity's frame: no rotation here. NaN for the trajectory controller -> no arrow.
    n = len(ts)
    wrench = np.stack([np.stack([ts["vmc_fx_n"], np.zeros(n), ts["vmc_fz_n"]], axis=1) * FORCE_SCALE_M_PER_N,
                       ts["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"] * TORQUE_SCALE_M_PER_NM], axis=1)  # fmt: skip
    ok = np.isfinite(wrench).all(axis=2)  # (n, 2): force, torque
    times.add(VMC_WRENCH, "Arrows3D", "vectors", wrench[ok], ok.sum(1))
    times.add(VMC_WRENCH, "Arrows3D", "class_ids", np.nonzero(ok)[1], ok.sum(1))


@functools.cache
def _path_styles() -> tuple[tuple[pa.Field, pa.Array], ...]:
    """The static columns of the foot paths' styles (the same in every run)."""
    static = _StaticBatch()
    static.add(FEET_PLANNED_PATH, rr.LineStrips3D.from_fields(radii=[0.004]))
    static.add(FEET_MEASURED_PATH, rr.LineStrips3D.from_fields(colors=_LEG_COLORS, radii=[0.003]))
    return tuple(static.columns)


@functools.cache
def scene_styles() -> tuple[rr.chunk.Chunk, ...]:
    """The static styles of the world, feet and force entities (the same in every run), built once."""
    static = _StaticBatch()
    static.add(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    legs = rr.AnnotationContext([(i, leg, tuple(_PALE[i])) for i, leg in enumerate(LEG_NAMES)])
    static.add(FEET_PLANNED, legs, rr.Points3D.from_fields(radii=[0.02]))
    legs = rr.AnnotationContext([(i, leg, tuple(_LEG_COLORS[i])) for i, leg in enumerate(LEG_NAMES)])
    # The class ids only color these arrows (as per-instance colors did): no label at every arrow.
    static.add(CONTACT_FORCES, legs, rr.Arrows3D.from_fields(radii=[0.008], show_labels=False))
    wrench = rr.AnnotationContext([(0, "vmc force", (250, 250, 250)), (1, "vmc torque", (200, 80, 220))])
    static.add(VMC_WRENCH, wrench, rr.Arrows3D.from_fields(radii=[0.012], show_labels=False))
    return _static_chunks(static.columns)
