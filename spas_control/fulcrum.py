"""Per-arm fulcrum measurement from the F/T sensor: distance along the shaft (eq. 3) and the
fulcrum point (eq. 4), with quality figures and a "no measurement" gate.

Model (section II.B, eq. 3 with no tissue interaction, F_P ≈ 0): the abdominal wall pushes the
shaft with a lateral force F_m at the fulcrum, at distance d = |^H D_F| from the sensor origin
along the shaft axis z. In the sensor frame, z = (0, 0, 1) and the moment about the sensor
origin is

    M = d · (z × F),   so   d = ((z × F) · M) / |z × F|²          (eq. 3 solved for d)

and the fulcrum point in `world` is eq. (4): p = ^W T_S · [0, 0, d, 1]ᵀ.

Sign convention (docs/CONVENTIONS.md): `wrench_sensor` = [Fx, Fy, Fz, Mx, My, Mz] is the
*compensated* reading (bias and gravity removed) = the sum of the external wrenches on the
instrument, in the `armN_ft_sensor` frame, moment about the sensor origin with M = r × F.
d is unchanged if the whole wrench changes sign (F and M both flip), so "force on the
instrument" vs "force on the sensor" does not matter here; what matters is that M is taken
about the sensor origin as r × F. A sensor reporting F × r (or a moment about another point)
gives a wrong, typically negative d, which the plausibility gate (`max_distance_m`) rejects.

Quality figures: the lateral force |z × F| in N (d is unobservable when it is small: below
`min_lateral_force_n` no distance is reported) and the residual |M − d·(z × F)| in N·m, the
moment the single-force model does not explain (torsion about the shaft, the tip force F_P of
eq. 3 when the instrument touches tissue, sensor noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spas_control.geometry import along_z, as_scalar, as_transform, cross3, point_along_z

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class FulcrumMeasurement:
    """One arm's fulcrum measurement (eqs. 3–4).

    valid: a distance was observable and plausible; when False, `distance_m` and
    `point_world_m` are None (never a number) and `reason` says why.
    distance_m: d, from the sensor origin along the shaft z axis to the fulcrum (m).
    point_world_m: eq. (4), the fulcrum point in `world` (m), shape (3,).
    lateral_force_n: |z × F| (N).
    residual_nm: |M − d·(z × F)| (N·m); |M| when no distance was computed.
    """

    valid: bool
    distance_m: float | None
    point_world_m: np.ndarray | None
    lateral_force_n: float
    residual_nm: float
    reason: str = ""


def _wrench(value) -> np.ndarray:
    w = np.asarray(value, dtype=float)
    if w.shape != (6,) or not np.isfinite(w).all():
        raise ValueError(
            f"wrench_sensor: expected 6 finite numbers [Fx, Fy, Fz (N), Mx, My, Mz (N·m)], "
            f"got {value!r}"
        )
    return w


def lateral_force(wrench_sensor) -> np.ndarray:
    """z × F (N), the part of the force that produces a moment about the shaft axis."""
    return cross3(_Z, _wrench(wrench_sensor)[:3])


def fulcrum_distance(wrench_sensor) -> float:
    """d = ((z × F)·M)/|z × F|² (m), eq. (3) solved for the distance along the shaft.

    Raises ValueError when the lateral force is exactly zero (d unobservable); use
    `measure_fulcrum` for a thresholded, quality-checked measurement.
    """
    w = _wrench(wrench_sensor)
    u = cross3(_Z, w[:3])
    uu = float(u @ u)
    if uu == 0.0:
        raise ValueError("wrench_sensor: zero lateral force, the distance is unobservable")
    return float(u @ w[3:]) / uu


def fulcrum_point(T_world_sensor, distance_m: float) -> np.ndarray:
    """Eq. (4): the fulcrum point ^W T_S · [0, 0, d, 1]ᵀ in `world` (m)."""
    return point_along_z(T_world_sensor, distance_m)


def measure_fulcrum(
    wrench_sensor,
    T_world_sensor,
    min_lateral_force_n: float = 0.5,
    max_distance_m: float | None = None,
) -> FulcrumMeasurement:
    """One arm's fulcrum measurement from a compensated wrench (eqs. 3–4), gated.

    wrench_sensor: 6-vector in the sensor frame (N, N·m), sign convention in the module doc.
    T_world_sensor: 4x4 pose of `armN_ft_sensor` in `world` (m).
    min_lateral_force_n: below this |z × F| (N) the result is "no measurement".
    max_distance_m: optional plausibility gate, d outside [0, max_distance_m] is invalid.
    """
    w = _wrench(wrench_sensor)
    T = as_transform(T_world_sensor, "T_world_sensor")
    f_min = as_scalar(min_lateral_force_n, "min_lateral_force_n")
    if f_min < 0.0:
        raise ValueError(f"min_lateral_force_n: must be >= 0 N, got {f_min}")
    if max_distance_m is not None:
        d_max = as_scalar(max_distance_m, "max_distance_m")
        if d_max <= 0.0:
            raise ValueError(f"max_distance_m: must be > 0 m, got {d_max}")

    M = w[3:]
    u = cross3(_Z, w[:3])
    f_lat = float(np.linalg.norm(u))
    if f_lat < f_min or f_lat == 0.0:
        return FulcrumMeasurement(
            False, None, None, f_lat, float(np.linalg.norm(M)),
            f"lateral force {f_lat:.3g} N below threshold {f_min:.3g} N",
        )
    d = float(u @ M) / f_lat**2
    residual = float(np.linalg.norm(M - d * u))
    if max_distance_m is not None and not 0.0 <= d <= d_max:
        return FulcrumMeasurement(
            False, None, None, f_lat, residual,
            f"distance {d:.4g} m outside [0, {d_max:.4g}] m",
        )
    return FulcrumMeasurement(True, d, along_z(T, d), f_lat, residual)  # eq. (4), T checked
