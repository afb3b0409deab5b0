"""Online F/T bias observer: keeps the compensated wrench calibrated while the sensor's bias
drifts (temperature, time).

Input each sample: the compensated wrench w (6,) (N, N·m, sensor frame: raw − calibrated bias −
instrument weight, `spas_control.wrench.compensate`), the arm's largest joint speed (rad/s), whether
the tissue detector says the tip is free, and the sample period (s). Output: w − b̂, the wrench
with the drift estimate b̂ removed.

Model: the drift is slow against the control cycle (a ramp of ~0.1 N/min, a random walk), so
whatever the arm still measures when it is at rest with a free tip and a small load is drift.
While the arm has been still for `still_time_s` (every |q̇| below `still_speed_rad_s`), the tip
is free and |w − b̂| is below the re-zero window (`max_force_n`, `max_torque_nm`: a real load —
the abdominal wall pushed, a tissue contact the detector missed — is never absorbed), b̂ follows
w with a first-order low-pass of time constant τ:

    b̂ ← b̂ + (dt / (τ + dt)) · (w − b̂)

A ramp of slope s is then tracked with a lag of s·τ (0.1 N/min and τ = 10 s: 0.017 N). Otherwise
b̂ is held. |b̂| is saturated at `max_correction_*` (a sensor that drifts further is faulty and
must be re-calibrated offline: `saturated` says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spas_control.params import ranged, validate_ranged_fields


@dataclass(frozen=True)
class BiasObserverParams:
    """Tunables of the observer (module docstring), each with its range and unit (the wrench
    compensator's `bias_*` parameters); ValueError naming the field outside its range."""

    time_constant_s: float = ranged(10.0, 0.01, 3600.0, "s", "τ of the re-zeroing low-pass")
    still_speed_rad_s: float = ranged(0.01, 0.0, 1.0, "rad/s",
                                      "still: every joint slower than this")
    still_time_s: float = ranged(0.5, 0.0, 60.0, "s", "still this long before re-zeroing")
    max_force_n: float = ranged(0.5, 0.0, 10.0, "N", "|F − b̂_F| above this is a load, not drift")
    max_torque_nm: float = ranged(0.05, 0.0, 1.0, "N·m", "the same for the moment")
    max_correction_force_n: float = ranged(5.0, 0.0, 50.0, "N", "|b̂_F| saturation")
    max_correction_torque_nm: float = ranged(0.5, 0.0, 5.0, "N·m", "|b̂_M| saturation")

    def __post_init__(self):
        validate_ranged_fields(self)


def _saturate(v: np.ndarray, limit: float) -> tuple[np.ndarray, bool]:
    n = float(np.linalg.norm(v))
    if n > limit:
        return v * (limit / n), True
    return v, False


class BiasObserver:
    """b̂ of the module docstring; `step` returns the corrected wrench."""

    def __init__(self, params: BiasObserverParams | None = None):
        self.params = params or BiasObserverParams()
        self.bias = np.zeros(6)
        self.still_s = 0.0
        self.active = False       # b̂ was updated by the last step
        self.saturated = False    # |b̂| reached a max_correction_* limit

    def reset(self) -> None:
        self.bias = np.zeros(6)
        self.still_s = 0.0
        self.active = self.saturated = False

    def step(self, wrench, joint_speed_rad_s: float, tip_free: bool, dt_s: float) -> np.ndarray:
        """One sample: update b̂ if the arm is at rest with a free tip and a small residual;
        return w − b̂ (6,). Non-finite input raises ValueError (the caller rejects the sample)."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,) or not np.isfinite(w).all():
            raise ValueError(f"wrench: expected 6 finite numbers (N, N·m), got {wrench!r}")
        speed, dt = float(joint_speed_rad_s), float(dt_s)
        if not (math.isfinite(speed) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"joint_speed_rad_s, dt_s: expected finite, dt > 0, got "
                             f"{joint_speed_rad_s!r}, {dt_s!r}")
        p = self.params
        still = abs(speed) < p.still_speed_rad_s
        self.still_s = self.still_s + dt if still else 0.0
        residual = w - self.bias
        self.active = (still and bool(tip_free) and self.still_s >= p.still_time_s
                       and float(np.linalg.norm(residual[:3])) <= p.max_force_n
                       and float(np.linalg.norm(residual[3:])) <= p.max_torque_nm)
        if self.active:
            b = self.bias + (dt / (p.time_constant_s + dt)) * residual
            f, sat_f = _saturate(b[:3], p.max_correction_force_n)
            m, sat_m = _saturate(b[3:], p.max_correction_torque_nm)
            self.bias = np.concatenate([f, m])
            self.saturated = sat_f or sat_m
        return w - self.bias
