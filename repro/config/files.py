"""Where experiment and terrain files live, and how they are read (safely).

YAML is read with a hardened safe loader: no object construction, no duplicate keys, and limits on
the file size, the nesting depth and the number of nodes its aliases expand to (a "billion laughs"
file is refused in milliseconds instead of exhausting memory).
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml

PROJECT_ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS_DIR = PROJECT_ROOT / "experiments"
TERRAINS_DIR = PROJECT_ROOT / "terrains"
GAINS_DIR = EXPERIMENTS_DIR / "gains"  # overlays (e.g. `repro tune`'s tuned gains) that experiments apply

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]*$")

# Limits of a configuration file (the shipped ones are < 4 KB, < 6 levels deep, < 300 nodes).
MAX_YAML_BYTES = 256 * 1024
MAX_YAML_DEPTH = 32
MAX_YAML_NODES = 100_000  # after alias expansion: what the validation would walk


class ConfigError(ValueError):
    """A problem with a configuration file or override; str() is the one-line message."""


class _LimitError(yaml.YAMLError):
    def __init__(self, problem: str, mark: Any = None):
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


class SafeLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses duplicate keys and documents nested deeper than MAX_YAML_DEPTH."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _LimitError(f"nested deeper than {MAX_YAML_DEPTH} levels", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                    key = (key_node.tag, key_node.value)
                    if key in seen:
                        raise _LimitError(
                            f"duplicate key '{key_node.value}' (first on line {seen[key]})", key_node.start_mark
                        )
                    seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


# YAML 1.2 floats: PyYAML (YAML 1.1) reads 1e-3 and 1.0e12 as strings, which a number field refuses.
SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9_]+|[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def expanded_size(root: Any, limit: int = MAX_YAML_NODES) -> int:
    """Number of nodes the document has once every alias is expanded (memoized, stops past limit)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        if isinstance(node, yaml.ScalarNode):
            sizes[id(node)] = 1
            continue
        children = [c for kv in node.value for c in kv] if isinstance(node, yaml.MappingNode) else list(node.value)
        if children_done:
            sizes[id(node)] = min(limit + 1, 1 + sum(sizes.get(id(c), 0) for c in children))
        else:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes.get(id(root), 0)


def line_index(root: Any) -> dict[tuple, int]:
    """(key, key, ...) -> 1-based line of a composed document, each node walked once (aliases too)."""
    out: dict[tuple, int] = {}
    seen: set[int] = set()
    stack: list[tuple[Any, tuple]] = [(root, ())]
    while stack:
        node, prefix = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                key = prefix + (k.value,)
                out.setdefault(key, k.start_mark.line + 1)
                stack.append((v, key))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out.setdefault(prefix + (i,), v.start_mark.line + 1)
                stack.append((v, prefix + (i,)))
    return out


def _read_text(path: Path) -> str:
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except (IsADirectoryError, PermissionError, OSError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc.__class__.__name__})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: file is larger than {MAX_YAML_BYTES // 1024} KB (the limit of a configuration file)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: cannot read (not UTF-8 text)") from None


def parse_yaml(text: str, source: str) -> tuple[Any, dict[tuple, int]]:
    """(data, line index) of one YAML document, within the limits; errors name source and line."""
    loader = SafeLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None, {}
        if expanded_size(root) > MAX_YAML_NODES:
            raise _LimitError(f"aliases expand to more than {MAX_YAML_NODES} nodes", root.start_mark)
        data = loader.construct_document(root)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{source}{where}: invalid YAML: {problem}") from None
    except RecursionError:  # not reachable within MAX_YAML_DEPTH; a last guard
        raise ConfigError(f"{source}: invalid YAML: nested too deeply") from None
    finally:
        loader.dispose()
    return data, line_index(root)


def read_yaml_lines(path: Path) -> tuple[Any, dict[tuple, int]]:
    """The file's data and its line index; errors name the file and line."""
    data, lines = parse_yaml(_read_text(path), str(path))
    if data is None:
        raise ConfigError(f"{path}: file is empty")
    return data, lines


def read_yaml(path: Path) -> Any:
    """Safe YAML (no object construction, limits above); errors name the file and line."""
    return read_yaml_lines(path)[0]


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
    key = file_key(path)
    if _terrains.get(path, (None,))[0] != key:  # every sweep point validates its terrain: read each file once
        data = read_yaml(path)
        if not isinstance(data, dict):
            raise ValueError(f"terrains/{name}.yaml must be a mapping")
        _terrains[path] = (key, data)
    return copy.deepcopy(_terrains[path][1])


_terrains: dict[Path, tuple[tuple, dict[str, Any]]] = {}


def file_key(path: Path) -> tuple:
    """What identifies a file's version for a cache: (size, mtime_ns, inode)."""
    st = path.stat()
    return (st.st_size, st.st_mtime_ns, st.st_ino)


def _deep_merge(into: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    for k, v in over.items():
        into[k] = _deep_merge(into[k], v) if isinstance(v, dict) and isinstance(into.get(k), dict) else copy.deepcopy(v)
    return into


def _check_controller(over: dict[str, Any], base: dict[str, Any], data: dict[str, Any], name: str, where: str) -> None:
    """An overlay written for one controller (its `controller.name`) applies to that controller only: not over
    a base of another controller, and not to an experiment that varies the controller (every point would
    get these gains)."""
    target = (over.get("controller") or {}).get("name") if isinstance(over.get("controller"), dict) else None
    if target is None:
        return
    have = (base.get("controller") or {}).get("name") if isinstance(base.get("controller"), dict) else None
    if have is not None and have != target:
        raise ConfigError(f"{where}: overlays: '{name}' is for controller {target}, the base runs {have}")
    for form in ("sweep", "zip", "one_at_a_time"):
        if isinstance(data.get(form), dict) and "controller.name" in data[form]:
            raise ConfigError(f"{where}: overlays: '{name}' is for controller {target} only, and {form} varies "
                              "controller.name (one experiment per controller, as tuned-comparison does)")


def apply_overlays(data: dict[str, Any], source: str, lines: dict[tuple, int]) -> tuple[dict[str, Any], list[tuple]]:
    """An experiment's `overlays: [name, ...]` (files in experiments/gains/) deep-merged over its `base`, in
    order (an overlay wins over the base); the key is removed. Returns the data and the (path, file_key) read."""
    if "overlays" not in data:
        return data, []
    names, line = data["overlays"], lines.get(("overlays",))
    where = f"{source}:{line}" if line else source
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"{where}: overlays: must be a list of names from experiments/gains/")
    data = {k: v for k, v in data.items() if k != "overlays"}
    base = copy.deepcopy(data.get("base") or {})
    if not isinstance(base, dict):
        return data, []  # the schema reports the bad base
    files = []
    for name in names:
        if not _NAME.match(name) or not (path := GAINS_DIR / f"{name}.yaml").is_file():
            known = ", ".join(sorted(p.stem for p in GAINS_DIR.glob("*.yaml"))) or "none"
            raise ConfigError(f"{where}: overlays: unknown overlay '{name}' (known: {known})")
        over = read_yaml(path)
        if not isinstance(over, dict):
            raise ConfigError(f"{path}: an overlay must be a mapping of RunConfig fields")
        _check_controller(over, base, data, name, where)
        base = _deep_merge(base, over)
        files.append((path.resolve(), file_key(path)))
    data["base"] = base
    return data, files
