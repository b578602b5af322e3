"""Compiled models kept per model structure, so a worker compiles each structure once.

Building the scene (dm_control MJCF -> XML -> MuJoCo's compiler) costs ~25-70 ms per run, more than a
5 s episode's overhead budget. What a run changes within one structure (the robot, the physics options,
the ground's kind and grid) is the heightfield's heights, which the compiler only copies and normalises;
so the first run of a structure compiles it, and every later run takes a copy of that compiled model and
writes its own heights into it (hfield data, the field's z range and the two ground geoms' heights, as
the compiler would have). The drawn conditions are then applied as before (repro.sim.conditions).

A compiled structure is also kept on disk (MuJoCo's binary model, `.mjb`, ~2 MB with the textures, in
$REPRO_MODEL_CACHE, by default ~/.cache/repro/models; `off` keeps none), in a folder per simulation code
version, MuJoCo version and dm_control version, named by the structure, with its sha256 beside it: a new
process (a worker, `repro run` of one run) loads it instead of importing dm_control and compiling. A file
that does not match its digest or does not load is compiled again and replaced; any folder can be
deleted at any time.

tests/test_models.py checks every array of the model and whole episodes against fresh compiles, bit for
bit, for flat, uneven and randomized runs, from memory and from disk.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import math
import os
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from repro.config.schema import RunConfig
from repro.model.terrain import TerrainSurface, compiled_hfield_data, hfield_placement, terrain_surface
from repro.sim.native_loop import corner_sums, use_native_falloff

use_native_falloff()  # the terrain's falloff (libm.quintic_falloff) in C where the extension is built

# Structures a worker keeps (each a few hundred kB): physics-sensitivity cycles through 18 per grid point.
CACHE_SIZE = 32


@dataclass(frozen=True)
class _Compiled:
    model: mujoco.MjModel  # never stepped: each run steps a copy
    hfield: int  # ids in the model, -1 for a plane
    terrain_geom: int
    ground_geom: int
    surface: TerrainSurface  # the compiled ground's (what a run of a whole-ground structure gets)
    scratch: mujoco.MjData  # for the statistics' kinematics at qpos0 (a data of this structure, reused)


_cache: OrderedDict[str, _Compiled] = OrderedDict()


# Built-in kinds whose compiled model differs only in its heights (written per run): the grid is structure.
HEIGHT_GRIDS = ("flat", "uneven")


def structure_key(cfg: RunConfig) -> str:
    """What the compiled model depends on besides the heights: everything build_scene reads (the robot,
    every physics option, the ground) but a built-in height grid's heights. Any other ground (a plug-in
    terrain) is structure as a whole, with its seed: it is compiled once per config, never rewritten."""
    t = cfg.terrain
    if t.kind in HEIGHT_GRIDS:
        ground: list = ["grid", t.size_x, t.size_y, t.x_dim, t.y_dim]
    elif t.kind == "plane":
        ground = ["plane"]
    else:
        ground = ["whole", t.model_dump(mode="json"), cfg.terrain_seed]
    blob = {"robot": cfg.robot.model_dump(mode="json"), "physics": cfg.physics.model_dump(mode="json"),
            "ground": ground}  # fmt: skip
    return json.dumps(blob, sort_keys=True)


def compile_scene(cfg: RunConfig, textures: bool = False) -> tuple[mujoco.MjModel, TerrainSurface]:
    """A fresh compile of the run's scene (the reference the cache must equal). Without its textures unless
    asked: they are only drawn (the sky and the ground's checker: 1.97 MB of a 2.0 MB model), and every run
    copies its model; a rendering (Fig. 5) compiles the scene with them. Nothing else of the model differs
    (tests/test_models.py)."""
    from repro.model.scene import build_scene  # dm_control's MJCF: imported only when a structure is new

    scene = build_scene(cfg)
    if not textures:
        _drop_textures(scene.mjcf_model)
    model = mujoco.MjModel.from_xml_string(scene.mjcf_model.to_xml_string(), scene.mjcf_model.get_assets())
    return model, scene.terrain


def _drop_textures(root) -> None:
    """Every texture of an MJCF tree (dm_control's), and the materials' references to them."""
    for material in root.find_all("material"):
        material.texture = None
    for texture in root.find_all("texture"):
        texture.remove()


def scene_model(cfg: RunConfig, key: str | None = None) -> tuple[mujoco.MjModel, TerrainSurface]:
    """The run's compiled model (a private copy, free to change) and its ground. `key`: the config's
    structure_key, where the caller has it already."""
    key = structure_key(cfg) if key is None else key
    entry = _cache.get(key)
    if entry is None:
        path = disk_path(key, cfg)
        loaded = _load(path)
        if loaded is None:
            model, surface = compile_scene(cfg)
            entry = _remember(key, _entry(model, surface))
            _save(path, model)
        else:  # a structure of the height grids: the file's heights are another run's, written over below
            entry = _remember(key, _entry(loaded, terrain_surface(cfg.terrain, cfg.terrain_seed, corner_sums)))
    _cache.move_to_end(key)
    model = copy.copy(entry.model)
    if cfg.terrain.kind not in HEIGHT_GRIDS:  # the whole ground is in the key: the compiled one is this run's
        return model, entry.surface
    # a run's heights with the noise's corner sums in C (a compile's too: its MJCF builder's came from numpy,
    # the same bits by construction, and one path for every run is the simpler one to trust)
    terrain = terrain_surface(cfg.terrain, cfg.terrain_seed, corner_sums)
    if entry.hfield >= 0:
        _write_heights(model, entry, terrain)
    return model, terrain


def clear_cache() -> None:
    """Forget the compiled structures of this process (the disk cache stays), and their spare data."""
    _cache.clear()
    _spare.clear()


# The MjData of finished episodes, per structure, for the next episode of that structure: a new one costs
# ~0.7 ms (its 14 MB arena, the bindings' views of every array), mj_resetData makes a used one what a new one
# is (MuJoCo's own reset: every array of the state set as mj_makeData sets it; the arena is scratch that
# MuJoCo writes before it reads). An episode takes one (`take_data`) and gives it back when done with it
# (`give_back`): one episode at a time uses a data, whatever the threads; an episode that raised keeps its.
_spare: OrderedDict[str, list[mujoco.MjData]] = OrderedDict()


def take_data(key: str, model: mujoco.MjModel) -> mujoco.MjData:
    """A data for `model` (of structure `key`, structure_key): a spare one reset for it, else a new one."""
    spare = _spare.get(key)
    if spare:
        data = spare.pop()
        mujoco.mj_resetData(model, data)
        return data
    return mujoco.MjData(model)


def give_back(key: str, data: mujoco.MjData) -> None:
    spare = _spare.setdefault(key, [])
    _spare.move_to_end(key)
    if len(spare) < 2:
        spare.append(data)
    if len(_spare) > CACHE_SIZE:
        _spare.popitem(last=False)


def _remember(key: str, entry: _Compiled) -> _Compiled:
    _cache[key] = entry
    if len(_cache) > CACHE_SIZE:
        _cache.popitem(last=False)
    return entry


def cache_folder() -> Path | None:
    """Where compiled structures are kept on disk ($REPRO_MODEL_CACHE; `off`: nowhere)."""
    setting = os.environ.get("REPRO_MODEL_CACHE", "")
    if setting.lower() == "off":
        return None
    if setting:
        return Path(setting)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "repro" / "models"


def disk_path(key: str, cfg: RunConfig) -> Path | None:
    """The structure's file: only the built-in grounds, whose surface a run computes from its config
    (a plug-in terrain's whole ground is its structure, and only its builder knows its surface)."""
    from repro.code_version import code_version

    folder = cache_folder()
    if folder is None or cfg.terrain.kind not in (*HEIGHT_GRIDS, "plane"):
        return None
    name = hashlib.sha256(key.encode()).hexdigest()[:32]
    # a folder per version of what writes a model (our code, dm_control's MJCF, MuJoCo's compiler): deletable
    return folder / f"{code_version()}-mujoco-{mujoco.__version__}-dm_control-{_dm_control_version()}" / f"{name}.mjb"


@functools.lru_cache(maxsize=1)
def _dm_control_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("dm-control")
    except PackageNotFoundError:
        return "unknown"


_DIGEST = 16  # hex digits of the file's sha256, kept in a line beside it


def _load(path: Path | None) -> mujoco.MjModel | None:
    """The model of a file whose bytes hash to its recorded digest (`<name>.mjb.sha256`), else None: a file
    damaged on disk or half replaced is compiled again, never loaded."""
    if path is None or not path.is_file():
        return None
    try:
        data, digest = path.read_bytes(), _digest_path(path).read_text().strip()
        if hashlib.sha256(data).hexdigest()[:_DIGEST] != digest:
            return None
        return mujoco.MjModel.from_binary_path(str(path))
    except Exception:  # noqa: BLE001 (unreadable, or from another build: compiled again and replaced)
        return None


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _save(path: Path | None, model: mujoco.MjModel) -> None:
    """Written whole beside it, then renamed: a reader sees no file or the whole file. A folder that
    cannot be written keeps nothing (the cache is an optimisation, never an error)."""
    if path is None:
        return
    unique = f"tmp-{os.getpid()}-{os.urandom(6).hex()}"  # writers on other hosts may share the folder
    tmp, tmp_digest = path.with_name(f".{path.name}.{unique}"), path.with_name(f".{path.name}.sha256.{unique}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        mujoco.mj_saveModel(model, str(tmp), None)
        tmp_digest.write_text(hashlib.sha256(tmp.read_bytes()).hexdigest()[:_DIGEST] + "\n")
        # the digest first: a reader between the two renames sees the old file and the new digest, and compiles
        os.replace(tmp_digest, _digest_path(path))
        os.replace(tmp, path)
    except Exception:  # noqa: BLE001 (an unwritable folder, a full disk: the run compiles next time)
        tmp.unlink(missing_ok=True)
        tmp_digest.unlink(missing_ok=True)


def _entry(model: mujoco.MjModel, surface: TerrainSurface) -> _Compiled:
    hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "terrain_hfield")
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    return _Compiled(copy.copy(model), hfield, geom, ground, surface, mujoco.MjData(model))


def _write_heights(model: mujoco.MjModel, entry: _Compiled, terrain: TerrainSurface) -> None:
    """What the compiler derives from the heights (repro.model.terrain.add_terrain), written in place with
    the compiler's own arithmetic (MuJoCo 4.0 src/user/user_objects.cc: mjCGeom::Compile, ComputeAABB,
    GetRBound, mjCBoundingVolumeHierarchy::MakeBVH; src/engine/engine_setconst.c: setStat)."""
    heights = terrain.heights
    hmin, span = hfield_placement(heights)
    h, g = entry.hfield, entry.terrain_geom
    adr = model.hfield_adr[h]
    model.hfield_data[adr : adr + heights.size] = compiled_hfield_data(heights)
    size = model.hfield_size[h]
    size[2] = span
    model.geom_pos[g, 2] = hmin
    model.geom_pos[entry.ground_geom, 2] = terrain.plane_height
    model.geom_size[g] = [size[0], size[1], 0.25 * size[2] + 0.5 * size[3]]
    # aabb (centre, half size) of the (min, max) box [-s0, -s1, -s3] .. [s0, s1, s2]
    lo, hi = [-size[0], -size[1], -size[3]], [size[0], size[1], size[2]]
    model.geom_aabb[g] = [(b + a) / 2 for a, b in zip(lo, hi)] + [(b - a) / 2 for a, b in zip(lo, hi)]
    model.geom_rbound[g] = math.sqrt(size[0] * size[0] + size[1] * size[1] + max(size[2] * size[2], size[3] * size[3]))
    model.geom_sameframe[g] = _SAMEFRAME_BODY if hmin == 0.0 else _SAMEFRAME_BODYROT
    model.geom_sameframe[entry.ground_geom] = _SAMEFRAME_BODY if terrain.plane_height == 0.0 else _SAMEFRAME_BODYROT
    _world_bvh(model)
    _box_statistics(model, entry.scratch)


# mjtSameFrame: a world geom with the identity orientation is at the body frame when its position is 0
_SAMEFRAME_BODY, _SAMEFRAME_BODYROT = 1, 3
_MJ_EPS = 1e-14  # mjEPS of the user model


def _world_bvh(model: mujoco.MjModel) -> None:
    """The world body's bounding volumes from its geoms' aabbs (MakeBVH with identity frames)."""
    adr, num = model.body_bvhadr[0], model.body_bvhnum[0]
    nodes = range(adr, adr + num)
    leaves = {int(model.bvh_nodeid[i]): i for i in nodes if model.bvh_nodeid[i] >= 0}
    for i in nodes:
        geoms = [model.bvh_nodeid[i]] if model.bvh_nodeid[i] >= 0 else list(leaves)
        lo, hi = [math.inf] * 3, [-math.inf] * 3
        for gid in geoms:
            c, e, p = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:], model.geom_pos[gid]
            for k in range(3):  # the box's corners, moved by the geom's position (identity rotations)
                lo[k] = min(lo[k], (c[k] - e[k]) + p[k], (c[k] + e[k]) + p[k])
                hi[k] = max(hi[k], (c[k] - e[k]) + p[k], (c[k] + e[k]) + p[k])
        for k in range(3):
            if abs(lo[k] - hi[k]) < _MJ_EPS:
                lo[k], hi[k] = lo[k] - _MJ_EPS, hi[k] + _MJ_EPS
        model.bvh_aabb[i] = [(hi[k] + lo[k]) / 2 for k in range(3)] + [(hi[k] - lo[k]) / 2 for k in range(3)]


def _box_statistics(model: mujoco.MjModel, d: mujoco.MjData) -> None:
    """stat.center and stat.extent: the box around bodies, joints, sites and geoms at qpos0 (setStat).
    `d`: a data of the model's structure (its kinematics depend on qpos and the model alone)."""
    d.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, d)
    rbound = model.geom_rbound.copy()
    for i in np.flatnonzero(rbound <= 0):  # planes and hfields without a bounding sphere
        if model.geom_type[i] == mujoco.mjtGeom.mjGEOM_PLANE:
            sx, sy = model.geom_size[i, :2]
            rbound[i] = max(sx, sy) * 0.1 if (sx or sy) else 0.01
        elif model.geom_type[i] == mujoco.mjtGeom.mjGEOM_HFIELD:
            rbound[i] = max(model.hfield_size[model.geom_dataid[i]]) * 0.1
    points = np.vstack([d.xpos[1:], d.xipos[1:], d.xanchor, d.site_xpos])
    lo = np.minimum(np.minimum(points.min(axis=0), (d.geom_xpos - rbound[:, None]).min(axis=0)), 1e10)
    hi = np.maximum(np.maximum(points.max(axis=0), (d.geom_xpos + rbound[:, None]).max(axis=0)), -1e10)
    model.stat.center[:] = (lo + hi) * 0.5
    if hi[0] > lo[0]:
        model.stat.extent = max(1e-5, max(hi[0] - lo[0], max(hi[1] - lo[1], hi[2] - lo[2])))
