"""Growth with the number of arms: the scene's step cost with 1, 2 and 4 arms,
each arm count in its own process (so the peak RSS is per arm count), no ROS.

Per arm count: the physics ceiling's cycle of bench.physics (command every arm, `step(15)`,
constant 0.01·[1, −1, 1, −1, 1, −1] rad/s reversed at each repeat), µs per physics step and
real-time factor, and the same world stepped by PyBullet alone (`engine only`).

The rest of its protocol: bench/README.md "bench.growth".

Run alone: `python -m bench.growth [--quick]`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.harness import (
    GroupRun,
    finish,
    fmt,
    fmt_plus,
    fmt_spread,
    group_parser,
    peak_rss_mib,
    platform_module,
    summaries,
    summary,
    target_text,
)

ARM_COUNTS = (1, 2, 4)
CLOCKS = ("cpu", "wall")
REPO = Path(__file__).resolve().parent.parent


def _settings(quick: bool) -> dict:
    if quick:
        return {"rounds": 1, "repeats_per_round": 3, "cycles_per_repeat": 7}
    return {"rounds": 3, "repeats_per_round": 5, "cycles_per_repeat": 67}


def platform_config(arm_count: int) -> dict:
    """Scene config of the first `arm_count` arms of the platform in use, bases and start
    joints given explicitly (the scene's defaults, so every arm count builds the same way)."""
    load_platform = platform_module().load_platform

    arms = list(load_platform().arms.values())[:arm_count]
    return {"sim": {"arm_count": arm_count,
                    "base_poses": [a.T_world_base.tolist() for a in arms],
                    "start_q": [a.q_start.tolist() for a in arms]}}


def four_arm_platform(out_dir: Path) -> tuple[Path, dict]:
    """(platform file of 4 arms written into out_dir, facts for the report)."""
    from spas_sim import make_urdf
    load_platform = platform_module().load_platform
    write_turned_copies = platform_module().write_turned_copies
    from spas_sim.scene import URDF_DIR

    path = write_turned_copies(out_dir)
    bases = [a.T_world_base for a in load_platform(path).arms.values()]
    facts = {"make_urdf_reproduces_arm1":
             make_urdf.arm_urdf(1) == (URDF_DIR / "arm1.urdf").read_text(),
             "base_positions_m": [np.round(T[:3, 3], 4).tolist() for T in bases]}
    return path, facts


def run_case(arm_count: int, quick: bool) -> dict:
    """One arm count, measured in this process (the child side)."""
    from unittest import mock

    from bench.physics import measure
    from spas_sim import scene as scene_module
    PLATFORM_ENV = platform_module().PLATFORM_ENV

    s = _settings(quick)
    rss0 = peak_rss_mib()
    with tempfile.TemporaryDirectory(prefix="spas-bench-platform-") as tmp:
        facts: dict = {}
        env = {}
        if arm_count > 2:
            if arm_count != 4:
                raise ValueError(f"arm_count: 1, 2 or 4 arms, got {arm_count}")
            path, facts = four_arm_platform(Path(tmp))
            env = {PLATFORM_ENV: str(path)}
        with mock.patch.dict(os.environ, env):
            config = platform_config(arm_count)
            t0 = time.perf_counter()
            scene = scene_module.SpasScene(config)
            build_s = time.perf_counter() - t0
    try:
        facts["port_force_n_at_start"] = [round(float(np.linalg.norm(scene.abdominal_force(a))),
                                                3) for a in range(1, arm_count + 1)]
        facts["shaft_to_fulcrum_m"] = []
        F = np.asarray(scene.true_fulcrum())
        for a in range(1, arm_count + 1):
            T = scene.frame_pose(a, "ft_sensor")
            r = F - T[:3, 3]
            facts["shaft_to_fulcrum_m"].append(
                round(float(np.linalg.norm(r - (r @ T[:3, 2]) * T[:3, 2])), 5))
        full, engine = _empty(), _empty()
        for r in range(s["repeats_per_round"]):  # scene and engine-only interleaved
            for out, kw in ((full, {}), (engine, {"engine_only": True})):
                one = measure(scene, 1, s["cycles_per_repeat"], first=r, warm_up=r == 0, **kw)
                _extend(out, one["samples"])
    finally:
        scene.close()
    return {"arm_count": arm_count, "build_s": build_s, "scene": full, "engine_only": engine,
            "peak_rss_mib": round(peak_rss_mib(), 1), "peak_rss_before_scene_mib": round(rss0, 1),
            "facts": facts}


def _empty() -> dict:
    return {q: {c: [] for c in CLOCKS} for q in ("us_per_step", "rtf")}


def _extend(into: dict, samples: dict) -> None:
    for q, by_clock in samples.items():
        for c, values in by_clock.items():
            into[q][c] += values


def _child(arm_count: int, quick: bool) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = Path(f.name)
    try:
        cmd = [sys.executable, "-m", "bench.growth", "--case", str(arm_count),
               "--case-output", str(out)] + (["--quick"] if quick else [])
        proc = subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
        if proc.returncode != 0:
            raise RuntimeError(f"bench.growth --case {arm_count} failed:\n{proc.stderr}")
        return json.loads(out.read_text())
    finally:
        out.unlink(missing_ok=True)


def run(quick: bool = False) -> dict:
    s = _settings(quick)
    grp = GroupRun("growth", quick, {**s, "arm_counts": list(ARM_COUNTS), "steps_per_cycle": 15})
    # Rounds of one process per arm count (1, 2, 4, 1, 2, 4, ...): the machine's load drifts
    # over minutes, so each arm count samples it at several times.
    runs: dict = {n: [] for n in ARM_COUNTS}
    for _ in range(s["rounds"]):
        for n in ARM_COUNTS:
            runs[n].append(_child(n, quick))
    cases = {}
    for n, rs in runs.items():
        scene, engine = _empty(), _empty()
        for r in rs:
            _extend(scene, r["scene"])
            _extend(engine, r["engine_only"])
        cases[n] = {"scene": {q: summaries(v) for q, v in scene.items()},
                    "engine_only": {q: summaries(v) for q, v in engine.items()},
                    "build_s": summary([r["build_s"] for r in rs]),
                    "peak_rss_mib": max(r["peak_rss_mib"] for r in rs),
                    "peak_rss_before_scene_mib": max(r["peak_rss_before_scene_mib"] for r in rs),
                    "facts": rs[0]["facts"], "processes": len(rs)}
    grp.data["cases"] = {str(n): c for n, c in cases.items()}
    one = cases[1]["scene"]["us_per_step"]["cpu"]["median"]
    rows = []
    for n, c in cases.items():
        u, e = c["scene"]["us_per_step"], c["engine_only"]["us_per_step"]
        med, iqr, _ = fmt_spread(u["cpu"])
        wmed, _, wrng = fmt_spread(u["wall"])
        rows.append([str(n), med, iqr, wmed, wrng, fmt(u["cpu"]["median"] / n),
                     fmt(u["cpu"]["median"] / one), target_text(u["cpu"]["median"]),
                     fmt(e["cpu"]["median"]), fmt(c["scene"]["rtf"]["cpu"]["median"]),
                     fmt(c["build_s"]["median"]), fmt(c["peak_rss_mib"])])
    xs = np.array(ARM_COUNTS, dtype=float)
    ys = [cases[n]["scene"]["us_per_step"]["cpu"]["median"] for n in ARM_COUNTS]
    ye = [cases[n]["engine_only"]["us_per_step"]["cpu"]["median"] for n in ARM_COUNTS]
    slope, intercept = np.polyfit(xs, ys, 1)
    e_slope, e_intercept = np.polyfit(xs, ye, 1)
    grp.data["fit"] = {"us_per_arm": float(slope), "us_fixed": float(intercept),
                       "engine_us_per_arm": float(e_slope), "engine_us_fixed": float(e_intercept)}
    repeats = s["rounds"] * s["repeats_per_round"]
    grp.table("Scene step cost against the number of arms, CPU µs per physics step",
              ["arms", "CPU µs/step median", "CPU IQR", "wall µs/step median", "wall min–max",
               "µs per arm", "× 1 arm", "step ≤ 100 µs", "engine only µs/step",
               "real-time factor (CPU)", "scene build s", "peak RSS MiB"], rows,
              f"{repeats} repeats of {s['cycles_per_repeat']} cycles × 15 steps per arm count, "
              f"in {s['rounds']} rounds of one process per arm count (1, 2, 4, 1, 2, 4, …); "
              "scene and engine-only repeats interleaved. Peak RSS: the largest of the arm "
              f"count's processes. Linear fit of the medians: {fmt(slope)} µs per arm "
              f"{fmt_plus(intercept)} µs (PyBullet alone: {fmt(e_slope)} µs per arm "
              f"{fmt_plus(e_intercept)} µs).")
    per = "/".join(fmt(cases[n]["scene"]["us_per_step"]["cpu"]["median"]) for n in ARM_COUNTS)
    rtfs = "/".join(fmt(cases[n]["scene"]["rtf"]["cpu"]["median"]) for n in ARM_COUNTS)
    grp.headlines.append(
        f"scene step cost is linear in the arms: {fmt(slope)} µs per arm "
        f"{fmt_plus(intercept)} µs; {'/'.join(map(str, ARM_COUNTS))} arms: {per} µs per step, "
        f"{rtfs}× real time (CPU clock); peak RSS "
        f"{'/'.join(fmt(cases[n]['peak_rss_mib']) for n in ARM_COUNTS)} MiB.")
    f4 = cases[4]["facts"]
    grp.notes.append(
        "4 arms: arms 3 and 4 are arms 1 and 2 with bases turned by π about F's vertical "
        f"(bases at {f4['base_positions_m'][2]} and {f4['base_positions_m'][3]} m), URDFs "
        "generated by make_urdf into a temporary directory; make_urdf reproduces the shipped "
        f"arm1.urdf: {f4['make_urdf_reproduces_arm1']}. Shaft-to-F distance at start per arm "
        f"(m): {f4['shaft_to_fulcrum_m']}; port force at start (N): "
        f"{f4['port_force_n_at_start']}.")
    return grp.result()


def main(argv=None) -> int:
    ap = group_parser("growth", __doc__)
    ap.add_argument("--case", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--case-output", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.case is not None:  # child: one arm count, JSON to --case-output
        args.case_output.write_text(json.dumps(run_case(args.case, args.quick)))
        return 0
    return finish(run(args.quick), args)


if __name__ == "__main__":
    raise SystemExit(main())
