"""The arena: terrain + robot + physics options, compiled into a QuadrupedPhysics."""

from __future__ import annotations

from dataclasses import dataclass

from dm_control import mjcf

from repro.config.schema import RunConfig
from repro.model.legs import ROBOT_PREFIX  # noqa: F401 (re-exported: the scene attaches the robot under it)
from repro.native_table import G
from repro.model.robot import build_robot
from repro.model.terrain import TerrainSurface, add_terrain


@dataclass(frozen=True)
class Scene:
    mjcf_model: mjcf.RootElement
    terrain: TerrainSurface


def build_scene(cfg: RunConfig) -> Scene:
    arena = mjcf.RootElement(model="arena")
    arena.option.timestep = cfg.physics.timestep
    arena.option.integrator = cfg.physics.integrator
    arena.option.gravity = [0, 0, -G]  # the g of the VMC gravity term (eq. 21) and the C step
    arena.visual.headlight.ambient = [0.4, 0.4, 0.4]
    arena.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    getattr(arena.visual, "global").offwidth = 1280
    getattr(arena.visual, "global").offheight = 720
    arena.asset.add("texture", name="sky", type="skybox", builtin="gradient", rgb1=[0.6, 0.75, 0.9],
                    rgb2=[0.95, 0.95, 1.0], width=256, height=256)
    arena.worldbody.add("light", name="sun", pos=[0, 0, 6], dir=[0.2, 0.3, -1], directional=True,
                        diffuse=[0.6, 0.6, 0.6])
    terrain = add_terrain(arena, cfg.terrain, cfg.terrain_seed, cfg.physics.friction)

    ph = cfg.physics
    arena.option.cone, arena.option.impratio = ph.cone, ph.impratio
    arena.option.solver, arena.option.iterations = ph.solver, ph.iterations
    robot = build_robot(cfg.robot)
    for geom in robot.find_all("geom"):
        if geom.contype:
            geom.friction = [cfg.physics.friction, 0.005, 0.0001]
    # Contact settings on both sides of every contact (robot and ground: MuJoCo mixes the two, so equal
    # values are exactly these); condim is the larger of the two sides'.
    for geom in [*robot.find_all("geom"), *arena.find_all("geom")]:
        if geom.contype or geom.conaffinity:
            geom.condim, geom.solref, geom.solimp = ph.condim, list(ph.solref), list(ph.solimp)
    frame = arena.attach(robot)
    frame.add("freejoint", name="root")
    arena.worldbody.add("camera", name="side", mode="trackcom", pos=[0.5, -3.2, 1.2], xyaxes=[1, 0, 0, 0, 0.35, 1])
    return Scene(mjcf_model=arena, terrain=terrain)
