"""spas benchmarks (issue 7): how fast the stack runs and how its cost grows. Not tests: they
print figures and ratios against baselines measured in the same run, and never assert timing.

`GROUPS` is the registry `bench.run` (and `make bench`) walks, in order. Each built group is a
module `bench.<name>` with `run(quick: bool) -> dict` (the group's result, see
`bench.harness.group_result`) and `main(argv)`, so `python -m bench.<name> [--quick]` runs it
alone. A planned group has `module=None` and says what it waits for; to add it, write the
module and fill in `module`. See bench/README.md for what each group measures.
"""

from __future__ import annotations

from typing import NamedTuple


class Group(NamedTuple):
    name: str
    module: str | None  # None: planned, not built yet
    measures: str
    issue_items: str
    waits_for: str = ""


GROUPS = (
    Group("components", "bench.components",
          "µs per call of each per-cycle algorithm (no ROS), the windowed Viterbi against the "
          "window n, and every contract message conversion both ways", "4, 5 (HMM window)"),
    Group("physics", "bench.physics",
          "the physics ceiling: simulated seconds per wall second of the scene alone (two arms, "
          "1 kHz, port and tissue, 15 steps per cycle, no ROS), with a profile", "2 (ceiling)"),
    Group("growth", "bench.growth",
          "scene step cost with 1, 2 and 4 arms (one process per arm count)", "5 (arms)"),
    Group("lockstep", "bench.lockstep",
          "real-time factor of exp4 in lockstep: composed on EventsExecutor, composed on "
          "SingleThreadedExecutor, one process per node; the graph's peak RSS; 1 and 2 arms; "
          "a cProfile of the composed run", "2, 5 (arms), RSS"),
    Group("realtime", "bench.realtime",
          "realtime mode at 15 ms and 2 ms cycles: deadline misses, jitter, sensor-to-command "
          "latency p50/p99/max from stamps, separate processes and composed", "3"),
    Group("recording", "bench.recording",
          "per-cycle cost against the number of recorded topics (exp4 lockstep composed with "
          "a recorder of 0, 1, 8 and all topics)", "5 (topics)"),
    Group("wakeups", "bench.wakeups",
          "where the separate-process graph's time goes: CPU per thread wake-up on this "
          "machine, per cross-process message, and per node process of exp4 lockstep (CPU and "
          "wake-ups per cycle)", "2, 6 (profile of the missed 3× target)"),
)


def group(name: str) -> Group:
    for g in GROUPS:
        if g.name == name:
            return g
    raise ValueError(f"benchmark group: unknown {name!r} (known: {[g.name for g in GROUPS]})")
