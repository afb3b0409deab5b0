"""Realtime mode (issue 7 item 3): the control experiment (exp4: the π/6 motion about the fulcrum,
then the hold) paced to the wall clock at the paper's 15 ms cycle and at 2 ms
(`sim.control_period_s`), with one process per node and composed (EventsExecutor), and at
15 ms also with `--stack-composed` (the bridge in its own process, every other node in one):
deadline misses, cycle jitter and sensor-to-command latency.

Each case is one run of `spas-launch exp4 --realtime` in a fresh worker process (bench.graph)
with a probe node of this benchmark on the same graph: composed, in the launcher's executor
(`run_composed(on_start=...)`), beside the bridge; with separate processes, in the worker (its
own Context and executor on a thread, the run's ROS_DOMAIN_ID). The probe subscribes without
deserializing (raw CDR, the stamp read from the bytes, as the recorder does) to `/clock` and
every `/armN/joint_command`, and to `/diagnostics`; it keeps only the run phase (after the
launcher's "all nodes up" line). From its receipt times (time.monotonic_ns):

- cycle interval: wall time between the receipts of consecutive samples (stamps one cycle
  apart); jitter = interval − period: median, p99 and max of |jitter|, and its standard
  deviation;
- sensor-to-command latency: for each arm and sample stamp t_k, the first `joint_command`
  stamped t_k minus the receipt of `/clock` t_k (both seen by the same subscriber, so the
  figure is the loop "sample out -> command in" as the bridge sees it, within one callback's
  scheduling; the recorder's `command_latency` channel is the same measurement): p50, p99, max;
- deadline misses: the bridge's own count (`/diagnostics` "sim_bridge: loop"
  `deadline_misses`, the ticks that came a whole period late), its last value in the run phase
  minus its first (composed: read from the bridge node itself at the start and the end);
- the real-time factor over the window (simulated s / wall s): a loop that cannot keep up
  falls behind (the bridge skips the missed ticks), so its simulated time runs slow.

Timing of a case: the motion (scenario.motion.start) is moved to `lead` s after the bridge
starts (the start-up of the separate processes takes several seconds, and the realtime clock
runs from the bridge's start), and the scenario lasts lead + `window` simulated s; a case that
cannot keep up is cut at `window` + lead + 10 s of wall time (the launcher's --timeout) and its
figures are over what it ran. Targets: 15 ms with separate processes, 0 deadline misses; 2 ms
composed, p99 latency ≤ 1 ms.

Run alone: `python -m bench.realtime [--quick] [--window S]` (default window 30 s, so that
`make bench` stays within ~10 min; issue 7's figure is `--window 60`).
"""

from __future__ import annotations

import os
import struct
import sys
import threading
import time

import numpy as np

from bench import graph
from bench.harness import GroupRun, finish, fmt, group_parser

TARGET_LATENCY_P99_MS = 1.0
CASES = (
    ("p15_processes", 0.015, "processes"), ("p15_stack", 0.015, "stack"),
    ("p15_composed", 0.015, "composed"),
    ("p2_processes", 0.002, "processes"), ("p2_composed", 0.002, "composed"),
)
LAYOUTS = {"processes": "processes", "stack": "2 processes: bridge + composed stack",
           "composed": "composed (Events)"}
"""Graph layouts of the cases: one process per node; `--stack-composed` (the bridge in its own
process, every other node in one; no recorder here); every node in one process."""
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


def _settings(quick: bool, window_s: float | None = None) -> dict:
    if quick:
        return {"window_s": window_s or 2.0, "lead_processes_s": 12.0, "lead_composed_s": 1.0}
    return {"window_s": window_s or 30.0, "lead_processes_s": 15.0, "lead_composed_s": 1.0}


def _stamp(data: bytes) -> int:
    if len(data) < 12:
        return 0
    sec, nsec = (_STAMP if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


# ------------------------------------------------------------------------------ the probe


class Probe:
    """Receipt times of /clock, the joint commands and the bridge's deadline-miss count."""

    def __init__(self, arms: int):
        self.arms = arms
        self.active = False
        self.clock: dict[int, int] = {}
        self.cmd: dict[tuple[int, int], int] = {}
        self.misses: list[tuple[int, int]] = []  # (wall ns, bridge count) from /diagnostics
        self.node = None

    def make_node(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from spas_msgs_py import qos, topics

        node = Node("bench_realtime_probe", context=context)

        def sub(cls, name, cb, raw=True):
            spec = topics.find_topic(name)
            node.create_subscription(cls, name, cb, qos.profile_for(spec.role, "realtime"),
                                     raw=raw)

        sub(Clock, topics.CLOCK, self._on_clock)
        for a in range(1, self.arms + 1):
            sub(JointState, topics.joint_command(a), lambda d, a=a: self._on_cmd(a, d))
        sub(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, raw=False)
        self.node = node
        return node

    def _on_clock(self, data: bytes) -> None:
        if self.active:
            self.clock.setdefault(_stamp(data), time.monotonic_ns())

    def _on_cmd(self, arm: int, data: bytes) -> None:
        if self.active:
            self.cmd.setdefault((arm, _stamp(data)), time.monotonic_ns())

    def _on_diag(self, msg) -> None:
        if not self.active:
            return
        for st in msg.status:
            if st.name == "sim_bridge: loop":
                for kv in st.values:
                    if kv.key == "deadline_misses":
                        self.misses.append((time.monotonic_ns(), int(kv.value)))

    def figures(self, period_s: float) -> dict:
        period_ns = int(round(period_s * 1e9))
        stamps = sorted(self.clock)
        out: dict = {"samples": len(stamps)}
        if len(stamps) < 3:
            return out
        s = np.asarray(stamps, dtype=np.int64)
        w = np.asarray([self.clock[k] for k in stamps], dtype=np.int64)
        consecutive = np.diff(s) == period_ns
        interval_ms = np.diff(w)[consecutive] / 1e6
        jitter = np.abs(interval_ms - period_s * 1e3)
        out["cycle_interval_ms"] = _pct(interval_ms)
        out["jitter_ms"] = {**_pct(jitter), "std": float(np.std(interval_ms))}
        out["sample_gaps"] = int(np.count_nonzero(~consecutive))  # skipped stamps (late ticks)
        out["window_wall_s"] = float((w[-1] - w[0]) / 1e9)
        out["window_sim_s"] = float((s[-1] - s[0]) / 1e9)
        out["rtf"] = out["window_sim_s"] / out["window_wall_s"]
        lat = [(t - self.clock[k]) / 1e6 for (a, k), t in self.cmd.items() if k in self.clock]
        out["commands"] = len(lat)
        out["unanswered"] = len(stamps) * self.arms - len(lat)
        if lat:
            out["latency_ms"] = _pct(np.asarray(lat))
        if self.misses:
            out["deadline_misses_diag"] = self.misses[-1][1] - self.misses[0][1]
        return out


def _pct(x: np.ndarray) -> dict:
    p50, p99 = np.percentile(x, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(np.max(x)),
            "mean": float(np.mean(x)), "n": int(x.size)}


# ------------------------------------------------------------------------------ the worker


def _worker(case: dict) -> dict:
    import domain_coordinator

    probe = Probe(arms=2)
    bridge_misses: dict = {}
    with domain_coordinator.domain_id() as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        if case["composed"]:
            holder: dict = {}

            def on_start(nodes, executor):
                holder["bridge"] = nodes.get("sim_bridge")
                executor.add_node(probe.make_node(next(iter(nodes.values())).context))

            def on_run_start():
                bridge_misses["start"] = holder["bridge"].deadline_misses
                probe.active = True

            record = graph.run_case(case, on_start=on_start, on_run_start=on_run_start)
            bridge_misses["end"] = holder["bridge"].deadline_misses
            record["bridge_deadline_misses"] = bridge_misses["end"] - bridge_misses["start"]
        else:
            import rclpy
            from rclpy.executors import SingleThreadedExecutor

            ctx = rclpy.Context()
            rclpy.init(context=ctx, domain_id=domain)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(probe.make_node(ctx))
            stop = threading.Event()

            def spin():
                while not stop.is_set() and ctx.ok():
                    ex.spin_once(timeout_sec=0.05)

            th = threading.Thread(target=spin, daemon=True)
            th.start()
            try:
                record = graph.run_case(case, on_run_start=lambda: setattr(probe, "active",
                                                                           True))
            finally:
                probe.active = False
                stop.set()
                th.join(timeout=2.0)
                ex.shutdown(timeout_sec=1.0)
                rclpy.try_shutdown(context=ctx)
    probe.active = False
    record["probe"] = probe.figures(case["period_s"])
    return record


# ------------------------------------------------------------------------------- the group


def _case(key: str, period_s: float, layout: str, s: dict) -> dict:
    composed = layout == "composed"
    lead = s["lead_composed_s"] if composed else s["lead_processes_s"]
    return {"key": key, "scenario": "exp4", "mode": "realtime", "composed": composed,
            "stack": layout == "stack",
            "executor": "events", "period_s": period_s, "duration": lead + s["window_s"],
            "timeout_s": s["window_s"] + lead + 10.0,
            "overrides": [["sim.control_period_s", period_s],
                          ["scenario.motion", {"start": lead + 0.5}]]}


def run(quick: bool = False, window_s: float | None = None) -> dict:
    s = _settings(quick, window_s)
    grp = GroupRun("realtime", quick, {**s, "scenario": "exp4", "cases": [c[0] for c in CASES]})
    rows = []
    for key, period, layout in CASES:
        rec = graph.spawn("bench.realtime", _case(key, period, layout, s),
                          timeout_s=4 * (s["window_s"] + 60.0))
        grp.data[key] = rec
        p = rec["probe"]
        print(f"  realtime {key}: {p.get('samples')} samples, load {rec['load_before']}",
              file=sys.stderr, flush=True)
        misses = rec.get("bridge_deadline_misses", p.get("deadline_misses_diag"))
        lat = p.get("latency_ms", {})
        jit = p.get("jitter_ms", {})
        verdict = "—"
        if key == "p15_processes":
            verdict = "met" if misses == 0 else "missed"
        elif key == "p2_composed":
            verdict = ("met" if lat and lat["p99"] <= TARGET_LATENCY_P99_MS else "missed")
        rows.append([f"{period * 1e3:g} ms", LAYOUTS[layout],
                     fmt(p.get("window_wall_s", 0.0)), fmt(p.get("rtf", 0.0)),
                     str(p.get("samples", 0)), "n/a" if misses is None else str(misses),
                     str(p.get("sample_gaps", "")),
                     fmt(jit.get("p50", float("nan"))), fmt(jit.get("p99", float("nan"))),
                     fmt(jit.get("max", float("nan"))), fmt(jit.get("std", float("nan"))),
                     fmt(lat.get("p50", float("nan"))), fmt(lat.get("p99", float("nan"))),
                     fmt(lat.get("max", float("nan"))), str(p.get("unanswered", "")),
                     str(rec["load_before"]), verdict])
        target = ("0 deadline misses" if key == "p15_processes" else
                  f"p99 latency ≤ {TARGET_LATENCY_P99_MS:g} ms" if key == "p2_composed" else "")
        grp.headlines.append(
            f"realtime {period * 1e3:g} ms {LAYOUTS[layout]}: "
            f"{'n/a' if misses is None else misses} deadline misses in "
            f"{fmt(p.get('window_wall_s', 0.0))} s wall ({fmt(p.get('rtf', 0.0))}× real time), "
            f"jitter p99 {fmt(jit.get('p99', float('nan')))} ms, sample -> command latency "
            f"p50/p99/max {fmt(lat.get('p50', float('nan')))}/"
            f"{fmt(lat.get('p99', float('nan')))}/{fmt(lat.get('max', float('nan')))} ms"
            + (f"; target {target} {verdict}" if target else ""))
    grp.table(f"Realtime exp4 (motion + hold), {fmt(s['window_s'])} s window per case (item 3)",
              ["cycle", "graph", "window wall s", "real-time factor", "samples",
               "deadline misses (bridge)", "skipped samples", "|jitter| p50 ms",
               "|jitter| p99 ms", "|jitter| max ms", "interval std ms", "latency p50 ms",
               "latency p99 ms", "latency max ms", "samples without command (both arms)",
               "load average before", "target"], rows,
              "Measured by a probe node on the graph, run phase only (module docstring). "
              "Deadline misses: the bridge's count over the window. Skipped samples: gaps in "
              "the sample stamps the probe saw (ticks the bridge skipped, or samples lost). "
              "Latency: first joint_command stamped t_k minus /clock t_k, at the probe, both "
              "arms. Targets: 15 ms processes 0 misses; 2 ms composed p99 ≤ 1 ms.")
    grp.notes.append(
        f"each case: scenario.duration = lead + {fmt(s['window_s'])} s, the motion at lead + "
        f"0.5 s (lead {fmt(s['lead_processes_s'])} s for processes, "
        f"{fmt(s['lead_composed_s'])} s composed: the realtime clock runs from the bridge's "
        "start), cut after window + lead + 10 s of wall time if it cannot keep up.")
    return grp.result()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    code = graph.worker_main(argv, _worker)
    if code is not None:
        return code
    ap = group_parser("realtime", __doc__)
    ap.add_argument("--window", type=float, default=None, metavar="S",
                    help="measured window per case, s (default 30, so that `make bench` stays "
                    "within 10 min; issue 7 asks for 60; --quick: 2)")
    args = ap.parse_args(argv)
    if args.window is not None and args.window <= 0:
        ap.error("--window: a positive number of seconds")
    return finish(run(args.quick, args.window), args)


if __name__ == "__main__":
    raise SystemExit(main())
