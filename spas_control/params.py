"""Validation shared by the algorithms' parameter dataclasses (ControllerParams,
EstimatorParams): each field carries `min`, `max` and `unit` in its dataclass metadata
(`min` None marks a boolean). Pure: no rclpy."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np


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
