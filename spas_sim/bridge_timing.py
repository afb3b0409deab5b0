"""The bridge's realtime tick timing: how late each tick ran (maximum, histogram), the stalls
(ticks over `STALL_S` late, counted for the launcher's loop report), and, behind the debug
parameter `debug_stall_forensics`, where a stall's time went.

In: each tick's lateness (wall s) and, with forensics, its phases (apply, physics, publish), the
CPU time of its thread and process, the slowest single publish and the machine's steal time
(/proc/stat). Out: `diagnostics()` fields of the `sim_bridge: loop` entry, `summary()` for the
log, and a warning per stall (with forensics: the previous tick's phases, so a clock gap can be
told apart: the bridge's own work, or waiting for a core or the hypervisor).
"""

from __future__ import annotations

import os
import time

STALL_S = 0.1
"""A realtime tick this late (wall s) is a stall."""
LATE_BINS_MS = (1, 5, 15, 30, 100)
"""Upper edges (ms) of the lateness histogram (`late_hist`: ticks <= 1, <= 5, <= 15, <= 30,
<= 100 ms and over 100 ms after their deadline)."""


class TickTiming:
    """Lateness counts of the realtime ticks; with `forensics`, each tick's phases too."""

    def __init__(self, logger, forensics: bool = False):
        self.logger = logger
        self.forensics = forensics
        self.stalls = 0
        self.max_late_s = 0.0
        self.late_hist = [0] * (len(LATE_BINS_MS) + 1)
        # forensics: (start, apply, physics, publish, end, thread CPU, process CPU, slowest
        # publish) of the last tick, and (wall, steal s) at most once a second
        self._last_tick: tuple | None = None
        self._slowest_publish = (0.0, "")
        self._steal: tuple[float, float] | None = None
        self._tick_start: tuple[float, float, float] | None = None

    def late(self, late_s: float) -> None:
        """Keep a tick's lateness in the maximum and the histogram."""
        self.max_late_s = max(self.max_late_s, late_s)
        late_ms = 1e3 * late_s
        for i, edge in enumerate(LATE_BINS_MS):
            if late_ms <= edge:
                self.late_hist[i] += 1
                return
        self.late_hist[-1] += 1

    def stall(self, late_s: float, sim_time_s: float) -> None:
        """A tick over `STALL_S` late: counted and logged (with forensics: where the previous
        tick's time went: its phases, its thread's CPU in it — a phase much longer than that CPU:
        the thread waited, preempted or blocked — and the machine's steal time since)."""
        self.stalls += 1
        where = ""
        if self.forensics:
            where = ": " + self._previous_tick()
        self.logger.warning(f"realtime tick {1e3 * late_s:.0f} ms late at t = {sim_time_s:.3f} s "
                            f"(stall {self.stalls}){where}", throttle_duration_sec=1.0)

    def _previous_tick(self) -> str:
        last = self._last_tick
        where = "no earlier tick"
        if last is not None:
            start, apply_s, step_s, publish_s, end, cpu_s, proc_s, (slow_s, slow_topic) = last
            where = (f"the previous tick took {1e3 * (end - start):.0f} ms (apply "
                     f"{1e3 * apply_s:.1f}, physics {1e3 * step_s:.1f}, publish "
                     f"{1e3 * publish_s:.1f} ms; CPU of its thread {1e3 * cpu_s:.1f} ms, of the "
                     f"whole process {1e3 * proc_s:.1f} ms; slowest single publish "
                     f"{1e3 * slow_s:.1f} ms, {slow_topic or 'none'}) and ended "
                     f"{1e3 * (time.monotonic() - end):.0f} ms ago")
        steal = machine_steal_s()
        if steal is not None and self._steal is not None:
            where += (f"; machine steal time {1e3 * (steal - self._steal[1]):.0f} ms (all CPUs) "
                      f"in the last {time.monotonic() - self._steal[0]:.2f} s")
        return where

    def tick_started(self) -> None:
        """Forensics: the tick's work starts now."""
        if self.forensics:
            self._tick_start = (time.monotonic(), time.thread_time(), time.process_time())
            self._slowest_publish = (0.0, "")

    def tick_ended(self, applied_at: float, step_s: float) -> None:
        """Forensics: the tick's work ended; `applied_at` (monotonic s) ended its apply phase,
        `step_s` its physics took."""
        if not self.forensics or self._tick_start is None:
            return
        t0, cpu0, proc0 = self._tick_start
        t2 = time.monotonic()
        self._last_tick = (t0, applied_at - t0, step_s, t2 - applied_at - step_s, t2,
                           time.thread_time() - cpu0, time.process_time() - proc0,
                           self._slowest_publish)
        if self._steal is None or t2 - self._steal[0] > 1.0:
            steal = machine_steal_s()
            self._steal = None if steal is None else (t2, steal)

    def publish(self, publisher, msg) -> None:
        """publisher.publish(msg); with forensics its wall time is kept if it is this tick's
        slowest (a stall with little thread CPU was seen inside the publishing phases)."""
        if not self.forensics:
            publisher.publish(msg)
            return
        t = time.monotonic()
        publisher.publish(msg)
        took = time.monotonic() - t
        if took > self._slowest_publish[0]:
            self._slowest_publish = (took, publisher.topic_name)

    def summary(self) -> str:
        """Stalls, maximum lateness and the histogram, one line."""
        edges = [f"<={e:g}" for e in LATE_BINS_MS] + [f">{LATE_BINS_MS[-1]:g}"]
        return (f"{self.stalls} stalls, max tick lateness {1e3 * self.max_late_s:.1f} ms; ticks "
                "late by (ms) " + ", ".join(f"{e}: {n}" for e, n in zip(edges, self.late_hist)))

    def diagnostics(self) -> dict[str, str]:
        """The `sim_bridge: loop` fields: stalls, max_late_ms, late_hist."""
        return {"stalls": str(self.stalls), "max_late_ms": f"{1e3 * self.max_late_s:.1f}",
                "late_hist": " ".join(str(n) for n in self.late_hist)}


def machine_steal_s() -> float | None:
    """Steal time of all CPUs since boot (s): the time the hypervisor gave this VM's virtual
    CPUs to other guests (/proc/stat, Linux); None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None
