"""Trapezoidal trajectory generator of the control scheme (section IV, Fig. 5): rest-to-rest
trapezoidal velocity profiles, applied to a motion about the fulcrum.

1-D profile (`Trapezoid`, `plan_trapezoid`): accelerate at a, cruise at v, decelerate at a;
triangular (no cruise) when the move is short. Without a duration it is the fastest profile
within |v| ≤ v_max, |a| ≤ a_max:
    |D| ≤ v_max²/a_max: triangular, t_acc = √(|D|/a_max), T = 2·t_acc;
    otherwise: t_acc = v_max/a_max, T = |D|/v_max + v_max/a_max.
With a duration T ≥ that minimum it reaches the goal exactly at T. The profiles reaching D
in T form a family v ∈ (|D|/T, 2|D|/T] with t_acc = T − |D|/v, a = v/t_acc; we take the usual
"thirds" profile v = 1.5·|D|/T (accelerate, cruise, decelerate a third of T each) and, if a
limit forbids it, the nearest feasible one (longer cruise if v_max binds, longer ramps up to
triangular if a_max binds). A duration below the minimum is refused (ValueError, with why).

Motion about the fulcrum (`FulcrumMove`, `FulcrumTrajectory`): a reference is the tip pose in
the `fulcrum` frame (axes parallel to `world`, origin at the fulcrum; spas_msgs_py.convert): its
rotation R gives the shaft direction z = R[:, 2] (into the body) and its translation is the
insertion depth along that z, p = depth·z. A move from A to B rotates about the fixed axis of
R_B·R_Aᵀ (angle-axis, angle ∈ [0, π]) with a trapezoid in the angle, and changes the depth with
a trapezoid of the same duration, so that R(t) = Rot(k, s(t))·R_A, depth(t) = d_A + e(t).
Angles in rad, depths in m, times in s from the start of the trajectory.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from spas_control.geometry import (
    as_rotation,
    as_scalar,
    as_transform,
    rotation_about_axis,
    transform,
)

_ALONG_Z_TOL_M = 1e-6


def _positive(value, name: str) -> float:
    x = as_scalar(value, name)
    if x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {x}")
    return x


@dataclass(frozen=True)
class Trapezoid:
    """Rest-to-rest trapezoidal profile of one coordinate q, from q = 0 at t = 0 to
    q = `distance` at t = `duration_s` (q in rad or m, t in s).

    v_peak: cruise speed (magnitude, unit/s). a: ramp acceleration (magnitude, unit/s²).
    t_acc_s: duration of each ramp; t_acc_s = duration_s / 2 when triangular.
    """

    distance: float
    duration_s: float
    v_peak: float
    a: float
    t_acc_s: float

    @property
    def triangular(self) -> bool:
        return self.distance != 0.0 and self.t_acc_s == 0.5 * self.duration_s

    def position(self, t_s: float) -> float:
        """q(t); 0 before the start, exactly `distance` from `duration_s` on."""
        T, ta, v, a = self.duration_s, self.t_acc_s, self.v_peak, self.a
        if t_s >= T:
            return self.distance
        if t_s <= 0.0 or self.distance == 0.0:
            return 0.0
        sign = 1.0 if self.distance > 0.0 else -1.0
        if t_s < ta:
            q = 0.5 * a * t_s * t_s
        elif t_s <= T - ta:
            q = v * (t_s - 0.5 * ta)
        else:
            return self.distance - sign * 0.5 * a * (T - t_s) ** 2
        return sign * q

    def velocity(self, t_s: float) -> float:
        """dq/dt (unit/s); 0 outside (0, duration_s)."""
        T, ta = self.duration_s, self.t_acc_s
        if t_s <= 0.0 or t_s >= T or self.distance == 0.0:
            return 0.0
        sign = 1.0 if self.distance > 0.0 else -1.0
        if t_s < ta:
            return sign * self.a * t_s
        if t_s <= T - ta:
            return sign * self.v_peak
        return sign * self.a * (T - t_s)

    def acceleration(self, t_s: float) -> float:
        """d²q/dt² (unit/s²), piecewise constant: +a, 0, −a (times the sign of the move)."""
        T, ta = self.duration_s, self.t_acc_s
        if t_s <= 0.0 or t_s >= T or self.distance == 0.0:
            return 0.0
        sign = 1.0 if self.distance > 0.0 else -1.0
        if t_s < ta:
            return sign * self.a
        if t_s <= T - ta:
            return 0.0
        return -sign * self.a


def min_duration(distance: float, v_max: float, a_max: float) -> float:
    """Shortest rest-to-rest time (s) for `distance` within |v| ≤ v_max, |a| ≤ a_max."""
    D = abs(as_scalar(distance, "distance"))
    v_max, a_max = _positive(v_max, "v_max"), _positive(a_max, "a_max")
    if D <= v_max * v_max / a_max:
        return 2.0 * math.sqrt(D / a_max)
    return D / v_max + v_max / a_max


def plan_trapezoid(
    distance: float, v_max: float, a_max: float, duration_s: float | None = None
) -> Trapezoid:
    """Trapezoidal profile for `distance` (rad or m) within v_max (unit/s) and a_max (unit/s²):
    the fastest one if `duration_s` is None, else one that ends exactly at `duration_s` (s).

    Raises ValueError (naming the limit that binds) if `duration_s` is shorter than possible.
    """
    D_signed = as_scalar(distance, "distance")
    D = abs(D_signed)
    v_max, a_max = _positive(v_max, "v_max"), _positive(a_max, "a_max")
    T_min = min_duration(D, v_max, a_max)

    if duration_s is None:
        if D == 0.0:
            return Trapezoid(D_signed, 0.0, 0.0, 0.0, 0.0)
        if D <= v_max * v_max / a_max:
            ta = math.sqrt(D / a_max)
            return Trapezoid(D_signed, 2.0 * ta, a_max * ta, a_max, ta)
        ta = v_max / a_max
        return Trapezoid(D_signed, T_min, v_max, a_max, ta)

    T = as_scalar(duration_s, "duration_s")
    if T < 0.0:
        raise ValueError(f"duration_s: must be >= 0 s, got {T}")
    if D == 0.0:
        return Trapezoid(D_signed, T, 0.0, 0.0, T / 3.0)
    if T < T_min * (1.0 - 1e-12):
        binding = (
            f"a_max = {a_max:g}" if D <= v_max * v_max / a_max
            else f"v_max = {v_max:g} and a_max = {a_max:g}"
        )
        raise ValueError(
            f"duration_s: {T:g} s is shorter than the fastest move of {D:g} within {binding} "
            f"({T_min:.6g} s)"
        )
    # Smallest cruise speed the acceleration limit allows: root of v² − a·T·v + a·D = 0.
    disc = max(a_max * a_max * T * T - 4.0 * a_max * D, 0.0)
    v_lo = 2.0 * a_max * D / (a_max * T + math.sqrt(disc))
    v_hi = min(2.0 * D / T, v_max)
    v = min(max(1.5 * D / T, v_lo), v_hi)
    if v >= 2.0 * D / T:
        v, ta = 2.0 * D / T, 0.5 * T  # triangular
    else:
        ta = T - D / v
    return Trapezoid(D_signed, T, v, v / ta, ta)


@dataclass(frozen=True)
class MotionLimits:
    """Limits of a motion about the fulcrum: angular speed (rad/s) and acceleration (rad/s²)
    of the rotation, speed (m/s) and acceleration (m/s²) of the insertion depth."""

    angular_velocity_rad_s: float
    angular_acceleration_rad_s2: float
    insertion_velocity_m_s: float
    insertion_acceleration_m_s2: float

    def __post_init__(self):
        for name in (
            "angular_velocity_rad_s", "angular_acceleration_rad_s2",
            "insertion_velocity_m_s", "insertion_acceleration_m_s2",
        ):
            _positive(getattr(self, name), name)


def fulcrum_tip_pose(R, insertion_m: float) -> np.ndarray:
    """Reference pose in the `fulcrum` frame: rotation R (shaft z = R[:, 2] into the body) and
    the tip at `insertion_m` (m) along that z from the fulcrum."""
    R = as_rotation(R, "R")
    d = as_scalar(insertion_m, "insertion_m")
    return transform(R, d * R[:, 2])


def insertion_depth(T_fulcrum_tip, name: str = "T_fulcrum_tip") -> float:
    """Insertion depth (m) of a reference pose: its translation along its own z. Raises
    ValueError if the translation is not along z (the tip must be on the shaft through the
    fulcrum, within 1 µm)."""
    T = as_transform(T_fulcrum_tip, name)
    z, p = T[:3, 2], T[:3, 3]
    d = float(p @ z)
    off = float(np.linalg.norm(p - d * z))
    if off > _ALONG_Z_TOL_M:
        raise ValueError(
            f"{name}: translation is {off:.3g} m off its z axis; a reference about the fulcrum "
            f"has the tip on the shaft (translation = depth · z)"
        )
    return d


def _angle_axis(R_rel: np.ndarray) -> tuple[np.ndarray, float]:
    import pinocchio as pin

    rotvec = np.asarray(pin.log3(R_rel), dtype=float)
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return np.array([0.0, 0.0, 1.0]), 0.0
    return rotvec / angle, angle


class FulcrumMove:
    """One rest-to-rest move about the fulcrum from reference A to B (module doc).

    T_A, T_B: reference poses in the `fulcrum` frame (translation along their own z).
    duration_s: the move's duration (s), or None for the fastest within `limits`; the angle and
    the depth profiles share it.
    """

    def __init__(self, T_A, T_B, limits: MotionLimits, duration_s: float | None = None):
        if not isinstance(limits, MotionLimits):
            raise ValueError(f"limits: expected MotionLimits, got {type(limits).__name__}")
        d_A = insertion_depth(T_A, "T_A")
        d_B = insertion_depth(T_B, "T_B")
        R_A = np.asarray(T_A, dtype=float)[:3, :3].copy()
        R_B = np.asarray(T_B, dtype=float)[:3, :3].copy()
        self.axis, self.angle_rad = _angle_axis(R_B @ R_A.T)
        self.limits = limits
        w_max, dw_max = limits.angular_velocity_rad_s, limits.angular_acceleration_rad_s2
        v_max, a_max = limits.insertion_velocity_m_s, limits.insertion_acceleration_m_s2
        if duration_s is None:
            duration_s = max(
                min_duration(self.angle_rad, w_max, dw_max),
                min_duration(d_B - d_A, v_max, a_max),
            )
        try:
            self.angle_profile = plan_trapezoid(self.angle_rad, w_max, dw_max, duration_s)
        except ValueError as e:
            raise ValueError(f"rotation of {self.angle_rad:.6g} rad: {e}") from None
        try:
            self.insertion_profile = plan_trapezoid(d_B - d_A, v_max, a_max, duration_s)
        except ValueError as e:
            raise ValueError(f"insertion change of {d_B - d_A:.6g} m: {e}") from None
        self.duration_s = self.angle_profile.duration_s
        self._R_A, self._d_A = R_A, d_A
        # the start is the pose given, bit for bit: a generator holding that pose and then
        # starting the move publishes the same reference whichever it evaluates
        self.start = np.asarray(T_A, dtype=float).copy()
        self.goal = transform(R_B, d_B * R_B[:, 2])

    def sample(self, t_s: float) -> np.ndarray:
        """Reference pose (4x4, `fulcrum` frame) at t_s; the start before 0, exactly the goal
        from `duration_s` on."""
        t = as_scalar(t_s, "t_s")
        if t >= self.duration_s:
            return self.goal.copy()
        if t <= 0.0:
            return self.start.copy()
        R = rotation_about_axis(self.axis, self.angle_profile.position(t)) @ self._R_A
        return transform(R, (self._d_A + self.insertion_profile.position(t)) * R[:, 2])

    def velocity(self, t_s: float) -> tuple[np.ndarray, float]:
        """(angular velocity ω (3,) in rad/s, `fulcrum`/`world` axes; insertion rate in m/s)."""
        t = as_scalar(t_s, "t_s")
        return self.axis * self.angle_profile.velocity(t), self.insertion_profile.velocity(t)

    def tip_linear_velocity(self, t_s: float) -> np.ndarray:
        """Tip velocity (3,) in m/s: ω × p + (d depth/dt)·z."""
        T = self.sample(t_s)
        omega, rate = self.velocity(t_s)
        return np.cross(omega, T[:3, 3]) + rate * T[:3, 2]


class FulcrumTrajectory:
    """A goal of one or more points about the fulcrum (MultiDOFJointTrajectory-like), as a
    chain of rest-to-rest `FulcrumMove`s starting at `T_start` at t = 0.

    points: list of (pose, time_from_start_s); pose as for `FulcrumMove`, time_from_start_s in
    s from the start, strictly increasing, or None for "as fast as the limits allow" after the
    previous point. The velocity is zero at every point (each segment starts and ends at rest).
    """

    def __init__(self, T_start, points, limits: MotionLimits):
        if len(points) == 0:
            raise ValueError("points: expected at least one (pose, time_from_start_s)")
        insertion_depth(T_start, "T_start")
        self.moves: list[FulcrumMove] = []
        self.start_times_s: list[float] = []
        t_prev, T_prev = 0.0, T_start
        for i, point in enumerate(points):
            try:
                pose, t_i = point
            except (TypeError, ValueError):
                raise ValueError(f"points[{i}]: expected (pose, time_from_start_s)") from None
            duration = None
            if t_i is not None:
                t_i = as_scalar(t_i, f"points[{i}] time_from_start_s")
                duration = t_i - t_prev
                if duration < 0.0:
                    raise ValueError(
                        f"points[{i}] time_from_start_s: {t_i:g} s is before the previous "
                        f"point's end {t_prev:g} s"
                    )
            try:
                move = FulcrumMove(T_prev, pose, limits, duration)
            except ValueError as e:
                raise ValueError(f"points[{i}]: {e}") from None
            self.moves.append(move)
            self.start_times_s.append(t_prev)
            t_prev = t_prev + move.duration_s if t_i is None else t_i
            T_prev = move.goal
        self.duration_s = t_prev
        self.goal = self.moves[-1].goal.copy()

    def _move_at(self, t: float) -> tuple[FulcrumMove, float]:
        i = max(bisect.bisect_right(self.start_times_s, t) - 1, 0)
        return self.moves[i], t - self.start_times_s[i]

    def sample(self, t_s: float) -> np.ndarray:
        """Reference pose (4x4, `fulcrum` frame) at t_s; exactly the last goal from the end on."""
        t = as_scalar(t_s, "t_s")
        if t >= self.duration_s:
            return self.goal.copy()
        move, tau = self._move_at(t)
        return move.sample(tau)

    def velocity(self, t_s: float) -> tuple[np.ndarray, float]:
        """(ω (3,) rad/s, insertion rate m/s) at t_s."""
        t = as_scalar(t_s, "t_s")
        move, tau = self._move_at(t)
        return move.velocity(tau)

    def times(self, period_s: float = 0.015) -> np.ndarray:
        """Sample times k·period_s (s), k = 0 … ⌈duration/period⌉: one per control cycle, the
        last at or after the end (so the last sample is the goal)."""
        period = _positive(period_s, "period_s")
        n = math.ceil(self.duration_s / period)
        if n * period < self.duration_s:
            n += 1
        return np.arange(n + 1) * period
