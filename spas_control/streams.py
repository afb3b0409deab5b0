"""Input-stream bookkeeping of the cycle protocol, pure of rclpy: stamp matching (`StampSync`)
and counting of rejected input in bursts (`BurstCounter`). Every node that matches stamps or
rejects input uses them (the control nodes, the safety logic, the simulator's bridge); the
protocol they implement is docs/ARCHITECTURE.md "Stamp matching and bursts".

`StampSync(channels)`: values keyed by stamp (int ns) per channel. In: `add(channel, stamp_ns,
value)`. Out: the `Match`es that became ready, oldest first — a stamp newer than the last
matched one once every required channel has it (older incomplete stamps are then dropped); the
last matched stamp again, flagged `repeat` (a re-sent sample); in realtime (`stale_ns`) an
incomplete stamp once a stamp `stale_ns` newer has arrived. Older input is ignored; stamps more
than `keep_ns` behind the newest, or beyond `keep` stamps, are dropped; `dropped` counts them.
`latest(channel, at_ns)` looks a value up (the newest at or before a stamp).

`BurstCounter(length)`: a burst is the run of rejects since the last accepted input. In:
`reject(reason, cause)`, `accept()`. Out: `reject` is True once per burst, when the run
reaches `length` (log it, or trip a stop); `total`, `by_cause`, `run` for /diagnostics.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Any, NamedTuple


class Match(NamedTuple):
    """A stamp ready to process: {channel: value} of the required channels that arrived (all
    of them unless released stale; a repeat carries none), those that did not, and whether it
    repeats the last matched stamp (answer again with the same outputs)."""

    stamp_ns: int
    values: dict
    repeat: bool = False
    missing: tuple = ()


class StampSync:
    """Stamp matching of the cycle protocol (module docstring).

    channels: every channel `add` accepts. required: those a stamp needs to be complete
    (default: all; none: a look-up buffer that never matches). keep_ns: drop stamps older than
    the newest by more than this (None: no limit); keep: at most this many stamps (the oldest
    go first; None: no limit). stale_ns: realtime only, release an incomplete stamp once one
    this much newer has arrived (None: never). repeat_on: the channel whose arrival for the
    last matched stamp answers it again (None: once every required channel came again).
    """

    def __init__(self, channels: Sequence[Hashable], required: Sequence[Hashable] | None = None,
                 *, keep_ns: int | None = None, keep: int | None = None,
                 stale_ns: int | None = None, repeat_on: Hashable | None = None):
        self.channels = tuple(channels)
        self.required = self.channels if required is None else tuple(required)
        known = set(self.channels)
        if not self.channels or len(known) != len(self.channels):
            raise ValueError(f"channels: expected distinct channels, got {self.channels}")
        unknown = [c for c in (*self.required, repeat_on) if c is not None and c not in known]
        if unknown:
            raise ValueError(f"required/repeat_on: {unknown} not among channels {self.channels}")
        for name, v in (("keep_ns", keep_ns), ("keep", keep), ("stale_ns", stale_ns)):
            if v is not None and v < 1:
                raise ValueError(f"{name}: expected None or >= 1, got {v}")
        self._known = known
        self._n_required = len(self.required)
        self.keep_ns, self.keep, self.stale_ns = keep_ns, keep, stale_ns
        self.repeat_on = repeat_on
        self.pending: dict[int, dict] = {}  # stamp ns -> {channel: value}
        self.last_ns: int | None = None  # the last matched stamp
        self.newest_ns: int | None = None  # the newest stamp seen on any channel
        self.dropped = 0  # stamps dropped without a match
        self.dropped_missing: dict = {}  # required channel -> dropped stamps that lacked it
        self.last_dropped_ns: int | None = None

    def add(self, channel: Hashable, stamp_ns: int, value: Any) -> list[Match]:
        """Store one input; the matches it makes ready, oldest first (class docstring)."""
        if channel not in self._known:
            raise ValueError(f"channel: expected one of {self.channels}, got {channel!r}")
        stamp_ns = int(stamp_ns)
        last = self.last_ns
        if last is not None and stamp_ns <= last:
            if stamp_ns < last:
                return []  # older than the last match: nothing asks for it any more
            if self.repeat_on is not None:
                return [Match(stamp_ns, {}, True)] if channel == self.repeat_on else []
        if self.newest_ns is None or stamp_ns > self.newest_ns:
            self.newest_ns = stamp_ns
        entry = self.pending.get(stamp_ns)
        if entry is None:
            entry = self.pending[stamp_ns] = {}
        entry[channel] = value
        out: list[Match] = []
        if self.stale_ns is not None:
            for s in sorted(self.pending):
                if s < stamp_ns and self.newest_ns - s >= self.stale_ns:
                    out.extend(self._release(s))
        if self._n_required and stamp_ns in self.pending and self._complete(entry):
            out.extend(self._release(stamp_ns))
        self._prune()
        return out

    def latest(self, channel: Hashable, at_ns: int, before: bool = False):
        """(stamp, value) of the newest `channel` value stamped at or before `at_ns` (strictly
        before with `before`) still kept, or None."""
        best = None
        for s, entry in self.pending.items():
            if (s < at_ns if before else s <= at_ns) and channel in entry and (
                    best is None or s > best):
                best = s
        return None if best is None else (best, self.pending[best][channel])

    def _complete(self, entry: dict) -> bool:
        if len(entry) < self._n_required:
            return False
        return all(c in entry for c in self.required)

    def _release(self, stamp_ns: int) -> list[Match]:
        entry = self.pending.pop(stamp_ns)
        values = {c: entry[c] for c in self.required if c in entry}
        if stamp_ns == self.last_ns:  # the re-sent sample: once it is complete again
            return [Match(stamp_ns, values, True)] if len(values) == self._n_required else []
        for s in [s for s in self.pending if s < stamp_ns]:
            self._drop(s)
        self.last_ns = stamp_ns
        missing = tuple(c for c in self.required if c not in entry)
        return [Match(stamp_ns, values, False, missing)]

    def _prune(self) -> None:
        if self.keep_ns is not None:
            for s in [s for s in self.pending if self.newest_ns - s > self.keep_ns]:
                self._drop(s)
        if self.keep is not None and len(self.pending) > self.keep:
            for s in sorted(self.pending)[:len(self.pending) - self.keep]:
                self._drop(s)

    def _drop(self, stamp_ns: int) -> None:
        entry = self.pending.pop(stamp_ns)
        self.dropped += 1
        self.last_dropped_ns = stamp_ns
        for c in self.required:
            if c not in entry:
                self.dropped_missing[c] = self.dropped_missing.get(c, 0) + 1


class BurstCounter:
    """Rejected inputs, counted in total and per cause, in bursts (module docstring).

    length: the rejects in a row at which `reject` says so (1: at the first of a burst, when
    it is logged; the safety monitor's `burst_samples`: when it trips the stop).
    """

    def __init__(self, length: int = 1):
        if length < 1:
            raise ValueError(f"burst length: expected >= 1, got {length}")
        self.length = int(length)
        self.total = 0
        self.by_cause: dict[str, int] = {}
        self.run = 0  # rejects since the last accepted input (the current burst)
        self.first_reason = ""  # of the current (or last) burst
        self.last_reason = ""

    def reject(self, reason: str = "", cause: str | None = None) -> bool:
        """Count one rejected input; True when this reject makes the run reach `length`
        (once per burst)."""
        self.total += 1
        if cause is not None:
            self.by_cause[cause] = self.by_cause.get(cause, 0) + 1
        self.run += 1
        if self.run == 1:
            self.first_reason = reason
        self.last_reason = reason
        return self.run == self.length

    def accept(self) -> int:
        """An input was accepted: the burst (if any) is over; returns its length (0: none)."""
        run, self.run = self.run, 0
        return run

    @property
    def ongoing(self) -> bool:
        """The run has reached `length` and no input was accepted since."""
        return self.run >= self.length


__all__ = ["BurstCounter", "Match", "StampSync"]
