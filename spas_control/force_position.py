"""Parallel force-position control law of section IV (Fig. 5 and Fig. 6), one arm, one cycle.

Pure of rclpy: the kinematics come in as arrays from the caller (`kinematics.py` through the
node); pinocchio only for the SO(3) logarithm. One `ForcePositionController` per arm keeps the
force loop's state (ΔP_F and the trend filter); `step` runs once per control cycle (15 ms).

In: T_world_sensor (R, p_H; z = R[:, 2], the shaft into the body), the Jacobian J of the shaft
point at d_HF, the fulcrum estimate p̂_F, the reference (R_ref, δ_ref), L_tip, the compensated
wrench, `touching`. Out (`ControlOutput`): joint velocities θ̇ (rad/s) and the diagnostics.

    e_p = (I − z zᵀ)(p̂_F + ΔP_F − P_F'') + (δ_ref − (L_tip − s))·z      (Fig. 6, m)
    e_ω = log(R_ref·Rᵀ);  ṙ = K_d·(e_p, e_ω) + (δ̇_ref·z, ω_ref),  K_d = (1 − e^(−K_J·dt))/dt
    θ̇ = V·diag(σ_i/(σ_i² + λ²))·Uᵀ·ṙ (damped least squares), scaled into θ̇max
    ΔP_F ← bound((I − z zᵀ)·(ΔP_F + g·F_lat·dt), ΔP_max),  g: fuzzy tuner of ref. [19]

`force_feedback=False` (Table III) keeps ΔP_F = 0; while `touching` ΔP_F is frozen. A
non-finite input gives a zero command, `valid=False` and its name; a wrong shape raises
ValueError. Symbols, the DLS schedule, the fuzzy sets and rule base, the default gains and the
pivot choice: docs/ARCHITECTURE.md "The force-position law".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pinocchio as pin

from spas_control.geometry import as_scalar, cross3
from spas_control.params import ParamSpec, parameter_table, ranged, validate_ranged_fields

N_JOINTS = 6


@dataclass(frozen=True)
class ControllerParams:
    """Every parameter of the law, with its unit and allowed range (module docstring).

    Construction validates each field and raises ValueError naming the field and its range.
    `PARAMETER_SPEC` lists the same table for the node's ROS parameter declarations.
    """

    K_J: float = ranged(10.0, 0.1, 60.0, "1/s",
                        "position-loop gain: first-order closed loop with time constant 1/K_J "
                        "(Fig. 6, ref. [19])")
    force_feedback: bool = ranged(True, None, None, "",
                                  "apply the force-feedback increment ΔP_F (Table III column)")
    feed_forward: bool = ranged(True, None, None, "",
                                "add the reference velocity (ω_ref, dδ_ref/dt) to the twist")
    dls_sigma_threshold: float = ranged(0.02, 1e-4, 1.0, "m/rad (J's singular values)",
                                        "damped least squares: damping starts when the smallest "
                                        "singular value of J falls below this ε")
    dls_lambda_max: float = ranged(0.02, 1e-4, 1.0, "m/rad (J's singular values)",
                                   "damped least squares: damping λ at a singularity (σ_min = 0)")
    delta_P_max_m: float = ranged(0.04, 0.0, 0.2, "m",
                                  "bound on |ΔP_F|, the force loop's pivot correction")
    F_small_n: float = ranged(0.1, 0.0, 20.0, "N",
                              "fuzzy tuner: |F_lat| up to which the force is Small (no action)")
    F_medium_n: float = ranged(0.5, 0.0, 20.0, "N",
                               "fuzzy tuner: |F_lat| where the force is fully Medium")
    F_large_n: float = ranged(3.0, 0.0, 50.0, "N",
                              "fuzzy tuner: |F_lat| from which the force is fully Large")
    trend_n_per_s: float = ranged(2.0, 1e-3, 1000.0, "N/s",
                                  "fuzzy tuner: |d|F_lat|/dt| from which the force is fully "
                                  "Increasing or Decreasing")
    trend_filter_s: float = ranged(0.1, 0.0, 5.0, "s",
                                   "time constant τ_D of the filtered derivative d|F_lat|/dt")
    g_small_m_per_n_s: float = ranged(0.0, 0.0, 0.1, "m/(N·s)",
                                      "fuzzy tuner output for Small forces (clearance band)")
    g_moderate_m_per_n_s: float = ranged(0.004, 0.0, 0.1, "m/(N·s)",
                                         "fuzzy tuner output for decreasing or medium forces")
    g_high_m_per_n_s: float = ranged(0.01, 0.0, 0.1, "m/(N·s)",
                                     "fuzzy tuner output for large or increasing forces")
    pivot_rate_max_m_s: float = ranged(0.03, 1e-4, 10.0, "m/s",
                                       "along_shaft pivot: the fastest the pivot follows a new "
                                       "fulcrum estimate along the shaft (pivot_along_shaft)")
    dt_max_s: float = ranged(0.1, 1e-3, 1.0, "s",
                             "a longer cycle is integrated as this long, so a stall does not "
                             "throw the pivot")

    def __post_init__(self):
        validate_ranged_fields(self)
        if not self.F_small_n < self.F_medium_n < self.F_large_n:
            raise ValueError(
                f"F_small_n < F_medium_n < F_large_n required, got {self.F_small_n}, "
                f"{self.F_medium_n}, {self.F_large_n} N")
        if not self.g_small_m_per_n_s <= self.g_moderate_m_per_n_s <= self.g_high_m_per_n_s:
            raise ValueError(
                "g_small_m_per_n_s <= g_moderate_m_per_n_s <= g_high_m_per_n_s required, got "
                f"{self.g_small_m_per_n_s}, {self.g_moderate_m_per_n_s}, "
                f"{self.g_high_m_per_n_s} m/(N·s)")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ControllerParams:
        """Build from {name: value} (e.g. the node's declared parameters); unknown names are
        refused with a ValueError naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown controller parameter(s) {unknown}; known: {sorted(known)}")
        return cls(**dict(values))


PARAMETER_SPEC: tuple[ParamSpec, ...] = parameter_table(ControllerParams())
"""(name, default, min, max, unit, description) of every `ControllerParams` field; min/max are
None for the booleans."""


# --------------------------------------------------------------------------- fuzzy gain tuner


def _ramp(x: float, x0: float, x1: float) -> float:
    """0 for x ≤ x0, 1 for x ≥ x1, linear between (x0 < x1)."""
    if x <= x0:
        return 0.0
    if x >= x1:
        return 1.0
    return (x - x0) / (x1 - x0)


def fuzzy_gain(F_lat_n: float, trend_n_per_s: float, params: ControllerParams) -> float:
    """Sugeno gain g (m/(N·s)) of the force loop from |F_lat| (N) and d|F_lat|/dt (N/s).

    Membership functions and rule base: the table in the module docstring (ref. [19]).
    """
    p = params
    mu_large = _ramp(F_lat_n, p.F_medium_n, p.F_large_n)
    mu_small = 1.0 - _ramp(F_lat_n, p.F_small_n, p.F_medium_n)
    mu_medium = 1.0 - mu_small - mu_large
    mu_incr = _ramp(trend_n_per_s, 0.0, p.trend_n_per_s)
    mu_decr = _ramp(-trend_n_per_s, 0.0, p.trend_n_per_s)
    mu_steady = 1.0 - mu_incr - mu_decr
    g_s, g_m, g_h = p.g_small_m_per_n_s, p.g_moderate_m_per_n_s, p.g_high_m_per_n_s
    return (mu_small * g_s
            + mu_medium * ((mu_decr + mu_steady) * g_m + mu_incr * g_h)
            + mu_large * (mu_decr * g_m + (mu_steady + mu_incr) * g_h))


# --------------------------------------------------------------------------- pivot


def pivot_along_shaft(anchor_m, p_F_hat, T_world_sensor, max_step_m=None) -> np.ndarray:
    """The pivot {F''} the position loop holds the shaft through, moved along the CURRENT shaft
    axis z to the estimate's depth: anchor + z·(z·(p̂_F − anchor)).

    The paper's controller needs the estimated distance |H'D_F''| (section IV: "the estimated
    distance between the end effector and fulcrum point is needed"), and eq. (4) puts F'' on the
    shaft. So only the estimate's component along the shaft moves the pivot; its lateral offset
    does not drag the shaft sideways (that would push the abdomen with a prior that lies off the
    shaft, e.g. the mean of two arms' priors). Lateral correction is the force loop's ΔP_F.
    Start with `anchor_m` = the sensor origin: the first call gives the estimate's projection on
    the shaft.

    `max_step_m` (m per call, None: no limit) bounds how far the pivot moves along the shaft in
    one cycle: `pivot_rate_max_m_s`·dt in the controller node. Without it a new estimate (a raw
    eq. (3)-(4) measurement without Kalman, the first fused measurements with it) moves the
    pivot by tens of mm in one cycle; the insertion loop then follows with δ̇ = K_J·(step) and the
    instrument's axial inertia alone reads 3-6 N on the F/T sensor (m = 0.29 kg at 10-20 m/s²)
    while the abdomen feels < 1 N. The fulcrum itself moves slowly (5 mm, 0.25 Hz breathing:
    ≤ 8 mm/s), so a rate limit well above that costs no tracking."""
    A = _as_array(anchor_m, (3,), "anchor_m")
    p = _as_array(p_F_hat, (3,), "p_F_hat")
    z = np.asarray(T_world_sensor, dtype=float)[:3, 2]
    step = float(z @ (p - A))
    if max_step_m is not None:
        limit = as_scalar(max_step_m, "max_step_m", finite=False)
        if not limit >= 0.0:
            raise ValueError(f"max_step_m: expected a number >= 0 m, got {max_step_m!r}")
        step = max(-limit, min(limit, step))
    return A + z * step


def reference_rates(R_prev, delta_prev_m, R_now, delta_now_m, dt_s):
    """Feed-forward of the reference by a backward difference: (ω_ref rad/s in world axes,
    insertion rate m/s) from two consecutive references dt_s apart (the contract carries no
    reference twist)."""
    return rotation_log(R_now @ np.asarray(R_prev).T) / dt_s, (delta_now_m - delta_prev_m) / dt_s


# --------------------------------------------------------------------------- rotation error


def rotation_log(R) -> np.ndarray:
    """Rotation vector ω (rad) with exp([ω]×) = R, |ω| ∈ [0, π]: the SO(3) logarithm used for
    the orientation error e_ω = log(R_ref·Rᵀ) of Fig. 6 (R a proper 3x3 rotation; pin.log3)."""
    return pin.log3(np.asarray(R, dtype=float))


# --------------------------------------------------------------------------- the law


@dataclass(slots=True)
class ControlOutput:
    """One cycle's command and diagnostics (fresh arrays, safe to keep)."""

    qdot_rad_s: np.ndarray
    """Joint velocity command (6), rad/s; zeros when the input was invalid."""
    valid: bool
    """False when an input was non-finite: the command is zero and the state was not changed."""
    invalid_input: str
    """Name of the first non-finite argument ('' when valid)."""
    e_p_m: np.ndarray
    """Position error of {F''} (3, world, m): lateral to the desired pivot + insertion."""
    e_omega_rad: np.ndarray
    """Orientation error log(R_ref·Rᵀ) (3, world, rad)."""
    insertion_error_m: float
    """δ_ref − (L_tip − s), m (positive: go deeper)."""
    twist: np.ndarray
    """Commanded twist (Ṗ, ω) of J's point before DLS and limits (6, world, m/s and rad/s)."""
    delta_P_F_m: np.ndarray
    """Force-feedback pivot increment ΔP_F after this cycle (3, world, m)."""
    F_lat_n: float
    """|F_lat|, lateral force at the fulcrum (N)."""
    F_lat_trend_n_per_s: float
    """Filtered d|F_lat|/dt (N/s)."""
    gain_m_per_n_s: float
    """Fuzzy gain g used this cycle (0 while the force loop is off or frozen), m/(N·s)."""
    sigma_min: float
    """Smallest singular value of J."""
    damping_lambda: float
    """DLS damping λ applied (0 = exact inverse)."""
    velocity_scale: float
    """Factor (≤ 1) applied to θ̇ by the joint velocity limits; 1 when within limits."""
    velocity_limited: bool
    """True when the limits scaled the command."""


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _perp(v, z) -> tuple[float, float, float]:
    """(I − z zᵀ)·v for a unit z: the part of v perpendicular to the shaft."""
    k = v[0] * z[0] + v[1] * z[1] + v[2] * z[2]
    return v[0] - k * z[0], v[1] - k * z[1], v[2] - k * z[2]


def _as_array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers of shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    return arr


class ForcePositionController:
    """Per-arm parallel force-position law (Fig. 5, Fig. 6). See the module docstring.

    Args:
        params: the law's parameters.
        qdot_max_rad_s: joint velocity limits θ̇max (6, rad/s, > 0), e.g. from the URDF.
    """

    def __init__(self, params: ControllerParams | None = None, qdot_max_rad_s=None):
        self.params = params if params is not None else ControllerParams()
        if not isinstance(self.params, ControllerParams):
            raise ValueError(f"params: expected ControllerParams, got {type(params).__name__}")
        if qdot_max_rad_s is None:
            raise ValueError("qdot_max_rad_s: the 6 joint velocity limits (rad/s) are required")
        self._qdot_max = self._limits(qdot_max_rad_s)
        self._delta_P_F = (0.0, 0.0, 0.0)
        self._F_filt = 0.0            # low-passed |F_lat| (N), state of the trend's filter
        self._has_F = False
        self._trend = 0.0
        self._zero3 = np.zeros(3)

    @staticmethod
    def _limits(value) -> np.ndarray:
        q = _as_array(value, (N_JOINTS,), "qdot_max_rad_s")
        if not (np.all(np.isfinite(q)) and np.all(q > 0.0)):
            raise ValueError(f"qdot_max_rad_s: must be finite and > 0 rad/s, got {q.tolist()}")
        return q.copy()

    @property
    def delta_P_F_m(self) -> np.ndarray:
        """Current force-feedback increment ΔP_F (3, world, m), a copy."""
        return np.array(self._delta_P_F)

    def reset(self) -> None:
        """Clear ΔP_F and the trend filter (new run, new fulcrum estimate, re-homing)."""
        self._delta_P_F = (0.0, 0.0, 0.0)
        self._F_filt = 0.0
        self._has_F = False
        self._trend = 0.0

    def step(self, T_world_sensor, J, d_HF_m, p_F_hat, R_ref, delta_ref_m, L_tip_m,
             wrench_sensor, touching: bool, dt_s, omega_ref_rad_s=None,
             delta_dot_ref_m_s=0.0, qdot_max_rad_s=None) -> ControlOutput:
        """One control cycle: joint velocities θ̇ (rad/s) for the arm, and diagnostics.

        Args:
            T_world_sensor: 4x4 pose of the sensor frame {H'} in world (m).
            J: 6x6 LOCAL_WORLD_ALIGNED Jacobian of the shaft point d_HF_m along z.
            d_HF_m: distance (m) from the sensor origin to J's point (the fulcrum estimate).
            p_F_hat: estimated fulcrum p̂_F (3, world, m).
            R_ref: 3x3 desired orientation of the sensor frame (z = shaft direction).
            delta_ref_m: desired insertion δ_ref (m, tip beyond the fulcrum).
            L_tip_m: tip distance from the sensor origin along z (m).
            wrench_sensor: compensated wrench [F; M] (6, sensor frame, N and N·m).
            touching: tissue detector says the tip touches tissue (freezes ΔP_F).
            dt_s: control period (s, > 0).
            omega_ref_rad_s: optional reference angular velocity (3, world, rad/s).
            delta_dot_ref_m_s: optional reference insertion rate (m/s).
            qdot_max_rad_s: optional per-call joint velocity limits (6, rad/s).
        """
        p = self.params
        T = _as_array(T_world_sensor, (4, 4), "T_world_sensor")
        J = _as_array(J, (6, 6), "J")
        p_F = _as_array(p_F_hat, (3,), "p_F_hat")
        R_ref = _as_array(R_ref, (3, 3), "R_ref")
        w = _as_array(wrench_sensor, (6,), "wrench_sensor")
        d = as_scalar(d_HF_m, "d_HF_m", False)
        delta_ref = as_scalar(delta_ref_m, "delta_ref_m", False)
        L_tip = as_scalar(L_tip_m, "L_tip_m", False)
        dt = as_scalar(dt_s, "dt_s", False)
        delta_dot = as_scalar(delta_dot_ref_m_s, "delta_dot_ref_m_s", False)
        omega_ref = (self._zero3 if omega_ref_rad_s is None
                     else _as_array(omega_ref_rad_s, (3,), "omega_ref_rad_s"))
        qdot_max = self._qdot_max if qdot_max_rad_s is None else self._limits(qdot_max_rad_s)

        # One sum detects any NaN/Inf; the slow path only names the culprit.
        T_rows, p_F_l, w_l, omega_ref_l = T.tolist(), p_F.tolist(), w.tolist(), omega_ref.tolist()
        total = (sum(T_rows[0]) + sum(T_rows[1]) + sum(T_rows[2]) + sum(T_rows[3])
                 + float(J.sum()) + float(R_ref.sum()) + sum(p_F_l) + sum(w_l) + sum(omega_ref_l)
                 + d + delta_ref + L_tip + dt + delta_dot)
        if not (math.isfinite(total) and dt > 0.0):
            return self._invalid(self._first_invalid(
                (("T_world_sensor", T), ("J", J), ("d_HF_m", d), ("p_F_hat", p_F),
                 ("R_ref", R_ref), ("delta_ref_m", delta_ref), ("L_tip_m", L_tip),
                 ("wrench_sensor", w), ("dt_s", dt), ("omega_ref_rad_s", omega_ref),
                 ("delta_dot_ref_m_s", delta_dot))))
        dt = min(dt, p.dt_max_s)

        # 3-vectors as float tuples: numpy's per-call overhead would dominate the cycle.
        (r00, r01, zx, px), (r10, r11, zy, py), (r20, r21, zz, pz), _ = T_rows
        z = (zx, zy, zz)
        r = (p_F_l[0] - px, p_F_l[1] - py, p_F_l[2] - pz)  # p̂_F − p_H
        s = _dot(r, z)                        # {F''} = p_H + s·z, the shaft point nearest p̂_F
        lateral = _perp(r, z)                 # p̂_F − P_F'', perpendicular to z

        # Force loop: lateral force at the fulcrum, fuzzy gain, integral into ΔP_F.
        fx, fy, fz = w_l[0], w_l[1], w_l[2]
        F = (r00 * fx + r01 * fy + zx * fz, r10 * fx + r11 * fy + zy * fz,
             r20 * fx + r21 * fy + zz * fz)  # R·f, world
        F_lat = _perp(F, z)
        F_lat_n = math.sqrt(_dot(F_lat, F_lat))
        tau = p.trend_filter_s
        if not self._has_F:
            self._F_filt, self._trend, self._has_F = F_lat_n, 0.0, True
        elif tau > 0.0:                       # filtered derivative s/(τ_D·s + 1)
            self._F_filt += dt / (tau + dt) * (F_lat_n - self._F_filt)
            self._trend = (F_lat_n - self._F_filt) / tau
        else:
            self._trend = (F_lat_n - self._F_filt) / dt
            self._F_filt = F_lat_n
        gain = 0.0
        dP = self._delta_P_F
        if p.force_feedback and not touching:
            gain = fuzzy_gain(F_lat_n, self._trend, p)
            k = gain * dt
            dP = _perp((dP[0] + k * F_lat[0], dP[1] + k * F_lat[1], dP[2] + k * F_lat[2]), z)
            norm = math.sqrt(_dot(dP, dP))
            if norm > p.delta_P_max_m:
                k = p.delta_P_max_m / norm
                dP = (k * dP[0], k * dP[1], k * dP[2])
            self._delta_P_F = dP

        # Position loop (Fig. 6): pose error of {F''} against {F'} = (p̂_F + ΔP_F, R_ref).
        insertion_error = delta_ref - (L_tip - s)
        dP_lat = _perp(dP, z)
        e_p = tuple(lateral[i] + dP_lat[i] + insertion_error * z[i] for i in range(3))
        e_w = pin.log3(R_ref @ T[:3, :3].T)
        K_d = -math.expm1(-p.K_J * dt) / dt
        v = [K_d * e for e in e_p]
        omega = [K_d * e for e in e_w.tolist()]
        if p.feed_forward:
            v = [v[i] + delta_dot * z[i] for i in range(3)]
            omega = [omega[i] + omega_ref_l[i] for i in range(3)]
        lever = d - s                         # carry the twist from {F''} to J's point
        if lever != 0.0:
            c = cross3(np.array(omega), T[:3, 2]).tolist()
            v = [v[i] + lever * c[i] for i in range(3)]
        twist = np.array(v + omega)

        # θ̇ = J⁻¹·ṙ, damped near singularities, then uniform scaling into the limits.
        U, sigma, Vt = np.linalg.svd(J)
        sigma_min = float(sigma[-1])
        eps = p.dls_sigma_threshold
        lam2 = 0.0 if sigma_min >= eps else (1.0 - (sigma_min / eps) ** 2) * p.dls_lambda_max ** 2
        coeff = U.T @ twist
        coeff *= sigma / (sigma * sigma + lam2)
        qdot = Vt.T @ coeff
        ratio = max(abs(q) / m for q, m in zip(qdot.tolist(), qdot_max.tolist()))
        scale = 1.0
        if ratio > 1.0:
            scale = 1.0 / ratio
            qdot *= scale
        if not math.isfinite(ratio):          # cannot happen with λ_max > 0; never emit it
            return self._invalid("internal")

        return ControlOutput(
            qdot_rad_s=qdot, valid=True, invalid_input="", e_p_m=np.array(e_p),
            e_omega_rad=e_w, insertion_error_m=insertion_error, twist=twist,
            delta_P_F_m=np.array(dP), F_lat_n=F_lat_n, F_lat_trend_n_per_s=self._trend,
            gain_m_per_n_s=gain, sigma_min=sigma_min, damping_lambda=math.sqrt(lam2),
            velocity_scale=scale, velocity_limited=scale < 1.0)

    @staticmethod
    def _first_invalid(named) -> str:
        for name, value in named:
            if not np.all(np.isfinite(value)):
                return name
        return "dt_s"                         # finite but not > 0

    def _invalid(self, name: str) -> ControlOutput:
        return ControlOutput(
            qdot_rad_s=np.zeros(N_JOINTS), valid=False, invalid_input=name,
            e_p_m=np.zeros(3), e_omega_rad=np.zeros(3), insertion_error_m=0.0,
            twist=np.zeros(6), delta_P_F_m=np.array(self._delta_P_F), F_lat_n=0.0,
            F_lat_trend_n_per_s=0.0, gain_m_per_n_s=0.0, sigma_min=0.0, damping_lambda=0.0,
            velocity_scale=0.0, velocity_limited=False)
