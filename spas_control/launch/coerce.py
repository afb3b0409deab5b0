"""A scenario value as the ROS parameter its node declares (`coerce`): type of the ParamSpec's
default, range by `ParamSpec.check`.

Ints are accepted for floats and written as floats (a ROS parameter file is typed by its
literals); a scalar for a list is a one-element list; nested lists are flattened (a per-arm
table). A mismatch raises `ScenarioError` naming the key.
"""

from __future__ import annotations

import math
from typing import Any

from spas_control.launch.schema import ScenarioError


def _type_name(default: Any) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    if isinstance(default, float):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, (list, tuple)) and default:
        return f"a list of {_type_name(default[0]).replace('an ', '').replace('a ', '')}s"
    return type(default).__name__


def _flatten_list(value):
    out = []
    for v in value:
        if isinstance(v, (list, tuple)):
            out.extend(_flatten_list(v))
        else:
            out.append(v)
    return out


def coerce(spec, value: Any, key: str, source: str) -> Any:
    """`value` as the ROS parameter `spec` declares it (type of its default), range-checked by
    `spec.check`. Ints are accepted for floats (and written as floats); a scalar for a list is
    a one-element list; nested lists are flattened (a per-arm table)."""
    default = spec.default

    def bad(what: str):
        return ScenarioError(f"expected {what}, got {value!r} ({spec.description})", key,
                             source)

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("a number")
        value = float(value)
        if not math.isfinite(value):
            raise bad("a finite number")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
    elif isinstance(default, (list, tuple)):
        items = _flatten_list(value) if isinstance(value, (list, tuple)) else [value]
        if not items:
            raise bad(f"{_type_name(default)} (a ROS parameter array cannot be empty)")
        first = default[0]
        out = []
        for x in items:
            if isinstance(first, float):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise bad(_type_name(default) + ", finite")
                out.append(float(x))
            elif isinstance(first, int):
                if isinstance(x, bool) or not isinstance(x, int):
                    raise bad(_type_name(default))
                out.append(int(x))
            elif not isinstance(x, type(first)):
                raise bad(_type_name(default))
            else:
                out.append(x)
        value = out
    try:
        if not isinstance(value, list):
            value = spec.check(value)
        else:
            spec.check(value) if spec.choices is not None else None
    except ValueError as exc:
        raise ScenarioError(str(exc), key, source) from None
    return value
