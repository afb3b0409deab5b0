"""Lockstep speed of exp4 (issue 7 item 2), the graph's peak RSS (issue 7 targets: 1.5 GB as
separate processes, 400 MB composed) and its growth with the number of arms (item 5), measured
on the launcher's own runs.

Cases, each run of `spas-launch exp4 --lockstep` in a fresh worker process (bench.graph):
- composed on rclpy.experimental.EventsExecutor (`--composed`, the default executor);
- composed on rclpy's SingleThreadedExecutor (`--composed --executor single`);
- one process per node (`spas-launch exp4 --lockstep`, the launcher's supervisor);
- the bridge in its own process and every other node composed in one (`--stack-composed`).
The cases are interleaved round by round (events, single, processes, stack, events, ...), so the
machine's load drifts over all of them alike; figures are the median and spread over the
rounds. Per run: real-time factor = simulated s of the run phase / wall s of the run phase (the
launcher's figure: from "all nodes up" to the end of the scenario; start-up is reported apart),
CPU s per simulated s (every process of the graph), and peak RSS.

Baseline measured in the same run: the physics ceiling of bench.physics (the scene alone, two
arms, 15 steps per cycle, no ROS), one repeat of ~1 s simulated between rounds, in this process,
on the wall clock like the lockstep figures; each case is given as a fraction of it. The
targets are 10× real time composed and 3× with separate processes.

Growth with the arms: the same exp4 with `sim.arm_count` 1 (arm 1 alone), 2 (the paper's two
arms) and 4, composed (EventsExecutor) and as processes. config/platform.yaml has two arms, so
the 4-arm runs use a platform of four (`spas_sim.platform.write_turned_copies`: arms 3 and 4 are
arms 1 and 2 with their bases turned by π about the vertical through F, as in bench.growth),
written into a temporary directory and given to the run as `SPAS_PLATFORM`; every arm follows
exp4's π/6 rotation about F.

Where the time goes: one more composed EventsExecutor run under cProfile (CPU clock), top
functions by own time and own time grouped by package (rclpy, the nodes, the scene, ...).

Run alone: `python -m bench.lockstep [--quick]`.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import sys
import time

from bench import graph
from bench.harness import GroupRun, finish, fmt, group_parser, summary
from bench.physics import TARGET_RTF_COMPOSED, TARGET_RTF_PROCESSES
from spas_sim.platform import PLATFORM_ENV

RSS_BUDGET_PROCESSES_MIB = 1.5 * 1000**3 / 2**20  # 1.5 GB
RSS_BUDGET_COMPOSED_MIB = 400 * 1000**2 / 2**20  # 400 MB
PERIOD_S = 0.015  # exp4's control cycle
CASES = (
    ("events", "composed, EventsExecutor", {"composed": True, "executor": "events"}),
    ("single", "composed, SingleThreadedExecutor", {"composed": True, "executor": "single"}),
    ("processes", "one process per node", {"composed": False}),
    ("stack", "2 processes: bridge + composed stack (--stack-composed)",
     {"composed": False, "stack": True}),
)


def _settings(quick: bool) -> dict:
    if quick:
        return {"rounds": 1, "duration_s": 0.6, "growth_rounds": 1, "profile": True}
    return {"rounds": 4, "duration_s": 3.5, "growth_rounds": 1, "profile": True}


def _case(kind: dict, duration: float, arms: int = 2, platform: str | None = None) -> dict:
    """One exp4 run; `platform`: a platform file of at least `arms` arms (SPAS_PLATFORM)."""
    overrides = [] if arms == 2 else [["sim.arm_count", arms]]
    env = {} if platform is None else {PLATFORM_ENV: platform}
    return {"scenario": "exp4", "mode": "lockstep", "duration": duration,
            "overrides": overrides, "env": env, **kind}


# ------------------------------------------------------------------------------ the worker


def _worker(case: dict) -> dict:
    if not case.get("profile"):
        return graph.run_case(case)
    prof = cProfile.Profile(time.process_time_ns, 1e-9)
    record = graph.run_case(case, on_run_start=prof.enable)  # the run phase, not the imports
    prof.disable()
    record["profile"] = _profile_rows(prof, record.get("sim_s") or 0.0)
    return record


def _where(filename: str) -> str:
    """The package a profiled function belongs to."""
    f = filename.replace("\\", "/")
    msgs = "ROS message classes (rosidl-generated Python)"
    for key, label in (("_msgs/msg/_", msgs), ("builtin_interfaces/msg/_", msgs),
                       ("<frozen importlib", "imports inside message constructors (importlib)"),
                       ("/rclpy/", "rclpy (Python side)"), ("spas_sim/", "spas_sim (scene)"),
                       ("spas_control/nodes/", "spas_control/nodes (node adapters)"),
                       ("spas_control/launch/", "launcher"),
                       ("spas_control/", "spas_control (algorithms)"),
                       ("spas_msgs_py/", "spas_msgs_py (conversion, QoS)"),
                       ("/numpy/", "numpy (Python side)"), ("pinocchio", "pinocchio"),
                       ("filterpy", "filterpy"), ("/bench/", "bench")):
        if key in f:
            return label
    if f.startswith("<built-in") or f == "~":
        return "C calls (built-ins, extensions)"
    return "other Python (stdlib, ...)"


def _profile_rows(prof: cProfile.Profile, sim_s: float, top: int = 15) -> dict:
    stats = pstats.Stats(prof, stream=io.StringIO())
    total = sum(v[2] for v in stats.stats.values())
    rows, by_pkg = [], {}
    for (filename, line, name), (_cc, nc, tt, ct, _callers) in stats.stats.items():
        if filename == "~":
            where = name  # a C function: "<built-in method ...>"
            pkg = _c_package(name)
        else:
            short = "/".join(filename.rsplit("/", 2)[-2:])
            where = f"{short}:{line} {name}"
            pkg = _where(filename)
        rows.append((tt, ct, nc, where))
        by_pkg[pkg] = by_pkg.get(pkg, 0.0) + tt
    rows.sort(key=lambda r: -r[0])
    per = sim_s if sim_s > 0 else 1.0
    return {"total_cpu_s": total, "sim_s": sim_s,
            "top": [{"function": w, "calls": nc, "own_s": tt, "cum_s": ct, "share": tt / total}
                    for tt, ct, nc, w in rows[:top]],
            "by_package": sorted(([k, v, v / total, v / per] for k, v in by_pkg.items()),
                                 key=lambda r: -r[1])}


def _c_package(name: str) -> str:
    low = name.lower()
    if "pybullet" in low:
        return "PyBullet (C)"
    if "rclpy" in low or "_rclpy" in low:
        return "rclpy (C extension)"
    if "numpy" in low:
        return "numpy (C)"
    if "pinocchio" in low:
        return "pinocchio (C++)"
    return "C calls (built-ins, extensions)"


# ------------------------------------------------------------------------------- the group


def _ceiling(scene, r: int) -> tuple[float, float]:
    """(wall, CPU) real-time factor of one ~1 s repeat of the physics ceiling's cycle."""
    from bench.physics import measure

    one = measure(scene, 1, 67, first=r, warm_up=r == 0)
    return one["samples"]["rtf"]["wall"][0], one["samples"]["rtf"]["cpu"][0]


def run(quick: bool = False) -> dict:
    from spas_sim.scene import SpasScene

    s = _settings(quick)
    grp = GroupRun("lockstep", quick, {**s, "scenario": "exp4", "cases": [c[0] for c in CASES]})
    records: dict = {key: [] for key, _, _ in CASES}
    ceiling: list[float] = []
    ceiling_cpu: list[float] = []
    scene = SpasScene()
    try:
        for r in range(s["rounds"]):
            wall, cpu_rtf = _ceiling(scene, r)
            ceiling.append(wall)
            ceiling_cpu.append(cpu_rtf)
            for key, _, kind in CASES:
                rec = graph.spawn("bench.lockstep", _case(kind, s["duration_s"]))
                records[key].append(rec)
                print(f"  lockstep round {r + 1}/{s['rounds']} {key}: "
                      f"{_f(rec['rtf'])}x real time, load {rec['load_before']}",
                      file=sys.stderr, flush=True)
        wall, cpu_rtf = _ceiling(scene, s["rounds"])
        ceiling.append(wall)
        ceiling_cpu.append(cpu_rtf)
    finally:
        scene.close()
    ceil = summary(ceiling)
    grp.data["ceiling_wall_rtf"] = ceil
    grp.data["ceiling_cpu_rtf"] = summary(ceiling_cpu)
    grp.data["runs"] = records
    rows, rss_rows = [], []
    for key, label, kind in CASES:
        recs = records[key]
        done = [x for x in recs if x["completed"] and x["rtf"]]
        target = TARGET_RTF_COMPOSED if kind["composed"] else TARGET_RTF_PROCESSES
        if not done:
            rows.append([label, "failed: " + recs[0]["reason"]] + [""] * 10)
            continue
        rtf = summary([x["rtf"] for x in done])
        cpu = summary([x["cpu_per_sim_s"] for x in done])
        start = summary([x["startup_s"] for x in done])
        rss = summary([x["rss"]["sum_mib"] for x in done])
        load = summary([x["load_before"][0] for x in done if x["load_before"]])
        grp.data[key] = {"rtf": rtf, "cpu_s_per_sim_s": cpu, "startup_s": start,
                         "peak_rss_mib": rss, "completed": f"{len(done)}/{len(recs)}",
                         "load_1min": load}
        rows.append([label, fmt(rtf["median"]), f"{fmt(rtf['q1'])}–{fmt(rtf['q3'])}",
                     f"{fmt(rtf['min'])}–{fmt(rtf['max'])}", f"{len(done)}/{len(recs)}",
                     f"{fmt(target, 2)}×", "met" if rtf["median"] >= target else "missed",
                     fmt(rtf["median"] / ceil["median"]), fmt(cpu["median"]),
                     fmt(start["median"]), fmt(rss["median"]),
                     f"{fmt(load['median'])} ({fmt(load['min'])}–{fmt(load['max'])})"])
        budget = RSS_BUDGET_COMPOSED_MIB if kind["composed"] else RSS_BUDGET_PROCESSES_MIB
        last = done[-1]["rss"]
        detail = ", ".join(f"{n} {fmt(m)}" for n, m in last["per_process_mib"]) \
            if not kind["composed"] else "one process"
        rss_rows.append([label, str(last["processes"]), fmt(rss["median"]),
                         f"{fmt(rss['min'])}–{fmt(rss['max'])}", fmt(budget),
                         "met" if rss["max"] <= budget else "missed", detail])
    n_nodes = records["processes"][-1]["rss"]["processes"] if records["processes"] else "?"
    grp.table(f"exp4 in lockstep ({s['duration_s']:g} s simulated, 2 arms, {n_nodes} nodes), "
              "real-time "
              "factor on the wall clock (item 2)",
              ["case", "real-time factor median", "IQR", "min–max", "runs completed",
               "target", "verdict", "÷ physics ceiling (wall)", "CPU s per simulated s",
               "start-up s", "peak RSS MiB", "load average (1 min) before the run, median "
               "(min–max)"], rows,
              f"{s['rounds']} rounds, the cases interleaved, each run in a fresh worker process. "
              f"Real-time factor = simulated s / wall s of the run phase (after start-up). "
              f"Physics ceiling measured in the same run between the rounds (bench.physics, "
              f"wall clock, this process): {fmt(ceil['median'])}× real time median "
              f"({fmt(ceil['min'])}–{fmt(ceil['max'])}, {ceil['n']} repeats). CPU s per "
              "simulated s: every process of the graph, user + system, in the run phase.")
    grp.table("Peak RSS of the whole graph (issue 7: ≤ 1.5 GB as processes, ≤ 400 MB composed)",
              ["case", "processes", "peak RSS MiB median (sum over processes)", "min–max",
               "budget MiB", "verdict", "per process (last run), MiB"], rss_rows,
              "Composed: the worker's ru_maxrss (every node is in it). Separate processes: each "
              "node process's VmHWM, polled every 0.1 s, summed (an upper bound of the "
              "simultaneous peak); the launcher process (its supervisor and graph probe) is "
              "not in the sum: "
              + ", ".join(f"{fmt(x['rss_launcher_mib'])}" for x in records["processes"])
              + " MiB.")
    for key, label, kind in CASES:
        if key in grp.data:
            target = TARGET_RTF_COMPOSED if kind["composed"] else TARGET_RTF_PROCESSES
            med = grp.data[key]["rtf"]["median"]
            grp.headlines.append(
                f"exp4 lockstep {label}: {fmt(med)}× real time (median of "
                f"{grp.data[key]['rtf']['n']}, {fmt(grp.data[key]['rtf']['min'])}–"
                f"{fmt(grp.data[key]['rtf']['max'])}); target {fmt(target, 2)}× "
                f"{'met' if med >= target else 'missed'}; {fmt(med / ceil['median'])} of the "
                f"physics ceiling measured alongside ({fmt(ceil['median'])}× wall); "
                f"{fmt(grp.data[key]['cpu_s_per_sim_s']['median'])} CPU s per simulated s; "
                f"peak RSS {fmt(grp.data[key]['peak_rss_mib']['median'])} MiB.")
    _budget(grp)
    _growth(grp, s)
    _identical(grp, s)
    if s["profile"]:
        _profile(grp, s)
    return grp.result()


def _budget(grp: GroupRun) -> None:
    """Where a 15 ms cycle's CPU goes, from the figures of this run: the graph's CPU per cycle
    against the physics' (the ceiling's CPU clock) and the targets' budgets."""
    phys_ms = PERIOD_S * 1e3 / grp.data["ceiling_cpu_rtf"]["median"]
    rows = []
    for key, label, kind in CASES:
        if key not in grp.data:
            continue
        cpu_ms = grp.data[key]["cpu_s_per_sim_s"]["median"] * PERIOD_S * 1e3
        target = TARGET_RTF_COMPOSED if kind["composed"] else TARGET_RTF_PROCESSES
        budget_ms = PERIOD_S * 1e3 / target
        rows.append([label, fmt(cpu_ms), fmt(phys_ms), fmt(cpu_ms - phys_ms),
                     f"{100 * phys_ms / cpu_ms:.0f} %", fmt(budget_ms),
                     fmt(PERIOD_S * 1e3 / cpu_ms)])
    grp.data["cycle_budget_physics_cpu_ms"] = phys_ms
    if "events" in grp.data:
        cpu_ms = grp.data["events"]["cpu_s_per_sim_s"]["median"] * PERIOD_S * 1e3
        grp.headlines.append(
            f"cycle budget (composed, Events): {fmt(cpu_ms)} ms of CPU per 15 ms cycle, of which "
            f"the physics {fmt(phys_ms)} ms and the graph (messages, executor, node math) "
            f"{fmt(cpu_ms - phys_ms)} ms; 10× needs ≤ 1.5 ms per cycle in all, so on this "
            f"machine the physics alone ({fmt(PERIOD_S * 1e3 / phys_ms)}× on its CPU clock) "
            "already misses it.")
    grp.table("Where a 15 ms cycle's CPU goes (all processes of the graph), from this run",
              ["case", "CPU ms per cycle", "of which physics (ceiling, CPU clock)",
               "the rest: messages, executor, node math", "physics share",
               "wall ms per cycle at the target", "15 ms / CPU ms (the factor one dedicated "
               "core would allow)"], rows,
              "CPU ms per cycle = CPU s per simulated s × 15 ms. With separate processes the "
              "CPU is spread over the 2 cores but the lockstep cycle is a serial chain (bridge → "
              "compensators → estimator → controllers → bridge), so every hop's wake-up latency "
              "adds to the wall time as well.")


def _growth(grp: GroupRun, s: dict) -> None:
    import tempfile

    from spas_sim.platform import write_turned_copies

    arms = (1, 2, 4)
    kinds = (CASES[0], CASES[2])
    recs: dict = {(n, k[0]): [] for n in arms for k in kinds}
    with tempfile.TemporaryDirectory(prefix="spas-bench-platform-") as tmp:
        four = str(write_turned_copies(tmp))
        for _ in range(s["growth_rounds"]):
            for n in arms:
                for key, _, kind in kinds:
                    case = _case(kind, s["duration_s"], n, four if n > 2 else None)
                    recs[(n, key)].append(graph.spawn("bench.lockstep", case))
    rows = []
    grp.data["growth_arms"] = {}
    for n in arms:
        nodes = [x["rss"]["processes"] for x in recs[(n, "processes")] if x["completed"]]
        row = [str(n), str(nodes[-1]) if nodes else "?"]
        for key, _, _ in kinds:
            done = [x for x in recs[(n, key)] if x["completed"] and x["rtf"]]
            if not done:
                row += ["failed: " + recs[(n, key)][0]["reason"], "", ""]
                continue
            rtf = summary([x["rtf"] for x in done])
            cpu = summary([x["cpu_per_sim_s"] for x in done])
            rss = summary([x["rss"]["sum_mib"] for x in done])
            grp.data["growth_arms"][f"{n}_{key}"] = {"rtf": rtf, "cpu_s_per_sim_s": cpu,
                                                     "peak_rss_mib": rss}
            row += [f"{fmt(rtf['median'])} ({fmt(rtf['min'])}–{fmt(rtf['max'])})",
                    fmt(cpu["median"]), fmt(rss["median"])]
        rows.append(row)
    grp.table("Growth with the number of arms: exp4 lockstep with sim.arm_count (item 5)",
              ["arms", "nodes", "composed (Events) real-time factor median (min–max)",
               "composed CPU s per simulated s", "composed peak RSS MiB",
               "processes real-time factor median (min–max)", "processes CPU s per simulated s",
               "processes peak RSS MiB (sum)"], rows,
              f"{s['growth_rounds']} runs per cell, interleaved, {s['duration_s']:g} s "
              "simulated each. 4 arms: config/platform.yaml has two, so arms 3 and 4 are "
              "arms 1 and 2 with their bases turned by π about F's vertical "
              "(spas_sim.platform.write_turned_copies, SPAS_PLATFORM; module docstring).")
    g = grp.data["growth_arms"]
    parts = []
    for key, label, _ in kinds:
        got = [n for n in arms if f"{n}_{key}" in g]
        if len(got) < 2:
            continue
        cpu = [g[f"{n}_{key}"]["cpu_s_per_sim_s"]["median"] for n in got]
        slope = (cpu[-1] - cpu[0]) / (got[-1] - got[0])
        parts.append(
            f"{label}: {'/'.join(map(str, got))} arms "
            f"{'/'.join(fmt(g[f'{n}_{key}']['rtf']['median']) for n in got)}× real time, "
            f"{'/'.join(fmt(c) for c in cpu)} CPU s per simulated s "
            f"({fmt(slope)} more per added arm)")
    if parts:
        grp.headlines.append("growth with the arms (exp4 lockstep): " + "; ".join(parts) + ".")


def _identical(grp: GroupRun, s: dict) -> None:
    """The three cases record the same exp4 (same seed): their bags' decoded fields compared."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="spas-bench-bags-") as tmp:
        bags = {}
        for key, _, kind in CASES:
            bags[key] = Path(tmp) / key
            rec = graph.spawn("bench.lockstep", {**_case(kind, s["duration_s"]),
                                                 "bag": str(bags[key])})
            if not rec["completed"]:
                grp.notes.append(f"determinism check: the {key} run with a bag did not "
                                 f"complete: {rec['reason']}")
                return
        rows, summary_ = [], {}
        for key in ("single", "processes", "stack"):
            diff = graph.bag_differences(bags["events"], bags[key],
                                         int(round((s["duration_s"] - PERIOD_S) * 1e9)))
            same = [t for t, v in diff.items() if v == "identical"]
            other = {t: v for t, v in diff.items() if v != "identical"}
            summary_[key] = {"topics": len(diff), "identical": len(same), "differ": other}
            rows.append([f"composed Events vs {dict((c[0], c[1]) for c in CASES)[key]}",
                         str(len(diff)), str(len(same)),
                         "; ".join(f"{t}: {v}" for t, v in other.items()) or "none"])
    grp.data["bit_identical"] = summary_
    grp.table("Same seed, same results? exp4 lockstep bags of the four cases, every decoded "
              "field compared exactly (item 6: the lockstep results stay bit-identical)",
              ["comparison", "topics compared", "identical", "differing topics"], rows,
              "spas_control.analysis.bag.read_bag of each bag (recorder on, "
              f"{s['duration_s']:g} s simulated); the messages stamped up to one cycle before "
              "the scenario's end (whether the final sample, published as the graph stops, "
              "reaches the recorder depends on the shutdown); stamps and every "
              "decoded array compared with np.array_equal; /diagnostics (published on a "
              "wall-clock timer) and the recorder's own latency channels are not compared.")
    ok = all(not v["differ"] for v in summary_.values())
    grp.headlines.append(
        "lockstep determinism: the exp4 bags of the composed Events, composed SingleThreaded, "
        "separate-process and --stack-composed runs are "
        + ("bit-identical in every decoded field of every compared topic"
           if ok else "NOT identical (see the table)")
        + f" ({summary_['single']['topics']} topics).")


def _profile(grp: GroupRun, s: dict) -> None:
    case = {**_case(CASES[0][2], s["duration_s"]), "profile": True}
    rec = graph.spawn("bench.lockstep", case)
    prof = rec["profile"]
    grp.data["profile"] = prof
    sim = prof["sim_s"] or 1.0
    rows = [[p["function"], f"{p['calls'] / sim:.0f}", fmt(p["own_s"] / sim * 1e3),
             fmt(p["cum_s"] / sim * 1e3), f"{100 * p['share']:.1f} %"] for p in prof["top"]]
    grp.table(f"Where the composed lockstep time goes: cProfile of one EventsExecutor run "
              f"({fmt(sim)} s simulated), top {len(rows)} by own time",
              ["function", "calls per simulated s", "own CPU ms per simulated s",
               "cumulative ms per simulated s", "share of profiled CPU"], rows,
              f"Profiled on the CPU clock: {fmt(prof['total_cpu_s'])} s of CPU for {fmt(sim)} s "
              f"simulated ({rec['rtf'] and fmt(rec['rtf'])}× real time under the profiler, "
              "which inflates every Python call). Calls per simulated s: 66.7 control cycles "
              "per simulated s at 15 ms.")
    pkg_rows = [[k, fmt(v / sim * 1e3), f"{100 * share:.1f} %"]
                for k, v, share, _ in prof["by_package"]]
    grp.table("The same profile, own CPU time grouped by package",
              ["package", "own CPU ms per simulated s", "share"], pkg_rows,
              "At 10× real time the whole graph has 100 ms of CPU per simulated s; at 3×, "
              "333 ms (on one core).")
    top_pkg = prof["by_package"][:3]
    grp.headlines.append(
        "where the composed lockstep time goes (cProfile): "
        + "; ".join(f"{k} {100 * share:.0f} %" for k, _, share, _ in top_pkg)
        + f"; top function {prof['top'][0]['function']} "
          f"({100 * prof['top'][0]['share']:.0f} %).")


def _f(x) -> str:
    return "n/a" if x is None else fmt(x)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    code = graph.worker_main(argv, _worker)
    if code is not None:
        return code
    args = group_parser("lockstep", __doc__).parse_args(argv)
    return finish(run(args.quick), args)


if __name__ == "__main__":
    raise SystemExit(main())
