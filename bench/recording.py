"""Growth with the number of recorded topics: exp4 in lockstep, composed on the
EventsExecutor (`spas-launch exp4 --lockstep --composed`), with a recorder node of
spas_control.nodes.recorder recording 0 (no recorder: the baseline of the same run), 1
(`/clock`), 8 (per arm joint_states, wrench_raw, wrench, joint_command) and all of the
contract's topics (`all`: every topic of spas_msgs_py.topics.topic_table(2)).

The recorder is the launcher's own node class, added to the composed launcher's executor by its
`on_start` hook (the scenario cannot choose the recorded topics; `--bag` records all), with
output to a temporary directory; it is destroyed with the graph, so its bag is finalised within
the run. Each run in a fresh worker process (bench.graph), the cases interleaved over rounds.
Figures: real-time factor (wall) and CPU s per simulated s of the run phase; the CPU per
recorded topic and cycle from a linear fit of CPU ms per cycle against the topic count.

Run alone: `python -m bench.recording [--quick]`.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from bench import graph
from bench.harness import GroupRun, finish, fmt, group_parser, summary

PERIOD_S = 0.015


def _topic_sets() -> dict[str, list[str]]:
    from spas_msgs_py import topics

    eight = [name for a in (1, 2) for name in (topics.joint_states(a), topics.wrench_raw(a),
                                                topics.wrench(a), topics.joint_command(a))]
    return {"0": [], "1": [topics.CLOCK], "8": eight, "all": ["all"]}


def _settings(quick: bool) -> dict:
    if quick:
        return {"rounds": 1, "duration_s": 0.6}
    return {"rounds": 3, "duration_s": 3.5}


def _worker(case: dict) -> dict:
    wanted = case["topics"]
    if not wanted:
        return graph.run_case(case)
    with tempfile.TemporaryDirectory(prefix="spas-bench-rec-") as tmp:

        def on_start(nodes, executor):
            from spas_control.launch.compose import parameter_overrides
            from spas_control.nodes.recorder import Recorder

            context = next(iter(nodes.values())).context
            rec = Recorder(context=context, parameter_overrides=parameter_overrides(
                {"output_dir": str(Path(tmp) / "bag"), "topics": wanted, "arms": 2,
                 "mode": "lockstep"}))
            nodes["bench_recorder"] = rec  # destroyed (bag finalised) with the graph
            executor.add_node(rec)

        record = graph.run_case(case, on_start=on_start)
        bag = Path(tmp) / "bag"
        record["bag_bytes"] = sum(f.stat().st_size for f in bag.glob("*") if f.is_file())
        record["recorded_topics"] = len(_resolved(wanted))
    return record


def _resolved(wanted: list[str]) -> list:
    from spas_control.nodes.recorder import resolve_topics

    return resolve_topics(wanted, 2) if wanted else []


def run(quick: bool = False) -> dict:
    s = _settings(quick)
    sets = _topic_sets()
    grp = GroupRun("recording", quick, {**s, "scenario": "exp4", "topic_sets": list(sets)})
    recs: dict = {k: [] for k in sets}
    for r in range(s["rounds"]):
        for key, wanted in sets.items():
            case = {"scenario": "exp4", "mode": "lockstep", "duration": s["duration_s"],
                    "composed": True, "executor": "events", "topics": wanted}
            rec = graph.spawn("bench.recording", case)
            recs[key].append(rec)
            print(f"  recording round {r + 1}/{s['rounds']} {key} topics: "
                  f"{fmt(rec['rtf'] or 0.0)}x real time, load {rec['load_before']}",
                  file=sys.stderr, flush=True)
    rows, xs, ys = [], [], []
    base_cpu = None
    for key in sets:
        done = [x for x in recs[key] if x["completed"] and x["rtf"]]
        if not done:
            rows.append([key, "failed: " + recs[key][0]["reason"], "", "", "", "", ""])
            continue
        n = len(_resolved(sets[key]))
        rtf = summary([x["rtf"] for x in done])
        cpu = summary([x["cpu_per_sim_s"] for x in done])
        cpu_ms = cpu["median"] * PERIOD_S * 1e3
        base_cpu = cpu_ms if key == "0" else base_cpu
        xs.append(n)
        ys.append(cpu_ms)
        size = summary([x.get("bag_bytes", 0) for x in done])
        grp.data[key] = {"topics": n, "rtf": rtf, "cpu_s_per_sim_s": cpu,
                         "bag_bytes": size["median"]}
        rows.append([key if key != "all" else f"all ({n})", fmt(rtf["median"]),
                     f"{fmt(rtf['min'])}–{fmt(rtf['max'])}", fmt(cpu_ms),
                     "—" if base_cpu is None or key == "0" else f"+{fmt(cpu_ms - base_cpu)}",
                     fmt(size["median"] / 2**20) if key != "0" else "—",
                     f"{len(done)}/{len(recs[key])}"])
    fit = None
    if len(xs) >= 3:
        slope, intercept = np.polyfit(np.array(xs, dtype=float), np.array(ys), 1)
        fit = {"us_per_topic_per_cycle": float(slope * 1e3), "ms_per_cycle_fixed":
               float(intercept)}
        grp.data["fit"] = fit
    grp.table("exp4 lockstep composed (EventsExecutor) against the number of recorded topics",
              ["recorded topics", "real-time factor median", "min–max", "CPU ms per 15 ms cycle",
               "CPU ms per cycle over no recorder", "bag MiB", "runs completed"], rows,
              f"{s['rounds']} rounds, interleaved, {s['duration_s']:g} s simulated each; CPU = "
              "the worker's CPU in the run phase (every node and the recorder are in it)."
              + (f" Linear fit: {fmt(fit['us_per_topic_per_cycle'])} µs of CPU per recorded "
                 f"topic per cycle + {fmt(fit['ms_per_cycle_fixed'])} ms." if fit else ""))
    if fit:
        grp.headlines.append(
            f"recording: {fmt(fit['us_per_topic_per_cycle'])} µs of CPU per recorded topic per "
            f"15 ms cycle (composed lockstep exp4, linear fit over 0/1/8/all topics); real-time "
            f"factor {fmt(grp.data['0']['rtf']['median'])}× without a recorder, "
            f"{fmt(grp.data['all']['rtf']['median'])}× recording all "
            f"{grp.data['all']['topics']} topics.")
    return grp.result()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    code = graph.worker_main(argv, _worker)
    if code is not None:
        return code
    args = group_parser("recording", __doc__).parse_args(argv)
    return finish(run(args.quick), args)


if __name__ == "__main__":
    raise SystemExit(main())
