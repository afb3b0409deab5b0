"""Issue 7's targets against the figures of the recorded runs: one row per target with the
measured figure, the verdict, where the time goes (the same runs' budgets and profiles) and
what would close a missed one. `bench.harness.render_markdown` puts the rows in RESULTS.md's
"Targets" section; nothing is measured here, every number comes from bench/results.json.
"""

from __future__ import annotations

from bench.harness import TARGET_STEP_US, fmt

PERIOD_S = 0.015  # exp4's control cycle
CORES = 2


def _get(groups: dict, *path):
    node = groups
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _median(groups: dict, *path):
    return _get(groups, *path, "median")


def _verdict(ok: bool) -> str:
    return "met" if ok else "**missed**"


def _profile_text(groups: dict) -> str:
    by_pkg = _get(groups, "lockstep", "data", "profile", "by_package") or []
    top = sorted(by_pkg, key=lambda r: -r[2])[:3]
    return ", ".join(f"{name} {100 * share:.0f} %" for name, _s, share, _per in top)


def _lockstep(groups: dict) -> list[list[str]]:
    d = _get(groups, "lockstep", "data")
    if not d:
        return []
    rows = []
    phys_ms = d.get("cycle_budget_physics_cpu_ms")
    ceiling = _median(d, "ceiling_wall_rtf")
    events = _median(d, "events", "rtf")
    if events is not None:
        cpu_ms = _median(d, "events", "cpu_s_per_sim_s") * PERIOD_S * 1e3
        rows.append([
            "lockstep exp4 composed ≥ 10× real time", f"{fmt(events)}× (EventsExecutor)",
            _verdict(events >= 10.0),
            f"{fmt(cpu_ms)} ms of CPU per 15 ms cycle: physics {fmt(phys_ms)} ms, the graph "
            f"{fmt(cpu_ms - phys_ms)} ms; the physics alone reaches {fmt(ceiling)}× (wall). "
            f"Profile: {_profile_text(groups)}",
            f"10× allows {fmt(PERIOD_S * 1e3 / 10.0)} ms of CPU per cycle in all, the physics "
            f"alone takes {fmt(phys_ms)} ms: native physics glue (the scene's per-step "
            "Python) and native nodes (rclcpp: Python rclpy's message classes and executor "
            "are most of the graph's share)"])
    procs = _median(d, "processes", "rtf")
    if procs is not None:
        stack = _median(d, "stack", "rtf")
        wake = _get(groups, "wakeups", "data", "graph") or {}
        rows.append([
            "lockstep exp4 separate processes ≥ 3× real time",
            f"{fmt(procs)}× (one process per node)"
            + (f"; {fmt(stack)}× (--stack-composed)" if stack is not None else ""),
            _verdict(procs >= 3.0),
            (f"{fmt(wake['wakeups_per_cycle'])} thread wake-ups and "
             f"{fmt(wake['cpu_ms_per_cycle'])} ms of CPU per cycle (bench.wakeups), "
             f"against {fmt(PERIOD_S * 1e3 / 3.0 * CORES)} ms of CPU that 3× leaves on "
             f"{CORES} cores; the physics takes {fmt(phys_ms)} ms of it"
             if wake else "see bench.wakeups"),
            "fewer cross-process messages per cycle (grouping nodes: --stack-composed) and a "
            "cheaper wake-up per message than Python rclpy's (native nodes)"])
    return rows


def _realtime(groups: dict) -> list[list[str]]:
    d = _get(groups, "realtime", "data")
    if not d:
        return []

    def misses(key):
        rec = d.get(key) or {}
        return rec.get("bridge_deadline_misses", _get(rec, "probe", "deadline_misses_diag"))

    rows = []
    m_proc, m_stack = misses("p15_processes"), misses("p15_stack")
    if m_proc is not None:
        rec = d["p15_processes"]
        cpu_ms = (rec.get("cpu_per_sim_s") or 0.0) * PERIOD_S * 1e3
        window = _get(rec, "probe", "window_wall_s")
        rows.append([
            "realtime 15 ms, separate processes: 0 deadline misses in 60 s",
            f"{m_proc} misses in {fmt(window)} s (one process per node)"
            + (f"; {m_stack} (--stack-composed)" if m_stack is not None else ""),
            _verdict(m_proc == 0) + ("; met by --stack-composed" if m_stack == 0 else ""),
            f"one process per node needs {fmt(cpu_ms)} ms of CPU per 15 ms cycle on "
            f"{CORES} cores ({fmt(cpu_ms / (PERIOD_S * 1e3 * CORES))} of both): a late tick "
            "whenever the processes' wake-ups pile up on one core",
            "group the processes: bridge + composed stack (`spas-launch --stack-composed`"
            + (f": {m_stack} misses in the same run" if m_stack is not None else "")
            + "), or a cheaper graph per cycle (as above)"])
    rec = d.get("p2_composed")
    p99 = _get(rec, "probe", "latency_ms", "p99")
    if p99 is not None:
        cpu_ms = (rec.get("cpu_per_sim_s") or 0.0) * 2.0
        rows.append([
            "realtime 2 ms composed: p99 sample → command latency ≤ 1 ms",
            f"{fmt(p99)} ms (the loop kept {fmt(rec['rtf'])}× real time)",
            _verdict(p99 <= 1.0),
            f"{fmt(cpu_ms)} ms of CPU per 2 ms cycle in the one process (physics 2 steps, "
            "the bridge, 9 nodes): the loop cannot keep up, so commands answer old samples",
            "a graph cycle under 2 ms of CPU: native nodes and physics glue (at the composed "
            "lockstep's cost per message, Python needs several ms per cycle)"])
    return rows


def _components(groups: dict) -> list[list[str]]:
    d = _get(groups, "components", "data")
    if not d:
        return []
    per = [(k, _median(d, k, "cpu")) for k in _component_keys(d)]
    over = [(k, us) for k, us in per if us is not None and us > TARGET_STEP_US]
    engine = _median(groups, "physics", "data", "engine_only", "us_per_step", "cpu")
    law, cycle = _median(d, "controller_law", "cpu"), _median(d, "controller_cycle", "cpu")
    where = []
    if engine is not None and "physics_step" in d:
        where.append(f"physics step: PyBullet's stepSimulation {fmt(engine)} µs, the scene's "
                     "Python around it (servo, readout, port, tissue, sensor) the rest")
    if law is not None and cycle is not None:
        where.append(f"controller cycle: the law {fmt(law)} µs, FK + Jacobian and the rest "
                     f"{fmt(cycle - law)} µs")
    return [[
        f"every per-cycle component ≤ {fmt(TARGET_STEP_US)} µs",
        f"{len(per) - len(over)} of {len(per)} within; over: "
        + (", ".join(f"{k} {fmt(us)} µs" for k, us in over) or "none"),
        _verdict(not over), "; ".join(where),
        "native code for the physics step's Python and the controller law (both are already "
        "plain-float Python: a numpy call costs ~1 µs, the arithmetic less)"]]


def _component_keys(d: dict) -> list[str]:
    """The per-component table's keys (bench.components: the data keys before the Viterbi
    and conversion tables), baselines left out."""
    keys = []
    for k in d:
        if k.startswith(("viterbi_", "convert_")):
            break
        if not k.startswith("baseline"):
            keys.append(k)
    return keys


def _rss(groups: dict) -> list[list[str]]:
    d = _get(groups, "lockstep", "data")
    if not d:
        return []
    comp, procs = _median(d, "events", "peak_rss_mib"), _median(d, "processes", "peak_rss_mib")
    if comp is None or procs is None:
        return []
    return [["peak RSS ≤ 400 MB composed, ≤ 1.5 GB as processes",
             f"{fmt(comp)} MiB composed, {fmt(procs)} MiB as processes",
             _verdict(comp <= 400e6 / 2**20 and procs <= 1.5e9 / 2**20), "", ""]]


def rows(groups: dict) -> list[list[str]]:
    """The Targets table's rows (target, measured, verdict, where the time goes, what would
    close it) from the groups of bench/results.json; groups not recorded give no row."""
    return _lockstep(groups) + _realtime(groups) + _components(groups) + _rss(groups)


COLUMNS = ["target (issue 7)", "measured", "verdict", "where the time goes",
           "what would close it"]
