"""The one pydantic model between YAML files, command-line overrides and the code.

Every default here is either the paper's value (cited) or an assumption that is listed, with its
reason, in `repro.assumptions`. Unknown keys are rejected everywhere (``extra="forbid"``).
"""

from __future__ import annotations

import functools
import types
import typing
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel, ConfigDict, Field, SerializeAsAny, ValidationInfo, WithJsonSchema, field_validator, model_validator,
)  # fmt: skip
from pydantic_core import PydanticCustomError

from repro.registry.controllers import builtin_names as builtin_controllers

def _scalar_kinds(annotation: Any) -> set[str]:
    """'number' / 'bool' / 'other' for each alternative of a field's type (tuples: their elements)."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _scalar_kinds(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        return set().union(*(_scalar_kinds(a) for a in typing.get_args(annotation)))
    if annotation is bool:
        return {"bool"}
    if annotation in (int, float):
        return {"number"}
    if annotation is type(None):
        return {"none"}
    return {"other"}


def _strict_scalar(value: Any, kinds: set[str]) -> str | None:
    """Why value is not acceptable for a field of these kinds (None: acceptable)."""
    if value is None or "other" in kinds:
        return None
    if "number" in kinds and "bool" not in kinds and (isinstance(value, bool) or not isinstance(value, (int, float))):
        return f"Input should be a number, not {_shown(value)}"
    if "bool" in kinds and "number" not in kinds and not isinstance(value, bool):
        return f"Input should be true or false, not {_shown(value)}"
    return None


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return f"{'the string ' if isinstance(value, str) else 'a ' + type(value).__name__ + ' '}{value!r}"[:80]


class Strict(BaseModel):
    """Unknown keys are errors, floats are finite, booleans are not numbers and numbers not booleans."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_number_coercion(cls, data: Any) -> Any:
        """error type strict_scalar, its context naming the field (the message is reported as field: reason)."""
        if not isinstance(data, dict):
            return data
        checks = _field_checks(cls)
        for name, value in data.items():  # in the input's order: the first wrong field is the one reported
            check = checks.get(name) if isinstance(name, str) else None
            if check is None:
                continue
            problem = None
            if isinstance(check, _Scalar):
                if type(value) in check.fine:  # the common case, decided without a call
                    continue
                problem = _strict_scalar(value, check.kinds)
            elif isinstance(value, (list, tuple)):  # a tuple or list field: the kinds of each element
                if check.fine and all(type(v) in check.fine for v in value):  # the common case, no call each
                    continue
                items = zip(check.kinds, value) if isinstance(check, _Fixed) else ((check.kinds, v) for v in value)
                for i, (item_kinds, item) in enumerate(items):
                    if problem := _strict_scalar(item, item_kinds):
                        name = f"{name}.{i}"
                        break
            if problem:
                raise PydanticCustomError("strict_scalar", "{field}: {reason}", {"field": name, "reason": problem})
        return data


class _Scalar(typing.NamedTuple):
    kinds: set[str]
    fine: tuple[type, ...]  # the exact types _strict_scalar accepts for these kinds without looking further


class _Fixed(typing.NamedTuple):  # tuple[X, Y, ...]: element i has kinds[i]
    kinds: tuple[set[str], ...]
    fine: tuple[type, ...] = ()  # the exact types every element's kinds accept without looking further


class _Each(typing.NamedTuple):  # tuple[X, ...], list[X]: every element has kinds
    kinds: set[str]
    fine: tuple[type, ...] = ()


def _refusable(kinds: set[str]) -> bool:
    """Whether _strict_scalar can refuse a value for these kinds: a number or a boolean field, not both."""
    return "other" not in kinds and ("number" in kinds) != ("bool" in kinds)


def _elements(annotation: Any) -> _Fixed | _Each | None:
    """A tuple or list field's element kinds (through Annotated and Optional), None for any other field."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _elements(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        alternatives = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _elements(alternatives[0]) if len(alternatives) == 1 else None
    args = typing.get_args(annotation)
    if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
        return _Fixed(tuple(_scalar_kinds(a) for a in args))
    if origin in (tuple, list) and args:
        return _Each(_scalar_kinds(args[0]))
    return None


@functools.lru_cache(maxsize=None)
def _field_checks(cls: type[BaseModel]) -> dict[str, _Scalar | _Fixed | _Each]:
    """Per field of a model class that _strict_scalar can refuse: its scalar kinds, or a tuple or list
    field's element kinds (once per class: the annotations do not change; a field that can never be
    refused, such as one of another type or a number-or-bool, is never looked at)."""
    out: dict[str, _Scalar | _Fixed | _Each] = {}
    for name, field in cls.model_fields.items():
        annotation = field.annotation
        if (elements := _elements(annotation)) is not None:
            kinds = elements.kinds if isinstance(elements, _Fixed) else (elements.kinds,)
            if any(_refusable(k) for k in kinds):
                # the types fine for every element: for each kind _strict_scalar can refuse
                fine = set.intersection(*(set(_fine(k)) for k in kinds if _refusable(k)))
                out[name] = elements._replace(fine=tuple(t for t in (int, float, bool, type(None)) if t in fine))
        elif _refusable(kinds := _scalar_kinds(annotation)):
            out[name] = _Scalar(kinds, _fine(kinds))
    return out


def _fine(kinds: set[str]) -> tuple[type, ...]:
    """The exact types _strict_scalar accepts for these (refusable) kinds without looking further."""
    return (int, float, type(None)) if "number" in kinds else (bool, type(None))


PosFloat = Annotated[float, Field(gt=0)]


def stored(info: ValidationInfo | None) -> bool:
    """Validating a stored run's config.yaml for reading (`context={"stored": True}`): plug-ins are not
    imported and their stored params and source hashes are kept, so a report never needs the plug-in."""
    return bool(info is not None and isinstance(info.context, dict) and info.context.get("stored"))


def _one_line(exc: Exception) -> str:
    """A plug-in's pydantic error as 'params.field: message'; anything else as its message."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            first = errors()[0]
            where = ".".join(str(p) for p in first.get("loc", ()))
            return f"params.{where}: {first.get('msg')}" if where else str(first.get("msg"))
        except Exception:  # an `errors` that is not pydantic's
            pass
    return (str(exc).splitlines() or [type(exc).__name__])[0]


class FootConfig(Strict):
    """Foot collision shape. The paper's kinematics imply a point foot; see assumption A-foot."""

    shape: Literal["sphere", "cylinder", "capsule", "box"] = Field(
        "cylinder", description="capsule and box: the cylinder's footprint (length 2 half_width across, 2 radius deep)"
    )
    radius: PosFloat = 0.03
    half_width: PosFloat = Field(0.08, description="cylinder half-length along the body y axis [m]")


class RobotConfig(Strict):
    """Table 1 of the paper (b, a, h, l1, l2, m_b, m_t, m_s), hip height of Sec. 3.4."""

    trunk_length: PosFloat = 1.0  # 2b
    trunk_width: PosFloat = 0.5  # 2a
    trunk_height: PosFloat = 0.2  # Table 1 h
    trunk_mass: PosFloat = 55.0
    thigh_length: PosFloat = 0.35
    thigh_mass: PosFloat = 7.0
    shin_length: PosFloat = 0.35
    shin_mass: PosFloat = 2.0
    hip_height: PosFloat = 0.6  # Sec. 3.4 h
    balance_angle_deg: float = Field(30.0, ge=0, lt=90, description="theta_h: +front, -hind")
    leg_radius: PosFloat = 0.025
    torque_limit: PosFloat = Field(400.0, description="per joint [N m]")
    armature: float = Field(0.01, ge=0, le=1.0, description="rotor inertia on every hinge [kg m^2] (A-armature)")
    foot: FootConfig = FootConfig()

    @model_validator(mode="after")
    def _reachable(self) -> "RobotConfig":
        if self.hip_height >= self.thigh_length + self.shin_length:
            raise ValueError("hip_height must be shorter than thigh_length + shin_length (leg cannot reach)")
        return self


# Engines beside MuJoCo: the module each needs and the extra that installs it (repro.sim.engines).
ENGINE_PACKAGES: dict[str, tuple[str, str]] = {"bullet": ("pybullet", "bullet")}


def missing_engine(engine: str) -> str | None:
    """'needs pybullet: pip install ...' if `engine` cannot run here, else None (nothing is imported)."""
    import importlib.util

    if engine in ENGINE_PACKAGES and importlib.util.find_spec(ENGINE_PACKAGES[engine][0]) is None:
        module, extra = ENGINE_PACKAGES[engine]
        return f"needs {module}: pip install -e '.[{extra}]'"
    return None


# Settings of MuJoCo's integrator, contacts and solver, which another engine does not have.
MUJOCO_ONLY = ("integrator", "cone", "condim", "impratio", "solref", "solimp", "solver", "iterations")


class PhysicsConfig(Strict):
    engine: Literal["mujoco", "bullet"] = Field(
        "mujoco", description="physics engine: MuJoCo (the reference) or PyBullet (`pip install -e '.[bullet]'`; A-bullet)"
    )
    timestep: PosFloat = Field(0.0025, description="physics timestep [s]; see A-physics and `repro bench`")
    control_hz: PosFloat = Field(200.0, description="control frequency, Sec. 5 [Hz]")
    integrator: Literal["Euler", "implicit", "implicitfast", "RK4"] = "implicitfast"
    friction: float = Field(1.0, gt=0, le=3.0, description="foot-ground sliding friction")
    # Contact and solver settings (MuJoCo's defaults; the physics-sensitivity experiment varies each, A-contact):
    cone: Literal["pyramidal", "elliptic"] = Field("pyramidal", description="friction cone")
    condim: Literal[3, 4, 6] = Field(3, description="foot-ground contact dimension (3: sliding, 4: +torsion, 6: +rolling)")
    impratio: float = Field(1.0, ge=1.0, le=100.0, description="frictional-to-normal impedance ratio")
    solref: tuple[PosFloat, PosFloat] = Field(
        (0.02, 1.0), description="foot and ground contact softness: time constant [s], damping ratio"
    )
    solimp: tuple[float, float, float, float, float] = Field(
        (0.9, 0.95, 0.001, 0.5, 2.0), description="foot and ground impedance: dmin, dmax, width [m], midpoint, power"
    )
    solver: Literal["Newton", "CG", "PGS"] = Field("Newton", description="constraint solver")
    iterations: int = Field(100, ge=1, le=10000, description="solver iterations")

    @model_validator(mode="after")
    def _timestep_divides_period(self) -> "PhysicsConfig":
        ratio = (1.0 / self.control_hz) / self.timestep
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"timestep {self.timestep} s does not divide the control period "
                f"1/{self.control_hz} s into a whole number of steps (ratio {ratio:.4f})"
            )
        if self.solref[0] < 2 * self.timestep:
            raise ValueError(f"solref time constant {self.solref[0]} s is below 2 x timestep ({2 * self.timestep:g} s): "
                             "MuJoCo would clamp it to that")
        return self

    @model_validator(mode="after")
    def _engine_settings(self) -> "PhysicsConfig":
        if self.engine != "mujoco":  # Bullet has its own solver and contacts (repro.sim.bullet.BULLET_SETTINGS)
            for name in MUJOCO_ONLY:
                if getattr(self, name) != PhysicsConfig.model_fields[name].default:
                    raise ValueError(f"{name} is a MuJoCo setting; engine '{self.engine}' does not use it (A-bullet)")
        return self

    @field_validator("solimp")
    @classmethod
    def _impedance(cls, value: tuple) -> tuple:
        dmin, dmax, width, mid, power = value
        if not (0 < dmin <= dmax < 1 and width > 0 and 0 < mid < 1 and power >= 1):
            raise ValueError(f"{list(value)}: need 0 < dmin <= dmax < 1, width > 0, 0 < midpoint < 1, power >= 1")
        return value

    @property
    def substeps(self) -> int:
        return int(round((1.0 / self.control_hz) / self.timestep))


class GaitConfig(Strict):
    name: Literal["trot", "pace"] = "trot"
    swing_period: PosFloat = Field(0.5, description="T_y, Sec. 3.3 [s]")
    duty_factor: float = Field(0.5, gt=0, lt=1)
    stance_on_contact: bool = Field(
        False, description="a swing leg that touches down late in its swing enters stance at once "
        "(off = the paper's open-loop timed gait)",
    )
    contact_switch_after: float = Field(
        0.5, gt=0, le=1, description="with stance_on_contact: the part of the swing after which a touchdown switches"
    )

    @property
    def stance_period(self) -> float:
        return self.swing_period * self.duty_factor / (1.0 - self.duty_factor)

    @property
    def cycle_period(self) -> float:
        return self.swing_period + self.stance_period


class SwingConfig(Strict):
    step_length: PosFloat = Field(0.2, description="S_o [m]")
    step_height: PosFloat = Field(0.05, description="H_o [m]")
    mu: float = Field(
        0.05, ge=0.0, le=0.2, description="stop-time scale of eq. 3; 0 = composite cycloid of ref. [12]"
    )
    liftoff_blend: bool = Field(True, description="start each swing from the measured lift-off x")


class VMCGains(Strict):
    """Spring-damper gains of eq. 23 (the paper gives none)."""

    k_vx: float = Field(300.0, ge=0)
    k_h: float = Field(4000.0, ge=0)
    k_vz: float = Field(400.0, ge=0)
    k_phi_x: float = Field(600.0, ge=0)
    k_omega_x: float = Field(60.0, ge=0)
    k_psi_y: float = Field(1500.0, ge=0)
    k_omega_y: float = Field(150.0, ge=0)
    k_omega_z: float = Field(60.0, ge=0)
    mass_model: Literal["whole_robot", "trunk"] = Field("whole_robot", description="M in eq. 21")


class JointPD(Strict):
    kp: float = Field(400.0, ge=0)
    kd: float = Field(12.0, ge=0)


class ControllerConfig(Strict):
    name: str = Field(
        "proposed", description="a registered controller (repro.registry.controllers), an entry point of the group "
        "repro.controllers, or a plug-in 'module:Class' / 'file.py:Class'",
        json_schema_extra={"examples": builtin_controllers()},
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="the controller's own parameters, validated by its Params model"
    )
    source_sha: str | None = Field(
        None, description="filled at validation: a plug-in's source hash, so its runs are redone when it changes"
    )
    target_speed: float | None = Field(
        None, ge=0, le=2.0, description="v_xd [m/s]; null = S_o / T_stance (kinematically consistent)"
    )
    target_height: PosFloat | None = Field(None, description="h_bd [m]; null = robot.hip_height")
    vmc: VMCGains = VMCGains()
    swing_pd: JointPD = JointPD(kp=800.0, kd=16.0)  # see A-swing-pd
    stance_pd: JointPD = JointPD(kp=1000.0, kd=30.0)  # trajectory baseline only; see A-stance-pd
    fixed_swing_foot: tuple[float, float] = Field(
        (0.0, 0.05),
        description="vmc_fixed_swing: swing foot held at (x, lift) in the hip frame [m]; "
        "the joint values are its IK. Default: the apex of the paper's own swing.",
    )

    @field_validator("name")
    @classmethod
    def _registered(cls, name: str, info: ValidationInfo) -> str:
        from repro.registry import controllers as registry

        if not stored(info):
            registry.get(name)  # ControllerError (a ValueError): unknown, or a plug-in that does not import
        return name

    @model_validator(mode="before")
    @classmethod
    def _own_params(cls, data: Any, info: ValidationInfo) -> Any:
        """A plug-in's params are validated by its own model (and completed with its defaults)."""
        from repro.registry import controllers as registry

        if not isinstance(data, dict) or not isinstance(name := data.get("name", "proposed"), str) or stored(info):
            return data
        spec = registry.find(name)
        if spec is None:
            return data  # the name's own validator says why
        try:
            params = registry.validate_params(name, data.get("params") or {})
        except Exception as exc:  # ControllerError, the plug-in's ValidationError, or its own bug: one line
            raise PydanticCustomError("controller_params", "{reason}", {"reason": _one_line(exc)}) from None
        return {**data, "params": params, "source_sha": spec.source_sha}


class TerrainBase(Strict):
    """A ground kind's config: `kind` names its registry entry (repro.registry.terrains)."""

    kind: str
    source_sha: str | None = Field(
        None, description="filled at validation: a plug-in terrain's source hash (its runs go stale when it changes)"
    )

    def label(self) -> str:
        """How tables, figures and the viewer name this ground."""
        return self.kind


class FlatTerrain(TerrainBase):
    """Flat ground as a heightfield of zero amplitude on the uneven terrain's default grid, so flat and
    uneven ground share one contact model (MuJoCo's hfield collider; see assumption A-contact)."""

    kind: Literal["flat"] = "flat"
    size_x: PosFloat = Field(50.0, le=500.0, description="extent along x [m] (as UnevenTerrain)")
    size_y: PosFloat = Field(50.0, le=500.0, description="extent along y [m]")
    x_dim: int = Field(50, ge=2, le=2000, description="grid points along x")
    y_dim: int = Field(50, ge=2, le=2000, description="grid points along y")


class PlaneTerrain(TerrainBase):
    """MuJoCo's infinite plane: a different contact model from the heightfield (fewer contact points
    per cylinder foot); for the ablation that shows what the plane changes."""

    kind: Literal["plane"] = "plane"


class UnevenTerrain(TerrainBase):
    """Port of Webots' UnevenTerrain PROTO (the paper's Sec. 5); see repro.model.terrain."""

    kind: Literal["uneven"] = "uneven"
    height: float = Field(0.2, gt=0, le=2.0, description="size.y of the PROTO: the noise amplitude [m]")
    size_x: PosFloat = Field(50.0, le=500.0, description="extent along x [m]")
    size_y: PosFloat = Field(50.0, le=500.0, description="extent along y [m]")
    x_dim: int = Field(50, ge=2, le=2000, description="grid points along x")
    y_dim: int = Field(50, ge=2, le=2000, description="grid points along y")
    octaves: int = Field(3, ge=1, le=10)
    seed: int | None = Field(None, ge=0, description="randomSeed; null = the run seed")
    flat_start: float = Field(1.5, ge=0, description="half-size of a flat pad around the start [m]")

    def label(self) -> str:
        return f"uneven {self.height:.2f} m"


def _terrain_json_schema() -> dict[str, Any]:
    """`repro schema`: the built-in grounds' own schemas, a plug-in's (any fields, a 'module:Class' kind) and a
    name from terrains/ (validation itself goes through the registry, repro.registry.terrains)."""
    plugin = {"type": "object", "required": ["kind"], "properties": {"kind": {"type": "string", "pattern": ":"}},
              "description": "a plug-in terrain ('file.py:Class' / 'module:Class'), validated by its own model"}
    named = {"type": "string", "description": "a terrain file of terrains/ (e.g. uneven)"}
    return {"anyOf": [m.model_json_schema() for m in (FlatTerrain, PlaneTerrain, UnevenTerrain)] + [plugin, named]}


# Any registered ground (its own model validates it, chosen by `kind`); dumped with all its fields.
TerrainConfig = Annotated[SerializeAsAny[TerrainBase], WithJsonSchema(_terrain_json_schema())]


class InitConfig(Strict):
    perturbation_deg: float = Field(0.5, ge=0, le=10, description="std of initial roll, pitch, yaw")
    height_offset: float = Field(0.0, ge=-0.1, le=0.2)


class NoiseConfig(Strict):
    imu_angle_deg: float = Field(0.0, ge=0)
    gyro_rad_s: float = Field(0.0, ge=0)
    encoder_rad: float = Field(0.0, ge=0)


class FallConfig(Strict):
    max_roll_deg: float = Field(45.0, gt=0, le=180)
    max_pitch_deg: float = Field(45.0, gt=0, le=180)
    min_height: float = Field(0.25, gt=0, description="trunk height above the ground below it [m]")


class Dist(Strict):
    """A scalar distribution: uniform on [low, high], or normal(mean, std) clipped to [low, high]."""

    dist: Literal["uniform", "normal"] = "uniform"
    low: float
    high: float
    mean: float | None = None
    std: float | None = Field(None, ge=0)

    @model_validator(mode="after")
    def _consistent(self) -> "Dist":
        if self.low > self.high:
            raise ValueError(f"low {self.low} is above high {self.high}")
        if self.dist == "normal" and (self.mean is None or self.std is None):
            raise ValueError("a normal distribution needs mean and std")
        if self.dist == "uniform" and (self.mean is not None or self.std is not None):
            raise ValueError("a uniform distribution takes low and high only")
        return self


class PushSpec(Strict):
    """Random pushes on the trunk: an impulse of random size and direction at a random time."""

    impulse_ns: Dist = Field(description="impulse magnitude [N s]")
    direction: Literal["sagittal", "lateral", "any"] = Field(
        "any", description="sagittal: +-x, lateral: +-y (sign drawn), any: a uniform heading"
    )
    time_s: Dist = Field(Dist(low=5.0, high=6.0), description="push start [s]; one gait cycle = a random gait phase")
    duration_s: PosFloat = Field(0.1, le=1.0, description="the impulse is a constant force over this time [s]")


class Randomize(Strict):
    """What a seed draws (repro.config.randomize): each entry a distribution, absent = nominal.

    Scales multiply the nominal value. Drawn per run at experiment expansion from the run seed alone,
    so every controller sees the same conditions for a seed (common random numbers)."""

    friction_scale: Dist | None = None
    trunk_mass_scale: Dist | None = None
    com_offset_m: Dist | None = Field(None, description="trunk centre of mass shift, x and y drawn apart [m]")
    link_mass_scale: Dist | None = Field(None, description="per thigh and shin")
    motor_strength_scale: Dist | None = Field(None, description="per motor (its gear)")
    imu_angle_deg: Dist | None = Field(None, description="IMU attitude noise std [deg] (Python step)")
    gyro_rad_s: Dist | None = Field(None, description="gyro noise std [rad/s] (Python step)")
    encoder_rad: Dist | None = Field(None, description="encoder noise std [rad] (Python step)")
    latency_s: Dist | None = Field(None, description="control latency, rounded to physics steps [s]")
    init_tilt_deg: Dist | None = Field(None, description="initial roll, pitch, yaw, drawn apart [deg]")
    init_velocity_mps: Dist | None = Field(None, description="initial trunk velocity, x and y drawn apart [m/s]")
    push: PushSpec | None = None


class Push(Strict):
    time_s: float = Field(ge=0)
    impulse_x_ns: float
    impulse_y_ns: float
    duration_s: PosFloat


class Conditions(Strict):
    """The drawn values of one run (defaults: nominal, nothing changed), recorded in its config.yaml."""

    friction_scale: PosFloat = 1.0
    trunk_mass_scale: PosFloat = 1.0
    com_offset_m: tuple[float, float] = (0.0, 0.0)
    link_mass_scale: tuple[PosFloat, ...] = Field((1.0,) * 8, min_length=8, max_length=8)
    motor_strength_scale: tuple[PosFloat, ...] = Field((1.0,) * 8, min_length=8, max_length=8)
    latency_s: float = Field(0.0, ge=0)
    init_tilt_deg: tuple[float, float, float] | None = Field(
        None, description="null: drawn from the run seed with init.perturbation_deg (the nominal runs)"
    )
    init_velocity_mps: tuple[float, float] = (0.0, 0.0)
    pushes: tuple[Push, ...] = ()


class RunConfig(Strict):
    """Everything one episode depends on. Its hash (with the code version) is the run_id."""

    controller: ControllerConfig = ControllerConfig()
    gait: GaitConfig = GaitConfig()
    swing: SwingConfig = SwingConfig()
    robot: RobotConfig = RobotConfig()
    physics: PhysicsConfig = PhysicsConfig()
    terrain: TerrainConfig = FlatTerrain()
    init: InitConfig = InitConfig()
    noise: NoiseConfig = NoiseConfig()
    fall: FallConfig = FallConfig()
    randomize: Randomize | None = Field(
        None, description="distributions a seed draws from ('nominal': the registered dispersion; null/'none': none)"
    )
    conditions: Conditions = Field(Conditions(), description="the drawn values (filled at experiment expansion)")
    duration: PosFloat = Field(20.0, le=3600.0, description="simulated seconds")
    seed: int = Field(0, ge=0, lt=2**31)
    stats_start: float = Field(
        1.0, ge=0, description="statistics window starts here (one gait cycle) [s]"
    )

    @field_validator("terrain", mode="before")
    @classmethod
    def _terrain_by_name(cls, value: Any, info: ValidationInfo) -> Any:
        """A name from terrains/, or a mapping validated by the model its `kind` names (default flat)."""
        if isinstance(value, str):
            from repro.config.files import load_terrain_file

            value = load_terrain_file(value)
        if isinstance(value, dict):
            from repro.registry import terrains

            kind = value.get("kind", "flat")
            if not isinstance(kind, str):
                raise ValueError(f"kind: must be a string, not {kind!r}")
            if stored(info):  # a stored run read back: its plug-in need not import here
                try:
                    model = terrains.config_class(kind)
                except ValueError:
                    return TerrainBase.model_construct(**value)
                return model.model_validate(value, context=info.context)
            return terrains.config_class(kind).model_validate({**value, "kind": kind,
                                                               "source_sha": terrains.get(kind).source_sha})
        return value

    @field_validator("randomize", mode="before")
    @classmethod
    def _randomize_preset(cls, value: Any) -> Any:
        if isinstance(value, str):
            from repro.config.randomize import PRESETS

            if value not in PRESETS:
                raise ValueError(f"unknown preset '{value}' (known: {', '.join(PRESETS)}, or a mapping)")
            return PRESETS[value]
        return value

    @model_validator(mode="after")
    def _consistent(self) -> "RunConfig":
        for push in self.conditions.pushes:
            if push.time_s + push.duration_s > self.duration:
                raise ValueError(f"conditions.pushes: a push at {push.time_s} s for {push.duration_s} s ends after "
                                 f"the run ({self.duration} s)")
        if self.conditions.latency_s > 1.0 / self.physics.control_hz + 1e-12:
            raise ValueError(f"conditions.latency_s {self.conditions.latency_s} is longer than a control period")
        if self.stats_start >= self.duration:
            raise ValueError(f"stats_start {self.stats_start} must be before duration {self.duration}")
        if self.physics.engine == "bullet" and self.robot.armature != 0:
            raise ValueError(f"robot.armature {self.robot.armature}: Bullet has no joint armature; "
                             "engine 'bullet' needs robot.armature: 0 (A-bullet)")
        return self

    @property
    def terrain_seed(self) -> int:
        seed = getattr(self.terrain, "seed", None)
        return self.seed if seed is None else int(seed)

    @property
    def target_speed(self) -> float:
        if self.controller.target_speed is not None:
            return self.controller.target_speed
        return self.swing.step_length / self.gait.stance_period

    @property
    def target_height(self) -> float:
        return self.controller.target_height or self.robot.hip_height


class Times(Strict):
    """One-at-a-time values as multiples of the path's base value: `{times: [0.5, 2]}`."""

    times: list[float] = Field(min_length=1, description="factors applied to the base value")


def _empty_list() -> list:
    """`list` itself as a default factory would cost every process ~3 ms: pydantic reads the factory's
    signature, and a builtin's is parsed from its text by the tokenizer, whose patterns compile then."""
    return []


class ExperimentConfig(Strict):
    """A YAML experiment: a base run and its sweep forms; the run grid is the product of the `sweep` grid,
    the `zip` rows and the `one_at_a_time` variants (each form that is absent counts as one point)."""

    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$", max_length=64)
    description: str = ""
    base: RunConfig = RunConfig()
    sweep: dict[str, list[Any]] = Field(
        default_factory=dict, description="dotted RunConfig path -> values; the grid is their product"
    )
    zip: dict[str, list[Any]] = Field(
        default_factory=dict, description="dotted RunConfig path -> values, all of one length: point i sets every "
                                          "path to its i-th value (paths varied together)"
    )
    one_at_a_time: dict[str, list[Any] | Times] = Field(
        default_factory=dict, description="dotted RunConfig path -> values, or {times: [factors]} of its base value: "
                                          "each value of each path is one variant with every other path at its base "
                                          "value; the base is run once as the reference"
    )
    include: list[Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$")]] = Field(
        default_factory=_empty_list, description="names of other experiments in experiments/ whose runs belong here"
    )

    @field_validator("one_at_a_time", mode="before")
    @classmethod
    def _values_or_times(cls, axes: Any) -> Any:
        for axis, v in axes.items() if isinstance(axes, dict) else ():  # one message, not one per union member
            if isinstance(v, dict) and set(v) != {"times"}:
                raise ValueError(f"axis '{axis}': a list of values or {{times: [factors]}}, "
                                 f"got the keys {', '.join(map(str, v))}")
            if not isinstance(v, (dict, list)):
                raise ValueError(f"axis '{axis}': a list of values or {{times: [factors]}}, "
                                 f"got {v!r}")
        return axes

    @field_validator("sweep", "zip", "one_at_a_time")
    @classmethod
    def _axes_not_empty(cls, axes: dict[str, Any], info) -> dict[str, Any]:
        for axis, values in axes.items():
            if isinstance(values, list) and not values:
                raise ValueError(f"{info.field_name} axis '{axis}' is empty")
        return axes

    @field_validator("zip")
    @classmethod
    def _zip_lengths_equal(cls, axes: dict[str, list[Any]]) -> dict[str, list[Any]]:
        if len({len(v) for v in axes.values()}) > 1:
            sizes = ", ".join(f"{a} {len(v)}" for a, v in axes.items())
            raise ValueError(f"every zip axis needs the same number of values, got {sizes}")
        return axes

    @property
    def axes(self) -> dict[str, str]:
        """Every varied path -> the form that varies it ('sweep', 'zip' or 'one_at_a_time')."""
        return {a: form for form in ("sweep", "zip", "one_at_a_time") for a in getattr(self, form)}
