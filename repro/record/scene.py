"""The 3D part of a recording: the ground (checkered plane, height-field mesh), the robot's geoms at
their replayed poses, the planned and measured feet, and the contact forces and virtual wrench as arrows.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import rerun as rr
from dm_control import mjcf

from repro.config.schema import RunConfig
from repro.control.gait import LEG_NAMES
from repro.model.robot import hip_offsets
from repro.model.terrain import GROUND_RGBA, TerrainSurface, add_terrain
from repro.record.replay import RobotReplay, _rotate, geom_poses
from repro.record.series import _LEG_RGB, _Columns, _TemporalBatch

# Entity paths.
WORLD = "world"
TERRAIN = "world/terrain"
FEET_PLANNED = "world/feet/planned"  # the cycloid swing target of each swinging leg, per step
FEET_MEASURED = "world/feet/measured"  # the foot sites, per step
FEET_PLANNED_PATH = "world/feet/planned_path"  # static: every planned swing, one strip each
FEET_MEASURED_PATH = "world/feet/measured_path"  # static: the whole foot path, one strip per leg
CONTACT_FORCES = "world/forces/contact"
VMC_FORCE = "world/forces/vmc_force"
VMC_TORQUE = "world/forces/vmc_torque"

# Arrow scales: contact forces of a 91 kg robot are ~450 N per stance foot -> ~0.45 m arrows.
FORCE_SCALE_M_PER_N = 0.001
TORQUE_SCALE_M_PER_NM = 0.01
CHECKER_TILE_M = 0.5  # ground tiles (motion cue on flat ground)
GROUND_MARGIN_M = 3.0  # ground drawn this far around the trunk's path


_TERRAINS: OrderedDict[str, TerrainSurface] = OrderedDict()  # the last few grounds (sweeps repeat them)


def _terrain_surface(cfg: RunConfig) -> TerrainSurface:
    """The episode's ground, as the scene builds it (into a throwaway MJCF root: nothing is compiled)."""
    seed = 0 if cfg.terrain.kind == "flat" else cfg.terrain_seed  # flat ground has no seed
    key = f"{cfg.terrain.model_dump_json()}/{seed}"
    if key not in _TERRAINS:
        _TERRAINS[key] = add_terrain(mjcf.RootElement(), cfg.terrain, cfg.terrain_seed, cfg.physics.friction)
        while len(_TERRAINS) > 4:
            _TERRAINS.popitem(last=False)
    _TERRAINS.move_to_end(key)
    return _TERRAINS[key]


def _log_terrain(rec: rr.RecordingStream, terrain: TerrainSurface, ts: _Columns) -> None:
    """Static ground: a checkered plane around the path, and the uneven patch as a height mesh."""
    x, y = ts["trunk_x_m"], ts["trunk_y_m"]
    lo = np.floor((np.array([x.min(), y.min()]) - GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    hi = np.ceil((np.array([x.max(), y.max()]) + GROUND_MARGIN_M) / CHECKER_TILE_M) * CHECKER_TILE_M
    if terrain.heights is None:
        rec.log(f"{TERRAIN}/ground", _checker_mesh(lo, hi, terrain.plane_height), static=True)
        return
    rec.log(f"{TERRAIN}/hfield", _height_mesh(terrain), static=True)
    inside = (np.abs(np.r_[lo, hi]) <= 0.5 * np.r_[terrain.size_x, terrain.size_y, terrain.size_x, terrain.size_y]).all()
    if not inside:  # the robot reaches the plane around the patch
        rec.log(f"{TERRAIN}/ground", _checker_mesh(lo, hi, terrain.plane_height - 1e-3), static=True)


def _checker_mesh(lo: np.ndarray, hi: np.ndarray, z: float) -> rr.Mesh3D:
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
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colors,
                     vertex_normals=np.tile([0.0, 0.0, 1.0], (len(verts), 1)))  # fmt: skip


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

def _log_robot(rec: rr.RecordingStream, robot: RobotReplay, ts: _Columns, times: _TemporalBatch) -> None:
    """Static shape per geom, plus one Transform3D column per geom from the replayed kinematics."""
    pos, quat = geom_poses(robot.model, robot.qpos(ts), robot.geoms)
    pos = pos.astype(np.float32)  # Rerun stores translations and quaternions as float32
    quat = quat[..., [1, 2, 3, 0]].astype(np.float32)  # xyzw
    for gi, (entity, shape) in enumerate(zip(robot.entities, robot.shapes)):
        rec.log(entity, shape, static=True)
        times.add(entity, "Transform3D", "translation", pos[:, gi])
        times.add(entity, "Transform3D", "quaternion", quat[:, gi])


def _hip_to_world(ts: _Columns, hips: np.ndarray, leg: int, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Hip-frame (x, z) of one leg -> world points: p = trunk + R (hip + [x, 0, z]) (pitch-only legs)."""
    local = hips[leg] + np.stack([x, np.zeros_like(x), z], axis=1)
    return ts["trunk_x_m", "trunk_y_m", "trunk_z_m"] + _rotate(ts["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"], local)


def _log_feet(rec: rr.RecordingStream, cfg, ts: _Columns, times: _TemporalBatch) -> None:
    """Planned (cycloid) and measured feet: the current points per step, the whole paths as static strips.

    One entity per kind holding the four legs (colored per leg), not one per leg: every entity costs
    a send call and a row-id column, and the feet are always looked at together.
    """
    hips = hip_offsets(cfg.robot)
    planned = np.stack(
        [_hip_to_world(ts, hips, i, ts[f"plan_{l}_x_m"], ts[f"plan_{l}_z_m"]) for i, l in enumerate(LEG_NAMES)], axis=1
    )  # (n, 4, 3); NaN where a leg has no plan (VMC stance)
    measured = _feet(ts)
    has_plan = np.isfinite(planned).all(axis=2)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    pale = (0.5 * colors + 127).astype(np.uint8)

    rec.log(FEET_MEASURED, rr.Points3D.from_fields(colors=colors, radii=[0.02]), static=True)
    times.add(FEET_MEASURED, "Points3D", "positions", measured.reshape(-1, 3))
    # Rows list only the legs with a plan, so per-instance colors would shift: color by class id (leg).
    rec.log(FEET_PLANNED, rr.AnnotationContext([(i, l, tuple(pale[i])) for i, l in enumerate(LEG_NAMES)]), static=True)
    rec.log(FEET_PLANNED, rr.Points3D.from_fields(radii=[0.02]), static=True)
    legs = np.broadcast_to(np.arange(4, dtype=np.uint16), has_plan.shape)
    times.add(FEET_PLANNED, "Points3D", "positions", planned[has_plan], has_plan.sum(1))
    times.add(FEET_PLANNED, "Points3D", "class_ids", legs[has_plan], has_plan.sum(1))

    strips, strip_colors = [], []
    for i in range(4):
        for s in _runs(has_plan[:, i]):
            if s.stop - s.start > 1:
                strips.append(planned[s, i].astype(np.float32))
                strip_colors.append(pale[i])
    if strips:
        rec.log(FEET_PLANNED_PATH, rr.LineStrips3D(strips, colors=strip_colors, radii=[0.004]), static=True)
    rec.log(FEET_MEASURED_PATH, rr.LineStrips3D(list(np.swapaxes(measured, 0, 1).astype(np.float32)), colors=colors,
                                                radii=[0.003]), static=True)  # fmt: skip


def _feet(ts: _Columns) -> np.ndarray:
    """(n, 4, 3) measured world positions of the foot sites."""
    return np.stack([ts[f"footw_{l}_x_m", f"footw_{l}_y_m", f"footw_{l}_z_m"] for l in LEG_NAMES], axis=1)


def _runs(mask: np.ndarray) -> list[slice]:
    """Maximal runs of True in a boolean array, as slices."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


def _log_forces(rec: rr.RecordingStream, ts: _Columns, times: _TemporalBatch) -> None:
    """Ground forces at the feet and the virtual wrench of eq. 23 at the trunk, as arrows."""
    n = len(ts)
    feet = _feet(ts)
    force = np.stack([ts[f"force_{l}_x_n", f"force_{l}_y_n", f"force_{l}_z_n"] for l in LEG_NAMES], axis=1)
    colors = np.array([_LEG_RGB[l] for l in LEG_NAMES], dtype=np.uint8)
    rec.log(CONTACT_FORCES, rr.Arrows3D.from_fields(colors=colors, radii=[0.008]), static=True)
    times.add(CONTACT_FORCES, "Arrows3D", "origins", feet.reshape(-1, 3))
    times.add(CONTACT_FORCES, "Arrows3D", "vectors", FORCE_SCALE_M_PER_N * force.reshape(-1, 3))

    # The wrench is in the trunk frame (x forward, z up); NaN for the trajectory controller -> no arrow.
    quat = ts["trunk_qw", "trunk_qx", "trunk_qy", "trunk_qz"]
    trunk = ts["trunk_x_m", "trunk_y_m", "trunk_z_m"]
    f_body = np.stack([ts["vmc_fx_n"], np.zeros(n), ts["vmc_fz_n"]], axis=1)
    t_body = ts["vmc_tx_nm", "vmc_ty_nm", "vmc_tz_nm"]
    for entity, body, scale, rgb in (
        (VMC_FORCE, f_body, FORCE_SCALE_M_PER_N, (250, 250, 250)),
        (VMC_TORQUE, t_body, TORQUE_SCALE_M_PER_NM, (200, 80, 220)),
    ):
        ok = np.isfinite(body).all(axis=1)
        rec.log(entity, rr.Arrows3D.from_fields(colors=[rgb], radii=[0.012]), static=True)
        times.add(entity, "Arrows3D", "origins", trunk[ok], ok)
        times.add(entity, "Arrows3D", "vectors", scale * _rotate(quat[ok], body[ok]), ok)
