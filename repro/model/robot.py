"""The paper's quadruped (Table 1) as an MJCF model built with dm_control.mjcf.

Trunk box with a free joint; four legs with two pitch hinges each (hip, knee; axis +y), thigh and
shin capsules, a foot at the end of the shin (sphere, or a cylinder lying across the body), and a
torque motor per joint. Only the feet and the trunk collide, and only with the ground.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from dm_control import mjcf

from repro.config.schema import RobotConfig
from repro.model.kinematics import inverse
from repro.model.legs import EPS, JOINT_NAMES, LEG_NAMES, SIDE  # noqa: F401 (JOINT_NAMES: re-exported)

# Sensors per foot, in sensordata order: the contact sensor (count, force xyz, point xyz), then the
# foot site's world position, linear velocity and angular velocity (3 each).
FOOT_SENSORS = ("contact", "foot_framepos", "foot_framelinvel", "foot_frameangvel")


def hip_offsets(cfg: RobotConfig) -> np.ndarray:
    """(4, 3) hip positions in the trunk frame: the corners of the trunk (b, a of Table 1)."""
    b, a = cfg.trunk_length / 2, cfg.trunk_width / 2
    return np.stack([np.array(EPS) * b, np.array(SIDE) * a, np.zeros(4)], axis=1)


def nominal_joint_angles(cfg: RobotConfig) -> np.ndarray:
    """(4, 2) MuJoCo angles with every foot straight below its hip at hip_height (the balance pose)."""
    theta_h = np.radians(cfg.balance_angle_deg)
    return np.array(
        [inverse(0.0, -cfg.hip_height, cfg.thigh_length, cfg.shin_length, e, e * theta_h) for e in EPS]
    )


def foot_clearance(cfg: RobotConfig) -> float:
    """Distance from the foot point (end of the shin, the kinematic foot) to the bottom of the foot."""
    return cfg.foot.radius


def build_robot(cfg: RobotConfig) -> "mjcf.RootElement":
    from dm_control import mjcf  # here: the geometry helpers above serve episodes, which never import it

    root = mjcf.RootElement(model="quadruped")
    root.default.geom.contype = 0
    root.default.geom.conaffinity = 0
    root.default.joint.armature = cfg.armature  # A-armature
    root.asset.add("material", name="trunk_mat", rgba=[0.25, 0.35, 0.6, 1])
    root.asset.add("material", name="leg_mat", rgba=[0.75, 0.55, 0.25, 1])
    root.asset.add("material", name="foot_mat", rgba=[0.15, 0.15, 0.15, 1])

    # The free joint is added by the arena on the attachment frame (dm_control's walker pattern).
    trunk = root.worldbody.add("body", name="trunk")
    trunk.add(
        "geom",
        name="trunk",
        type="box",
        size=[cfg.trunk_length / 2, cfg.trunk_width / 2, cfg.trunk_height / 2],
        mass=cfg.trunk_mass,
        material="trunk_mat",
        contype=1,
    )
    trunk.add("site", name="imu", size=[0.02])

    ctrl = [-cfg.torque_limit, cfg.torque_limit]
    for leg, hip in zip(LEG_NAMES, hip_offsets(cfg)):
        thigh = trunk.add("body", name=f"{leg}_thigh", pos=hip.tolist())
        thigh.add("joint", name=f"{leg}_hip", type="hinge", axis=[0, 1, 0], range=[-160, 160], limited=True)
        thigh.add(
            "geom", name=f"{leg}_thigh", type="capsule", fromto=[0, 0, 0, 0, 0, -cfg.thigh_length],
            size=[cfg.leg_radius], mass=cfg.thigh_mass, material="leg_mat",
        )
        thigh.add("site", name=f"{leg}_hip", size=[0.01])
        shin = thigh.add("body", name=f"{leg}_shin", pos=[0, 0, -cfg.thigh_length])
        shin.add("joint", name=f"{leg}_knee", type="hinge", axis=[0, 1, 0], range=[-175, 175], limited=True)
        shin.add(
            "geom", name=f"{leg}_shin", type="capsule", fromto=[0, 0, 0, 0, 0, -cfg.shin_length],
            size=[cfg.leg_radius * 0.8], mass=cfg.shin_mass, material="leg_mat",
        )
        foot_pos = [0, 0, -cfg.shin_length]
        if cfg.foot.shape == "sphere":
            shin.add("geom", name=f"{leg}_foot", type="sphere", pos=foot_pos, size=[cfg.foot.radius],
                     mass=0.0, material="foot_mat", contype=1)
        elif cfg.foot.shape == "box":
            # The cylinder's footprint: 2 half_width across the body, 2 radius along it and deep.
            shin.add("geom", name=f"{leg}_foot", type="box", pos=foot_pos,
                     size=[cfg.foot.radius, cfg.foot.half_width, cfg.foot.radius], mass=0.0, material="foot_mat", contype=1)
        else:
            # A cylinder's (or capsule's) axis is its local z; zaxis=(0,1,0) lays it across the body. The
            # capsule's caps end where the cylinder ends: its segment is half_width - radius each way.
            size = ([cfg.foot.radius, cfg.foot.half_width] if cfg.foot.shape == "cylinder"
                    else [cfg.foot.radius, max(cfg.foot.half_width - cfg.foot.radius, 1e-4)])  # fmt: skip
            shin.add("geom", name=f"{leg}_foot", type=cfg.foot.shape, pos=foot_pos, zaxis=[0, 1, 0],
                     size=size, mass=0.0, material="foot_mat", contype=1)
        shin.add("site", name=f"{leg}_foot", pos=foot_pos, size=[0.01])
        # Net ground force on the foot, world axes, in one sensordata slice: [n_contacts, fx, fy, fz,
        # px, py, pz] (the force the foot exerts, the ground force on the robot is its negative; the
        # force-weighted contact point). With the foot site's position and velocities they give the
        # contact point's velocity at every physics step (repro.sim.contacts). Layout: FOOT_SENSORS.
        root.sensor.add("contact", name=f"{leg}_contact", geom1=f"{leg}_foot", data="found force pos",
                        reduce="netforce")  # fmt: skip
        for kind in ("framepos", "framelinvel", "frameangvel"):
            root.sensor.add(kind, name=f"{leg}_foot_{kind}", objtype="site", objname=f"{leg}_foot")
        for joint in ("hip", "knee"):
            root.actuator.add("motor", name=f"{leg}_{joint}", joint=f"{leg}_{joint}", ctrlrange=ctrl,
                              ctrllimited=True, gear=[1])
    return root


def total_mass(cfg: RobotConfig) -> float:
    return cfg.trunk_mass + 4 * (cfg.thigh_mass + cfg.shin_mass)
