"""The controller registry: one entry per controller, the only place controller names are listed.

An entry is a controller class (a `repro.control.controllers.GaitController` subclass, or anything
with the same constructor and call) with its presentation: `name`, `label`, `color`, `marker`, and
optionally `Params`, a pydantic model of its own gains (validated from `controller.params`).

Names resolve three ways, in this order:
- a built-in (registered in repro.control.controllers) or an already registered name;
- an installed package's entry point in the group ``repro.controllers`` (name -> "module:Class");
- ``module.path:Class`` (importable from sys.path) or ``path/to/file.py:Class`` (a file outside the
  package, relative to the working directory): a plug-in, registered under the name as written.

Plug-ins are imported where a config is validated (the CLI, each pool or Ray worker, the report), so a
file plug-in needs no installation. Its source hash goes into the run config (`controller.source_sha`),
so editing the plug-in file makes its cached runs stale.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ENTRY_POINT_GROUP = "repro.controllers"
# Colours and markers for controllers that do not choose their own (plug-ins), in order of first use.
FALLBACK_COLORS = ("#7b3294", "#c51b7d", "#8c510a", "#01665e", "#762a83", "#b35806")
FALLBACK_MARKERS = ("D", "v", "P", "X", "*", "h")
PLUGIN_NAME = re.compile(r"^(?P<module>[^:]+):(?P<attr>[A-Za-z_][A-Za-z0-9_]*)$")


class ControllerError(ValueError):
    """A controller name that does not resolve, or a plug-in that does not satisfy the interface."""


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    target: str  # "module:Class" of the implementation
    label: str
    color: str
    marker: str
    params: type | None  # a pydantic model of the controller's own parameters, or None
    builtin: bool
    source_sha: str | None  # sha256 of a plug-in's source file (None for built-ins)

    @property
    def cls(self) -> type:
        """The controller class (imported on first use: the schema validates names without it)."""
        return import_target(self.target, self.name)


# The paper's three controllers (Sec. 5), in the order every table and figure shows them.
BUILTINS: tuple[ControllerSpec, ...] = (
    ControllerSpec("proposed", "repro.control.controllers:Proposed", "proposed (cycloid swing + VMC)",
                   "#1f5fbf", "o", None, True, None),
    ControllerSpec("trajectory", "repro.control.controllers:TrajectoryPlanning", "(i) trajectory planning [14]",
                   "#e07b00", "s", None, True, None),
    ControllerSpec("vmc_fixed_swing", "repro.control.controllers:VMCFixedSwing", "(ii) VMC + fixed swing [15]",
                   "#2a9d3c", "^", None, True, None),
)  # fmt: skip
_REGISTRY: dict[str, ControllerSpec] = {s.name: s for s in BUILTINS}


def register(cls: type, name: str | None = None) -> ControllerSpec:
    """Register a plug-in controller class under `name` (default: its `name` attribute)."""
    name = name or getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ControllerError(f"controller class {cls.__qualname__} has no `name`")
    if name in _REGISTRY and _REGISTRY[name].builtin:
        raise ControllerError(f"controller '{name}' is a built-in name; choose another")
    _check_interface(cls, name)
    n = sum(1 for s in _REGISTRY.values() if not s.builtin and s.name != name)
    spec = ControllerSpec(
        name=name,
        target=f"{cls.__module__}:{cls.__qualname__}",
        label=str(getattr(cls, "label", name)),
        color=str(getattr(cls, "color", None) or FALLBACK_COLORS[n % len(FALLBACK_COLORS)]),
        marker=str(getattr(cls, "marker", None) or FALLBACK_MARKERS[n % len(FALLBACK_MARKERS)]),
        params=getattr(cls, "Params", None),
        builtin=False,
        source_sha=source_sha(cls),
    )
    _REGISTRY[name] = spec
    _CLASSES[spec.target] = cls
    return spec


def names() -> list[str]:
    """Registered names: the built-ins in the paper's order, then plug-ins in order of registration."""
    return [n for n, s in _REGISTRY.items() if s.builtin] + [n for n, s in _REGISTRY.items() if not s.builtin]


def builtin_names() -> list[str]:
    return [n for n, s in _REGISTRY.items() if s.builtin]


def get(name: str) -> ControllerSpec:
    """The entry for a controller name (importing a plug-in or entry point on first use; a file plug-in
    edited since it was imported is imported again, so a long-lived process never runs stale code)."""
    spec = _REGISTRY.get(name)
    if spec is not None and (spec.builtin or file_sha(name) in (None, spec.source_sha)):
        return spec
    target = _entry_points().get(name)
    if target is not None:
        return register(import_target(target, name), name=name)
    if PLUGIN_NAME.match(name):
        return register(import_target(name, name), name=name)
    known = ", ".join(names())
    raise ControllerError(f"unknown controller '{name}' (known: {known}; or a plug-in 'module:Class' / 'file.py:Class')")


def file_sha(target: str) -> str | None:
    """The source hash of a 'file.py:Class' target's file as it is now (None: not a file target, or no file)."""
    m = PLUGIN_NAME.match(target)
    if m is None or not m["module"].endswith(".py"):
        return None
    try:
        return hashlib.sha256(Path(m["module"]).read_bytes()).hexdigest()[:16]
    except OSError:
        return None


def find(name: str) -> ControllerSpec | None:
    """Like `get`, but None where the name does not resolve (the report shows such runs under their name)."""
    try:
        return get(name)
    except ControllerError:
        return None


def _entry_points() -> dict[str, str]:
    return {ep.name: ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


_CLASSES: dict[str, type] = {}


def import_target(target: str, name: str, role: str = "controller") -> type:
    """The class a 'module:Class' / 'file.py:Class' target names; errors in one line naming the role."""
    sha = file_sha(target)
    key = f"{target}@{sha}" if sha else target  # an edited file is a new module
    if key in _CLASSES:  # imported before, or registered in this process
        return _CLASSES[key]
    m = PLUGIN_NAME.match(target)
    if m is None:
        raise ControllerError(f"{role} '{name}': '{target}' is not 'module:Class' or 'file.py:Class'")
    module_name, attr = m["module"], m["attr"]
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise ControllerError(f"{role} '{name}': no such file {path} (from {Path.cwd()})")
            mod_key = "repro_plugin_" + hashlib.sha256(f"{path.resolve()}@{sha}".encode()).hexdigest()[:12]
            module = sys.modules.get(mod_key)
            if module is None:
                spec = importlib.util.spec_from_file_location(mod_key, path)
                assert spec is not None and spec.loader is not None
                module = importlib.util.module_from_spec(spec)
                sys.modules[mod_key] = module
                try:
                    spec.loader.exec_module(module)
                except BaseException:
                    del sys.modules[mod_key]
                    raise
        else:
            module = importlib.import_module(module_name)
    except ControllerError:
        raise
    except (Exception, SystemExit) as exc:  # the plug-in's own import error, in one line
        first = (str(exc).splitlines() or [""])[0]
        raise ControllerError(f"{role} '{name}': cannot import {module_name} ({type(exc).__name__}: {first})") from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise ControllerError(f"{role} '{name}': {module_name} has no class {attr}")
    _CLASSES[key] = cls
    return cls


def _check_interface(cls: type, name: str) -> None:
    """A controller is built as cls(cfg) and called as controller(observation) -> Command."""
    if not any("__call__" in k.__dict__ for k in cls.__mro__ if k is not object):
        raise ControllerError(f"controller '{name}': {cls.__qualname__} is not callable")
    try:
        params = list(inspect.signature(cls).parameters.values())
    except (TypeError, ValueError):
        return
    required = [p for p in params if p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(required) != 1:
        raise ControllerError(f"controller '{name}': {cls.__qualname__}(cfg) must take exactly one argument, the run config")
    model = getattr(cls, "Params", None)
    if model is not None and not hasattr(model, "model_validate"):
        raise ControllerError(f"controller '{name}': {cls.__qualname__}.Params must be a pydantic model")


def source_sha(cls: type) -> str | None:
    try:
        source = Path(inspect.getfile(cls)).read_bytes()
    except (OSError, TypeError):
        return None
    return hashlib.sha256(source).hexdigest()[:16]


def validate_params(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """A controller's own parameters, validated by its Params model and completed with its defaults."""
    spec = get(name)
    if spec.params is None:
        if params:
            raise ControllerError(f"controller '{name}' takes no params (got {', '.join(map(str, params))})")
        return {}
    return spec.params.model_validate(params).model_dump(mode="json")
