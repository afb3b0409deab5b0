"""Validation shared by the algorithms' parameter dataclasses (ControllerParams,
EstimatorParams): each field carries `min`, `max` and `unit` in its dataclass metadata
(`min` None marks a boolean). Pure: no rclpy."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, NamedTuple

import numpy as np


class ConfigurationError(ValueError):
    """A configuration file (parameters, platform, model) that must not be run: its message names
    the file and the key. Node mains turn it into one line and exit code 2 (spas_node.runtime)."""


def validate_ranged_fields(params) -> None:
    """Check and normalise every field of a frozen dataclass instance in place: booleans stay
    booleans, numbers become finite floats within [min, max]. ValueError names the field."""
    for f in fields(params):
        value = getattr(params, f.name)
        lo, hi, unit = f.metadata["min"], f.metadata["max"], f.metadata["unit"]
        if lo is None:
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{f.name}: expected true or false, got {value!r}")
            object.__setattr__(params, f.name, bool(value))
            continue
        if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{f.name}: expected a number in [{lo}, {hi}] {unit}, "
                             f"got {value!r}")
        value = float(value)
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{f.name} = {value} is outside the allowed range "
                             f"[{lo}, {hi}] {unit}")
        object.__setattr__(params, f.name, value)


class ParameterSpec(NamedTuple):
    """One row of a parameter table: a node declares a ROS parameter from it."""

    name: str
    default: Any
    min: float | None
    max: float | None
    unit: str
    description: str


def parameter_table(params) -> tuple[ParameterSpec, ...]:
    """The ParameterSpec rows of a parameter dataclass instance, its values as defaults."""
    return tuple(ParameterSpec(f.name, getattr(params, f.name), f.metadata["min"],
                               f.metadata["max"], f.metadata["unit"], f.metadata["description"])
                 for f in fields(params))
