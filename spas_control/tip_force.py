"""Tip-force estimation: the compensated F/T wrench split into the abdominal-wall force at the
fulcrum and the tissue force at the tip (section II.B, eqs. (2)-(3) solved for both forces).

Model, in the sensor frame `armN_ft_sensor` (z = shaft axis, into the body; docs/CONVENTIONS.md):
the compensated wrench w = [f; m] is the sum of the external wrenches on the instrument, moment
about the sensor origin. Two forces act on it:

    F_m = (a_x, a_y, 0)   abdominal wall, perpendicular to the shaft (eq. (2)), at r_F = d·z
    F_P = (P_x, P_y, P_z) tissue on the tip, at r_P (the tip point, from FK)

    f = F_m + F_P                                                   (force balance)
    m = d·(z × F_m) + r_P × F_P                                     (eq. (3) with F_P)

d = zᵀ(p̂_F − p_S) is the fulcrum estimate's distance along the shaft (eq. (4)). These are 6
linear equations A·x = w in the 5 unknowns x = (a_x, a_y, P_x, P_y, P_z), solved by (weighted)
least squares, rows scaled by 1/σ_F (force) and 1/σ_M (moment). With the tip on the axis,
r_P = L·z, m_z has no unknown in it (torsion about the shaft), the other five rows determine x
exactly when L ≠ d; the residual |w − A·x| (force N, moment N·m) is the quality figure. Inputs
and outputs in N, N·m, m; `estimate_tip_force` takes world poses and returns world forces too.
`TipForceFilter`: a first-order low-pass of the per-sample estimate (the sensor noise passes
through the solve at ~0.09 N RMS; 10 Hz takes it to ~0.06 N for one cycle of lag).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spas_control.geometry import as_transform, as_vector3
from spas_control.wrench import skew

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TipForceEstimate:
    """One solution of eq. (3) with F_P (module docstring).

    tip_force_sensor_n: F_P in the sensor frame (N). abdominal_force_sensor_n: F_m in the
    sensor frame (N, z component 0). residual_force_n / residual_moment_nm: the part of the
    wrench the two-force model does not explain (N, N·m). lever_m: L − d, the tip's distance
    beyond the fulcrum along the shaft (m); the solution is ill-conditioned as it goes to 0.
    valid: False when |lever_m| < min_lever_m (then both forces are zeros, `reason` says why).
    """

    tip_force_sensor_n: np.ndarray
    abdominal_force_sensor_n: np.ndarray
    residual_force_n: float
    residual_moment_nm: float
    lever_m: float
    valid: bool = True
    reason: str = ""


def _wrench(value) -> np.ndarray:
    w = np.asarray(value, dtype=float)
    if w.shape != (6,) or not np.isfinite(w).all():
        raise ValueError(f"wrench_sensor: expected 6 finite numbers [Fx, Fy, Fz (N), Mx, My, "
                         f"Mz (N·m)], got {value!r}")
    return w


def design_matrix(fulcrum_distance_m: float, tip_point_sensor_m) -> np.ndarray:
    """The 6x5 matrix A of the module docstring: w = A·(a_x, a_y, P_x, P_y, P_z)."""
    r_P = as_vector3(tip_point_sensor_m, "tip_point_sensor_m")
    A = np.zeros((6, 5))
    A[0, 0] = A[1, 1] = 1.0  # f = F_m + F_P
    A[0:3, 2:5] = np.eye(3)
    A[3:6, 0:2] = (float(fulcrum_distance_m) * skew(_Z))[:, 0:2]  # d·(z × F_m), F_m ⟂ z
    A[3:6, 2:5] = skew(r_P)  # r_P × F_P
    return A


def solve_tip_force(wrench_sensor, fulcrum_distance_m: float, tip_point_sensor_m,
                    sigma_force_n: float = 1.0, sigma_moment_nm: float = 1.0,
                    min_lever_m: float = 0.005) -> TipForceEstimate:
    """Eq. (3) with the tip force, solved for F_m (lateral) and F_P by least squares.

    wrench_sensor: compensated [f; m] (N, N·m), sensor frame, moment about its origin.
    fulcrum_distance_m: d along the shaft z from the sensor origin to the fulcrum (eq. (4)).
    tip_point_sensor_m: the tip point r_P in the sensor frame (m; (0, 0, L) on the axis).
    sigma_force_n, sigma_moment_nm: row weights 1/σ (the sensor's noise, N and N·m).
    min_lever_m: |L − d| below this (m) gives valid=False (the tip at the fulcrum: F_m and F_P
    act at one point and cannot be told apart).
    """
    w = _wrench(wrench_sensor)
    d = float(fulcrum_distance_m)
    if not np.isfinite(d):
        raise ValueError(f"fulcrum_distance_m: expected a finite number, got {fulcrum_distance_m}")
    r_P = as_vector3(tip_point_sensor_m, "tip_point_sensor_m")
    if not (sigma_force_n > 0.0 and sigma_moment_nm > 0.0):
        raise ValueError(f"sigma_force_n, sigma_moment_nm: must be > 0, got {sigma_force_n}, "
                         f"{sigma_moment_nm}")
    lever = float(r_P[2]) - d
    if abs(lever) < min_lever_m:
        return TipForceEstimate(np.zeros(3), np.zeros(3), float(np.linalg.norm(w[:3])),
                                float(np.linalg.norm(w[3:])), lever, False,
                                f"tip {lever * 1e3:.1f} mm from the fulcrum along the shaft "
                                f"(< {min_lever_m * 1e3:g} mm): the two forces cannot be told "
                                f"apart")
    A = design_matrix(d, r_P)
    weights = np.array([1.0 / sigma_force_n] * 3 + [1.0 / sigma_moment_nm] * 3)
    x = np.linalg.lstsq(A * weights[:, None], w * weights, rcond=None)[0]
    r = w - A @ x
    return TipForceEstimate(x[2:5].copy(), np.array([x[0], x[1], 0.0]),
                            float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:])), lever)


@dataclass(frozen=True)
class WorldTipForce:
    """`estimate_tip_force` output: the solution in the sensor frame and its forces in `world`
    (N): tip_force_world_n (the tissue's force on the tip), abdominal_force_world_n."""

    solution: TipForceEstimate
    tip_force_world_n: np.ndarray
    abdominal_force_world_n: np.ndarray


def estimate_tip_force(wrench_sensor, T_world_sensor, p_F_hat_world_m, p_tip_world_m,
                       sigma_force_n: float = 1.0, sigma_moment_nm: float = 1.0,
                       min_lever_m: float = 0.005) -> WorldTipForce:
    """`solve_tip_force` from world quantities: the sensor pose (4x4, FK), the fulcrum estimate
    p̂_F and the tip point (m, world). d = zᵀ(p̂_F − p_S) (the estimate's depth along the shaft:
    the wall's force acts on the shaft), r_P = Rᵀ(p_tip − p_S)."""
    T = as_transform(T_world_sensor, "T_world_sensor")
    R, p_S = T[:3, :3], T[:3, 3]
    d = float(R[:, 2] @ (as_vector3(p_F_hat_world_m, "p_F_hat_world_m") - p_S))
    r_P = R.T @ (as_vector3(p_tip_world_m, "p_tip_world_m") - p_S)
    sol = solve_tip_force(wrench_sensor, d, r_P, sigma_force_n, sigma_moment_nm, min_lever_m)
    return WorldTipForce(sol, R @ sol.tip_force_sensor_n, R @ sol.abdominal_force_sensor_n)


class TipForceFilter:
    """First-order low-pass of the tip force (N, any frame): y ← y + α(F − y), α = 1 −
    exp(−2π·f_c·dt); with no estimate (None) it outputs zeros and restarts from the next one."""

    def __init__(self, cutoff_hz: float):
        cutoff = float(cutoff_hz)
        if not (np.isfinite(cutoff) and cutoff > 0.0):
            raise ValueError(f"cutoff_hz: must be a finite number > 0, got {cutoff_hz!r}")
        self.cutoff_hz = cutoff
        self.y: np.ndarray | None = None

    def step(self, force_n, dt_s: float) -> np.ndarray:
        if force_n is None:
            self.y = None
            return np.zeros(3)
        F = as_vector3(force_n, "force_n")
        if self.y is None:
            self.y = F.copy()
        else:
            alpha = 1.0 - np.exp(-2.0 * np.pi * self.cutoff_hz * max(0.0, float(dt_s)))
            self.y = self.y + alpha * (F - self.y)
        return self.y.copy()


__all__ = ["TipForceFilter", "TipForceEstimate", "WorldTipForce", "design_matrix",
           "solve_tip_force", "estimate_tip_force"]
