"""Realtime mode: the control experiment (exp4: the π/6 motion about the fulcrum, then the hold)
paced to the wall clock in the launcher's default layout (stack: the bridge alone, every other
node in one process), recording (the recorder on, a bag per run), at the paper's 15 ms cycle
(three runs of the window), at 5 ms (200 Hz) and at 2 ms (`sim.control_period_s`); with
`--isolated`, also one process per node at 15 ms for comparison: deadline misses, cycle jitter
and sensor-to-command latency.

Each case is one run of `spas-launch exp4 --realtime --bag <tmp>` in a fresh worker process
(bench.graph) with a probe node of this benchmark on the same graph: composed, in the
launcher's executor (`run_composed(on_start=...)`), beside the bridge; with separate
processes (stack, isolated), in the worker (its own Context and executor on a thread, the
run's ROS_DOMAIN_ID). The probe subscribes without
deserializing (raw CDR, the stamp read from the bytes, as the recorder does) to `/clock` and
every `/armN/joint_command`, and to `/diagnostics`; it keeps only the run phase (after the
launcher's "all nodes up" line). From its receipt times (time.monotonic_ns):

The rest of its protocol: bench/README.md "bench.realtime".

Run alone: `python -m bench.realtime [--quick] [--window S] [--isolated]` (default window 60 s,
the targets' window; --quick: 2 s).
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

TARGETS = {0.015: (0, 3.0), 0.005: (0, 2.0)}
"""Per cycle period: (deadline misses allowed in the window, p99 latency ms), default layout."""
CASES = (
    ("p15_stack_1", 0.015, "stack"), ("p15_stack_2", 0.015, "stack"),
    ("p15_stack_3", 0.015, "stack"),
    ("p5_stack", 0.005, "stack"), ("p2_stack", 0.002, "stack"),
)
ISOLATED_CASES = (("p15_isolated", 0.015, "isolated"),)
LAYOUTS = {"isolated": "isolated (one process per node)",
           "stack": "stack (default): bridge + every other node", "composed": "composed"}
"""Graph layouts of the cases (`spas-launch --layout`), every one recording."""
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


def _settings(quick: bool, window_s: float | None = None) -> dict:
    if quick:
        return {"window_s": window_s or 2.0,
                "lead_s": {"isolated": 12.0, "stack": 6.0, "composed": 1.0}}
    return {"window_s": window_s or 60.0,
            "lead_s": {"isolated": 15.0, "stack": 8.0, "composed": 1.0}}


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
    lead = s["lead_s"][layout]
    return {"key": key, "scenario": "exp4", "mode": "realtime", "composed": composed,
            "layout": layout, "record": True, "executor": "events", "period_s": period_s,
            "duration": lead + s["window_s"],
            "timeout_s": s["window_s"] + lead + 10.0,
            "overrides": [["sim.control_period_s", period_s],
                          ["scenario.motion", {"start": lead + 0.5}]]}


def _verdict(period: float, misses, lat: dict) -> str:
    target = TARGETS.get(period)
    if target is None:
        return "—"
    ok = misses is not None and misses <= target[0] and bool(lat) and lat["p99"] <= target[1]
    return "met" if ok else "missed"


def run(quick: bool = False, window_s: float | None = None, isolated: bool = False) -> dict:
    s = _settings(quick, window_s)
    cases = CASES + (ISOLATED_CASES if isolated else ())
    grp = GroupRun("realtime", quick, {**s, "scenario": "exp4", "recording": True,
                                       "cases": [c[0] for c in cases]})
    rows = []
    nan = float("nan")
    for key, period, layout in cases:
        rec = graph.spawn("bench.realtime", _case(key, period, layout, s),
                          timeout_s=4 * (s["window_s"] + 60.0))
        p = rec["probe"]
        misses = rec.get("bridge_deadline_misses", p.get("deadline_misses_diag"))
        lat = p.get("latency_ms", {})
        jit = p.get("jitter_ms", {})
        loop = rec.get("loop") or {}
        llat = loop.get("latency_ms") or {}
        verdict = _verdict(period, misses, lat) if layout == "stack" else "—"
        rec["verdict"] = verdict
        rec["deadline_misses"] = misses
        grp.data[key] = rec
        print(f"  realtime {key}: {p.get('samples')} samples, {misses} misses, p99 "
              f"{fmt(lat.get('p99', nan))} ms, load {rec['load_before']}",
              file=sys.stderr, flush=True)
        rows.append([f"{period * 1e3:g} ms", LAYOUTS[layout],
                     fmt(p.get("window_wall_s", 0.0)), fmt(p.get("rtf", 0.0)),
                     str(p.get("samples", 0)), "n/a" if misses is None else str(misses),
                     str(p.get("sample_gaps", "")),
                     fmt(jit.get("p99", nan)), fmt(jit.get("max", nan)),
                     fmt(lat.get("p50", nan)), fmt(lat.get("p99", nan)),
                     fmt(lat.get("max", nan)), str(p.get("unanswered", "")),
                     _n(loop.get("deadline_misses")), _n(loop.get("stalls")),
                     fmt(llat.get("p50", nan)), fmt(llat.get("p99", nan)),
                     fmt(llat.get("max", nan)),
                     fmt((rec.get("cpu_per_sim_s") or nan) * period * 1e3),
                     str(rec["load_before"]), verdict])
        target = TARGETS.get(period)
        grp.headlines.append(
            f"realtime {period * 1e3:g} ms {LAYOUTS[layout]}, recording ({key}): "
            f"{'n/a' if misses is None else misses} deadline misses in "
            f"{fmt(p.get('window_wall_s', 0.0))} s wall ({fmt(p.get('rtf', 0.0))}× real time), "
            f"jitter p99 {fmt(jit.get('p99', nan))} ms, sample -> command latency "
            f"p50/p99/max {fmt(lat.get('p50', nan))}/{fmt(lat.get('p99', nan))}/"
            f"{fmt(lat.get('max', nan))} ms (the launcher's: {_n(loop.get('deadline_misses'))} "
            f"misses over the whole run, p99 {fmt(llat.get('p99', nan))} ms)"
            + (f"; target {target[0]} misses and p99 ≤ {fmt(target[1])} ms {verdict}"
               if target and layout == "stack" else ""))
    grp.table(f"Realtime exp4 (motion + hold), recording, {fmt(s['window_s'])} s window per "
              "case",
              ["cycle", "layout", "window wall s", "real-time factor", "samples",
               "deadline misses (bridge, window)", "skipped samples", "|jitter| p99 ms",
               "|jitter| max ms", "latency p50 ms", "latency p99 ms", "latency max ms",
               "samples without command (both arms)", "launcher: deadline misses (whole run)",
               "launcher: ticks > 100 ms late", "launcher: latency p50 ms",
               "launcher: latency p99 ms", "launcher: latency max ms",
               "CPU ms per cycle (whole graph)", "load average before", "target"], rows,
              "Probe columns: a probe node on the graph, run phase only (module docstring). "
              "Deadline misses: the bridge's count over the window. Skipped samples: gaps in "
              "the sample stamps the probe saw (ticks the bridge skipped, or samples lost). "
              "Latency: first joint_command stamped t_k minus /clock t_k, at the probe, both "
              "arms. Launcher columns: RunResult.loop of the same run (its `[launch] loop:` "
              "line): the whole run, start-up included. Targets (default layout, probe "
              "figures): 15 ms 0 misses and p99 ≤ 3 ms in each run; 5 ms 0 misses and "
              "p99 ≤ 2 ms; 2 ms reported.")
    grp.notes.append(
        f"each case: scenario.duration = lead + {fmt(s['window_s'])} s, the motion at lead + "
        "0.5 s (lead " + ", ".join(f"{k} {fmt(v)} s" for k, v in s["lead_s"].items())
        + ": the realtime clock runs from the bridge's start), cut after window + lead + 10 s "
        "of wall time if it cannot keep up.")
    return grp.result()


def _n(x) -> str:
    return "n/a" if x is None else str(x)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    code = graph.worker_main(argv, _worker)
    if code is not None:
        return code
    ap = group_parser("realtime", __doc__)
    ap.add_argument("--window", type=float, default=None, metavar="S",
                    help="measured window per case, s (default 60, the targets' window; "
                    "--quick: 2)")
    ap.add_argument("--isolated", action="store_true",
                    help="also one process per node at 15 ms, for comparison")
    args = ap.parse_args(argv)
    if args.window is not None and args.window <= 0:
        ap.error("--window: a positive number of seconds")
    return finish(run(args.quick, args.window, args.isolated), args)


if __name__ == "__main__":
    raise SystemExit(main())
