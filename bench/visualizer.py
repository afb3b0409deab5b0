"""The visualizer's cost: CPU per publication of /spas/markers and per 15 ms control cycle, and
the realtime 15 ms loop of exp4 with the visualizer on against off.

1. In this process, no ROS graph, on exp4's start pose (both arms, a wrench and a tip force on
   each, the estimate with its covariance, the true fulcrum, the tissue): µs per call of the
   scene (`VisualScene.primitives`, FK of both arms included), of its encoding
   (`spas_msgs_py.markers.marker_array_to_cdr`, rosbags' serialiser) and of both (one
   publication), beside the same MarkerArray built from rclpy message classes and serialised
   by rclpy (what the node would cost without the CDR bytes) and the harness's baselines (an
   empty call, a numpy call on 3-vectors); all interleaved (bench.harness.time_interleaved).
   Per cycle = per publication × rate_hz × 15 ms (15 Hz: 0.225 publications per cycle).
2. `spas-launch exp4 --realtime` at 15 ms, default layout, recording, as bench.realtime's
   cases (its worker, probe and window), with `visualizer.enabled` false and true, interleaved
   round by round: deadline misses, p99 sample -> command latency, CPU ms per cycle of the
   whole graph, against the 15 ms target (0 misses, p99 ≤ 3 ms). Realtime figures move with
   the machine's load: the load average is printed with each run.

Run alone: `python -m bench.visualizer [--quick] [--rounds N] [--window S]`.
"""

from __future__ import annotations

import sys

import numpy as np

from bench import graph, realtime
from bench.harness import (
    GroupRun,
    finish,
    fmt,
    fmt_spread,
    group_parser,
    summaries,
    time_interleaved,
)

PERIOD_S = 0.015
RATE_HZ = 15.0


def _rclpy_marker_array(primitives, stamp_ns: int, lifetime_s: float):
    """The same MarkerArray from rclpy's message classes (the baseline of the encoding)."""
    from geometry_msgs.msg import Point
    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    from spas_msgs_py.markers import KINDS, NS_PER_S

    sec, nsec = divmod(stamp_ns, NS_PER_S)
    life_sec, life_nsec = divmod(round(lifetime_s * NS_PER_S), NS_PER_S)
    first = Marker(action=Marker.DELETEALL)
    first.header.frame_id = "world"
    first.header.stamp.sec, first.header.stamp.nanosec = sec, nsec
    out = [first]
    for p in primitives:
        m = Marker(ns=p.ns, id=p.id, type=KINDS[p.kind], action=Marker.ADD, text=p.text)
        m.header.frame_id = "world"
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(p.stamp_ns, NS_PER_S)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = p.position.tolist()
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = p.orientation.tolist()
        m.scale.x, m.scale.y, m.scale.z = p.scale.tolist()
        m.color.r, m.color.g, m.color.b, m.color.a = p.rgba.tolist()
        m.lifetime.sec, m.lifetime.nanosec = life_sec, life_nsec
        m.points = [Point(x=x, y=y, z=z) for x, y, z in p.points.tolist()]
        out.append(m)
    return serialize_message(MarkerArray(markers=out))


def _scene_inputs():
    from spas_control.visual_scene import ArmInputs, SceneInputs, SceneStyle, VisualScene
    from spas_description.platform import load_platform
    from spas_msgs_py.enums import TissueState
    from spas_msgs_py.values import PositionEstimate, StampedVector, StampedWrench, TissueEstimate

    platform = load_platform()
    scene = VisualScene([(a.model, a.instrument.shaft_diameter_m)
                         for a in platform.arms.values()], SceneStyle(tissue_enabled=True))
    F = platform.fulcrum_m
    arms = [ArmInputs(a.q_start, 30_000_000,
                      StampedWrench(np.array([0.4, -0.3, 0.2, 0.0, 0.0, 0.0]), "", 15_000_000),
                      StampedWrench(np.array([0.0, 0.5, 1.0, 0.0, 0.0, 0.0]), "", 15_000_000),
                      TissueEstimate(TissueState.NT, np.array([1.0, 0.0, 0.0, 0.0]), False,
                                     15_000_000))
            for a in platform.arms.values()]
    est = PositionEstimate(F + 1e-3, np.diag([2.0, 1.0, 3.0]) * 1e-6, np.eye(3), "world",
                           15_000_000)
    truth = StampedVector(F, "world", 15_000_000)
    return scene, SceneInputs(arms, est, truth, truth)


def _components(grp: GroupRun, quick: bool) -> None:
    from spas_msgs_py.markers import marker_array_to_cdr

    scene, inputs = _scene_inputs()
    prims = scene.primitives(inputs)
    arm = scene.arms[0][0]
    q = inputs.arms[0].q
    a, b, c = np.ones(3), np.full(3, 2.0), np.empty(3)
    rows = [
        ("baseline_python_call", "baseline: empty Python function call", lambda: None),
        ("baseline_numpy_call", "baseline: numpy call, np.add(a, b, out=c) on 3-vectors",
         lambda: np.add(a, b, out=c)),
        ("fk_sensor", "reference: FK of one arm's sensor frame (ArmModel.sensor_pose)",
         lambda: arm.sensor_pose(q)),
        ("scene", f"scene: VisualScene.primitives ({len(prims)} primitives, FK of both arms)",
         lambda: scene.primitives(inputs)),
        ("encode", "encoding: marker_array_to_cdr (rosbags' CDR serialiser)",
         lambda: marker_array_to_cdr(prims, 30_000_000, 0.5)),
        ("publication", "one publication: scene + encoding",
         lambda: marker_array_to_cdr(scene.primitives(inputs), 30_000_000, 0.5)),
        ("rclpy_encode", "baseline: the same MarkerArray from rclpy message classes + "
         "serialize_message", lambda: _rclpy_marker_array(prims, 30_000_000, 0.5)),
    ]
    samples = time_interleaved({k: fn for k, _, fn in rows}, 3 if quick else 15,
                               0.002 if quick else 0.025)
    stats = {k: summaries(v) for k, v in samples.items()}
    per_cycle = RATE_HZ * PERIOD_S
    numpy_us = stats["baseline_numpy_call"]["cpu"]["median"]
    table = []
    for key, label, _ in rows:
        cpu, wall = stats[key]["cpu"], stats[key]["wall"]
        table.append([label, *fmt_spread(cpu), str(cpu["n"]), fmt(wall["median"]),
                      fmt(cpu["median"] / numpy_us), fmt(cpu["median"] * per_cycle)])
    grp.data["components"] = stats
    grp.table("The visualizer's work, µs (CPU clock unless noted)",
              ["row", "CPU µs per call", "q1–q3", "min–max", "n", "wall µs", "numpy calls",
               f"CPU µs per 15 ms cycle at {fmt(RATE_HZ)} Hz"], table,
              f"interleaved batches (bench.harness); per cycle = per call × {fmt(per_cycle)} "
              "(publications per cycle at 15 Hz of simulated time). The visualizer does no "
              "other work per cycle than keeping each input's bytes (raw subscriptions, one "
              "stamp read per joint state).")
    pub = stats["publication"]["cpu"]["median"]
    grp.headlines.append(
        f"visualizer: one /spas/markers publication {fmt(pub)} µs CPU ({len(prims)} markers; "
        f"rclpy message classes would take {fmt(stats['rclpy_encode']['cpu']['median'])} µs "
        f"to encode alone), {fmt(pub * per_cycle)} µs per 15 ms cycle at 15 Hz "
        f"({fmt(100 * pub * per_cycle / (PERIOD_S * 1e6))} % of a core).")


def _realtime(grp: GroupRun, quick: bool, rounds: int, window_s: float | None) -> None:
    s = realtime._settings(quick, window_s)
    rows, nan = [], float("nan")
    records: dict = {"off": [], "on": []}
    for r in range(rounds):
        for label, on in (("off", False), ("on", True)):
            case = realtime._case(f"viz_{label}_{r}", PERIOD_S, "stack", s)
            case["overrides"].append(["visualizer.enabled", on])
            rec = graph.spawn("bench.realtime", case, timeout_s=4 * (s["window_s"] + 60.0))
            p = rec["probe"]
            misses = rec.get("bridge_deadline_misses", p.get("deadline_misses_diag"))
            lat = p.get("latency_ms", {})
            verdict = realtime._verdict(PERIOD_S, misses, lat)
            records[label].append({"misses": misses, "latency_ms": lat, "verdict": verdict,
                                   "cpu_per_sim_s": rec.get("cpu_per_sim_s"),
                                   "rss": rec.get("rss"),
                                   "load_before": rec["load_before"]})
            print(f"  visualizer {label} round {r}: {misses} misses, p99 "
                  f"{fmt(lat.get('p99', nan))} ms, load {rec['load_before']}", file=sys.stderr,
                  flush=True)
            rss = rec.get("rss") or {}
            biggest = max((m for _, m in rss.get("per_process_mib", [])), default=nan)
            rows.append([label, str(r + 1), str(p.get("samples", 0)),
                         "n/a" if misses is None else str(misses), fmt(lat.get("p50", nan)),
                         fmt(lat.get("p99", nan)), fmt(lat.get("max", nan)),
                         fmt((rec.get("cpu_per_sim_s") or nan) * PERIOD_S * 1e3),
                         fmt(rss.get("sum_mib", nan)), fmt(biggest),
                         str(rec["load_before"]), verdict])
    grp.data["realtime"] = records
    grp.table(f"Realtime exp4, 15 ms, default layout, recording, {fmt(s['window_s'])} s "
              "window: visualizer off and on",
              ["visualizer", "round", "samples", "deadline misses", "latency p50 ms",
               "latency p99 ms", "latency max ms", "CPU ms per cycle (whole graph)",
               "peak RSS MiB (all processes)", "peak RSS MiB (largest process)",
               "load average before", "target"], rows,
              "bench.realtime's worker and probe (its protocol: bench/README.md "
              "'bench.realtime'); target 0 misses and p99 ≤ 3 ms in each run.")
    for label in ("off", "on"):
        recs = records[label]
        grp.headlines.append(
            f"realtime 15 ms with the visualizer {label}: deadline misses "
            f"{[x['misses'] for x in recs]}, p99 latency "
            f"{[fmt(x['latency_ms'].get('p99', nan)) for x in recs]} ms, target "
            f"{'met' if all(x['verdict'] == 'met' for x in recs) else 'missed'} in "
            f"{sum(x['verdict'] == 'met' for x in recs)}/{len(recs)} runs.")


def run(quick: bool = False, rounds: int | None = None, window_s: float | None = None,
        realtime_runs: bool = True) -> dict:
    rounds = rounds or (1 if quick else 2)
    grp = GroupRun("visualizer", quick, {"rate_hz": RATE_HZ, "period_s": PERIOD_S,
                                         "rounds": rounds, "window_s": window_s})
    _components(grp, quick)
    if realtime_runs:
        _realtime(grp, quick, rounds, window_s)
    return grp.result()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = group_parser("visualizer", __doc__)
    ap.add_argument("--rounds", type=int, default=None, metavar="N",
                    help="realtime rounds (off, on) (default 2; --quick: 1)")
    ap.add_argument("--window", type=float, default=None, metavar="S",
                    help="realtime window per run, s (default 60; --quick: 2)")
    ap.add_argument("--no-realtime", action="store_true",
                    help="only the in-process figures (no realtime runs)")
    args = ap.parse_args(argv)
    if args.rounds is not None and args.rounds < 1:
        ap.error("--rounds: at least 1")
    if args.window is not None and args.window <= 0:
        ap.error("--window: a positive number of seconds")
    return finish(run(args.quick, args.rounds, args.window, not args.no_realtime), args)


if __name__ == "__main__":
    raise SystemExit(main())
