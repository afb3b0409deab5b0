"""The trocar's friction along the shaft, removed from the compensated wrench (pure numpy).

In: the compensated wrench w (6,) in the sensor frame (N, N·m; the sensor z axis is the shaft
axis), the shaft's axial velocity v (m/s, along +z: the sensor origin's velocity projected on
the shaft axis — the same at every point of the axis, so no fulcrum is needed) and the seal's
identified friction law. Out: w with the friction removed.

The seal's friction ON the instrument (docs/SIMULATOR.md (S1)) acts along the axis at a point of
the axis, so it is a pure F_z in the sensor frame with no moment about the sensor origin:

    f(v) = −(F_c·sat(v / v_s) + b·v),   sat(x) = max(−1, min(1, x))
    w' = w − [0, 0, f(v), 0, 0, 0]

Eq. (3) is blind to it (z × F and (z × F)·M drop F_z), but Table II's vertical and still
observations classify F_v = F_z: without this removal a free shaft sliding in its seal reads as
a tip pushing tissue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spas_control.params import ranged, validate_ranged_fields


@dataclass(frozen=True)
class AxialFriction:
    """The seal's friction law (module docstring): Coulomb F_c (N), viscous b (N·s/m), stiction
    band v_s (m/s). F_c = b = 0: no friction (`active` False)."""

    coulomb_n: float = ranged(0.0, 0.0, 20.0, "N", "Coulomb friction along the shaft")
    viscous_n_s_per_m: float = ranged(0.0, 0.0, 1000.0, "N·s/m", "its viscous part")
    band_m_s: float = ranged(0.001, 1e-6, 1.0, "m/s", "stiction band (linear ramp of F_c)")

    def __post_init__(self):
        validate_ranged_fields(self)

    @property
    def active(self) -> bool:
        return self.coulomb_n > 0.0 or self.viscous_n_s_per_m > 0.0

    def force_n(self, v_axial_m_s: float) -> float:
        """f(v), N along +z, ON the instrument (module docstring)."""
        v = float(v_axial_m_s)
        return -(self.coulomb_n * max(-1.0, min(1.0, v / self.band_m_s))
                 + self.viscous_n_s_per_m * v)

    def remove(self, wrench, v_axial_m_s: float) -> np.ndarray:
        """w' = w − [0, 0, f(v), 0, 0, 0] (6,); ValueError on a non-finite input."""
        w = np.array(wrench, dtype=float)
        v = float(v_axial_m_s)
        if w.shape != (6,) or not np.isfinite(w).all() or not math.isfinite(v):
            raise ValueError(f"wrench, v_axial_m_s: expected 6 finite numbers and a finite "
                             f"speed, got {wrench!r}, {v_axial_m_s!r}")
        w[2] -= self.force_n(v)
        return w
