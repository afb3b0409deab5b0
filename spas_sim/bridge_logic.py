"""What the sim_bridge decides each cycle, without ROS (docs/ARCHITECTURE.md, "Time").

`CommandGate` holds, per arm, the joint velocity command that the next physics cycle applies:

- lockstep: a cycle may run only when every arm has answered the current sample (a command whose
  stamp is the sample's stamp). A command that fails validation still answers the sample, with
  zero velocity: a controller that sends NaN must not stall the simulation, and a bad command
  never reaches the physics.
- realtime: the latest valid command is applied while it is fresh; a command whose sample stamp is
  older than the watchdog period (or no command at all) means zero joint velocity.

Rejections are counted per arm (a `spas_control.streams.BurstCounter`, with the last reason);
`reject` tells the node to log once per burst of consecutive rejections (the burst ends at the
next valid command).
"""

from __future__ import annotations

import numpy as np

from spas_control.streams import BurstCounter


class ArmCommandState:
    """Command bookkeeping of one arm."""

    def __init__(self, n_joints: int):
        self.qdot = np.zeros(n_joints)
        self.stamp_ns = -1  # sample stamp the command answered; -1: none yet
        self.rejects = BurstCounter()  # rejected commands: total, last reason, the burst
        self.accepted = 0
        self.watchdog_trips = 0
        self._stale = True


class CommandGate:
    """Per-arm command state of the bridge (module docstring)."""

    def __init__(self, n_arms: int, n_joints: int, watchdog_ns: int):
        if n_arms < 1 or n_joints < 1 or watchdog_ns <= 0:
            raise ValueError("CommandGate: n_arms, n_joints and watchdog_ns must be positive")
        self.arms = [ArmCommandState(n_joints) for _ in range(n_arms)]
        self.watchdog_ns = int(watchdog_ns)
        self._zero = np.zeros(n_joints)

    def accept(self, arm_index: int, qdot: np.ndarray, stamp_ns: int) -> None:
        """A valid command (`arm_index` 0-based) answering the sample stamped `stamp_ns`."""
        a = self.arms[arm_index]
        a.qdot[:] = qdot
        a.stamp_ns = int(stamp_ns)
        a.accepted += 1
        a.rejects.accept()

    def reject(self, arm_index: int, reason: str, stamp_ns: int | None) -> bool:
        """An invalid command: counted, zero velocity from now on. Returns True when this
        rejection starts a burst (log it), False inside a burst. With a readable stamp the
        rejection answers that sample (lockstep keeps running, at zero velocity)."""
        a = self.arms[arm_index]
        a.qdot[:] = 0.0
        if stamp_ns is not None:
            a.stamp_ns = int(stamp_ns)
        return a.rejects.reject(reason)

    def answered(self, sample_ns: int) -> bool:
        """Lockstep: has every arm answered the sample stamped `sample_ns`?"""
        return all(a.stamp_ns == sample_ns for a in self.arms)

    def lockstep_command(self, arm_index: int, sample_ns: int) -> np.ndarray:
        """The command applied during the cycle after sample `sample_ns` (lockstep)."""
        a = self.arms[arm_index]
        return a.qdot if a.stamp_ns == sample_ns else self._zero

    def realtime_command(self, arm_index: int, now_ns: int) -> np.ndarray:
        """The command applied now (realtime): the latest, or zero when older than the
        watchdog period. A fresh-to-stale transition counts one watchdog trip."""
        a = self.arms[arm_index]
        stale = a.stamp_ns < 0 or now_ns - a.stamp_ns > self.watchdog_ns
        if stale and not a._stale and a.stamp_ns >= 0:
            a.watchdog_trips += 1
        a._stale = stale
        return self._zero if stale else a.qdot


__all__ = ["CommandGate", "ArmCommandState"]
