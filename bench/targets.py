"""The speed and memory targets against the figures of the recorded runs: one row per target
with the measured figure, the verdict, where the time goes (the same runs' per-process CPU,
ceilings and profile) and what would close a missed one. `bench.harness.render_markdown` puts
the rows in RESULTS.md's "Targets" section; nothing is measured here, every number comes from
bench/results.json (groups lockstep, realtime, levers, wakeups).
"""

from __future__ import annotations

from bench.harness import fmt

PERIOD_S = 0.015  # exp4's control cycle
CORES = 2
TARGET_RTF_STACK = 2.5
TARGET_RTF_ISOLATED = 1.0
TARGET_COMPOSED_OF_ENGINE = 0.4
TARGET_CPU_PER_SIM_S = 0.4
REALTIME = ((0.015, ("p15_stack_1", "p15_stack_2", "p15_stack_3"), 3.0),
            (0.005, ("p5_stack",), 2.0))
"""Realtime targets, default layout recording: (period, runs, p99 latency ms); 0 misses."""
RSS_PROCESS_MB, RSS_ISOLATED_GB = 400, 1.5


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


def _per_process(d: dict, key: str) -> str:
    per = _get(d, "per_process_cpu_ms_per_cycle", key) or {}
    return ", ".join(f"{n} {fmt(v)} ms" for n, v in sorted(per.items(), key=lambda kv: -kv[1]))


def _lockstep(groups: dict) -> list[list[str]]:
    d = _get(groups, "lockstep", "data")
    if not d:
        return []
    rows = []
    engine = _median(d, "ceiling_engine_wall_rtf")
    scene = _median(d, "ceiling_scene_wall_rtf")
    phys_ms = d.get("cycle_budget_physics_cpu_ms")
    engine_ms = d.get("cycle_budget_engine_cpu_ms")
    profile = _profile_text(groups)
    ceilings = (f"ceilings in the same run: the scene {fmt(scene)}×, the engine alone "
                f"{fmt(engine)}× (wall)" if scene and engine else "")

    stack = _get(d, "stack")
    if stack:
        rtf, cpu_ms = stack["rtf"]["median"], stack["cpu_s_per_sim_s"]["median"] * 15.0
        per = _get(d, "per_process_cpu_ms_per_cycle", "stack") or {}
        worst = max(per.items(), key=lambda kv: kv[1]) if per else None
        budget = PERIOD_S * 1e3 / TARGET_RTF_STACK
        rows.append([
            f"lockstep exp4 recording, default layout (stack) ≥ {fmt(TARGET_RTF_STACK, 2)}× "
            "real time",
            f"{fmt(rtf)}× (median of {stack['rtf']['n']}, {fmt(stack['rtf']['min'])}–"
            f"{fmt(stack['rtf']['max'])})", _verdict(rtf >= TARGET_RTF_STACK),
            f"{fmt(cpu_ms)} ms of CPU per 15 ms cycle in all; per process: "
            f"{_per_process(d, 'stack')}; the cycle is a serial chain bridge → stack → bridge, "
            f"so its wall time is at least the bridge's plus the stack's CPU and two "
            f"cross-process hops. {ceilings}. Profile (composed, the same nodes): {profile}",
            "" if rtf >= TARGET_RTF_STACK else
            f"{fmt(TARGET_RTF_STACK, 2)}× leaves {fmt(budget)} ms of wall per cycle for the "
            "chain"
            + (f"; the {worst[0]} process alone takes {fmt(worst[1])} ms of CPU" if worst
               else "")
            + ": fewer Python calls per cycle in the stack's nodes (the profile's top "
            "packages), the recorder's per-message work, and the bridge's scene glue"])
    comp = _get(d, "composed")
    if comp and engine:
        rtf = comp["rtf"]["median"]
        target = TARGET_COMPOSED_OF_ENGINE * engine
        cpu_ms = comp["cpu_s_per_sim_s"]["median"] * PERIOD_S * 1e3
        allowed = PERIOD_S * 1e3 / target
        rows.append([
            f"lockstep exp4 recording, composed ≥ {fmt(TARGET_COMPOSED_OF_ENGINE, 2)} × the "
            "engine-only physics ceiling (same run)",
            f"{fmt(rtf)}× = {fmt(rtf / engine)} of the engine-only ceiling ({fmt(engine)}×; "
            f"target {fmt(target)}×)", _verdict(rtf >= target),
            f"{fmt(cpu_ms)} ms of CPU per 15 ms cycle: the engine {fmt(engine_ms)} ms, the "
            f"scene's Python around it {fmt((phys_ms or 0) - (engine_ms or 0))} ms, the graph "
            f"(nodes, messages, executor, recorder) {fmt(cpu_ms - (phys_ms or 0))} ms. "
            f"Profile: {profile}",
            "" if rtf >= target else
            f"{fmt(target)}× allows {fmt(allowed)} ms of CPU per cycle in the one process, the "
            f"engine takes {fmt(engine_ms)}: the graph and the scene glue together within "
            f"{fmt(allowed - (engine_ms or 0))} ms (now {fmt(cpu_ms - (engine_ms or 0))})"])
    iso = _get(d, "isolated")
    if iso:
        rtf = iso["rtf"]["median"]
        wake = _get(groups, "wakeups", "data", "graph", "isolated") or {}
        rows.append([
            f"lockstep exp4 recording, isolated (one process per node) ≥ "
            f"{fmt(TARGET_RTF_ISOLATED, 2)}× real time",
            f"{fmt(rtf)}× (median of {iso['rtf']['n']}, {fmt(iso['rtf']['min'])}–"
            f"{fmt(iso['rtf']['max'])})", _verdict(rtf >= TARGET_RTF_ISOLATED),
            f"{fmt(iso['cpu_s_per_sim_s']['median'] * 15.0)} ms of CPU per 15 ms cycle on "
            f"{CORES} cores"
            + (f", {fmt(wake['wakeups_per_cycle'])} thread wake-ups per cycle (bench.wakeups)"
               if wake else "")
            + f"; per process: {_per_process(d, 'isolated')}",
            "" if rtf >= TARGET_RTF_ISOLATED else
            f"{fmt(TARGET_RTF_ISOLATED, 2)}× leaves {fmt(PERIOD_S * 1e3 * CORES)} ms of CPU "
            "per cycle on both cores: fewer cross-process messages and wake-ups per cycle "
            "(each hop wakes cold threads), the layout the default already uses"])
    if stack:
        cpu = stack["cpu_s_per_sim_s"]["median"]
        rows.append([
            f"CPU per simulated second, default layout recording ≤ "
            f"{fmt(TARGET_CPU_PER_SIM_S, 2)} CPU-s",
            f"{fmt(cpu)} CPU-s ({fmt(cpu * 15.0)} ms per 15 ms cycle)",
            _verdict(cpu <= TARGET_CPU_PER_SIM_S),
            f"per process: {_per_process(d, 'stack')} (the launcher's supervisor and graph "
            f"probe included in the total); the scene alone {fmt(phys_ms)} ms per cycle "
            f"(engine {fmt(engine_ms)}). Profile: {profile}",
            "" if cpu <= TARGET_CPU_PER_SIM_S else
            f"{fmt(TARGET_CPU_PER_SIM_S, 2)} CPU-s is {fmt(TARGET_CPU_PER_SIM_S * 15.0)} ms per "
            f"cycle for everything, now {fmt(cpu * 15.0)}: the stack process's per-cycle "
            "Python and the launcher's own share"])
    return rows


def _realtime(groups: dict) -> list[list[str]]:
    d = _get(groups, "realtime", "data")
    if not d:
        return []
    rows = []
    for period, keys, p99_target in REALTIME:
        recs = [(k, d[k]) for k in keys if k in d]
        if not recs:
            continue
        parts, ok = [], True
        for _k, rec in recs:
            misses = rec.get("deadline_misses")
            p99 = _get(rec, "probe", "latency_ms", "p99")
            window = _get(rec, "probe", "window_wall_s")
            ok = ok and misses == 0 and p99 is not None and p99 <= p99_target
            parts.append(f"{misses} misses in {fmt(window or 0.0)} s, p99 "
                         f"{fmt(p99) if p99 is not None else 'n/a'} ms")
        cpu_ms = [(rec.get("cpu_per_sim_s") or 0.0) * period * 1e3 for _k, rec in recs]
        loads = [rec["load_before"][0] for _k, rec in recs if rec.get("load_before")]
        extra = ""
        if period == 0.005 and "p2_stack" in d:
            r2 = d["p2_stack"]
            p2 = _get(r2, "probe", "latency_ms") or {}
            extra = (f"; 2 ms: {r2.get('deadline_misses')} misses, p50/p99/max "
                     f"{fmt(p2.get('p50', float('nan')))}/{fmt(p2.get('p99', float('nan')))}/"
                     f"{fmt(p2.get('max', float('nan')))} ms, "
                     f"{fmt(_get(r2, 'probe', 'rtf') or 0.0)}× real time kept")
        rows.append([
            f"realtime {period * 1e3:g} ms, default layout recording: 0 deadline misses in "
            f"60 s, p99 sample → command latency ≤ {fmt(p99_target)} ms"
            + (f" ({len(keys)} runs)" if len(keys) > 1 else ""),
            "; ".join(parts) + extra, _verdict(ok),
            f"{' / '.join(fmt(c) for c in cpu_ms)} ms of CPU per {period * 1e3:g} ms cycle "
            f"(whole graph, on {CORES} cores); load average before "
            f"{' / '.join(fmt(x) for x in loads)}",
            "" if ok else
            "a late tick or a slow answer means the bridge or the stack process waited for "
            "a core: less CPU per cycle in the stack process (see the lockstep rows), and a "
            "core for the bridge (the other engineers' jobs share these 2)"])
    return rows


def _deliveries(groups: dict) -> list[list[str]]:
    lv = _get(groups, "levers", "data") or {}
    wk = _get(groups, "wakeups", "data", "graph") or {}
    base, head = lv.get("baseline"), lv.get("head")
    if not (base and head) and not wk:
        return []
    measured = []
    if base and head:
        measured.append(
            f"before (cd6d11c, one process per node): "
            f"{fmt(base['deliveries_per_cycle']['median'])} deliveries, "
            f"{fmt(base['wakeups_per_cycle']['median'])} wake-ups per cycle; after "
            f"({head['commit']}, default layout): {fmt(head['deliveries_per_cycle']['median'])}"
            f" deliveries, {fmt(head['wakeups_per_cycle']['median'])} wake-ups (bench.levers)")
    if wk:
        measured.append("at HEAD per layout (bench.wakeups): " + ", ".join(
            f"{k} {fmt(v['wakeups_per_cycle'])} wake-ups, {fmt(v['cpu_ms_per_cycle'])} ms"
            for k, v in wk.items() if isinstance(v, dict) and "wakeups_per_cycle" in v))
    where = ""
    if base and head:
        bt, ht = base.get("deliveries_per_topic", {}), head.get("deliveries_per_topic", {})
        drop = sorted(((t, bt.get(t, 0.0) - ht.get(t, 0.0)) for t in set(bt) | set(ht)),
                      key=lambda r: -r[1])[:3]
        where = ("largest drops per cycle: " + ", ".join(f"{t} −{fmt(x)}" for t, x in drop)
                 + f"; /clock subscriptions {base['subscribers'].get('/clock', '?')} → "
                 f"{head['subscribers'].get('/clock', '?')}")
    return [["per-cycle deliveries and wake-ups, before and after", "; ".join(measured),
             "reported", where, ""]]


def _rss(groups: dict) -> list[list[str]]:
    rss = _get(groups, "lockstep", "data", "rss")
    if not rss:
        return []
    parts = [f"{k.replace(':', ' ')} {fmt(v['peak_rss_mib']['max'])} MiB (budget "
             f"{fmt(v['budget_mib'])})" for k, v in rss.items()]
    return [[f"peak RSS ≤ {RSS_PROCESS_MB} MB the composed process and the stack process, "
             f"≤ {RSS_ISOLATED_GB:g} GB isolated (recording)", "; ".join(parts),
             _verdict(all(v["met"] for v in rss.values())), "", ""]]


def rows(groups: dict) -> list[list[str]]:
    """The Targets table's rows (target, measured, verdict, where the time goes, what would
    close it) from the groups of bench/results.json; groups not recorded give no row."""
    return _lockstep(groups) + _realtime(groups) + _deliveries(groups) + _rss(groups)


COLUMNS = ["target", "measured", "verdict", "where the time goes", "what would close it"]
