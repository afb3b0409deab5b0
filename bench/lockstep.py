"""Lockstep speed of exp4 in the launcher's three layouts, all recording (the recorder on, a bag
per run), the graph's peak RSS against its budgets, the same-seed determinism of the bags, and
the growth with the number of arms, measured on the launcher's own runs.

Cases, each a run of `spas-launch exp4 --lockstep --bag <tmp> --layout L` in a fresh worker
process (bench.graph):
- stack (the default): the bridge in its own process, every other node, the recorder included,
  in one process on the EventsExecutor; target ≥ 2.5× real time;
- isolated: one process per node (the recorder one of them); target ≥ 1×;
- composed: every node in one process (EventsExecutor); target ≥ 0.4 × the engine-only physics
  ceiling measured in the same run (below).
The cases are interleaved round by round (stack, isolated, composed, stack, ...), so the
machine's load drifts over all of them alike; figures are the median and spread over the
rounds. Per run: real-time factor = simulated s of the run phase / wall s of the run phase (the
launcher's figure: from "all nodes up" to the end of the scenario; start-up is reported apart),
CPU s per simulated s (every process of the graph, the recorder's included), CPU per cycle of
each process (stack: the bridge and the stack process apart), and peak RSS per process.

The rest of its protocol: bench/README.md "bench.lockstep".

Run alone: `python -m bench.lockstep [--quick]`.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

from bench import graph
from bench.harness import GroupRun, finish, fmt, group_parser, platform_module, summary

RSS_BUDGET_ISOLATED_MIB = 1.5 * 1000**3 / 2**20  # 1.5 GB, all processes together
RSS_BUDGET_PROCESS_MIB = 400 * 1000**2 / 2**20  # 400 MB: the composed process, the stack process
PERIOD_S = 0.015  # exp4's control cycle
TARGET_RTF_STACK = 2.5
TARGET_RTF_ISOLATED = 1.0
TARGET_COMPOSED_OF_ENGINE = 0.4
"""The lockstep targets: stack ≥ 2.5× real time, isolated ≥ 1×, composed ≥ 0.4 × the
engine-only physics ceiling measured in the same run."""
TARGET_CPU_PER_SIM_S = 0.4
"""CPU s per simulated s, the default layout recording: ≤ 0.4."""
CASES = (
    ("stack", "stack (default): bridge + one process of every other node, recorder in it",
     {"layout": "stack"}),
    ("isolated", "isolated: one process per node", {"layout": "isolated"}),
    ("composed", "composed: one process (EventsExecutor)", {"layout": "composed"}),
)


def _settings(quick: bool) -> dict:
    if quick:
        return {"rounds": 1, "duration_s": 0.6, "growth_rounds": 1, "profile": True}
    return {"rounds": 4, "duration_s": 3.5, "growth_rounds": 1, "profile": True}


def _case(kind: dict, duration: float, arms: int = 2, platform: str | None = None,
          bag: str | None = None) -> dict:
    """One exp4 run, recording (`bag`: kept there; else a temporary bag); `platform`: a
    platform file of at least `arms` arms (SPAS_PLATFORM)."""
    overrides = [] if arms == 2 else [["sim.arm_count", arms]]
    env = {} if platform is None else {platform_module().PLATFORM_ENV: platform}
    case = {"scenario": "exp4", "mode": "lockstep", "duration": duration,
            "overrides": overrides, "env": env, "record": True, **kind}
    if bag is not None:
        case["bag"] = bag
    return case


def target_of(key: str, engine_wall_rtf: float) -> float:
    """The real-time factor case `key` is held to."""
    if key == "stack":
        return TARGET_RTF_STACK
    if key == "isolated":
        return TARGET_RTF_ISOLATED
    return TARGET_COMPOSED_OF_ENGINE * engine_wall_rtf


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
                       ("filterpy", "filterpy"), ("/yaml/", "PyYAML (run files, bag metadata)"),
                       ("/mcap", "mcap (bag writing)"), ("/rosbags/", "rosbags"),
                       ("/bench/", "bench")):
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


def _ceilings(scene, r: int) -> dict:
    """Real-time factors (wall, CPU) of one ~1 s repeat of the scene ceiling's cycle and of
    the engine-only cycle (bench.physics.measure)."""
    from bench.physics import measure

    out = {}
    for key, kw in (("scene", {}), ("engine", {"engine_only": True})):
        one = measure(scene, 1, 67, first=r, warm_up=r == 0, **kw)
        out[key] = (one["samples"]["rtf"]["wall"][0], one["samples"]["rtf"]["cpu"][0])
    return out


def _done(recs: list) -> list:
    return [x for x in recs if x["completed"] and x["rtf"]]


def run(quick: bool = False) -> dict:
    from spas_sim.scene import SpasScene

    s = _settings(quick)
    grp = GroupRun("lockstep", quick, {**s, "scenario": "exp4", "recording": True,
                                       "cases": [c[0] for c in CASES]})
    records: dict = {key: [] for key, _, _ in CASES}
    ceil_raw: dict = {"scene": [], "engine": []}
    scene = SpasScene()
    with tempfile.TemporaryDirectory(prefix="spas-bench-bags-") as tmp:
        bags: dict = {key: [] for key, _, _ in CASES}
        try:
            for r in range(s["rounds"]):
                for k, v in _ceilings(scene, r).items():
                    ceil_raw[k].append(v)
                for key, _, kind in CASES:
                    bag = str(Path(tmp) / f"{key}-{r}")
                    rec = graph.spawn("bench.lockstep", _case(kind, s["duration_s"], bag=bag))
                    records[key].append(rec)
                    bags[key].append(bag if rec["completed"] else None)
                    print(f"  lockstep round {r + 1}/{s['rounds']} {key}: "
                          f"{_f(rec['rtf'])}x real time, {_f(rec['cpu_per_sim_s'])} CPU s per "
                          f"simulated s, load {rec['load_before']}", file=sys.stderr, flush=True)
            for k, v in _ceilings(scene, s["rounds"]).items():
                ceil_raw[k].append(v)
        finally:
            scene.close()
        if len(bags["stack"]) < 2:  # quick: a second stack run of the same seed
            bag = str(Path(tmp) / "stack-again")
            rec = graph.spawn("bench.lockstep", _case(CASES[0][2], s["duration_s"], bag=bag))
            bags["stack"].append(bag if rec["completed"] else None)
        _identical(grp, s, bags)
    for k in ("scene", "engine"):
        grp.data[f"ceiling_{k}_wall_rtf"] = summary([w for w, _ in ceil_raw[k]])
        grp.data[f"ceiling_{k}_cpu_rtf"] = summary([c for _, c in ceil_raw[k]])
    ceil = grp.data["ceiling_scene_wall_rtf"]
    engine = grp.data["ceiling_engine_wall_rtf"]
    grp.data["runs"] = records
    _speed(grp, s, records, ceil, engine)
    _rss(grp, records)
    _processes(grp, records)
    _budget(grp)
    _growth(grp, s)
    if s["profile"]:
        _profile(grp, s)
    return grp.result()


def _speed(grp: GroupRun, s: dict, records: dict, ceil: dict, engine: dict) -> None:
    rows = []
    for key, label, _kind in CASES:
        recs = records[key]
        done = _done(recs)
        target = target_of(key, engine["median"])
        if not done:
            rows.append([label, "failed: " + recs[0]["reason"]] + [""] * 11)
            continue
        rtf = summary([x["rtf"] for x in done])
        cpu = summary([x["cpu_per_sim_s"] for x in done])
        start = summary([x["startup_s"] for x in done])
        load = summary([x["load_before"][0] for x in done if x["load_before"]])
        bag_mib = [x["bag_bytes"] / 2**20 for x in done if x.get("bag_bytes")]
        grp.data[key] = {"rtf": rtf, "cpu_s_per_sim_s": cpu, "startup_s": start,
                         "completed": f"{len(done)}/{len(recs)}", "load_1min": load,
                         "target_rtf": target, "met": rtf["median"] >= target,
                         "of_scene_ceiling": rtf["median"] / ceil["median"],
                         "of_engine_ceiling": rtf["median"] / engine["median"],
                         "bag_mib": summary(bag_mib) if bag_mib else None}
        target_text = (f"{fmt(TARGET_COMPOSED_OF_ENGINE, 2)} × engine = {fmt(target)}×"
                       if key == "composed" else f"{fmt(target, 2)}×")
        rows.append([label, fmt(rtf["median"]), f"{fmt(rtf['q1'])}–{fmt(rtf['q3'])}",
                     f"{fmt(rtf['min'])}–{fmt(rtf['max'])}", f"{len(done)}/{len(recs)}",
                     target_text, "met" if rtf["median"] >= target else "missed",
                     fmt(rtf["median"] / ceil["median"]), fmt(rtf["median"] / engine["median"]),
                     fmt(cpu["median"]), fmt(cpu["median"] * PERIOD_S * 1e3),
                     fmt(start["median"]),
                     f"{fmt(load['median'])} ({fmt(load['min'])}–{fmt(load['max'])})"])
    grp.table(f"exp4 in lockstep, recording ({s['duration_s']:g} s simulated, 2 arms), "
              "real-time factor on the wall clock",
              ["layout", "real-time factor median", "IQR", "min–max", "runs completed",
               "target", "verdict", "÷ scene ceiling", "÷ engine-only ceiling",
               "CPU s per simulated s", "CPU ms per 15 ms cycle", "start-up s",
               "load average (1 min) before the run, median (min–max)"], rows,
              f"{s['rounds']} rounds, the layouts interleaved, each run in a fresh worker "
              "process with the recorder on (a bag per run). Real-time factor = simulated s / "
              "wall s of the run phase (after start-up). Ceilings measured in the same run "
              "between the rounds (this process, wall clock): the scene "
              f"{fmt(ceil['median'])}× real time median ({fmt(ceil['min'])}–{fmt(ceil['max'])}), "
              f"engine only (`p.stepSimulation` ×15 per cycle, two arms) "
              f"{fmt(engine['median'])}× ({fmt(engine['min'])}–{fmt(engine['max'])}), "
              f"{ceil['n']} repeats each. CPU: every process of the graph, user + system, in "
              "the run phase.")
    for key, label, _ in CASES:
        d = grp.data.get(key)
        if d is None:
            continue
        med = d["rtf"]["median"]
        cpu_med = d["cpu_s_per_sim_s"]["median"]
        cpu_target = ""
        if key == "stack":
            cpu_target = (f" (target ≤ {fmt(TARGET_CPU_PER_SIM_S)}: "
                          f"{'met' if cpu_med <= TARGET_CPU_PER_SIM_S else 'missed'})")
        grp.headlines.append(
            f"exp4 lockstep recording, {label}: {fmt(med)}× real time (median of "
            f"{d['rtf']['n']}, {fmt(d['rtf']['min'])}–{fmt(d['rtf']['max'])}); target "
            f"{fmt(d['target_rtf'])}× {'met' if d['met'] else 'missed'}; "
            f"{fmt(d['of_engine_ceiling'])} of the engine-only ceiling "
            f"({fmt(engine['median'])}×), {fmt(d['of_scene_ceiling'])} of the scene ceiling "
            f"({fmt(ceil['median'])}×); {fmt(cpu_med)} CPU s per simulated s{cpu_target}.")


def _rss(grp: GroupRun, records: dict) -> None:
    """Peak RSS per layout against its budget: 400 MB for the composed process and for the
    stack process (and the bridge beside it), 1.5 GB for the isolated processes together."""
    rows, out = [], {}
    for key, label, _ in CASES:
        done = [x for x in records[key] if x["completed"]]
        if not done:
            continue
        per = [dict(x["rss"]["per_process_mib"]) for x in done]
        if key == "isolated":
            checks = [("all node processes (sum)", [x["rss"]["sum_mib"] for x in done],
                       RSS_BUDGET_ISOLATED_MIB)]
        elif key == "stack":
            checks = [(name, [p.get(name, 0.0) for p in per], RSS_BUDGET_PROCESS_MIB)
                      for name in ("stack", "sim_bridge")]
        else:
            checks = [("the one process", [x["rss"]["sum_mib"] for x in done],
                       RSS_BUDGET_PROCESS_MIB)]
        last = done[-1]["rss"]
        detail = ", ".join(f"{n} {fmt(m)}" for n, m in last["per_process_mib"])
        for what, values, budget in checks:
            sm = summary(values)
            ok = sm["max"] <= budget
            out[f"{key}:{what}"] = {"peak_rss_mib": sm, "budget_mib": budget, "met": ok}
            rows.append([label, what, fmt(sm["median"]), f"{fmt(sm['min'])}–{fmt(sm['max'])}",
                         fmt(budget), "met" if ok else "missed",
                         detail if what == checks[0][0] else ""])
    grp.data["rss"] = out
    launcher = [fmt(x["rss_launcher_mib"]) for k in ("stack", "isolated") for x in records[k]
                if "rss_launcher_mib" in x]
    grp.table("Peak RSS against the budgets (≤ 400 MB the composed process and the stack "
              "process, ≤ 1.5 GB the isolated processes together), recording",
              ["layout", "process", "peak RSS MiB median", "min–max over the runs",
               "budget MiB", "verdict (the largest run)", "every process (last run), MiB"],
              rows,
              "Composed: the worker's ru_maxrss (every node and the recorder are in it). "
              "Separate processes: each process's VmHWM, polled every 0.1 s (isolated: summed, "
              "an upper bound of the simultaneous peak). The launcher's own process (its "
              "supervisor and graph probe) is apart: " + (", ".join(launcher) or "n/a")
              + " MiB.")
    ok = all(v["met"] for v in out.values())
    grp.headlines.append(
        "peak RSS recording: " + "; ".join(
            f"{k.replace(':', ' ')} {fmt(v['peak_rss_mib']['max'])} MiB (budget "
            f"{fmt(v['budget_mib'])})" for k, v in out.items())
        + (" — all within budget." if ok else " — over a budget."))


def _processes(grp: GroupRun, records: dict) -> None:
    """CPU per 15 ms cycle of each process of the separate-process layouts (last run)."""
    rows = []
    grp.data["per_process_cpu_ms_per_cycle"] = {}
    for key, label, _ in CASES:
        done = _done(records[key])
        if not done or key == "composed":
            continue
        per: dict = {}
        for x in done:
            cycles = x["sim_s"] / PERIOD_S
            for name, cpu in x["rss"].get("per_process_cpu_s", []):
                per.setdefault(name, []).append(1e3 * cpu / cycles)
        med = {n: float(summary(v)["median"]) for n, v in per.items()}
        grp.data["per_process_cpu_ms_per_cycle"][key] = med
        launcher = summary([1e3 * x["cpu_launcher_s"] / (x["sim_s"] / PERIOD_S) for x in done])
        for name, ms in sorted(med.items(), key=lambda kv: -kv[1]):
            rows.append([label, name, fmt(ms), fmt(ms / (PERIOD_S * 1e3))])
        rows.append([label, "launcher (supervisor, graph probe)", fmt(launcher["median"]),
                     fmt(launcher["median"] / (PERIOD_S * 1e3))])
    grp.table("CPU per 15 ms cycle of each process (separate-process layouts, recording; "
              "median over the runs)",
              ["layout", "process", "CPU ms per cycle", "÷ 15 ms"], rows,
              "/proc/PID/stat user + system from the start of the run phase to the process's "
              "last reading (0.1 s polls: up to 0.1 s of a process's last work is missed). "
              "In lockstep the cycle is a serial chain (bridge → compensators → estimator → "
              "controllers → bridge), so the wall time per cycle is at least the larger of the "
              "processes' CPU plus every hop's wake-up.")
    st = grp.data["per_process_cpu_ms_per_cycle"].get("stack")
    if st:
        grp.headlines.append(
            "stack layout CPU per 15 ms cycle: " + ", ".join(
                f"{n} {fmt(v)} ms" for n, v in sorted(st.items(), key=lambda kv: -kv[1])) + ".")


def _budget(grp: GroupRun) -> None:
    """Where a 15 ms cycle's CPU goes, from the figures of this run: the graph's CPU per cycle
    against the physics' (the ceilings' CPU clock) and the targets' wall budgets."""
    phys_ms = PERIOD_S * 1e3 / grp.data["ceiling_scene_cpu_rtf"]["median"]
    engine_ms = PERIOD_S * 1e3 / grp.data["ceiling_engine_cpu_rtf"]["median"]
    rows = []
    for key, label, _ in CASES:
        if key not in grp.data:
            continue
        cpu_ms = grp.data[key]["cpu_s_per_sim_s"]["median"] * PERIOD_S * 1e3
        budget_ms = PERIOD_S * 1e3 / grp.data[key]["target_rtf"]
        rows.append([label, fmt(cpu_ms), fmt(phys_ms), fmt(engine_ms), fmt(cpu_ms - phys_ms),
                     f"{100 * phys_ms / cpu_ms:.0f} %", fmt(budget_ms),
                     fmt(PERIOD_S * 1e3 / cpu_ms)])
    grp.data["cycle_budget_physics_cpu_ms"] = phys_ms
    grp.data["cycle_budget_engine_cpu_ms"] = engine_ms
    grp.table("Where a 15 ms cycle's CPU goes (all processes of the graph), from this run",
              ["layout", "CPU ms per cycle", "of which the scene (ceiling, CPU clock)",
               "of which the engine (stepSimulation ×15)", "the rest: messages, executor, "
               "node math, recording", "scene share", "wall ms per cycle at the target",
               "15 ms / CPU ms (the factor one dedicated core would allow)"], rows,
              "CPU ms per cycle = CPU s per simulated s × 15 ms. The scene and engine shares "
              "are this process's ceilings on the CPU clock.")


def _growth(grp: GroupRun, s: dict) -> None:
    write_turned_copies = platform_module().write_turned_copies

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
        row = [str(n)]
        for key, _, _ in kinds:
            done = _done(recs[(n, key)])
            if not done:
                row += ["failed: " + recs[(n, key)][0]["reason"], "", ""]
                continue
            rtf = summary([x["rtf"] for x in done])
            cpu = summary([x["cpu_per_sim_s"] for x in done])
            rss = summary([max(m for _, m in x["rss"]["per_process_mib"]) for x in done])
            grp.data["growth_arms"][f"{n}_{key}"] = {"rtf": rtf, "cpu_s_per_sim_s": cpu,
                                                     "largest_process_rss_mib": rss}
            row += [f"{fmt(rtf['median'])} ({fmt(rtf['min'])}–{fmt(rtf['max'])})",
                    fmt(cpu["median"]), fmt(rss["median"])]
        rows.append(row)
    grp.table("Growth with the number of arms: exp4 lockstep recording, sim.arm_count",
              ["arms", "stack real-time factor median (min–max)", "stack CPU s per simulated s",
               "stack largest process peak RSS MiB", "composed real-time factor median "
               "(min–max)", "composed CPU s per simulated s", "composed peak RSS MiB"], rows,
              f"{s['growth_rounds']} runs per cell, interleaved, {s['duration_s']:g} s "
              "simulated each. 4 arms: config/platform.yaml has two, so arms 3 and 4 are "
              "arms 1 and 2 with their bases turned by π about F's vertical "
              "(write_turned_copies, SPAS_PLATFORM; module docstring).")
    g = grp.data["growth_arms"]
    parts = []
    for key, _label, _ in kinds:
        got = [n for n in arms if f"{n}_{key}" in g]
        if len(got) < 2:
            continue
        cpu = [g[f"{n}_{key}"]["cpu_s_per_sim_s"]["median"] for n in got]
        slope = (cpu[-1] - cpu[0]) / (got[-1] - got[0])
        parts.append(
            f"{key}: {'/'.join(map(str, got))} arms "
            f"{'/'.join(fmt(g[f'{n}_{key}']['rtf']['median']) for n in got)}× real time, "
            f"{'/'.join(fmt(c) for c in cpu)} CPU s per simulated s "
            f"({fmt(slope)} more per added arm)")
    if parts:
        grp.headlines.append("growth with the arms (exp4 lockstep recording): "
                             + "; ".join(parts) + ".")


def _identical(grp: GroupRun, s: dict, bags: dict) -> None:
    """Same seed, same bags: the last round's three layouts, and two stack runs, compared
    field by field to the last message."""
    last = {key: next((b for b in reversed(bags[key]) if b), None) for key, _, _ in CASES}
    stack_two = [b for b in bags["stack"] if b][:2]
    pairs = [("stack vs isolated", last["stack"], last["isolated"]),
             ("stack vs composed", last["stack"], last["composed"]),
             ("stack vs stack (a second run, same seed)", *(stack_two + [None, None])[:2])]
    rows, out = [], {}
    for label, a, b in pairs:
        if a is None or b is None or a == b:
            rows.append([label, "", "", "a run did not complete: not compared"])
            out[label] = {"compared": False}
            continue
        diff = graph.bag_differences(a, b)  # to the end: no cut
        same = [t for t, v in diff.items() if v == "identical"]
        other = {t: v for t, v in diff.items() if v != "identical"}
        out[label] = {"compared": True, "topics": len(diff), "identical": len(same),
                      "differ": other}
        rows.append([label, str(len(diff)), str(len(same)),
                     "; ".join(f"{t}: {v}" for t, v in other.items()) or "none"])
    grp.data["bit_identical"] = out
    grp.table("Same seed, same results? exp4 lockstep bags compared field by field to the "
              "last message",
              ["comparison", "topics compared", "identical", "differing topics"], rows,
              "spas_control.analysis.bag.read_bag of each bag (recorder on, "
              f"{s['duration_s']:g} s simulated); every message to the end of the run (a "
              "lockstep run ends on the same sample in every layout): stamps and every "
              "decoded array compared with np.array_equal; /diagnostics (published on a "
              "wall-clock timer), /sim/start (launch-dependent) and the recorder's own "
              "latency channels are not compared.")
    compared = [v for v in out.values() if v["compared"]]
    ok = compared and all(not v["differ"] for v in compared)
    grp.headlines.append(
        "lockstep determinism (bags to the last message): "
        + ("the stack, isolated and composed bags and two stack runs are bit-identical in "
           f"every decoded field of every compared topic ({compared[0]['topics']} topics)"
           if ok else "NOT all identical (see the table)") + ".")


def _profile(grp: GroupRun, s: dict) -> None:
    case = {**_case(CASES[2][2], s["duration_s"]), "profile": True}
    rec = graph.spawn("bench.lockstep", case)
    prof = rec["profile"]
    grp.data["profile"] = prof
    sim = prof["sim_s"] or 1.0
    rows = [[p["function"], f"{p['calls'] / sim:.0f}", fmt(p["own_s"] / sim * 1e3),
             fmt(p["cum_s"] / sim * 1e3), f"{100 * p['share']:.1f} %"] for p in prof["top"]]
    grp.table(f"Where the composed lockstep time goes: cProfile of one recording run "
              f"({fmt(sim)} s simulated), top {len(rows)} by own time",
              ["function", "calls per simulated s", "own CPU ms per simulated s",
               "cumulative ms per simulated s", "share of profiled CPU"], rows,
              f"Profiled on the CPU clock: {fmt(prof['total_cpu_s'])} s of CPU for {fmt(sim)} s "
              f"simulated ({rec['rtf'] and fmt(rec['rtf'])}× real time under the profiler, "
              "which inflates every Python call). Calls per simulated s: 66.7 control cycles "
              "per simulated s at 15 ms. The profile runs from the launcher's start-up line "
              "to the end of the worker's run, so it includes the shutdown (the recorder "
              "closing its bag: PyYAML is its metadata); the figures above do not. The same "
              "nodes run in the stack layout's two processes.")
    pkg_rows = [[k, fmt(v / sim * 1e3), f"{100 * share:.1f} %"]
                for k, v, share, _ in prof["by_package"]]
    grp.table("The same profile, own CPU time grouped by package",
              ["package", "own CPU ms per simulated s", "share"], pkg_rows,
              f"At 2.5× real time a process has 400 ms of CPU per simulated s (one core); "
              f"{fmt(TARGET_CPU_PER_SIM_S)} CPU s per simulated s is the default layout's "
              "CPU target.")
    top_pkg = prof["by_package"][:3]
    grp.headlines.append(
        "where the composed lockstep time goes (cProfile, recording): "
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
