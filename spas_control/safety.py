"""Protective stop logic, pure of rclpy: input validity, bursts, stream liveness and the
latched stop with its reset rule. The safety_monitor node (spas_control/nodes/safety_monitor.py)
feeds it messages and publishes what it decides on `/estop` and `/diagnostics`.

Why one owner: `/estop` is latched (transient local, depth 1), so exactly one node publishes it
and one place decides when it may be cleared. The other nodes react to it (controllers command
zero, trajectory generators abort and hold, the bridge applies zero) and keep their own input
validation (they reject and count); this module decides when rejections become a stop.

Causes of a protective stop (`Cause.kind`):
- `force_limit`: |F| of a compensated wrench above `force_limit_n` (default 10 N): the force the
  instrument exerts on the abdomen and tissue, as the sensor sees it (the paper's |F_H|).
- `joint_limit`: a joint position outside [lower + margin, upper − margin] (URDF limits).
- `burst`: `burst_samples` consecutive invalid samples of one input (a `streams.BurstCounter`
  per input) — non-finite values, a wrench beyond the sensor's rated range (the paper's ATI
  Gamma SI-65-5: 65 N, 5 N·m), a malformed or non-finite command. Fewer are counted only.
- `silent`: realtime only — a stream the control depends on (joint states, wrenches, commands,
  the estimate, tissue states) more than `timeout_cycles` cycles behind the newest sample, or
  `/clock` not advancing for `clock_timeout_s` of wall time while the run is going (killed node,
  dropped topic, frozen clock). In lockstep the bridge only steps once every command is in, so a
  silent node stops the simulation itself and no stream can be stale while an arm moves.

Reset (`ProtectiveStop.reset`): refused while any cause is still present (force still over the
limit, a joint still outside, a burst still going, a stream still silent), granted otherwise; the
stop then clears and motion resumes from the held references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The paper's sensor, ATI Gamma SI-65-5: rated range per axis.
RATED_FORCE_N = 65.0
RATED_TORQUE_NM = 5.0


@dataclass(frozen=True)
class Cause:
    """Why the stop latched: kind (module docstring), where (input or stream), and a sentence."""

    kind: str
    where: str
    detail: str

    def __str__(self) -> str:
        return f"{self.kind} ({self.where}): {self.detail}"


def wrench_fault(wrench, rated_force_n: float = RATED_FORCE_N,
                 rated_torque_nm: float = RATED_TORQUE_NM) -> str | None:
    """Why a wrench [Fx, Fy, Fz, Mx, My, Mz] (N, N·m) cannot be used, or None: non-finite, or a
    component beyond the sensor's rated range (a saturated or broken reading)."""
    w = np.asarray(wrench, dtype=float)
    if w.shape != (6,):
        return f"expected 6 values, got shape {w.shape}"
    if not np.all(np.isfinite(w)):
        names = ("force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z")
        bad = [n for n, v in zip(names, w) if not math.isfinite(v)]
        return f"non-finite {', '.join(bad)}"
    f, m = np.abs(w[:3]).max(), np.abs(w[3:]).max()
    if f > rated_force_n:
        return f"force component {f:.1f} N beyond the rated {rated_force_n:g} N"
    if m > rated_torque_nm:
        return f"torque component {m:.2f} N*m beyond the rated {rated_torque_nm:g} N*m"
    return None


def joint_fault(q_rad, lower_rad, upper_rad, margin_rad: float = 0.0) -> str | None:
    """Why joint positions q (rad) are unsafe, or None: non-finite, or outside
    [lower + margin, upper − margin]."""
    q = np.asarray(q_rad, dtype=float)
    if not np.all(np.isfinite(q)):
        return f"non-finite joint position(s) {np.flatnonzero(~np.isfinite(q)).tolist()}"
    lo = np.asarray(lower_rad, dtype=float) + margin_rad
    hi = np.asarray(upper_rad, dtype=float) - margin_rad
    out = np.flatnonzero((q < lo) | (q > hi))
    if out.size:
        j = int(out[0])
        return (f"joint {j + 1} at {q[j]:.4f} rad outside [{lo[j]:.4f}, {hi[j]:.4f}] rad"
                + (f" (+{len(out) - 1} more)" if len(out) > 1 else ""))
    return None


class StreamWatch:
    """Realtime liveness of named streams, by sample stamps (ns) against the newest sample, and
    of the clock by wall time (s, monotonic). A stream is watched from its first message."""

    def __init__(self, timeout_ns: int, clock_timeout_s: float):
        if timeout_ns <= 0 or clock_timeout_s <= 0:
            raise ValueError("StreamWatch: timeouts must be positive")
        self.timeout_ns = int(timeout_ns)
        self.clock_timeout_s = float(clock_timeout_s)
        self.last_ns: dict[str, int] = {}
        self.newest_ns = -1
        self.clock_ns = -1
        self.clock_wall_s: float | None = None

    def saw(self, stream: str, stamp_ns: int) -> None:
        if stamp_ns > self.last_ns.get(stream, -1):
            self.last_ns[stream] = int(stamp_ns)
        self.newest_ns = max(self.newest_ns, int(stamp_ns))

    def clock(self, stamp_ns: int, wall_s: float) -> None:
        """A /clock message; the wall time of the last time it ADVANCED is what counts."""
        if stamp_ns > self.clock_ns:
            self.clock_ns = int(stamp_ns)
            self.clock_wall_s = float(wall_s)
        self.newest_ns = max(self.newest_ns, int(stamp_ns))

    def sim_time_at(self, wall_s: float, period_ns: int) -> int:
        """The simulated time of a decision taken at `wall_s` (monotonic s) between samples:
        the newest /clock plus the wall time since it advanced, at most one cycle (`period_ns`;
        without a newer /clock nothing says simulated time went further), ns. A decision on a
        wall-clock timer comes after the newest sample this process has, and the bridge may
        already have published the next one: stamped with the newest sample itself it read a
        cycle early (a fault-matrix row judged 'applies zero 30 ms after its detection')."""
        if self.clock_wall_s is None or self.clock_ns < 0:
            return max(self.newest_ns, 0)
        ahead = round(max(0.0, wall_s - self.clock_wall_s) * 1e9)
        return max(self.newest_ns, self.clock_ns + min(ahead, int(period_ns)))

    def silent(self, wall_s: float) -> list[tuple[str, str]]:
        """[(stream, why)] of the streams that are silent now."""
        out = []
        if self.clock_wall_s is not None and wall_s - self.clock_wall_s > self.clock_timeout_s:
            out.append(("/clock", f"not advanced for {1e3 * (wall_s - self.clock_wall_s):.0f} ms "
                                  f"wall (stuck at {self.clock_ns / 1e9:.3f} s)"))
        for stream, last in sorted(self.last_ns.items()):
            lag = self.newest_ns - last
            if lag > self.timeout_ns:
                out.append((stream, f"{lag / 1e6:.0f} ms behind the newest sample "
                                    f"({self.newest_ns / 1e9:.3f} s)"))
        return out


class ProtectiveStop:
    """The latched stop: `trip(cause, stamp_ns)` latches (the first cause is kept, later ones are
    counted); `reset(present)` clears it only when `present` (the causes still present now) is
    empty. Starts clear."""

    def __init__(self):
        self.active = False
        self.cause: Cause | None = None
        self.since_ns: int | None = None
        self.trips = 0
        self.resets = 0

    def trip(self, cause: Cause, stamp_ns: int) -> bool:
        """Latch; True when this call latched it (it was clear)."""
        self.trips += 1
        if self.active:
            return False
        self.active, self.cause, self.since_ns = True, cause, int(stamp_ns)
        return True

    def reset(self, present: list[Cause]) -> tuple[bool, str]:
        """(granted, message) of a reset request."""
        if not self.active:
            return True, "no protective stop active"
        if present:
            return False, ("refused: cause still present: " + "; ".join(map(str, present)))
        was = self.cause
        self.active, self.cause, self.since_ns = False, None, None
        self.resets += 1
        return True, f"protective stop cleared (was {was})"


__all__ = ["Cause", "wrench_fault", "joint_fault", "StreamWatch", "ProtectiveStop",
           "RATED_FORCE_N", "RATED_TORQUE_NM"]
