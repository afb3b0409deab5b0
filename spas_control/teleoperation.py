"""Teleoperation about the estimated fulcrum: a haptic master's stylus moves the instrument tip
(`TeleopMapping`), and the estimated tip force comes back to the stylus (`ForceFeedback`).

Mapping, once per control cycle of dt s (s: stylus position, device frame, m; p: tip target,
world, m; p̂_F: fulcrum estimate; a: port axis; R_WD: device-to-world rotation):
- clutch closes: anchor (no jump), goal g = p. While clutched, an accepted step Δs = s_k − s_k-1:
  g ← g + motion_scale·R_WD·Δs. Clutch open: hold (g = p).
- rejected (hold, g = p, counted): a non-finite sample or rotation ("invalid"), a stale stream
  ("stale", decided by the caller), |Δs| > max_master_step_m or a roll step > max_master_step_rad
  ("jump": the next step counts from the jumped-to sample, so a jump is never followed). After an
  invalid or stale sample the next one re-anchors.
- limits, in spherical coordinates about p̂_F: depth δ = |g − p̂_F| ∈ [insertion_min_m,
  insertion_max_m] (a goal behind p̂_F counts as depth 0 on the current shaft), ∠(g − p̂_F, a)
  ≤ max_cone_angle_rad (g moved onto the bound, its other coordinate kept); then p ← p +
  clip(ĝ − p, max_tip_speed_m_s·dt). A bound the target already violates (a start pose outside
  the cone) is relaxed to where the target is, so it only tightens (never a jump into the set).
- reference (what force_position_controller follows; trajectory.fulcrum_tip_pose): shaft u =
  (p − p̂_F)/δ, R_ref = (minimal rotation z_prev → u)·R_prev (roll kept; geometry.aim_z_at), then
  with follow_roll Rot(u, ψ) by the stylus roll about its axis (rate-limited); pose (R_ref, δ·u).
  The shaft passes through p̂_F by construction (eqs. (2)-(4): the pivot is the fulcrum).
Feedback: target = force_scale·R_WDᵀ·F_tip while clutched with a valid estimate, else 0;
first-order low-pass (cutoff_hz), |·| ≤ max_force_n (direction kept), rate limit max_rate_n_s.
Unclutched, the output ramps to exactly 0 at the rate limit (no kick, no sudden release).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from spas_control.geometry import aim_z_at, is_proper_rotation, rotation_about_axis, transform
from spas_control.trajectory import fulcrum_tip_pose

REJECT_CAUSES = ("invalid", "stale", "jump")
LIMITS = ("depth", "cone", "speed", "roll_speed")


def _positive(name: str, value) -> float:
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return x


def _unit(name: str, value) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise ValueError(f"{name}: expected a non-zero finite 3-vector, got {value!r}")
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class MappingParams:
    """The mapping's parameters (module docstring): scale (tip m per stylus m), R_world_device
    (3x3), port axis (world, into the body), depth range (m), cone half-angle (rad), tip speed
    (m/s), master step limits (m, rad per cycle), roll following and its speed (rad/s)."""

    motion_scale: float = 0.3
    R_world_device: np.ndarray = field(default_factory=lambda: np.eye(3))
    port_axis_world: tuple = (0.0, 0.0, -1.0)
    insertion_min_m: float = 0.03
    insertion_max_m: float = 0.25
    max_cone_angle_rad: float = math.pi / 4
    max_tip_speed_m_s: float = 0.05
    max_master_step_m: float = 0.01
    follow_roll: bool = False
    stylus_roll_axis: tuple = (0.0, 0.0, 1.0)
    max_roll_speed_rad_s: float = 1.0
    max_master_step_rad: float = 0.3

    def __post_init__(self):
        for name in ("motion_scale", "insertion_max_m", "max_cone_angle_rad",
                     "max_tip_speed_m_s", "max_master_step_m", "max_roll_speed_rad_s",
                     "max_master_step_rad"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if not 0.0 < float(self.insertion_min_m) < self.insertion_max_m:
            raise ValueError(f"insertion_min_m: must be in (0, insertion_max_m = "
                             f"{self.insertion_max_m}), got {self.insertion_min_m}")
        if self.max_cone_angle_rad >= math.pi:
            raise ValueError(f"max_cone_angle_rad: must be < pi, got {self.max_cone_angle_rad}")
        R = np.asarray(self.R_world_device, dtype=float)
        if R.shape != (3, 3) or not np.isfinite(R).all() or not is_proper_rotation(R):
            raise ValueError("R_world_device: expected a 3x3 proper rotation")
        object.__setattr__(self, "R_world_device", R)
        object.__setattr__(self, "port_axis_world", _unit("port_axis_world",
                                                          self.port_axis_world))
        object.__setattr__(self, "stylus_roll_axis", _unit("stylus_roll_axis",
                                                           self.stylus_roll_axis))


class MasterSample(NamedTuple):
    """One master sample: stylus position (m) and rotation (3x3) in the device's base frame,
    the clutch, and `problem` (non-empty: the caller rejects it, e.g. "stale: ...")."""

    position_m: object
    rotation: object
    clutched: bool
    problem: str = ""


@dataclass(frozen=True)
class MappingOutput:
    """One cycle: `reference` (4x4, `fulcrum` frame), the tip target (m, world), its insertion
    (m) and cone angle (rad), whether the tip follows the master (`following`), the reject
    cause ("" when none: one of REJECT_CAUSES) with its reason, and the limits that acted."""

    reference: np.ndarray
    tip_target_world_m: np.ndarray
    insertion_m: float
    cone_rad: float
    following: bool
    rejected: str
    reason: str
    limited: tuple


def _turn_z_to(R_prev, u) -> np.ndarray:
    """R_prev turned by the minimal rotation that takes its z axis to the unit vector u (roll
    kept). A turn of less than 1e-12 rad is done here: geometry.aim_z_at reads a cross product
    that small as antiparallel and turns the shaft half round (seen when the cone limit held
    the direction to 1e-16 while the depth changed: the reference flipped through the
    fulcrum for one cycle and the arm jerked at 2 rad/s)."""
    z_prev = R_prev[:, 2]
    cross = np.cross(z_prev, u)
    sin, cos = float(np.linalg.norm(cross)), float(z_prev @ u)
    if cos > 0.0 and sin < 1e-12:
        if sin == 0.0:
            return R_prev.copy()
        return rotation_about_axis(cross / sin, math.atan2(sin, cos)) @ R_prev
    return aim_z_at(transform(R_prev, np.zeros(3)), u)[:3, :3]


def twist_angle(R_rel, axis) -> float:
    """The rotation angle (rad) of R_rel about `axis` (its twist in a swing-twist split):
    2·atan2(vee(R − Rᵀ)·axis, 1 + tr R)."""
    v = np.array([R_rel[2, 1] - R_rel[1, 2], R_rel[0, 2] - R_rel[2, 0],
                  R_rel[1, 0] - R_rel[0, 1]])
    return 2.0 * math.atan2(float(v @ axis), 1.0 + float(np.trace(R_rel)))


def clip_norm(v, limit: float) -> tuple[np.ndarray, bool]:
    """v scaled to |v| ≤ limit (direction kept), and whether it was scaled."""
    n = float(np.linalg.norm(v))
    return (v * (limit / n), True) if n > limit else (v, False)


class TeleopMapping:
    """Master → tip target → reference, one arm (module docstring). Built from the arm's
    pose when teleoperation starts: the sensor orientation (roll), the tip point (m, world)."""

    def __init__(self, params: MappingParams, R_sensor, p_tip_world_m):
        self.p = params
        R = np.asarray(R_sensor, dtype=float)
        tip = np.asarray(p_tip_world_m, dtype=float)
        if R.shape != (3, 3) or not np.isfinite(R).all() or not is_proper_rotation(R):
            raise ValueError("R_sensor: expected a 3x3 proper rotation")
        if tip.shape != (3,) or not np.isfinite(tip).all():
            raise ValueError(f"p_tip_world_m: expected 3 finite numbers, got {p_tip_world_m!r}")
        self.R_prev = R.copy()  # the last reference's rotation
        self.target = tip.copy()  # p: the tip target, m, world
        self.goal = tip.copy()  # g
        self.roll_goal = 0.0  # rad still to turn about the shaft
        self.prev_s: np.ndarray | None = None  # last stylus sample (None: re-anchor)
        self.prev_R: np.ndarray | None = None
        self.rejects = dict.fromkeys(REJECT_CAUSES, 0)
        self.limits = dict.fromkeys(LIMITS, 0)

    # -- geometry -------------------------------------------------------------------------
    def _spherical(self, point, p_F):
        """(depth m, unit direction, cone angle rad) of `point` about p̂_F; the direction of
        the current target when `point` is at p̂_F."""
        v = point - p_F
        depth = float(np.linalg.norm(v))
        u = v / depth if depth > 1e-9 else self.R_prev[:, 2]
        cone = math.acos(min(1.0, max(-1.0, float(u @ self.p.port_axis_world))))
        return depth, u, cone

    def _clamp(self, point, p_F, lo, hi, alpha, limited: set):
        depth, u, cone = self._spherical(point, p_F)
        a = self.p.port_axis_world
        u_now = self._spherical(self.target, p_F)[1]
        if float(u @ u_now) <= 0.0:  # pulled back through the fulcrum: out of the port
            depth, u = 0.0, u_now
            cone = math.acos(min(1.0, max(-1.0, float(u @ a))))
        if cone > alpha:
            w = u - float(u @ a) * a  # towards u, perpendicular to the axis
            if float(np.linalg.norm(w)) < 1e-12:  # u opposite to the axis: any side will do
                w = np.cross(a, self.R_prev[:, 0]) + np.cross(a, self.R_prev[:, 1])
            u = math.cos(alpha) * a + math.sin(alpha) * w / float(np.linalg.norm(w))
            limited.add("cone")
        if not lo <= depth <= hi:
            depth = min(hi, max(lo, depth))
            limited.add("depth")
        return p_F + depth * u

    # -- one cycle ------------------------------------------------------------------------
    def step(self, sample: MasterSample, p_F_hat_m, dt_s: float) -> MappingOutput:
        """One control cycle: the master sample of the cycle, the fulcrum estimate p̂_F (m,
        world), dt (s). Returns the reference and what happened (MappingOutput)."""
        p_F = np.asarray(p_F_hat_m, dtype=float)
        if p_F.shape != (3,) or not np.isfinite(p_F).all():
            raise ValueError(f"p_F_hat_m: expected 3 finite numbers, got {p_F_hat_m!r}")
        dt = max(0.0, float(dt_s))
        rejected, reason, following = "", "", False
        problem = sample.problem or self._invalid(sample)
        if problem:
            rejected = "stale" if problem.startswith("stale") else "invalid"
            reason = problem.removeprefix(f"{rejected}: ")
            self.prev_s = self.prev_R = None  # re-anchor on the next good sample
        elif not sample.clutched:
            self.prev_s = self.prev_R = None
        else:
            s = np.asarray(sample.position_m, dtype=float)
            R_s = None if sample.rotation is None else np.asarray(sample.rotation, dtype=float)
            if self.prev_s is None:  # clutch closed (or recovery): anchor here, no motion
                following = True
            else:
                ds = s - self.prev_s
                dpsi = 0.0
                if self.p.follow_roll and R_s is not None and self.prev_R is not None:
                    dpsi = twist_angle(self.prev_R.T @ R_s, self.p.stylus_roll_axis)
                step_m = float(np.linalg.norm(ds))
                if step_m > self.p.max_master_step_m or abs(dpsi) > self.p.max_master_step_rad:
                    rejected = "jump"
                    reason = (f"master step {step_m * 1e3:.1f} mm / {math.degrees(dpsi):.1f} "
                              f"deg in one cycle (limits {self.p.max_master_step_m * 1e3:g} mm, "
                              f"{math.degrees(self.p.max_master_step_rad):g} deg)")
                else:
                    following = True
                    self.goal = self.goal + self.p.motion_scale * (self.p.R_world_device @ ds)
                    self.roll_goal += dpsi
            self.prev_s, self.prev_R = s, R_s
        if rejected:
            self.rejects[rejected] += 1
        if not following:  # hold: stop where the target is (no catching up after a reject)
            self.goal = self.target.copy()
            self.roll_goal = 0.0

        # limits: bounds relaxed to where the target is, so they never pull it (module doc)
        limited: set = set()
        depth, _, cone = self._spherical(self.target, p_F)
        lo = min(self.p.insertion_min_m, depth)
        hi = max(self.p.insertion_max_m, depth)
        alpha = max(self.p.max_cone_angle_rad, cone)
        goal = self._clamp(self.goal, p_F, lo, hi, alpha, limited)
        move, fast = clip_norm(goal - self.target, self.p.max_tip_speed_m_s * dt)
        if fast:
            limited.add("speed")
        self.target = self._clamp(self.target + move, p_F, lo, hi, alpha, set())
        roll = self.roll_goal
        if abs(roll) > self.p.max_roll_speed_rad_s * dt:
            roll = math.copysign(self.p.max_roll_speed_rad_s * dt, roll)
            limited.add("roll_speed")
        self.roll_goal -= roll
        for name in limited:
            self.limits[name] += 1

        depth, u, cone = self._spherical(self.target, p_F)
        R = _turn_z_to(self.R_prev, u)
        if roll:
            R = rotation_about_axis(u, roll) @ R
        self.R_prev = R
        return MappingOutput(fulcrum_tip_pose(R, depth), self.target.copy(), depth, cone,
                             following, rejected, reason, tuple(sorted(limited)))

    def _invalid(self, sample: MasterSample) -> str:
        s = sample.position_m
        if s is None or np.asarray(s).shape != (3,) or not np.isfinite(s).all():
            return f"invalid: stylus position {s!r} is not 3 finite numbers"
        R = sample.rotation
        if R is not None:
            R = np.asarray(R, dtype=float)
            if R.shape != (3, 3) or not np.isfinite(R).all() or not is_proper_rotation(R):
                return "invalid: stylus orientation is not a finite proper rotation"
        return ""


@dataclass(frozen=True)
class FeedbackParams:
    """Force feedback (module docstring): scale (device N per tip N), low-pass cutoff (Hz),
    saturation (N), rate limit (N/s)."""

    force_scale: float = 1.0
    cutoff_hz: float = 5.0
    max_force_n: float = 3.0
    max_rate_n_s: float = 30.0

    def __post_init__(self):
        for name in ("cutoff_hz", "max_force_n", "max_rate_n_s"):
            _positive(name, getattr(self, name))
        scale = float(self.force_scale)
        if not (math.isfinite(scale) and scale >= 0.0):
            raise ValueError(f"force_scale: must be a finite number >= 0, got {scale}")


class ForceFeedback:
    """The force command of the stylus, device frame, N (module docstring)."""

    def __init__(self, params: FeedbackParams, R_world_device):
        self.p = params
        self.R_world_device = np.asarray(R_world_device, dtype=float)
        self.filtered = np.zeros(3)  # low-pass state, device frame, N
        self.out = np.zeros(3)  # the last command, N

    def step(self, tip_force_world_n, clutched: bool, dt_s: float) -> np.ndarray:
        """The command of one cycle from the tip force (3, N, world; None: no valid estimate)."""
        dt = max(0.0, float(dt_s))
        F = None if tip_force_world_n is None else np.asarray(tip_force_world_n, dtype=float)
        if clutched and F is not None and np.isfinite(F).all():
            target = self.p.force_scale * (self.R_world_device.T @ F)
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.p.cutoff_hz * dt)
            self.filtered = self.filtered + alpha * (target - self.filtered)
            goal, _ = clip_norm(self.filtered, self.p.max_force_n)
        else:  # released, or no estimate: ramp to exactly zero
            self.filtered = np.zeros(3)
            goal = np.zeros(3)
        change, _ = clip_norm(goal - self.out, self.p.max_rate_n_s * dt)
        self.out = self.out + change
        return self.out.copy()


__all__ = ["MappingParams", "MasterSample", "MappingOutput", "TeleopMapping", "FeedbackParams",
           "ForceFeedback", "twist_angle", "clip_norm", "REJECT_CAUSES", "LIMITS"]
