"""The terrain registry: one entry per ground kind, the only place terrain kinds are listed.

A terrain is a config model (a `repro.config.schema.TerrainBase` subclass: its fields, validated like
every config) and a builder that adds the ground to the MJCF root and returns its `TerrainSurface`
(a plane height, or a height grid that the fall test, the C step and the recording read).

Kinds resolve as built-ins (flat, plane, uneven) or, for a plug-in, as ``file.py:Class`` /
``module:Class`` naming the config class, which then carries its builder as a method
``build(self, root, seed, friction) -> TerrainSurface``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from repro.registry.controllers import PLUGIN_NAME, ControllerError, file_sha, import_target, source_sha

TerrainError = ControllerError  # one error type for a name that does not resolve (a ValueError)


@dataclass(frozen=True)
class TerrainSpec:
    kind: str
    config: str  # "module:Class" of its config model
    builder: str | None  # "module:function(root, cfg, seed, friction)"; None: the config's own build method
    seeded: bool  # the run seed (or the config's own seed) changes the ground
    description: str
    source_sha: str | None = None  # a plug-in's source hash (in its configs, so its runs go stale when it changes)


BUILTINS: tuple[TerrainSpec, ...] = (
    TerrainSpec("flat", "repro.config.schema:FlatTerrain", "repro.model.terrain:build_flat", False,
                "a zero-amplitude heightfield (the uneven ground's contact model)"),
    TerrainSpec("plane", "repro.config.schema:PlaneTerrain", "repro.model.terrain:build_plane", False,
                "MuJoCo's infinite plane (the contact-model ablation)"),
    TerrainSpec("uneven", "repro.config.schema:UnevenTerrain", "repro.model.terrain:build_uneven", True,
                "the port of Webots' UnevenTerrain PROTO (Sec. 5)"),
)  # fmt: skip
_REGISTRY: dict[str, TerrainSpec] = {s.kind: s for s in BUILTINS}


def kinds() -> list[str]:
    return list(_REGISTRY)


def get(kind: str) -> TerrainSpec:
    spec = _REGISTRY.get(kind)
    if spec is not None and (spec.builder is not None or file_sha(kind) in (None, spec.source_sha)):
        return spec
    if PLUGIN_NAME.match(kind):
        cls = import_target(kind, kind, role="terrain")
        if not callable(getattr(cls, "build", None)) or not hasattr(cls, "model_validate"):
            raise TerrainError(f"terrain '{kind}': {cls.__qualname__} must be a TerrainBase subclass with a "
                               "build(root, seed, friction) method")
        spec = TerrainSpec(kind, kind, None, bool(getattr(cls, "seeded", True)), (cls.__doc__ or "").strip(),
                           source_sha(cls))
        _REGISTRY[kind] = spec
        return spec
    raise TerrainError(f"unknown terrain kind '{kind}' (known: {', '.join(kinds())}; or a plug-in 'file.py:Class')")


def config_class(kind: str) -> type:
    spec = get(kind)
    return import_target(spec.config, kind, role="terrain") if spec.builder is None else _builtin(spec.config)


def build(cfg: Any, root: Any, seed: int, friction: float) -> Any:
    """Add the ground of `cfg` to the MJCF root; its TerrainSurface."""
    spec = get(cfg.kind)
    if spec.builder is None:
        return cfg.build(root, seed, friction)
    return _builtin(spec.builder)(root, cfg, seed, friction)


def _builtin(target: str) -> Any:
    module, attr = target.split(":")
    return getattr(importlib.import_module(module), attr)
