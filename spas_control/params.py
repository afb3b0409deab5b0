"""Parameters, pure of rclpy: the one parameter-spec type (`ParamSpec`, what a node declares and
the launcher validates a scenario key against) and the validation of the algorithms' parameter
dataclasses (`ControllerParams`, `EstimatorParams`), whose fields are made by `ranged` and
carry `min`, `max`, `unit` and `description` in their metadata (`min` None marks a boolean).
`parameter_table` turns such a dataclass into `ParamSpec`s; `spas_node.runtime.declare_all`
declares them as ROS parameters. A bad value raises `ConfigError` naming the parameter."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


class ConfigurationError(ValueError):
    """A configuration file (parameters, platform, model) that must not be run: its message names
    the file and the key. Node mains turn it into one line and exit code 2 (spas_node.runtime)."""


class ConfigError(ConfigurationError):
    """A parameter, config file or model file is unusable; the node must not start."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its type is the default's (float, int, bool, str, or a homogeneous
    list); `min`/`max` bound numbers, `choices` lists the allowed values, `unit` is appended to
    the description a node declares."""

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: Sequence[Any] | None = None
    unit: str = ""

    @property
    def text(self) -> str:
        """The description with its unit, as declared."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    def check(self, value: Any) -> Any:
        """Validate one value; returns it (ints accepted for float parameters)."""
        where = f"parameter '{self.name}'"
        if isinstance(self.default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where}: expected a float, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(f"{where}: must be finite, got {value}")
        if self.min is not None and value < self.min:
            raise ConfigError(f"{where} = {value} is below its minimum {self.min} "
                              f"(allowed [{self.min}, {self.max}]): {self.text}")
        if self.max is not None and value > self.max:
            raise ConfigError(f"{where} = {value} is above its maximum {self.max} "
                              f"(allowed [{self.min}, {self.max}]): {self.text}")
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"{where} = {value!r} is not one of {list(self.choices)}")
        return value


def ranged(default, lo, hi, unit: str, description: str):
    """A dataclass field with its range [lo, hi] (None, None: a boolean), unit and
    description, for `validate_ranged_fields` and `parameter_table`."""
    return field(default=default,
                 metadata={"min": lo, "max": hi, "unit": unit, "description": description})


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


def parameter_table(params) -> tuple[ParamSpec, ...]:
    """The ParamSpecs of a parameter dataclass instance (fields made by `ranged`), its values
    as defaults."""
    return tuple(ParamSpec(f.name, getattr(params, f.name), f.metadata["description"],
                           f.metadata["min"], f.metadata["max"], unit=f.metadata["unit"])
                 for f in fields(params))
