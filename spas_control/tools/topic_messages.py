"""Messages as ros2topic shows and fills them, for `spas-topic` (rosidl_runtime_py's
message_to_yaml and set_message_fields, reimplemented: rosidl_runtime_py is not installable from
PyPI): `message_class` of "pkg/msg/Type", `message_to_dict` / `message_to_yaml` (echo's output,
`--no-arr`, `--no-str`, `--truncate-length`), `set_message_fields` (pub's YAML values, with
`header: auto` and `stamp: now` as in ros2).
"""

from __future__ import annotations

import array
import importlib
import sys
from collections import OrderedDict

DEFAULT_TRUNCATE_LENGTH = 128


def message_class(type_name: str) -> type:
    """The Python class of "pkg/msg/Type" (or "pkg/Type"): the contract's, else imported."""
    from spas_msgs_py import msg_types

    try:
        return msg_types.message_class(type_name)
    except ValueError:
        pass
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type: expected 'pkg/msg/Type', got {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f"message type: {type_name!r} is not installed") from None


def _nested_class(namespaced_type) -> type:
    module = importlib.import_module(".".join(namespaced_type.namespaces))
    return getattr(module, namespaced_type.name)


# ----------------------------------------------------------------------------- msg <-> dict
# After rosidl_runtime_py.convert.message_to_ordereddict / set_message.set_message_fields
# (Jazzy), which ros2topic uses: same output, same accepted input.


def _abbreviate(value, field_type) -> str:
    from rosidl_parser.definition import (
        AbstractString,
        AbstractWString,
        Array,
        BasicType,
        BoundedSequence,
        NamedType,
        NamespacedType,
    )

    vt = field_type.value_type
    if isinstance(vt, BasicType):
        name = vt.typename
    elif isinstance(vt, AbstractString):
        name = "string"
    elif isinstance(vt, AbstractWString):
        name = "wstring"
    elif isinstance(vt, NamedType):
        name = vt.name
    elif isinstance(vt, NamespacedType):
        name = "/".join(vt.namespaced_name())
    else:
        name = "unknown"
    if isinstance(field_type, Array):
        return f"<array type: {name}[{field_type.size}]>"
    if isinstance(field_type, BoundedSequence):
        return f"<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>"
    return f"<sequence type: {name}, length: {len(value)}>"


def message_to_dict(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False) -> OrderedDict:
    """A rosidl message as an OrderedDict of plain Python values (field order kept)."""
    out = OrderedDict()
    for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        out[name] = _convert(getattr(msg, name), field_type, truncate_length, no_arr, no_str)
    return out


def _convert(value, field_type, truncate_length, no_arr, no_str):
    import numpy

    if isinstance(value, bytes):
        if truncate_length is not None and len(value) > truncate_length:
            return "".join(chr(c) for c in value[:truncate_length]) + "..."
        return "".join(chr(c) for c in value)
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        if no_arr and field_type is not None:
            return _abbreviate(value, field_type)
        kind = tuple if isinstance(value, tuple) else list
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        items = [_convert(v, None, truncate_length, no_arr, no_str) for v in items]
        return kind(items + ["..."] if cut else items)
    if isinstance(value, numpy.number):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    return message_to_dict(value, truncate_length, no_arr, no_str)


def field_to_yaml(value, truncate_length: int | None = None, no_arr: bool = False,
                  no_str: bool = False) -> str:
    """One field's value (not a message) as echo prints it (`echo --field` of a scalar/array)."""
    return f"{_convert(value, None, truncate_length, no_arr, no_str)}"


def message_to_yaml(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """The YAML `ros2 topic echo` prints for a message (block style unless flow_style)."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_representer(OrderedDict, lambda d, data: d.represent_mapping(
        "tag:yaml.org,2002:map", data.items()))
    data = message_to_dict(msg, truncate_length, no_arr, no_str)
    return yaml.dump(data, Dumper=Dumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style)


def set_message_fields(msg, values, expand_header_auto: bool = True,
                       expand_time_now: bool = True) -> list:
    """Fill `msg` from a mapping (YAML input of `pub`); returns setters for `auto`/`now` stamps.

    Raises TypeError/AttributeError/ValueError naming the field on bad input.
    """
    import numpy
    from rosidl_parser.definition import AbstractNestedType, NamespacedType

    setters: list = []

    def fill(msg, values, path):
        if not isinstance(values, dict):
            raise TypeError(f"{path or 'message'}: expected a mapping, got "
                            f"{type(values).__name__} {values!r}")
        slots = dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))
        for name, given in values.items():
            where = f"{path}.{name}" if path else str(name)
            if name not in slots:
                raise AttributeError(f"{where}: {type(msg).__name__} has no field {name!r} "
                                     f"(fields: {list(slots)})")
            current = getattr(msg, name)
            kind = type(current)
            qualified = f"{kind.__module__}.{kind.__name__}"
            if kind is array.array:
                value = array.array(current.typecode, given)
            elif kind is numpy.ndarray:
                value = numpy.array(given, dtype=current.dtype)
            elif type(given) is kind:
                value = given
            elif qualified == "std_msgs.msg._header.Header" and given == "auto" \
                    and expand_header_auto:
                setters.append(lambda stamp, h=current: setattr(h, "stamp", stamp))
                continue
            elif qualified == "builtin_interfaces.msg._time.Time" and given == "now" \
                    and expand_time_now:
                setters.append(lambda stamp, m=msg, n=name: setattr(m, n, stamp))
                continue
            elif hasattr(current, "get_fields_and_field_types"):
                value = kind()
                fill(value, given, where)
            else:
                try:
                    value = kind(given)
                except (TypeError, ValueError) as exc:
                    raise TypeError(f"{where}: cannot make a {kind.__name__} of {given!r} "
                                    f"({exc})") from None
            slot = slots[name]
            if isinstance(slot, AbstractNestedType) and isinstance(slot.value_type,
                                                                   NamespacedType):
                element = _nested_class(slot.value_type)
                items = list(value)
                for i, item in enumerate(items):
                    sub = element()
                    fill(sub, item, f"{where}[{i}]")
                    items[i] = sub
                value = items
            try:
                setattr(msg, name, value)
            except (AssertionError, TypeError, ValueError) as exc:
                raise TypeError(f"{where}: {given!r} does not fit ({exc})") from None

    fill(msg, values, "")
    return setters
