"""Experiment files -> validated ExperimentConfig -> the grid of resolved RunConfigs.

Every problem becomes a ConfigError whose message is one line per problem:
``FILE:LINE: field.path: reason``.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from repro.config.files import EXPERIMENTS_DIR, ConfigError, read_yaml, resolve_named
from repro.config.schema import ExperimentConfig, RunConfig


@dataclass(frozen=True)
class PlannedRun:
    experiment: str
    config: RunConfig
    axes: dict[str, Any]  # the sweep values that made this run, for the summary table


def _line_index(path: Path) -> dict[tuple, int]:
    """(key, key, ...) -> 1-based YAML line, for error messages."""
    try:
        root = yaml.compose(path.read_text(encoding="utf-8"), Loader=yaml.SafeLoader)
    except Exception:  # the file was already parsed once; this is best effort
        return {}
    out: dict[tuple, int] = {}

    def walk(node: Any, prefix: tuple) -> None:
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                key = prefix + (k.value,)
                out[key] = k.start_mark.line + 1
                walk(v, key)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out[prefix + (i,)] = v.start_mark.line + 1
                walk(v, prefix + (i,))

    if root is not None:
        walk(root, ())
    return out


def format_validation_error(exc: ValidationError, source: str, lines: dict[tuple, int] | None = None) -> str:
    """One line per problem: SOURCE[:LINE]: dotted.path: reason."""
    msgs = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in ("flat", "uneven")))
        line = None
        if lines:
            for n in range(len(loc), 0, -1):  # nearest enclosing key that has a line
                if loc[:n] in lines:
                    line = lines[loc[:n]]
                    break
        where = f"{source}:{line}" if line else source
        field = ".".join(str(p) for p in loc) or "(top level)"
        reason = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            reason = "unknown field (typo?)"
        elif err["type"] == "literal_error":
            reason = f"{reason}, got {err.get('input')!r}"
        msgs.append(f"{where}: {field}: {reason}")
    return "\n".join(msgs)


def load_experiment(name_or_path: str) -> ExperimentConfig:
    path = resolve_named(name_or_path, EXPERIMENTS_DIR, "experiment")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of experiment fields, got {type(data).__name__}")
    try:
        exp = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(path), _line_index(path))) from None
    except ConfigError as exc:  # raised while reading a referenced terrain file
        raise ConfigError(f"{path}: {exc}") from None
    # Validate every grid point now, so a bad sweep value is reported before anything runs.
    expand(exp, source=str(path), lines=_line_index(path))
    for inc in exp.include:
        try:
            load_experiment(inc)
        except ConfigError as exc:
            line = _line_index(path).get(("include",))
            where = f"{path}:{line}" if line else str(path)
            raise ConfigError(f"{where}: include: {str(exc).splitlines()[0]}") from None
    return exp


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {} if key not in node or node[key] is None else node[key]
            if not isinstance(node[key], dict):
                raise ConfigError(f"--set {dotted}: '{key}' is not a section")
        node = node[key]
    node[keys[-1]] = value


def _get_dotted(data: dict[str, Any], dotted: str) -> Any:
    """The resolved value at a sweep axis (e.g. a terrain name resolves to its kind)."""
    node: Any = data
    for key in dotted.split("."):
        node = node[key]
    if isinstance(node, dict):
        return node.get("kind", str(node))
    return node


def expand(
    exp: ExperimentConfig,
    source: str = "<experiment>",
    lines: dict[tuple, int] | None = None,
) -> list[PlannedRun]:
    """The sweep axes' cartesian product applied to the base run, each point validated."""
    base = exp.base.model_dump(mode="json")
    axes = list(exp.sweep.items())
    runs = []
    for values in itertools.product(*(v for _, v in axes)):
        data = copy.deepcopy(base)
        point = {}
        for (axis, _), value in zip(axes, values):
            set_dotted(data, axis, value)
            point[axis] = value
        try:
            cfg = RunConfig.model_validate(data)
        except ValidationError as exc:
            # Name the sweep axis (and its line) rather than the synthetic grid point.
            text = format_validation_error(exc, source)
            where = ", ".join(f"{a}={v!r}" for a, v in point.items())
            line = None
            if lines:
                line = next((lines[("sweep", a)] for a in point if ("sweep", a) in lines), None)
            prefix = f"{source}:{line}" if line else source
            raise ConfigError(
                "\n".join(f"{prefix}: sweep point ({where}): {m.split(': ', 1)[1]}" for m in text.splitlines())
            ) from None
        resolved = cfg.model_dump(mode="json")
        runs.append(PlannedRun(exp.name, cfg, {axis: _get_dotted(resolved, axis) for axis in point}))
    return runs


def parse_override(item: str) -> tuple[str, Any]:
    """--set a.b=value, the value read as YAML (numbers, booleans, lists, null)."""
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected dotted.path=value")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {item!r}: empty field name")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ConfigError(f"--set {item!r}: value is not valid YAML") from None
    return key, value


def with_overrides(
    exp: ExperimentConfig,
    duration: float | None = None,
    seeds: int | None = None,
    sets: list[str] | None = None,
) -> ExperimentConfig:
    """Command-line overrides go through the same validation as the file."""
    data = exp.model_dump(mode="json")
    if duration is not None:
        data["base"]["duration"] = duration
        stats = data["base"].get("stats_start", 1.0)
        if stats >= duration:  # keep a short smoke run valid: statistics over its second half
            data["base"]["stats_start"] = duration / 2
    if seeds is not None:
        if seeds < 1:
            raise ConfigError(f"--seeds {seeds}: must be at least 1")
        data["sweep"]["seed"] = list(range(seeds))
    for item in sets or []:
        key, value = parse_override(item)
        if key.startswith("sweep."):
            axis = key.removeprefix("sweep.")
            data["sweep"][axis] = value if isinstance(value, list) else [value]
        else:
            set_dotted(data["base"], key.removeprefix("base."), value)
    try:
        out = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, "command line")) from None
    expand(out, source="command line")
    return out


def list_experiments() -> list[Path]:
    return sorted(EXPERIMENTS_DIR.glob("*.yaml"))
