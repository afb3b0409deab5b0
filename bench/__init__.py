"""spas benchmarks: how fast the stack runs and how its cost grows. Not tests: they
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
    """Which targets the group's figures serve."""
    waits_for: str = ""


GROUPS = (
    Group("components", "bench.components",
          "µs per call of each per-cycle algorithm (no ROS), the windowed Viterbi against the "
          "window n, and every contract message conversion both ways",
          "per-component cost, HMM window"),
    Group("physics", "bench.physics",
          "the physics ceiling: simulated seconds per wall second of the scene alone (two arms, "
          "1 kHz, port and tissue, 15 steps per cycle, no ROS), the engine alone, with a "
          "profile", "the ceilings"),
    Group("growth", "bench.growth",
          "scene step cost with 1, 2 and 4 arms (one process per arm count)", "arms"),
    Group("lockstep", "bench.lockstep",
          "real-time factor and CPU of exp4 in lockstep, recording, in the three layouts "
          "(stack, isolated, composed) against the scene and engine-only ceilings; CPU per "
          "process; peak RSS against the budgets; the bags compared to the end; 1, 2, 4 "
          "arms; a cProfile of the composed run", "lockstep, CPU, RSS, determinism"),
    Group("realtime", "bench.realtime",
          "realtime mode, default layout recording, at 15 ms (three runs), 5 ms and 2 ms: "
          "deadline misses, jitter, sample -> command latency p50/p99/max (a probe and the "
          "launcher's own loop report)", "realtime"),
    Group("recording", "bench.recording",
          "per-cycle cost against the number of recorded topics (exp4 lockstep composed with "
          "a recorder of 0, 1, 8 and all topics)", "topics"),
    Group("wakeups", "bench.wakeups",
          "where a graph of several processes spends its time: CPU per thread wake-up on this "
          "machine, per cross-process message, and per process of exp4 lockstep recording in "
          "the stack and isolated layouts (CPU and wake-ups per cycle)", "wake-ups"),
    Group("visualizer", "bench.visualizer",
          "the visualizer's CPU per /spas/markers publication and per 15 ms cycle (no ROS, "
          "beside rclpy message classes and the harness baselines), and the realtime 15 ms "
          "exp4 loop with it on against off", "visualizer: not slowing the control path"),
    Group("levers", "bench.levers",
          "what each speed lever bought: exp4 lockstep recording on clean snapshots of the "
          "commits where the levers landed, CPU per cycle, real-time factor, deliveries and "
          "wake-ups per cycle against the baseline commit", "levers, deliveries"),
)


def group(name: str) -> Group:
    for g in GROUPS:
        if g.name == name:
            return g
    raise ValueError(f"benchmark group: unknown {name!r} (known: {[g.name for g in GROUPS]})")
