"""Where experiment and terrain files live, and how they are read (safely)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

PROJECT_ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS_DIR = PROJECT_ROOT / "experiments"
TERRAINS_DIR = PROJECT_ROOT / "terrains"

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]*$")


class ConfigError(ValueError):
    """A problem with a configuration file or override; str() is the one-line message."""


def read_yaml(path: Path) -> Any:
    """yaml.safe_load (no object construction); errors name the file and line."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc.__class__.__name__})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{path}{where}: invalid YAML: {problem}") from None
    if data is None:
        raise ConfigError(f"{path}: file is empty")
    return data


def resolve_named(name_or_path: str, folder: Path, kind: str) -> Path:
    """A bare name resolves inside `folder` only; an explicit path must exist and be a .yaml file."""
    if _NAME.match(name_or_path):
        path = folder / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml"))) or "none"
            raise ConfigError(f"unknown {kind} '{name_or_path}' (known: {known})")
        return path
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        raise ConfigError(f"{kind} '{name_or_path}' is neither a name nor a .yaml path")
    if not path.is_file():
        raise ConfigError(f"{path}: file not found")
    return path


def load_terrain_file(name: str) -> dict[str, Any]:
    """Terrains referenced from experiments are names inside terrains/, never paths."""
    if not _NAME.match(name):
        raise ValueError(f"terrain '{name}' must be a name from terrains/ (no paths)")
    path = TERRAINS_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in TERRAINS_DIR.glob("*.yaml"))) or "none"
        raise ValueError(f"unknown terrain '{name}': no terrains/{name}.yaml (known: {known})")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"terrains/{name}.yaml must be a mapping")
    return data
