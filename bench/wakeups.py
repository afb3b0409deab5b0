"""Where the time of a graph of several processes goes: thread wake-ups. Four measurements,
each against a baseline of the same run.

1. A wake-up on this machine, no ROS: CPU µs per iteration of a loop doing ~20 µs of Python
   work, in a tight loop (the baseline) and with a 5 ms sleep per iteration (one wake-up each:
   the cost of a timer wake of an idle vCPU). The difference is the CPU a wake-up costs.
2. One cross-process message, rclpy only: a publisher process sends a 7-joint JointState every
   5 ms (each message a fresh wake-up, as a control cycle's messages are) to a subscriber
   process spinning an EventsExecutor as every spas node does (`spas_node.runtime.spin`); the
   subscriber's CPU and its voluntary context switches (all threads: the DDS listener and the
   executor) per message, and the publisher's CPU per publish, paced and in a tight loop (the
   baseline: the same publish without the wake-ups).
3. exp4 in lockstep, recording, in the default layout (stack: the bridge and one process of
   every other node) and one process per node (isolated) (`spas-launch exp4 --lockstep --bag
   <tmp> --layout L`), run phase only: per process, CPU ms and voluntary context switches per
   15 ms cycle (all its threads, from /proc/PID/task/*/status and /proc/PID/stat), and the CPU
   per wake-up. bench.levers gives the same graph's wake-ups per cycle at the older commits.

The rest of its protocol: bench/README.md "bench.wakeups".

Run alone: `python -m bench.wakeups [--quick]`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench import graph
from bench.harness import GroupRun, finish, fmt, group_parser, summary

PERIOD_S = 0.015
SPACING_S = 0.005


def _settings(quick: bool) -> dict:
    if quick:
        return {"repeats": 1, "loop_iterations": 100, "messages": 100, "duration_s": 0.6,
                "gc_repeats": 2}
    return {"repeats": 3, "loop_iterations": 400, "messages": 600, "duration_s": 3.5,
            "gc_repeats": 5}


# ------------------------------------------------------------------- 1. a wake-up, no ROS


def _work() -> int:
    s = 0
    for i in range(300):
        s += i
    return s


def wake_loop(iterations: int) -> dict:
    """CPU µs per iteration: tight, and with a SPACING_S sleep (one wake-up) per iteration."""
    out = {}
    for label, sleep_s in (("tight", 0.0), ("sleep", SPACING_S)):
        c0 = time.process_time()
        for _ in range(iterations):
            _work()
            if sleep_s:
                time.sleep(sleep_s)
        out[label] = 1e6 * (time.process_time() - c0) / iterations
    return out


# ---------------------------------------------------------- 2. one cross-process message


def _ctx_switches(pid: int | str = "self") -> int:
    total = 0
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/status") as f:
                for line in f:
                    if line.startswith("voluntary_ctxt_switches"):
                        total += int(line.split()[1])
    except OSError:
        pass
    return total


def _role_pub(messages: int, domain: int) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("bench_wake_pub", context=ctx)
    pub = node.create_publisher(JointState, "bench_wake", 10)
    t0 = time.monotonic()
    while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 20:
        time.sleep(0.05)
    time.sleep(0.5)
    msg = JointState(name=[f"j{i}" for i in range(7)], position=[0.1] * 7, velocity=[0.0] * 7,
                     effort=[0.0] * 7)
    res = {}
    for label, sleep_s in (("paced", SPACING_S), ("tight", 0.0)):
        c0 = time.process_time()
        for i in range(messages):
            msg.header.stamp.nanosec = i
            pub.publish(msg)
            if sleep_s:
                time.sleep(sleep_s)
        res[label] = 1e6 * (time.process_time() - c0) / messages
        time.sleep(0.3)
    print(f"PUB {res['paced']} {res['tight']}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _role_sub(messages: int, domain: int) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("bench_wake_sub", context=ctx)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    got = [0]
    mark: dict = {}

    def on_msg(_msg) -> None:
        got[0] += 1
        if got[0] == 1:
            mark.update(cpu=time.process_time(), ctx=_ctx_switches())
        if got[0] == messages:  # the paced phase ends here: the tight phase follows
            mark.update(cpu_end=time.process_time(), ctx_end=_ctx_switches())

    node.create_subscription(JointState, "bench_wake", on_msg, 10)
    end = time.monotonic() + 60
    while "cpu_end" not in mark and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    n = max(got[0] - 1, 1)
    print(f"SUB {1e6 * (mark.get('cpu_end', 0) - mark.get('cpu', 0)) / n} "
          f"{(mark.get('ctx_end', 0) - mark.get('ctx', 0)) / n}", flush=True)
    t_drain = time.monotonic() + 2.0
    while time.monotonic() < t_drain:  # take the tight phase so the publisher is not blocked
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def one_message(messages: int) -> dict:
    """Measurement 2: a publisher and a subscriber process on a free domain."""
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "PYTHONPATH": str(graph.REPO)}
        cmd = [sys.executable, "-m", "bench.wakeups", "--role"]
        sub = subprocess.Popen(cmd + ["sub", str(messages), str(domain)], env=env,
                               stdout=subprocess.PIPE, text=True, cwd=graph.REPO)
        pub = subprocess.run(cmd + ["pub", str(messages), str(domain)], env=env,
                             capture_output=True, text=True, timeout=120, cwd=graph.REPO)
        sub_out, _ = sub.communicate(timeout=120)
    p = next(line for line in pub.stdout.splitlines() if line.startswith("PUB")).split()
    s = next(line for line in sub_out.splitlines() if line.startswith("SUB")).split()
    return {"pub_paced_us": float(p[1]), "pub_tight_us": float(p[2]),
            "sub_us": float(s[1]), "sub_switches": float(s[2])}


# -------------------------------------------------- 4. a full collection after start-up


def _role_gc(repeats: int, domain: int) -> None:
    import gc

    import rclpy

    from spas_control.nodes.fulcrum_estimator import FulcrumEstimatorNode

    rclpy.init(domain_id=domain)
    node = FulcrumEstimatorNode()
    objects = len(gc.get_objects())

    def collect_ms() -> float:
        t = time.process_time()
        gc.collect()
        return 1e3 * (time.process_time() - t)

    gc.collect()  # the garbage of the start-up; what follows traverses the live objects only
    plain = [collect_ms() for _ in range(repeats)]
    gc.freeze()
    frozen = [collect_ms() for _ in range(repeats)]
    print(f"GC {objects} {float(np.median(plain))} {float(np.median(frozen))}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def full_collection(repeats: int) -> dict:
    """Measurement 4 in a fresh process on a free domain."""
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "PYTHONPATH": str(graph.REPO)}
        out = subprocess.run([sys.executable, "-m", "bench.wakeups", "--role", "gc",
                              str(repeats), str(domain)], env=env, capture_output=True,
                             text=True, timeout=120, cwd=graph.REPO)
    line = next((x for x in out.stdout.splitlines() if x.startswith("GC")), None)
    if line is None:
        raise RuntimeError(f"bench.wakeups --role gc failed:\n{out.stderr[-2000:]}")
    _, objects, plain, frozen = line.split()
    return {"objects": int(objects), "plain_ms": float(plain), "frozen_ms": float(frozen)}


# ------------------------------------------------------------ 3. per node, exp4 lockstep


LAYOUTS = ("stack", "isolated")


def _worker(case: dict) -> dict:
    """One exp4 lockstep run, recording, in the case's layout, polled per process (run
    phase)."""
    from spas_control.launch.compose import run_scenario

    last: dict[int, tuple[float, int]] = {}
    labels: dict[int, str] = {}
    mark: dict[int, tuple[float, int]] = {}
    stop = threading.Event()

    def sample(pid: int) -> tuple[float, int] | None:
        cpu = graph.proc_cpu_s(pid)
        return None if cpu is None else (cpu, _ctx_switches(pid))

    def poll() -> None:
        while not stop.wait(0.05):
            for pid in graph.descendants(os.getpid()):
                s = sample(pid)
                if s is None:
                    continue
                old = last.get(pid, (0.0, 0))
                last[pid] = (max(s[0], old[0]), max(s[1], old[1]))  # exiting threads
                label = graph.proc_label(pid)
                if not label.isdigit() and not label.startswith("python"):
                    labels[pid] = label  # a node process or the stack's

    def on_start() -> None:
        for pid in graph.descendants(os.getpid()):
            s = sample(pid)
            if s is not None:
                mark[pid] = s

    th = threading.Thread(target=poll, daemon=True)
    th.start()
    with tempfile.TemporaryDirectory(prefix="spas-bench-wake-") as tmp:
        result = run_scenario("exp4", [], layout=case.get("layout", "isolated"),
                              mode="lockstep", duration=case["duration"],
                              run_dir=Path(tmp) / "run", bag=Path(tmp) / "bag",
                              out=graph.LaunchWatch(on_start))
    stop.set()
    th.join(timeout=1.0)
    sim_s = (result.sim_time_s or 0.0) - (result.sim_start_s or 0.0)
    cycles = max(sim_s / PERIOD_S, 1.0)
    nodes = {}
    for pid, (cpu, sw) in last.items():
        if pid not in mark or pid not in labels:
            continue
        nodes[labels[pid]] = {"cpu_ms_per_cycle": 1e3 * (cpu - mark[pid][0]) / cycles,
                              "wakeups_per_cycle": (sw - mark[pid][1]) / cycles}
    return {"completed": bool(result.completed), "sim_s": sim_s, "run_s": result.run_s,
            "nodes": nodes}


# ------------------------------------------------------------------------------- the group


def run(quick: bool = False) -> dict:
    s = _settings(quick)
    grp = GroupRun("wakeups", quick, {**s, "spacing_s": SPACING_S, "scenario": "exp4"})
    loops, msgs, graphs, gcs = [], [], [], []
    for r in range(s["repeats"]):
        loops.append(wake_loop(s["loop_iterations"]))
        msgs.append(one_message(s["messages"]))
        gcs.append(full_collection(s["gc_repeats"]))
        for layout in LAYOUTS:
            graphs.append((layout, graph.spawn("bench.wakeups", {"duration": s["duration_s"],
                                                                 "layout": layout})))
        print(f"  wakeups round {r + 1}/{s['repeats']}: wake {fmt(loops[-1]['sleep'])} µs, "
              f"message {fmt(msgs[-1]['sub_us'])} µs", file=sys.stderr, flush=True)

    tight = summary([x["tight"] for x in loops])
    slept = summary([x["sleep"] for x in loops])
    wake_us = slept["median"] - tight["median"]
    grp.data["wake_loop"] = {"tight_us": tight, "sleep_us": slept, "wake_us": wake_us}
    grp.table("1. A wake-up on this machine, no ROS: CPU µs per loop iteration (~20 µs of "
              "Python work)",
              ["loop", "CPU µs per iteration, median", "min–max", "× tight"],
              [["tight (baseline)", fmt(tight["median"]), f"{fmt(tight['min'])}–"
                f"{fmt(tight['max'])}", "1.00"],
               [f"with a {SPACING_S * 1e3:g} ms sleep (one wake-up)", fmt(slept["median"]),
                f"{fmt(slept['min'])}–{fmt(slept['max'])}",
                fmt(slept["median"] / tight["median"])]],
              f"{s['repeats']} repeats of {s['loop_iterations']} iterations. A wake-up costs "
              f"{fmt(wake_us)} µs of CPU here (the difference).")

    keys = ("sub_us", "sub_switches", "pub_paced_us", "pub_tight_us")
    m = {k: summary([x[k] for x in msgs]) for k in keys}
    grp.data["message"] = m
    grp.table("2. One cross-process message (JointState, 7 joints), rclpy only",
              ["figure", "median", "min–max"],
              [["subscriber CPU µs per message (EventsExecutor, messages 5 ms apart)",
                fmt(m["sub_us"]["median"]), f"{fmt(m['sub_us']['min'])}–"
                f"{fmt(m['sub_us']['max'])}"],
               ["subscriber voluntary context switches per message (all threads)",
                fmt(m["sub_switches"]["median"]), f"{fmt(m['sub_switches']['min'])}–"
                f"{fmt(m['sub_switches']['max'])}"],
               ["publisher CPU µs per publish, 5 ms apart", fmt(m["pub_paced_us"]["median"]),
                f"{fmt(m['pub_paced_us']['min'])}–{fmt(m['pub_paced_us']['max'])}"],
               ["publisher CPU µs per publish, tight loop (baseline)",
                fmt(m["pub_tight_us"]["median"]), f"{fmt(m['pub_tight_us']['min'])}–"
                f"{fmt(m['pub_tight_us']['max'])}"]],
              f"{s['repeats']} runs of {s['messages']} messages each (publisher and subscriber "
              "in their own processes, a free ROS_DOMAIN_ID, localhost discovery).")

    rows, grp.data["graph"] = [], {}
    for layout in LAYOUTS:
        per_node: dict[str, list[tuple[float, float]]] = {}
        for lay, g in graphs:
            if lay != layout:
                continue
            for label, v in g["nodes"].items():
                per_node.setdefault(label, []).append((v["cpu_ms_per_cycle"],
                                                       v["wakeups_per_cycle"]))
        tot_cpu, tot_wake = 0.0, 0.0
        for label, vals in sorted(per_node.items(),
                                  key=lambda kv: -np.median([v[0] for v in kv[1]])):
            cpu = float(np.median([v[0] for v in vals]))
            wake = float(np.median([v[1] for v in vals]))
            tot_cpu += cpu
            tot_wake += wake
            rows.append([layout, label, fmt(cpu), fmt(wake),
                         fmt(1e3 * cpu / wake) if wake else "—"])
        rows.append([layout, "all its processes", fmt(tot_cpu), fmt(tot_wake),
                     fmt(1e3 * tot_cpu / tot_wake) if tot_wake else "—"])
        grp.data["graph"][layout] = {
            "per_node": per_node, "cpu_ms_per_cycle": tot_cpu, "wakeups_per_cycle": tot_wake,
            "wake_share": (wake_us * tot_wake / 1e3 / tot_cpu) if tot_cpu else 0.0}
    grp.table("3. exp4 lockstep recording: CPU and wake-ups per 15 ms cycle per process, the "
              "default layout (stack) and one process per node (run phase, medians over the "
              "runs)",
              ["layout", "process", "CPU ms per cycle", "wake-ups per cycle (voluntary "
               "context switches, all threads)", "CPU µs per wake-up"], rows,
              f"{s['repeats']} runs per layout of {s['duration_s']:g} s simulated; the "
              "launcher's own process is not counted.")
    st, iso = grp.data["graph"]["stack"], grp.data["graph"]["isolated"]
    grp.headlines.append(
        f"a message 5 ms after the last costs its subscriber {fmt(m['sub_us']['median'])} µs of "
        f"CPU ({fmt(m['sub_switches']['median'])} wake-ups) and its publisher "
        f"{fmt(m['pub_paced_us']['median'])} µs, against {fmt(m['pub_tight_us']['median'])} µs "
        f"for the same publish in a tight loop (a bare thread wake-up: {fmt(wake_us)} µs); "
        f"exp4 lockstep recording makes {fmt(st['wakeups_per_cycle'])} wake-ups per 15 ms "
        f"cycle for {fmt(st['cpu_ms_per_cycle'])} ms of CPU in the default layout (stack), "
        f"{fmt(iso['wakeups_per_cycle'])} for {fmt(iso['cpu_ms_per_cycle'])} ms with one "
        "process per node.")
    gc_plain = summary([x["plain_ms"] for x in gcs])
    gc_frozen = summary([x["frozen_ms"] for x in gcs])
    grp.data["full_collection"] = {"objects": gcs[-1]["objects"], "plain_ms": gc_plain,
                                   "frozen_ms": gc_frozen}
    grp.table("4. A full garbage collection (`gc.collect()`) in a node process after its "
              "start-up: the fulcrum estimator's node",
              ["objects alive", "CPU ms median", "min–max"],
              [[f"{gcs[-1]['objects']} (imports + construction), as they are",
                fmt(gc_plain["median"]), f"{fmt(gc_plain['min'])}–{fmt(gc_plain['max'])}"],
               ["the same after gc.freeze() (run_node, the composed launcher)",
                fmt(gc_frozen["median"]), f"{fmt(gc_frozen['min'])}–{fmt(gc_frozen['max'])}"]],
              f"{s['repeats']} processes, each the median of {s['gc_repeats']} collections per "
              "row. Without the freeze, the first full collection of a realtime exp4 run came "
              "within its first ~2 s in every node process (45-210 ms wall each, seen with "
              "gc.callbacks), longer than the safety monitor's 165 ms liveness window.")
    grp.headlines.append(
        f"a full garbage collection in a node process after start-up costs "
        f"{fmt(gc_plain['median'])} ms of CPU ({gcs[-1]['objects']} objects), "
        f"{fmt(gc_frozen['median'])} ms after gc.freeze(), which run_node and the composed "
        "launcher now call before they spin.")

    return grp.result()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--role"]:
        role, messages, domain = argv[1], int(argv[2]), int(argv[3])
        {"pub": _role_pub, "sub": _role_sub, "gc": _role_gc}[role](messages, domain)
        return 0
    code = graph.worker_main(argv, _worker)
    if code is not None:
        return code
    args = group_parser("wakeups", __doc__).parse_args(argv)
    return finish(run(args.quick), args)


if __name__ == "__main__":
    raise SystemExit(main())
