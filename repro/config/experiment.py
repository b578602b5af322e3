"""Experiment files -> validated ExperimentConfig -> the grid of resolved RunConfigs.

Every problem becomes a ConfigError whose message is one line per problem:
``FILE:LINE: field.path: reason``.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from repro.config.files import (
    EXPERIMENTS_DIR, ConfigError, apply_overlays, file_key, parse_yaml, read_yaml_lines, resolve_named,
)
from repro.config.randomize import with_drawn_conditions
from repro.config.schema import ExperimentConfig, RunConfig, Times
from repro.config.ids import run_id

# Limits of one experiment (the shipped ones: paper 800 runs, sensitivity 1,116). The grid's size is
# computed from the axes' lengths before anything is expanded; `repro run --max-runs N` raises it.
MAX_RUNS = 10_000
MAX_SEEDS = 1_000


@dataclass(frozen=True)
class PlannedRun:
    experiment: str
    config: RunConfig
    axes: dict[str, Any]  # the sweep values that made this run, for the summary table


def format_validation_error(exc: ValidationError, source: str, lines: dict[tuple, int] | None = None) -> str:
    """One line per problem: SOURCE[:LINE]: dotted.path: reason."""
    msgs = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in ("flat", "plane", "uneven")))
        if err["type"] == "strict_scalar":  # a bool for a number or the reverse (schema.Strict): name the field
            loc += tuple(int(p) if p.isdigit() else p for p in err["ctx"]["field"].split("."))
            err = {**err, "msg": err["ctx"]["reason"]}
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


FORMS = ("sweep", "zip", "one_at_a_time")


def _where(source: str, lines: dict[tuple, int] | None, *key: str) -> str:
    line = (lines or {}).get(key)
    return f"{source}:{line}" if line else source


def one_at_a_time_values(exp: ExperimentConfig, source: str = "<experiment>",
                         lines: dict[tuple, int] | None = None) -> dict[str, list[Any]]:
    """The one-at-a-time values of each path, `{times: [...]}` resolved against the base value."""
    base = exp.base.model_dump(mode="json")
    out: dict[str, list[Any]] = {}
    for axis, values in exp.one_at_a_time.items():
        if isinstance(values, Times):
            node: Any = base
            for key in axis.split("."):
                node = node.get(key) if isinstance(node, dict) else None
            if isinstance(node, bool) or not isinstance(node, (int, float)):
                raise ConfigError(f"{_where(source, lines, 'one_at_a_time', axis)}: one_at_a_time.{axis}: times "
                                  f"needs a number at this path of the base run, it is {node!r}")
            values = [node * f for f in values.times]
        out[axis] = values
    return out


def _form_sizes(exp: ExperimentConfig) -> tuple[int, int, int]:
    """Points of each form: the sweep's product, the zip's rows, the one-at-a-time variants plus the reference."""
    n_zip = len(next(iter(exp.zip.values()))) if exp.zip else 1
    n_oat = 1 + sum(len(v.times if isinstance(v, Times) else v) for v in exp.one_at_a_time.values()) \
        if exp.one_at_a_time else 1
    return math.prod(len(v) for v in exp.sweep.values()), n_zip, n_oat


def grid_size(exp: ExperimentConfig) -> int:
    """Number of runs of the experiment's own axes, without expanding them."""
    return math.prod(_form_sizes(exp))


def check_grid(exp: ExperimentConfig, source: str, lines: dict[tuple, int] | None = None,
               max_runs: int = MAX_RUNS) -> None:
    """Refuse a grid larger than max_runs (before expansion), a path varied twice, and repeated values."""
    n = grid_size(exp)
    if n > max_runs:
        form = next(f for f in FORMS if getattr(exp, f))
        _, n_zip, n_oat = _form_sizes(exp)
        sizes = " x ".join([*(f"{len(v)} {a}" for a, v in exp.sweep.items()),
                            *([f"{n_zip} zip rows"] if exp.zip else []),
                            *([f"{n_oat} one-at-a-time points"] if exp.one_at_a_time else [])])
        raise ConfigError(f"{_where(source, lines, form)}: {form}: {n} runs ({sizes}), more than the limit of "
                          f"{max_runs} (raise it with --max-runs)")
    paths = [(form, a) for form in FORMS for a in getattr(exp, form)]
    for i, (form, a) in enumerate(paths):  # one path in two forms, or inside another: which value would win?
        for form2, b in paths[:i]:
            if a == b or a.startswith(b + ".") or b.startswith(a + "."):
                what = "also" if a == b else f"overlaps {b!r},"
                raise ConfigError(f"{_where(source, lines, form, a)}: {form}.{a}: {what} an axis of {form2} "
                                  f"(vary each path in one form only)")
    oat = one_at_a_time_values(exp, source, lines)
    for form, axes in (("sweep", exp.sweep), ("one_at_a_time", oat)):
        for axis, values in axes.items():
            seen: set[str] = set()
            for v in values:
                key = json.dumps(v, sort_keys=True, default=str)
                if key in seen:
                    raise ConfigError(f"{_where(source, lines, form, axis)}: {form}.{axis}: value {v!r} is repeated "
                                      f"(each value is one run)")
                seen.add(key)
    rows: dict[str, int] = {}
    for i, row in enumerate(zip(*exp.zip.values())):
        key = json.dumps(row, sort_keys=True, default=str)
        if key in rows:
            shown = ", ".join(f"{a}={v!r}" for a, v in zip(exp.zip, row))
            raise ConfigError(f"{_where(source, lines, 'zip')}: zip: row {i + 1} ({shown}) repeats row "
                              f"{rows[key] + 1} (each row is one run)")
        rows[key] = i


def sweep_points(exp: ExperimentConfig) -> list[dict[str, Any]]:
    """Each run's assignments {path: value}: the sweep grid x the zip rows x the one-at-a-time points
    (the reference, with no assignment, first). Call check_grid first: this expands."""
    grid = [dict(zip(exp.sweep, values)) for values in itertools.product(*exp.sweep.values())]
    rows = [dict(zip(exp.zip, row)) for row in zip(*exp.zip.values())] or [{}]
    variants = [{}, *({a: v} for a, values in one_at_a_time_values(exp).items() for v in values)]
    return [g | r | o for g in grid for r in rows for o in variants]


# Experiments loaded and fully validated (with their include trees) by this process: resolved path ->
# ((max_runs, experiments folder), the (path, file_key) of every file of the tree, the experiment). `repro list` and a run load
# each file several times; an entry is used only while none of its files has changed.
_loaded: dict[Path, tuple[tuple, tuple, ExperimentConfig]] = {}


def _tree_unchanged(files: tuple) -> bool:
    try:
        return all(file_key(p) == k for p, k in files)
    except OSError:
        return False


def load_experiment(name_or_path: str, max_runs: int = MAX_RUNS, _stack: tuple[Path, ...] = ()) -> ExperimentConfig:
    path = resolve_named(name_or_path, EXPERIMENTS_DIR, "experiment")
    key = path.resolve()
    if key in _stack:
        chain = " -> ".join(p.name for p in (*_stack[_stack.index(key):], key))
        raise ConfigError(f"{path}: include cycle: {chain}")
    cached = _loaded.get(key)
    if cached is not None and cached[0] == (max_runs, EXPERIMENTS_DIR) and _tree_unchanged(cached[1]):
        return cached[2]
    exp, files = _load_experiment(path, key, max_runs, _stack)
    _loaded[key] = ((max_runs, EXPERIMENTS_DIR), files, exp)
    return exp


def _load_experiment(path: Path, key: Path, max_runs: int, _stack: tuple[Path, ...]) -> tuple[ExperimentConfig, tuple]:
    files = [(key, file_key(key))]
    data, lines = read_yaml_lines(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of experiment fields, got {type(data).__name__}")
    data, overlay_files = apply_overlays(data, str(path), lines)  # `overlays:` -> merged into base
    files += overlay_files
    try:
        exp = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(path), lines)) from None
    except ConfigError as exc:  # raised while reading a referenced terrain file
        raise ConfigError(f"{path}: {exc}") from None
    _check_registered_name(exp, path, lines)
    check_grid(exp, str(path), lines, max_runs)
    # Validate every grid point now, so a bad sweep value is reported before anything runs.
    expand(exp, source=str(path), lines=lines, max_runs=max_runs)
    for inc in exp.include:
        try:
            load_experiment(inc, max_runs, (*_stack, key))
            files += _loaded[resolve_named(inc, EXPERIMENTS_DIR, "experiment").resolve()][1]
        except ConfigError as exc:
            first = str(exc).splitlines()[0]
            if "include cycle:" in first:  # named once, by the file that closes the cycle
                raise ConfigError(first) from None
            line = lines.get(("include",))
            where = f"{path}:{line}" if line else str(path)
            raise ConfigError(f"{where}: include: {first}") from None
    return exp, tuple(files)


def _check_registered_name(exp: ExperimentConfig, path: Path, lines: dict[tuple, int]) -> None:
    """A file outside experiments/ may not take the name of one inside: they would share a store folder."""
    registered = EXPERIMENTS_DIR / f"{exp.name}.yaml"
    if registered.is_file() and registered.resolve() != path.resolve():
        line = lines.get(("name",))
        where = f"{path}:{line}" if line else str(path)
        raise ConfigError(f"{where}: name: '{exp.name}' belongs to experiments/{exp.name}.yaml "
                          "(runs would mix with its runs in the store); choose another name")


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {} if key not in node or node[key] is None else node[key]
            if not isinstance(node[key], dict):
                raise ConfigError(f"{dotted}: '{key}' is not a section")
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


def _show(point: dict[str, Any]) -> str:
    return ", ".join(f"{a}={v!r}" for a, v in point.items()) or "base"


# The last few expansions, by experiment object (held here, so an id is not reused while it is a key):
# load_experiment expands a file to validate it and `repro run` then expands the same object again, each
# ~1 s for a 400-run sweep (mostly the configs' validation). A successful expansion does not depend on the
# source or lines (they name the place of an error), so the object and max_runs are the key.
_EXPANDED: dict[int, tuple[ExperimentConfig, int, list[PlannedRun]]] = {}
_EXPANDED_KEEP = 8


def expand(
    exp: ExperimentConfig,
    source: str = "<experiment>",
    lines: dict[tuple, int] | None = None,
    max_runs: int = MAX_RUNS,
) -> list[PlannedRun]:
    """The runs of the experiment's sweep forms (sweep_points) applied to the base run, each validated.

    Refuses (ConfigError) a grid above max_runs, before expanding it, and two points that are one run.
    A run's axes are every path of the forms, at its resolved value (one-at-a-time paths at the base
    value where the run does not vary them), for the summary table."""
    hit = _EXPANDED.get(id(exp))
    if hit is not None and hit[0] is exp and hit[1] == max_runs:
        return [PlannedRun(r.experiment, r.config, dict(r.axes)) for r in hit[2]]
    runs = _expand(exp, source, lines, max_runs)
    _EXPANDED[id(exp)] = (exp, max_runs, runs)
    while len(_EXPANDED) > _EXPANDED_KEEP:
        del _EXPANDED[next(iter(_EXPANDED))]
    return [PlannedRun(r.experiment, r.config, dict(r.axes)) for r in runs]


def _json_scalars(value: Any) -> bool:
    """A string, number, boolean or null, or a list of them: what JSON writes so that no two differ alike."""
    if isinstance(value, list):
        return all(_json_scalars(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def _expand(exp: ExperimentConfig, source: str, lines: dict[tuple, int] | None, max_runs: int) -> list[PlannedRun]:
    check_grid(exp, source, lines, max_runs)
    form_of = exp.axes
    base = json.dumps(exp.base.model_dump(mode="json"))  # JSON data: a point's copy is json.loads (deepcopy: 5x the time)
    runs = []
    seen: dict[str, dict[str, Any]] = {}

    def where(point: dict[str, Any]) -> str:  # the line of the first varied path, else the file
        line = next((lines[(form_of[a], a)] for a in point if (form_of[a], a) in lines), None) if lines else None
        return f"{source}:{line}" if line else source

    # A point that differs from another only in its seed is that one's config with the seed set: validated
    # once per rest of the point (the seed's own check is its type and range; no validator reads it).
    # For a 400-seed sweep that is one validation, not 400 (~0.2 ms each, a third of its planning).
    validated: dict[str, RunConfig] = {}
    for point in sweep_points(exp):
        seed = point.get("seed")
        rest = {a: v for a, v in point.items() if a != "seed"}
        # the rest's JSON is its key: only of values whose JSON tells them apart (no mapping, whose keys
        # JSON makes strings; no date or other YAML type JSON has not), else the point is validated whole
        plain = ("seed" in point and type(seed) is int and 0 <= seed < 2**31
                 and all(_json_scalars(v) for v in rest.values()))  # fmt: skip
        rest = rest if plain else point
        rest_key = json.dumps(rest, sort_keys=True) if plain else None
        try:
            cfg = validated.get(rest_key) if plain else None
            if cfg is None:
                data = json.loads(base)
                for axis, value in rest.items():
                    try:
                        set_dotted(data, axis, value)
                    except ConfigError as exc:
                        raise ConfigError(f"{_where(source, lines, form_of[axis], axis)}: {form_of[axis]}.{exc}") from None
                cfg = RunConfig.model_validate(data)
                if plain:
                    validated[rest_key] = cfg
            if plain:
                cfg = cfg.model_copy(update={"seed": seed})
            cfg = with_drawn_conditions(cfg)  # the seed's randomized conditions
        except ValidationError as exc:
            # Name the sweep axis (and its line) rather than the synthetic grid point.
            text = format_validation_error(exc, source)
            raise ConfigError("\n".join(f"{where(point)}: sweep point ({_show(point)}): {m.split(': ', 1)[1]}"
                                        for m in text.splitlines())) from None
        for field, seed in (("seed", cfg.seed), ("terrain.seed", cfg.terrain_seed)):
            if seed >= MAX_SEEDS:  # evaluated seeds stay disjoint from the training seeds of `repro tune`
                raise ConfigError(f"{where(point)}: {field}: {seed} is a training seed of `repro tune` (seeds from "
                                  f"{MAX_SEEDS} up); an experiment evaluates seeds 0-{MAX_SEEDS - 1}")
        resolved = cfg.model_dump(mode="json")
        key = run_id(cfg, resolved)  # one run: the same resolved config (the store asks for the id next: it is kept)
        if key in seen:
            oat = [(a, v) for a, v in point.items() if form_of[a] == "one_at_a_time"]
            if oat and not any(form_of[a] == "one_at_a_time" for a in seen[key]):
                (a, v), = oat
                raise ConfigError(f"{_where(source, lines, 'one_at_a_time', a)}: one_at_a_time.{a}: value {v!r} "
                                  f"makes the base run (the base is run once, as the reference)")
            raise ConfigError(f"{where(point)}: sweep points ({_show(seen[key])}) and ({_show(point)}) are the same run")
        seen[key] = point
        runs.append(PlannedRun(exp.name, cfg, {axis: _get_dotted(resolved, axis) for axis in form_of}))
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
        value, _ = parse_yaml(raw, f"--set {item}")
    except ConfigError:
        raise ConfigError(f"--set {item!r}: value is not valid YAML") from None
    return key, value


def with_overrides(
    exp: ExperimentConfig,
    duration: float | None = None,
    seeds: int | None = None,
    sets: list[str] | None = None,
    max_runs: int = MAX_RUNS,
) -> ExperimentConfig:
    """Command-line overrides go through the same validation as the file."""
    if duration is None and seeds is None and not sets:
        return exp  # nothing to override: as loaded (load_experiment expanded it against max_runs already)
    data = exp.model_dump(mode="json")
    if duration is not None:
        data["base"]["duration"] = duration
        stats = data["base"].get("stats_start", 1.0)
        if stats >= duration:  # keep a short smoke run valid: statistics over its second half
            data["base"]["stats_start"] = duration / 2
    if seeds is not None:
        if seeds < 1:
            raise ConfigError(f"--seeds {seeds}: must be at least 1")
        if seeds > MAX_SEEDS:
            raise ConfigError(f"--seeds {seeds}: more than the limit of {MAX_SEEDS}")
        data["sweep"]["seed"] = list(range(seeds))
    for item in sets or []:
        key, value = parse_override(item)
        form = key.split(".", 1)[0]
        if form in FORMS and "." in key:  # --set sweep.a.b=[...], zip.a.b=[...], one_at_a_time.a.b=[...]
            keep = isinstance(value, list) or (form == "one_at_a_time" and isinstance(value, dict))  # {times: ..}
            data[form][key.split(".", 1)[1]] = value if keep else [value]
        else:
            try:
                set_dotted(data["base"], key.removeprefix("base."), value)
            except ConfigError as exc:
                raise ConfigError(f"--set {exc}") from None
    try:
        out = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, "command line")) from None
    expand(out, source="command line", max_runs=max_runs)
    return out


def list_experiments() -> list[Path]:
    return sorted(EXPERIMENTS_DIR.glob("*.yaml"))
