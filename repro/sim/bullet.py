"""PyBullet as the second physics engine (`physics.engine: bullet`, repro.sim.engines).

The robot is built from the run's compiled MuJoCo model, so both engines simulate the same bodies: the
trunk as the base of a Featherstone multibody, a revolute link per MuJoCo hinge, each link with MuJoCo's
mass, centre of mass, principal inertia and frame, and the colliding geoms (trunk box, feet) as collision
shapes in the geoms' frames; the ground is the run's height grid (and the fallback plane below it).
Randomized conditions are already in the compiled model (repro.sim.conditions), so they carry over.

Bullet integrates the dynamics and finds the contacts. After each step the state it reached is written
into the run's MjData, where MuJoCo computes only kinematics and the non-contact sensors (contacts are
disabled in that model), and the contact sensors' slots are filled from Bullet's contact points in the
MuJoCo sensor's layout. So the controllers, the fall test, the timeseries and the metrics read the same
arrays from either engine.

What differs, registered (A-bullet): Bullet has no joint armature, so a Bullet run needs robot.armature 0
(without it the two mass matrices agree to 1e-15); friction is combined as a product (the ground's is set
to 1, so a contact gets the foot's, which is MuJoCo's max of the pair as both sides are equal); contact
softness, solver and margins are Bullet's defaults (`BULLET_SETTINGS`); the first row has no contacts
(Bullet finds and solves them in its first step, MuJoCo's mj_forward already at the initial state).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from repro.model.legs import ROBOT_PREFIX
from repro.model.terrain import TerrainSurface

# Bullet settings that are not MuJoCo's model: its defaults, stated (A-bullet) and recorded per run.
BULLET_SETTINGS = {
    "solver_iterations": 50,  # Bullet's default numSolverIterations
    "ground_friction": 1.0,  # Bullet multiplies the two sides' friction: the foot's value acts alone
    "restitution": 0.0,
}


def xyzw(q_wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


def wxyz(q_xyzw) -> np.ndarray:
    x, y, z, w = q_xyzw
    return np.array([w, x, y, z])


def _rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), np.asarray(q_wxyz, dtype=float))
    return out


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


@dataclass(frozen=True)
class _Layout:
    """Which MuJoCo body, joint and geom each Bullet link stands for."""

    trunk: int  # MuJoCo body id of the base
    link_bodies: list[int]  # MuJoCo body per Bullet link (hinge links, in MuJoCo body order)
    link_dofs: list[int]  # the hinge's dof address
    link_qpos: list[int]  # the hinge's qpos address
    foot_links: list[int]  # Bullet link index of each leg's foot geom (LEG_NAMES order)


def _rpy(q_wxyz) -> str:
    """URDF's fixed-axis roll, pitch, yaw of a MuJoCo quaternion (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    from repro.sim.physics import quat_to_rpy

    return " ".join(repr(float(v)) for v in quat_to_rpy(q_wxyz))


def _xyz(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _geometry(m: mujoco.MjModel, g: int) -> str:
    """URDF geometry of MuJoCo geom g (the same shape: MuJoCo's sizes are half sizes)."""
    kind, size = m.geom_type[g], m.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return f'<box size="{_xyz(2 * size)}"/>'
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return f'<sphere radius="{float(size[0])!r}"/>'
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return f'<cylinder radius="{float(size[0])!r}" length="{2 * float(size[1])!r}"/>'
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # length: the cylinder part's, caps extra (as MuJoCo's 2 size[1])
        return f'<capsule radius="{float(size[0])!r}" length="{2 * float(size[1])!r}"/>'
    raise ValueError(f"geom '{m.geom(g).name}': type {mujoco.mjtGeom(kind).name} has no Bullet shape here")


def robot_urdf(m: mujoco.MjModel, lay: "_Layout") -> str:
    """The robot of compiled model m as URDF: the trunk as the base link, one link per hinge body, with
    MuJoCo's masses, inertial frames, principal inertias, joint frames, axes and limits, and the colliding
    geoms as collision shapes in their frames."""

    def link(name: str, b: int) -> str:
        i = m.body_inertia[b]
        g = _colliding_geom(m, b)
        coll = (f'<collision><origin xyz="{_xyz(m.geom_pos[g])}" rpy="{_rpy(m.geom_quat[g])}"/>'
                f"<geometry>{_geometry(m, g)}</geometry></collision>") if g >= 0 else ""  # fmt: skip
        return (f'<link name="{name}"><inertial><origin xyz="{_xyz(m.body_ipos[b])}" rpy="{_rpy(m.body_iquat[b])}"/>'
                f'<mass value="{float(m.body_mass[b])!r}"/><inertia ixx="{float(i[0])!r}" iyy="{float(i[1])!r}" izz="{float(i[2])!r}" '
                f'ixy="0" ixz="0" iyz="0"/></inertial>{coll}</link>')  # fmt: skip

    names = {lay.trunk: "trunk", **{b: f"link{k}" for k, b in enumerate(lay.link_bodies)}}
    parts = [link("trunk", lay.trunk)]
    for b in lay.link_bodies:
        j = m.body_jntadr[b]
        parts.append(link(names[b], b))
        lo, hi = (m.jnt_range[j] if m.jnt_limited[j] else (-1e9, 1e9))
        parts.append(
            f'<joint name="j{names[b]}" type="revolute"><parent link="{names[m.body_parentid[b]]}"/>'
            f'<child link="{names[b]}"/><origin xyz="{_xyz(m.body_pos[b])}" rpy="{_rpy(m.body_quat[b])}"/>'
            f'<axis xyz="{_xyz(m.jnt_axis[j])}"/><limit lower="{float(lo)!r}" upper="{float(hi)!r}" effort="1e9" '
            f'velocity="1e9"/></joint>'
        )
    return f'<?xml version="1.0"?><robot name="quadruped">{"".join(parts)}</robot>'


def _colliding_geom(m: mujoco.MjModel, body: int) -> int:
    geoms = [g for g in range(m.body_geomadr[body], m.body_geomadr[body] + m.body_geomnum[body]) if m.geom_contype[g]]
    if len(geoms) > 1:
        raise ValueError(f"body '{m.body(body).name}' has {len(geoms)} colliding geoms; the Bullet model takes one")
    return geoms[0] if geoms else -1


def _layout(m: mujoco.MjModel) -> _Layout:
    from repro.control.gait import LEG_NAMES

    trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + "trunk")
    free = m.body_parentid[trunk]  # the attachment frame carries the free joint; the trunk sits at its origin
    if m.jnt_type[m.body_jntadr[free]] != mujoco.mjtJoint.mjJNT_FREE or m.body_mass[free] != 0.0:
        raise ValueError("the Bullet model expects the trunk's parent to be a massless frame with the free joint")
    if np.any(m.body_pos[trunk] != 0.0) or np.any(m.body_quat[trunk] != [1.0, 0.0, 0.0, 0.0]):
        raise ValueError("the Bullet model expects the trunk at the free joint's frame")
    bodies = [b for b in range(trunk + 1, m.nbody)]
    for b in bodies:
        j = m.body_jntadr[b]
        if m.body_jntnum[b] != 1 or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or np.any(m.jnt_pos[j] != 0.0):
            raise ValueError(f"body '{m.body(b).name}': the Bullet model takes one hinge at the body's origin")
    if np.any(m.dof_armature != 0.0):  # the schema refuses it too (robot.armature)
        raise ValueError("Bullet has no joint armature: the model needs robot.armature 0")
    feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{ROBOT_PREFIX}{leg}_foot") for leg in LEG_NAMES]
    return _Layout(
        trunk=trunk,
        link_bodies=bodies,
        link_dofs=[int(m.jnt_dofadr[m.body_jntadr[b]]) for b in bodies],
        link_qpos=[int(m.jnt_qposadr[m.body_jntadr[b]]) for b in bodies],
        foot_links=[bodies.index(int(m.geom_bodyid[g])) for g in feet],
    )


class BulletEngine:
    """One run's PyBullet world, stepped from and read back into the run's MjData (see module doc)."""

    name = "bullet"

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, terrain: TerrainSurface, contact_sensors: np.ndarray):
        self.m, self.d, self.layout = m, d, _layout(m)
        self.contact_sensors = np.asarray(contact_sensors)
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # MuJoCo computes kinematics and sensors only
        c = self.client = Client()
        try:
            self._build(terrain)
        except BaseException:
            c.disconnect()  # a world per run: none left behind in a long-lived worker
            raise

    def _build(self, terrain: TerrainSurface) -> None:
        c, m = self.client, self.m
        c.setGravity(*m.opt.gravity.tolist())
        c.setTimeStep(float(m.opt.timestep))
        c.setPhysicsEngineParameter(numSolverIterations=BULLET_SETTINGS["solver_iterations"],
                                    deterministicOverlappingPairs=1)  # fmt: skip
        self.ground = _ground(c, terrain)
        self.robot = self._robot()
        lo, hi = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        limited = m.actuator_ctrllimited.astype(bool)
        self._lo, self._hi = np.where(limited, lo, -np.inf), np.where(limited, hi, np.inf)
        self._lo, self._hi = self._lo.tolist(), self._hi.tolist()
        self._gear = m.actuator_gear[:, 0].tolist()
        # actuator i drives the hinge of Bullet link act_link[i]
        dof_to_link = {dof: i for i, dof in enumerate(self.layout.link_dofs)}
        self._act_link = [dof_to_link[int(m.jnt_dofadr[m.actuator_trnid[i, 0]])] for i in range(m.nu)]
        self._joints = list(range(len(self.layout.link_bodies)))

    # --- building -------------------------------------------------------------------------------
    def _robot(self) -> int:
        c, m, lay = self.client, self.m, self.layout
        t = lay.trunk
        self._base_ipos = m.body_ipos[t].copy()
        self._base_iquat = m.body_iquat[t].copy()
        with tempfile.TemporaryDirectory(prefix="repro-bullet-") as tmp:  # loadURDF reads a file
            path = Path(tmp) / "quadruped.urdf"
            path.write_text(robot_urdf(m, lay))
            # implicit cylinders: without the flag Bullet would mesh the cylinder foot into a polygon hull
            robot = c.loadURDF(str(path), flags=c.URDF_USE_INERTIA_FROM_FILE | c.URDF_USE_IMPLICIT_CYLINDER)
        n = len(lay.link_bodies)
        c.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0)  # Bullet's default 0.04 each
        for i in range(n):
            c.changeDynamics(robot, i, maxJointVelocity=1e4, linearDamping=0.0, angularDamping=0.0)
        world = (m.geom_bodyid == 0) & (m.geom_contype > 0)
        ground_mu = float(m.geom_friction[world, 0].max())
        for k, b in enumerate([t, *lay.link_bodies]):
            g = _colliding_geom(m, b)
            if g >= 0:  # MuJoCo's friction of the pair: the larger side's
                c.changeDynamics(robot, k - 1, lateralFriction=max(float(m.geom_friction[g, 0]), ground_mu),
                                 restitution=BULLET_SETTINGS["restitution"])  # fmt: skip
        # no joint motors (Bullet's default velocity motors act as joint friction)
        c.setJointMotorControlArray(robot, list(range(n)), c.VELOCITY_CONTROL, forces=[0.0] * n)
        return robot

    # --- the state, both ways -------------------------------------------------------------------
    def start(self) -> None:
        """Take over the state in MjData (the initial pose and velocities)."""
        c, d, lay = self.client, self.d, self.layout
        q = d.qpos[3:7].copy()
        com = d.qpos[0:3] + _rotate(q, self._base_ipos)
        c.resetBasePositionAndOrientation(self.robot, com.tolist(), xyzw(_quat_mul(q, self._base_iquat)))
        omega = _rotate(q, d.qvel[3:6])  # MuJoCo: local angular velocity; Bullet: world
        v_com = d.qvel[0:3] + np.cross(omega, com - d.qpos[0:3])
        c.resetBaseVelocity(self.robot, v_com.tolist(), omega.tolist())
        for i, (qa, va) in enumerate(zip(lay.link_qpos, lay.link_dofs)):
            c.resetJointState(self.robot, i, float(d.qpos[qa]), float(d.qvel[va]))
        self._read_contacts()

    def _read_state(self) -> None:
        c, d, lay = self.client, self.d, self.layout
        com, q_com = c.getBasePositionAndOrientation(self.robot)
        v_com, omega = c.getBaseVelocity(self.robot)
        q = _quat_mul(wxyz(q_com), _conj(self._base_iquat))
        mujoco.mju_normalize4(q)
        if q @ d.qpos[3:7] < 0.0:  # the same rotation; keep the sign continuous, as MuJoCo's integration does
            q = -q
        offset = _rotate(q, self._base_ipos)
        (wx, wy, wz), (ox, oy, oz) = omega, offset
        d.qpos[0:3] = (com[0] - ox, com[1] - oy, com[2] - oz)
        d.qpos[3:7] = q
        d.qvel[0:3] = (v_com[0] - (wy * oz - wz * oy), v_com[1] - (wz * ox - wx * oz), v_com[2] - (wx * oy - wy * ox))
        d.qvel[3:6] = _rotate(_conj(q), np.array(omega))
        states = c.getJointStates(self.robot, self._joints)
        d.qpos[lay.link_qpos] = [st[0] for st in states]
        d.qvel[lay.link_dofs] = [st[1] for st in states]

    def _read_contacts(self) -> None:
        """The contact sensors' slots (repro.model.robot: count, force the foot exerts, force-weighted point)."""
        sd = self.d.sensordata
        points: dict[int, list] = {}
        for pt in self.client.getContactPoints(bodyA=self.robot):  # one call, sorted by link
            points.setdefault(pt[3], []).append(pt)
        for adr, link in zip(self.contact_sensors, self.layout.foot_links):
            n, force, weighted, total = 0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0
            for pt in points.get(link, ()):
                fn = pt[9]
                if fn <= 0.0:
                    continue  # a point within Bullet's contact threshold that carries no force: not touching
                n += 1
                # the ground's force on the foot: normal (on B, towards A) and the two friction directions
                normal, f1, dir1, f2, dir2, on_a, on_b = pt[7], pt[10], pt[11], pt[12], pt[13], pt[5], pt[6]
                for k in range(3):
                    force[k] += fn * normal[k] + f1 * dir1[k] + f2 * dir2[k]
                    weighted[k] += fn * 0.5 * (on_a[k] + on_b[k])
                total += fn
            sd[adr] = n
            sd[adr + 1 : adr + 4] = (-force[0], -force[1], -force[2])
            sd[adr + 4 : adr + 7] = [w / total for w in weighted] if total > 0 else 0.0

    # --- one physics step (the engine seam's `step(m, d)`) ---------------------------------------
    def step(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        c = self.client
        forces = [0.0] * len(self._joints)
        for link, u, lo, hi, gear in zip(self._act_link, d.ctrl.tolist(), self._lo, self._hi, self._gear):
            forces[link] += (lo if u < lo else hi if u > hi else u) * gear  # MuJoCo's clamp, then the gear
        c.setJointMotorControlArray(self.robot, self._joints, c.TORQUE_CONTROL, forces=forces)
        push = d.xfrc_applied[self.layout.trunk]
        if push.any():  # at the trunk's centre of mass, as MuJoCo applies xfrc_applied
            com, _ = c.getBasePositionAndOrientation(self.robot)
            c.applyExternalForce(self.robot, -1, push[0:3].tolist(), com, c.WORLD_FRAME)
            if push[3:].any():
                c.applyExternalTorque(self.robot, -1, push[3:].tolist(), c.WORLD_FRAME)
        # As after mj_step, MjData then holds the new state, and the sensors of the state the step started
        # from: MuJoCo's kinematic sensors here (contacts disabled in m), Bullet's contacts, which it detects
        # at the start of the step and solves in it (repro.sim.contacts: t = j dt is step j's start).
        mujoco.mj_forward(m, d)
        c.stepSimulation()
        self._read_contacts()
        self._read_state()
        d.time += m.opt.timestep
        mujoco.mj_checkPos(m, d)  # mj_step's own checks: a bad state raises the warning that ends the run
        mujoco.mj_checkVel(m, d)

    def settings(self) -> dict:
        return {"engine": "bullet", "pybullet": _pybullet_version(), **BULLET_SETTINGS}

    def close(self) -> None:
        self.client.disconnect()


class Client:
    """A PyBullet world of its own (DIRECT, no GUI): pybullet's functions with this world's id bound.

    pybullet prints its build time on import and argv on connect to the C stdout and stderr; both are silenced so a
    run's output stays one line per event."""

    def __init__(self) -> None:
        with _quiet_stdout():
            pb = _pybullet()
            self._pb, self.id = pb, pb.connect(pb.DIRECT)

    def __getattr__(self, name: str):
        attr = getattr(self._pb, name)
        if callable(attr):
            attr = functools.partial(attr, physicsClientId=self.id)
        setattr(self, name, attr)  # bound once
        return attr

    def disconnect(self) -> None:
        if self.id >= 0:
            self._pb.disconnect(physicsClientId=self.id)
            self.id = -1


@contextlib.contextmanager
def _quiet_stdout():
    """fds 1 and 2 to /dev/null for pybullet's import and connect (their banners only; errors raise)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved, null = (os.dup(1), os.dup(2)), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C's buffered output, before the fds are back
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
        os.close(null)


def _pybullet():
    import pybullet

    return pybullet


def _pybullet_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pybullet")
    except PackageNotFoundError:
        return "unknown"


def _conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _ground(c, terrain: TerrainSurface) -> list[int]:
    """The run's ground: its height grid as a Bullet heightfield, and the fallback plane below it.

    Bullet splits a cell along the other diagonal than MuJoCo ((x, y+1)-(x+1, y) against (x, y)-(x+1,
    y+1)); turned a quarter about z, Bullet's grid has MuJoCo's triangles: local u = world y, v = -x. Bullet
    centres a heightfield on its height range, so the body sits at the range's middle."""
    bodies = []
    plane = c.createCollisionShape(c.GEOM_PLANE)
    bodies.append(c.createMultiBody(0, plane, basePosition=[0, 0, terrain.plane_height]))
    h = terrain.heights
    if h is not None:
        ny, nx = h.shape
        data = h[:, ::-1].T.ravel()  # data[i + j * ny] = h[i, nx - 1 - j]
        shape = c.createCollisionShape(
            c.GEOM_HEIGHTFIELD, meshScale=[terrain.size_y / (ny - 1), terrain.size_x / (nx - 1), 1.0],
            heightfieldData=data.tolist(), numHeightfieldRows=ny, numHeightfieldColumns=nx,
        )  # fmt: skip
        z = 0.5 * (float(h.min()) + float(h.max()))
        quarter = [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]
        bodies.append(c.createMultiBody(0, shape, basePosition=[0, 0, z], baseOrientation=quarter))
    for b in bodies:
        c.changeDynamics(b, -1, lateralFriction=BULLET_SETTINGS["ground_friction"], restitution=BULLET_SETTINGS["restitution"])
    return bodies
