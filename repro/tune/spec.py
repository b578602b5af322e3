"""A tuning spec (experiments/tune/<name>.yaml): the controller, its search space, the training
conditions and the objective, validated like an experiment (one line per problem, FILE:LINE: field: reason).

The search space names dotted RunConfig paths (`controller.vmc.k_vx`, `controller.fixed_swing_foot.0`);
each path must exist in RunConfig, a range must be a number field and its bounds valid values of it,
a categorical must list valid values. Training seeds start at TRAIN_SEED_MIN so they are disjoint from
every seed an experiment evaluates (`--seeds N` gives 0..N-1, at most MAX_SEEDS).
"""

from __future__ import annotations

import copy
from typing import Any, Literal

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator

from repro.config.experiment import MAX_SEEDS, format_validation_error
from repro.config.files import EXPERIMENTS_DIR, ConfigError, read_yaml_lines, resolve_named
from repro.config.schema import RunConfig, Strict
from repro.metrics.summary import METRICS

TUNE_DIR = EXPERIMENTS_DIR / "tune"
TRAIN_SEED_MIN = MAX_SEEDS  # evaluated seeds are < MAX_SEEDS (the report uses 0..29)
OBJECTIVE_METRICS = ("fell", *METRICS)
_DEFAULTS = RunConfig().model_dump(mode="json")


def get_path(data: Any, dotted: str) -> Any:
    """The value at a dotted path of a dumped RunConfig (list items by index); KeyError if absent."""
    node = data
    for key in dotted.split("."):
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and key.isdigit() and int(key) < len(node):
            node = node[int(key)]
        else:
            raise KeyError(key)
    return node


def set_path(data: Any, dotted: str, value: Any) -> None:
    """Set the value at a dotted path that exists (get_path's rules)."""
    *head, last = dotted.split(".")
    node = get_path(data, ".".join(head)) if head else data
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


class Param(Strict):
    """A range (low, high; log-uniform unless log: false) or a categorical (choices)."""

    low: float | None = None
    high: float | None = None
    log: bool = True
    choices: list[str | bool | int | float] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _one_kind(self) -> "Param":
        if self.choices is not None:
            if self.low is not None or self.high is not None:
                raise ValueError("give either low and high (a range) or choices, not both")
            return self
        if self.low is None or self.high is None:
            raise ValueError("a range needs low and high (or give choices)")
        if not self.low < self.high:
            raise ValueError(f"empty range: low {self.low} is not below high {self.high}")
        if self.log and self.low <= 0:
            raise ValueError(f"a log range needs low > 0, got {self.low}")
        return self


class Term(Strict):
    """weight x the run's metric; `missing` stands in for a metric a run has none of (NaN)."""

    metric: str
    weight: float
    missing: float = 0.0

    @field_validator("metric")
    @classmethod
    def _known(cls, m: str) -> str:
        if m not in OBJECTIVE_METRICS:
            raise ValueError(f"unknown metric '{m}' (known: {', '.join(OBJECTIVE_METRICS)})")
        return m


class Objective(Strict):
    """The mean over a trial's runs of the sum of the terms, maximized."""

    direction: Literal["maximize"] = "maximize"
    terms: list[Term] = Field(min_length=1)


class Training(Strict):
    duration: float = Field(10.0, gt=0, le=60.0, description="simulated seconds per training run")
    stats_start: float = Field(1.0, ge=0)
    randomize: str | None = Field("nominal", description="a preset of repro.config.randomize")
    terrains: list[str | dict[str, Any]] = Field(min_length=1, description="terrain names or mappings")
    seeds: list[int] = Field(min_length=1)

    @field_validator("terrains")
    @classmethod
    def _terrains(cls, terrains: list[str | dict[str, Any]]) -> list[str | dict[str, Any]]:
        for t in terrains:
            try:
                RunConfig.model_validate({"terrain": t})
            except (ValidationError, ValueError) as exc:
                msg = exc.errors()[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
                raise ValueError(f"{t!r}: {msg.removeprefix('Value error, ')}") from None
        return terrains

    @field_validator("randomize")
    @classmethod
    def _preset(cls, value: str | None) -> str | None:
        from repro.config.randomize import PRESETS

        if value is not None and value not in PRESETS:
            raise ValueError(f"unknown preset '{value}' (known: {', '.join(PRESETS)})")
        return value

    @field_validator("seeds")
    @classmethod
    def _held_out(cls, seeds: list[int]) -> list[int]:
        low = [s for s in seeds if s < TRAIN_SEED_MIN]
        if low:
            raise ValueError(f"seed {low[0]} is below {TRAIN_SEED_MIN}: training seeds must be disjoint from the "
                             f"evaluated seeds 0..{TRAIN_SEED_MIN - 1}")
        if len(set(seeds)) != len(seeds):
            raise ValueError("a seed is repeated")
        return seeds


class TuneSpec(Strict):
    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$", max_length=48)
    description: str = ""
    controller: Literal["proposed", "trajectory", "vmc_fixed_swing"]
    sampler_seed: int = Field(0, ge=0, lt=2**31)
    trials: int = Field(40, ge=1, le=10_000, description="completed trials of the study (--trials overrides)")
    batch: int = Field(4, ge=1, le=256, description="trials asked at once, their runs executed together")
    training: Training
    objective: Objective
    space: dict[str, Param] = Field(min_length=1)

    @field_validator("space")
    @classmethod
    def _paths(cls, space: dict[str, Param], info: ValidationInfo) -> dict[str, Param]:
        controller = info.data.get("controller")
        if controller is None:  # reported on its own field
            return space
        for path, p in space.items():
            problem = _path_problem(path, p, controller)
            if problem:
                raise ValueError(f"{path}: {problem}")
        return space

    def base_config(self) -> dict[str, Any]:
        """The training runs' RunConfig (as data) before the trial's parameters, terrain and seed."""
        data = copy.deepcopy(_DEFAULTS)
        data["controller"]["name"] = self.controller
        data.update(duration=self.training.duration, stats_start=self.training.stats_start,
                    randomize=self.training.randomize)
        return data

    @property
    def runs_per_trial(self) -> int:
        return len(self.training.terrains) * len(self.training.seeds)


def _path_problem(path: str, p: Param, controller: str) -> str | None:
    if path.split(".")[0] in ("seed", "terrain", "duration", "randomize", "conditions", "stats_start"):
        return "is set by the training conditions, not a parameter"
    if path == "controller.name":
        return "the controller is the spec's `controller`"
    try:
        default = get_path(_DEFAULTS, path)
    except KeyError as exc:
        return f"unknown RunConfig field '{exc.args[0]}'"
    if isinstance(default, (dict, list)):
        return "is a section, not a value"
    values = p.choices if p.choices is not None else [p.low, p.high]
    if p.choices is None and (isinstance(default, bool) or not isinstance(default, (int, float))):
        return f"a range needs a number field, this one is {default!r}; give choices"
    for v in values:
        data = copy.deepcopy(_DEFAULTS)
        data["controller"]["name"] = controller
        set_path(data, path, v)
        try:
            RunConfig.model_validate(data)
        except ValidationError as exc:
            return f"{v!r} is not a valid value ({exc.errors()[0]['msg']})"
    return None


def load_spec(name_or_path: str) -> TuneSpec:
    """A spec by name (experiments/tune/<name>.yaml) or path; ConfigError with one line per problem."""
    path = resolve_named(name_or_path, TUNE_DIR, "tuning spec")
    data, lines = read_yaml_lines(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of tuning-spec fields, got {type(data).__name__}")
    try:
        return TuneSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(path), lines)) from None


def with_trials(spec: TuneSpec, trials: int | None) -> TuneSpec:
    if trials is None:
        return spec
    if trials < 1:
        raise ConfigError(f"--trials {trials}: must be at least 1")
    return spec.model_copy(update={"trials": trials})

