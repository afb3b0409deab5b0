"""Scenario files as data: finding one by name, reading its YAML, applying `--set key=value`.

`parse_set` parses one override (dotted key, value as YAML), `set_key` applies it (a mapping is
merged into a mapping, anything else replaces), `flatten` gives {dotted key: value}. Errors are
`ScenarioError`s naming the key and where it came from (the file or `--set`).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from spas_control.launch.schema import ScenarioError


class _Loader(yaml.SafeLoader):
    """YAML with 1.2's floats: PyYAML (YAML 1.1) reads `1e-6` (no dot) as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _yaml_load(stream):
    return yaml.load(stream, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def parse_set(text: str) -> tuple[str, Any]:
    """`"a.b=VALUE"` → ("a.b", VALUE parsed as YAML: `1` int, `1.0` float, `true`, `[1, 2]`,
    `{axis: [0, 1, 0]}`; an empty VALUE is null)."""
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(f"expected KEY=VALUE, got {text!r}", source="--set")
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError(f"expected a dotted key before '=', got {text!r}", source="--set")
    try:
        value = _yaml_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"value {raw!r} is not YAML ({_first_line(exc)})", key,
                            "--set") from None
    return key, value


def _first_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def resolve_scenario_path(scenario: str | Path) -> Path:
    """A scenario name (`exp4` → config/experiments/exp4.yaml of the installed package) or a
    path to a YAML file."""
    from spas_msgs_py.paths import config_path

    text = str(scenario)
    path = Path(text).expanduser()
    if path.suffix in (".yaml", ".yml") or "/" in text or path.exists():
        if not path.is_file():
            raise ScenarioError(f"no such scenario file {str(path)!r}")
        return path
    path = config_path("experiments", f"{text}.yaml")
    if not path.is_file():
        names = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise ScenarioError(f"no scenario named {text!r} (shipped: {', '.join(names)}; or give "
                            "a path to a YAML file)")
    return path


def read_yaml(path: Path) -> dict:
    try:
        with open(path) as f:
            data = _yaml_load(f)
    except OSError as exc:
        raise ScenarioError(f"cannot read ({exc.strerror})", source=str(path)) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"not valid YAML: {_yaml_problem(exc)}", source=str(path)) from None
    return {} if data is None else data


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's several-line message as one line: the problem and where (1-based)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or _first_line(exc)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    context = getattr(exc, "context", None)
    return f"{problem}{where}" + (f" ({context})" if context else "")


def set_key(data: dict, key: str, value: Any) -> None:
    """data[a][b] = value for key "a.b"; a mapping is merged into a mapping."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ScenarioError(f"{'.'.join(parts[:i + 1])} is not a mapping (it is "
                                f"{child!r}), so it has no key {parts[i + 1]!r}", key, "--set")
        node = child
    last = parts[-1]
    if isinstance(value, dict) and isinstance(node.get(last), dict):
        merged = copy.deepcopy(node[last])
        for k, v in value.items():
            if not isinstance(k, str):
                raise ScenarioError(f"keys must be strings, got {k!r}", key, "--set")
            set_key(merged, k, v)
        node[last] = merged
    else:
        node[last] = copy.deepcopy(value)


def flatten(data: dict, source_of: Callable[[str], str]) -> dict[str, Any]:
    """Nested sections → {dotted key: value}; `actions`, `scenario.motion` and
    `teleop.scripts` stay whole."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict) and prefix not in ("scenario.motion", "teleop.scripts"):
            for k, v in value.items():
                if not isinstance(k, str):
                    raise ScenarioError(f"keys must be strings, got {k!r}",
                                        prefix or None, source_of(prefix))
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            flat[prefix] = value

    for section, body in data.items():
        if section in ("actions", "faults"):
            flat[section] = body
        elif isinstance(body, dict):
            walk(section, body)
        elif body is None:
            continue  # an empty section
        else:
            raise ScenarioError(f"expected a mapping of keys, got {body!r}", section,
                                source_of(section))
    return flat


def yaml_inline(value: Any) -> str:
    """One line of YAML (it goes into a `#` comment: a wrapped line would not be commented)."""
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=float("inf"))
    return " ".join(text.strip().removesuffix("\n...").splitlines())
