"""The physics ceiling ("the physics alone is the ceiling"): simulated seconds
per wall second of the scene alone, no ROS.

The scene is the paper's set-up (`SpasScene()` defaults: two arms, physics at 1 kHz, one port
channel per instrument on the abdominal wall of eq. (2), tissue surface enabled). One control
cycle = set each arm's joint velocity command, then `step(15)` (15 physics steps of 1 ms), as
the sim_bridge does in lockstep. The command is constant, 0.01·[1, −1, 1, −1, 1, −1] rad/s on
every arm, reversed at each repeat so the shafts stay near the port (each repeat is ~1 s of
simulated time). Figures per repeat: µs per physics step and the real-time factor (simulated s
per s), on the CPU clock (the scene's own work, what a dedicated core would give) and on the
wall clock (this shared machine as it was); median and spread over the repeats. The variants
below are built side by side (PyBullet clients coexist) and interleaved repeat by repeat.

The rest of its protocol: bench/README.md "bench.physics".

Run alone: `python -m bench.physics [--quick]`.
"""

from __future__ import annotations

import cProfile
import time

import numpy as np

from bench.harness import (
    GroupRun,
    fmt,
    fmt_spread,
    group_main,
    summaries,
    target_text,
)

QDOT_RAD_S = 0.01 * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
STEPS_PER_CYCLE = 15
TARGET_RTF_COMPOSED = 10.0
TARGET_RTF_PROCESSES = 3.0
"""The old lockstep targets for exp4 (composed; one process per node)."""
CLOCKS = ("cpu", "wall")


def _settings(quick: bool) -> dict:
    if quick:
        return {"repeats": 3, "cycles_per_repeat": 7, "profile_cycles": 20}
    return {"repeats": 15, "cycles_per_repeat": 67, "profile_cycles": 200}


def _readout(scene) -> None:
    for arm in range(1, scene.arm_count + 1):
        scene.joint_state(arm)
        scene.wrench_raw(arm)
        scene.abdominal_force(arm)
        scene.tip_contact(arm)
        scene.tip_force(arm)
    scene.true_fulcrum()


def cycles(scene, n_cycles: int, sign: float, readout: bool = False,
           engine_only: bool = False) -> None:
    """`n_cycles` control cycles: command every arm, step 15 (module docstring)."""
    import pybullet as p

    qdot = sign * QDOT_RAD_S
    for _ in range(n_cycles):
        for arm in range(1, scene.arm_count + 1):
            scene.set_joint_velocity_command(arm, qdot)
        if engine_only:
            for _ in range(STEPS_PER_CYCLE):
                p.stepSimulation(physicsClientId=scene._client)
        else:
            scene.step(STEPS_PER_CYCLE)
        if readout:
            _readout(scene)


def measure(scene, repeats: int, cycles_per_repeat: int, first: int = 0, warm_up: bool = True,
            **kw) -> dict:
    """Per repeat: µs per physics step and real-time factor on the CPU and wall clocks (as in
    bench.harness), raw ("samples") and summarised. Repeat r commands the sign (−1)^(first + r).
    """
    if warm_up:
        cycles(scene, 2, 1.0, **kw)
    us: dict = {"cpu": [], "wall": []}
    rtf: dict = {"cpu": [], "wall": []}
    steps = cycles_per_repeat * STEPS_PER_CYCLE
    sim_s = steps * scene.dt_s
    for r in range(first, first + repeats):
        t0, c0 = time.perf_counter_ns(), time.process_time_ns()
        cycles(scene, cycles_per_repeat, -1.0 if r % 2 else 1.0, **kw)
        c1, t1 = time.process_time_ns(), time.perf_counter_ns()
        for clock, ns in (("cpu", c1 - c0), ("wall", t1 - t0)):
            us[clock].append(ns / steps / 1e3)
            rtf[clock].append(sim_s / (ns / 1e9))
    return {"us_per_step": summaries(us), "rtf": summaries(rtf), "sim_s_per_repeat": sim_s,
            "samples": {"us_per_step": us, "rtf": rtf}}


def profile(scene, n_cycles: int, top: int = 10) -> list[dict]:
    """The `top` functions by own time over `n_cycles` ceiling cycles, per physics step."""
    prof = cProfile.Profile(time.process_time_ns, 1e-9)  # CPU clock, as the figures
    prof.enable()
    cycles(scene, n_cycles, 1.0)
    prof.disable()
    entries = [e for e in prof.getstats() if "Profiler" not in str(e.code)]
    steps = n_cycles * STEPS_PER_CYCLE
    total = sum(e.inlinetime for e in entries)
    rows = []
    for e in sorted(entries, key=lambda e: -e.inlinetime)[:top]:
        code = e.code
        if isinstance(code, str):  # a C function: "<built-in method pybullet.stepSimulation>"
            where = code
        else:
            where = (f"{code.co_filename.rsplit('/', 2)[-2]}/{code.co_filename.rsplit('/', 1)[-1]}"
                     f" {code.co_qualname}")
        rows.append({"function": where, "calls_per_step": e.callcount / steps,
                     "us_per_step": e.inlinetime / steps * 1e6, "share": e.inlinetime / total})
    return rows


def run(quick: bool = False) -> dict:
    from spas_sim.scene import SpasScene

    s = _settings(quick)
    grp = GroupRun("physics", quick, {**s, "steps_per_cycle": STEPS_PER_CYCLE,
                                      "qdot_rad_s": QDOT_RAD_S.tolist()})
    variants = (
        ("ceiling", "ceiling: command + `step(15)` per cycle", {}, {}),
        ("readout", "+ readout of every sample (no conversion)", {}, {"readout": True}),
        ("tissue_contact", "tissue contact (tissue.depth 0.10 m: arm 2's tip 5 mm in)",
         {"tissue": {"depth": 0.10}}, {}),
        ("engine_only", "engine only: `p.stepSimulation` ×15 per cycle", {},
         {"engine_only": True}),
    )
    scenes, rows = {}, []
    try:
        for key, _, config, _ in variants:
            t0 = time.perf_counter()
            scenes[key] = SpasScene(config)
            grp.data[key] = {"build_s": time.perf_counter() - t0}
        grp.data["tissue_contact_at_start"] = [scenes["tissue_contact"].tip_contact(a)
                                               for a in (1, 2)]
        # Interleaved: one repeat of each variant in turn (see bench.harness).
        samples: dict = {key: {"us_per_step": {c: [] for c in CLOCKS},
                               "rtf": {c: [] for c in CLOCKS}} for key in scenes}
        for r in range(s["repeats"]):
            for key, _, _, kw in variants:
                one = measure(scenes[key], 1, s["cycles_per_repeat"], first=r, warm_up=r == 0,
                              **kw)
                grp.data[key]["sim_s_per_repeat"] = one["sim_s_per_repeat"]
                for q in ("us_per_step", "rtf"):
                    for c in CLOCKS:
                        samples[key][q][c] += one["samples"][q][c]
        grp.data["profile"] = profile(scenes["ceiling"], s["profile_cycles"])
        grp.data["port_force_n_at_end"] = [
            float(np.linalg.norm(scenes["ceiling"].abdominal_force(a))) for a in (1, 2)]
    finally:
        for scene in scenes.values():
            scene.close()
    for key, label, _, _ in variants:
        merged = {q: summaries(samples[key][q]) for q in ("us_per_step", "rtf")}
        grp.data[key].update(merged)
        u, r = merged["us_per_step"], merged["rtf"]
        med, iqr, _ = fmt_spread(u["cpu"])
        wmed, _, wrng = fmt_spread(u["wall"])
        rtf_cpu, rtf_wall = r["cpu"], r["wall"]
        rows.append([label, med, iqr, wmed, wrng, target_text(u["cpu"]["median"]),
                     fmt(rtf_cpu["median"]), f"{fmt(rtf_cpu['q1'])}–{fmt(rtf_cpu['q3'])}",
                     fmt(rtf_wall["median"]), f"{fmt(rtf_wall['min'])}–{fmt(rtf_wall['max'])}",
                     fmt(rtf_cpu["median"] / TARGET_RTF_COMPOSED)])
    grp.table("Physics alone, two arms at 1 kHz with port and tissue, 15 steps per cycle",
              ["variant", "CPU µs/step median", "CPU IQR", "wall µs/step median",
               "wall min–max", "step ≤ 100 µs", "real-time factor (CPU) median", "IQR",
               "real-time factor (wall) median", "wall min–max", "÷ 10× target (CPU)"], rows,
              f"{s['repeats']} repeats of {s['cycles_per_repeat']} cycles "
              f"({s['cycles_per_repeat'] * STEPS_PER_CYCLE} physics steps, "
              f"{grp.data['ceiling']['sim_s_per_repeat']:.3f} s simulated) per variant, the "
              "variants interleaved repeat by repeat; real-time factor = simulated s / s of one "
              "repeat, on the CPU clock (the scene's own work: what a dedicated core gives) and "
              "on the wall clock (this shared machine as it was).")
    ceil = grp.data["ceiling"]["us_per_step"]["cpu"]["median"]
    engine = grp.data["engine_only"]["us_per_step"]["cpu"]["median"]
    cycle_ms = ceil * STEPS_PER_CYCLE / 1e3
    budget = {f"{int(t)}x": STEPS_PER_CYCLE / t - cycle_ms
              for t in (TARGET_RTF_COMPOSED, TARGET_RTF_PROCESSES)}
    grp.data["budget_ms_per_cycle"] = budget
    grp.data["engine_share"] = engine / ceil
    grp.notes.append(
        f"one 15 ms cycle of physics costs {fmt(cycle_ms)} ms of CPU, so at the lockstep "
        f"targets everything else in the graph (messages, nodes, executor) has "
        f"{fmt(budget['10x'])} ms per cycle for 10× real time (1.5 ms − physics) and "
        f"{fmt(budget['3x'])} ms for 3× (5 ms − physics), if it all ran on one core.")
    rtf = grp.data["ceiling"]["rtf"]
    grp.headlines.append(
        f"physics ceiling (two arms, port + tissue, no ROS): {fmt(rtf['cpu']['median'])}× real "
        f"time on the CPU clock ({fmt(ceil)} µs per 1 ms step; {fmt(rtf['wall']['median'])}× "
        f"on the wall clock of this shared machine). The 10× composed lockstep target is "
        f"{'above' if rtf['cpu']['median'] < TARGET_RTF_COMPOSED else 'within'} the physics "
        f"alone ({fmt(cycle_ms)} ms of physics per 15 ms cycle vs a 1.5 ms budget); 3× leaves "
        f"{fmt(budget['3x'])} ms per cycle for the graph (on the physics' core).")
    glue = ceil - engine
    grp.data["glue_us_per_step"] = glue
    grp.headlines.append(
        f"PyBullet's stepSimulation is {fmt(engine)} µs ({100 * engine / ceil:.0f} %) of the "
        f"step; the scene's Python around it (servo, readout, port, tissue, sensor) is the "
        f"other {fmt(glue)} µs, {fmt(glue / engine)}× stepSimulation (the glue target: "
        f"≤ 1×, {'met' if glue <= engine else 'missed'}).")
    grp.notes.append(
        f"PyBullet's stepSimulation is {fmt(engine)} µs of the {fmt(ceil)} µs step "
        f"({100 * engine / ceil:.0f} %); the rest is the scene's Python per step (servo, "
        "state readout, port model of eq. (2), tissue, sensor model).")
    prof_rows = [[r["function"], fmt(r["calls_per_step"]), fmt(r["us_per_step"]),
                  f"{100 * r['share']:.1f} %"] for r in grp.data["profile"]]
    grp.table(f"Where the ceiling's step goes: cProfile over {s['profile_cycles']} cycles, top "
              "10 by own time", ["function", "calls per step", "own µs per step (profiled)",
                                 "share of profiled time"], prof_rows,
              "Profiled on the CPU clock. cProfile adds its overhead to every Python call, so "
              "the Python shares are inflated relative to the unprofiled step; C calls into "
              "PyBullet show as built-in methods.")
    return grp.result()


def main(argv=None) -> int:
    return group_main("physics", __doc__, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
