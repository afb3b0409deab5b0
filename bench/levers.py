"""What each speed lever bought: exp4 in lockstep, recording, run on clean snapshots of the
commits where the levers landed, each with the launcher of its own commit.

Each lever is a commit (and the layout flags of its row): its tree is extracted with
`git archive <commit> | tar -x -C <tmp>` (then byte-compiled, so no run pays the compile) and
run with PYTHONPATH=<tmp>, this venv, the same launcher CLI as a user would:
`python -m spas_control.launch.cli exp4 --lockstep --bag <tmp bag> --duration D [flags]`.
The old code is not instrumented; the figures come from outside:

The rest of its protocol: bench/README.md "bench.levers".

Run alone: `python -m bench.levers [--quick] [--levers KEY,KEY]`.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.harness import GroupRun, finish, fmt, group_parser, summary

REPO = Path(__file__).resolve().parent.parent
PERIOD_S = 0.015
LEVERS = (
    ("baseline", "cd6d11c", [], "baseline: one process per node (the old default)"),
    ("baseline_stack", "cd6d11c", ["--stack-composed"],
     "baseline with --stack-composed (bridge, recorder, stack: 3 processes)"),
    ("raw_part_stack", "8a4e2f6", ["--stack-composed"],
     "raw CDR on the compensators, detectors, estimator, trajectory generators, controllers "
     "and safety monitor; servo and port glue in floats (3 processes, the old layout)"),
    ("layout_stack", "295dc91", [],
     "end of run one sample, recorder in the stack, --layout stack the default"),
    ("raw_all", "c6c1944", [], "raw CDR on every node (the experiment the last)"),
    ("glue", "7151544", [], "physics glue: the scene's per-step Python in floats"),
    ("no_sim_time", "555bd3a", [], "no node runs with use_sim_time"),
    ("kalman", "53c4a53", [], "Kalman fusion without filterpy/scipy"),
    ("head", "HEAD", [], "HEAD"),
)
_TIMINGS = re.compile(r"run ([0-9.]+) s for ([0-9.]+) s simulated \(([0-9.]+)x real time\)")


def _settings(quick: bool) -> dict:
    if quick:
        return {"rounds": 1, "short_s": 0.6, "long_s": 1.5}
    return {"rounds": 2, "short_s": 1.5, "long_s": 9.0}


# ------------------------------------------------------------------------------ the probe


def _probe(domain: int, out_path: str) -> None:
    """The subscription-count probe (a process of its own): polls until SIGTERM, then writes
    {topic: largest count_subscribers seen}."""
    import rclpy
    from rclpy.node import Node

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("bench_levers_probe", context=ctx)
    from spas_msgs_py import topics

    names = {t.name for t in topics.topic_table(2)} | {"/clock"}
    peak: dict[str, int] = {}
    print("ready", flush=True)
    while not stop:
        try:
            names |= {n for n, _ in node.get_topic_names_and_types()}
            for name in names:
                peak[name] = max(peak.get(name, 0), node.count_subscribers(name))
        except Exception:  # noqa: BLE001 - the graph can change under a query; try again
            pass
        time.sleep(0.5)
    Path(out_path).write_text(json.dumps(peak))
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


# ------------------------------------------------------------------------------- one run


def _snapshot(commit: str, root: Path) -> tuple[str, Path]:
    """(short hash, tree) of a clean snapshot of `commit`, byte-compiled."""
    short = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", commit],
                           capture_output=True, text=True, check=True).stdout.strip()
    tree = root / short
    if not tree.exists():
        tree.mkdir(parents=True)
        archive = subprocess.Popen(["git", "-C", str(REPO), "archive", short],
                                   stdout=subprocess.PIPE)
        subprocess.run(["tar", "-x", "-C", str(tree)], stdin=archive.stdout, check=True)
        archive.wait()
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree)],
                       capture_output=True)
    return short, tree


def _messages(bag: Path) -> dict[str, int]:
    from spas_control.analysis.bag import read_raw_messages

    counts: dict[str, int] = {}
    for topic, _t, _data in read_raw_messages(bag).messages:
        counts[topic] = counts.get(topic, 0) + 1
    return counts


def run_snapshot(tree: Path, flags: list, duration: float, tmp: Path) -> dict:
    """One launcher run of a snapshot, with the probe: CPU and wake-ups (rusage of the waited
    descendants), the launcher's timings, subscriptions per topic, messages per topic."""
    import domain_coordinator

    bag, run_dir = tmp / "bag", tmp / "run"
    probe_out = tmp / "probe.json"
    with domain_coordinator.domain_id() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONUNBUFFERED": "1"}
        probe = subprocess.Popen([sys.executable, "-m", "bench.levers", "--probe", str(domain),
                                  str(probe_out)], cwd=REPO, stdout=subprocess.PIPE, text=True,
                                 env={**env, "PYTHONPATH": str(REPO)})
        probe.stdout.readline()  # "ready": the probe is on the graph before the run starts
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "spas_control.launch.cli", "exp4",
                               "--lockstep", "--duration", f"{duration:g}", "--bag", str(bag),
                               "--run-dir", str(run_dir), *flags],
                              cwd=tree, env={**env, "PYTHONPATH": str(tree)},
                              capture_output=True, text=True, timeout=600 + 60 * duration)
        wall = time.monotonic() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        probe.send_signal(signal.SIGTERM)  # waited for after the rusage: not in the figures
        probe.wait(timeout=30)
    out = {"exit_code": proc.returncode, "wall_s": wall,
           "cpu_s": (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime),
           "nvcsw": ru1.ru_nvcsw - ru0.ru_nvcsw}
    text = proc.stdout + proc.stderr
    m = _TIMINGS.search(text)
    if m:
        out["run_s"], out["sim_s"], out["rtf"] = (float(g) for g in m.groups())
    else:
        out["sim_s"], out["rtf"] = duration, None
    out["cycles"] = out["sim_s"] / PERIOD_S
    out["completed"] = proc.returncode == 0 and m is not None
    if not out["completed"]:
        out["reason"] = " | ".join(text.strip().splitlines()[-3:])
    out["subscribers"] = json.loads(probe_out.read_text()) if probe_out.exists() else {}
    out["messages"] = _messages(bag) if bag.exists() else {}
    return out


def deliveries_per_cycle(rec: dict) -> tuple[float, dict]:
    """Σ over the bag's topics of messages per cycle × subscriptions; and per topic. Cycles:
    the bag's /clock messages (one per sample), else the launcher's simulated s / 15 ms."""
    cycles = rec["messages"].get("/clock") or rec["cycles"]
    per = {}
    for topic, n in rec["messages"].items():
        subs = rec["subscribers"].get(topic, 0)
        if subs:
            per[topic] = n / cycles * subs
    return sum(per.values()), per


# ------------------------------------------------------------------------------- the group


def run(quick: bool = False, only: list[str] | None = None) -> dict:
    s = _settings(quick)
    levers = [lv for lv in LEVERS if not only or lv[0] in only]
    grp = GroupRun("levers", quick, {**s, "scenario": "exp4", "recording": True,
                                     "levers": [lv[0] for lv in levers]})
    runs: dict = {lv[0]: [] for lv in levers}
    with tempfile.TemporaryDirectory(prefix="spas-bench-levers-") as tmp:
        root = Path(tmp)
        trees = {lv[0]: _snapshot(lv[1], root / "trees") for lv in levers}
        for r in range(s["rounds"]):
            for key, _commit, flags, _label in levers:
                short, tree = trees[key]
                pair = {}
                for which in ("short", "long"):
                    work = root / f"{key}-{r}-{which}"
                    work.mkdir()
                    pair[which] = run_snapshot(tree, flags, s[f"{which}_s"], work)
                runs[key].append(pair)
                lg = pair["long"]
                print(f"  levers round {r + 1}/{s['rounds']} {key} ({short}): "
                      f"{lg.get('rtf')}x real time, exit {lg['exit_code']}",
                      file=sys.stderr, flush=True)
    rows, data, failed = [], {}, {}
    for key, _commit, _flags, label in levers:
        short = trees[key][0]
        good = [p for p in runs[key] if p["short"]["completed"] and p["long"]["completed"]
                and p["long"]["cycles"] > p["short"]["cycles"]]
        if not good:
            reason = next((p[w].get("reason") for p in runs[key] for w in ("short", "long")
                           if not p[w]["completed"]), "no complete pair")
            failed[key] = f"failed: {reason}"
            continue
        cpu_ms = [1e3 * (p["long"]["cpu_s"] - p["short"]["cpu_s"])
                  / (p["long"]["cycles"] - p["short"]["cycles"]) for p in good]
        wakes = [(p["long"]["nvcsw"] - p["short"]["nvcsw"])
                 / (p["long"]["cycles"] - p["short"]["cycles"]) for p in good]
        rtf = [p["long"]["rtf"] for p in good]
        deliv = [deliveries_per_cycle(p["long"]) for p in good]
        data[key] = {"commit": short, "flags": flags, "label": label,
                     "cpu_ms_per_cycle": summary(cpu_ms), "rtf": summary(rtf),
                     "wakeups_per_cycle": summary(wakes),
                     "deliveries_per_cycle": summary([d for d, _ in deliv]),
                     "deliveries_per_topic": deliv[-1][1],
                     "subscribers": good[-1]["long"]["subscribers"],
                     "completed": f"{len(good)}/{len(runs[key])}"}
    base = data.get("baseline")
    for key, _commit, flags, label in levers:
        d = data.get(key)
        if d is None:
            rows.append([label, trees[key][0], " ".join(flags) or "(none)", failed[key]]
                        + [""] * 7)
            continue
        cpu, rtf = d["cpu_ms_per_cycle"], d["rtf"]
        rows.append([label, d["commit"], " ".join(flags) or "(none)",
                     f"{fmt(cpu['median'])} ({fmt(cpu['min'])}–{fmt(cpu['max'])})",
                     f"{fmt(rtf['median'])} ({fmt(rtf['min'])}–{fmt(rtf['max'])})",
                     fmt(rtf["median"] / base["rtf"]["median"]) if base else "—",
                     fmt(cpu["median"] / base["cpu_ms_per_cycle"]["median"]) if base else "—",
                     fmt(d["deliveries_per_cycle"]["median"]),
                     fmt(d["wakeups_per_cycle"]["median"]),
                     str(d["subscribers"].get("/clock", "?")), d["completed"]])
    grp.data["runs"] = runs
    grp.data.update(data)
    grp.table(f"Levers: exp4 lockstep recording on clean snapshots, CPU per 15 ms cycle from "
              f"runs of {s['short_s']:g} s and {s['long_s']:g} s",
              ["lever (cumulative)", "commit", "layout flags", "CPU ms per 15 ms cycle "
               "median (min–max)", "real-time factor (long run) median (min–max)",
               "× baseline (real-time factor)", "CPU ÷ baseline", "deliveries per cycle",
               "wake-ups per cycle (voluntary context switches)", "/clock subscriptions",
               "rounds completed"], rows,
              f"{s['rounds']} rounds, the levers interleaved. CPU and wake-ups: rusage of "
              "the launcher and every node process, the long run minus the short one per "
              "cycle (module docstring). Deliveries: Σ over the bag's topics of messages per "
              "cycle × subscriptions (a probe's largest count_subscribers), the recorder's "
              "included. Baseline: cd6d11c, one process per node.")
    if base and "head" in data:
        h = data["head"]
        grp.headlines.append(
            f"levers (exp4 lockstep recording): baseline cd6d11c one process per node "
            f"{fmt(base['cpu_ms_per_cycle']['median'])} ms of CPU per cycle, "
            f"{fmt(base['rtf']['median'])}× real time, "
            f"{fmt(base['deliveries_per_cycle']['median'])} deliveries and "
            f"{fmt(base['wakeups_per_cycle']['median'])} wake-ups per cycle; HEAD "
            f"({h['commit']}, default layout) {fmt(h['cpu_ms_per_cycle']['median'])} ms, "
            f"{fmt(h['rtf']['median'])}× ({fmt(h['rtf']['median'] / base['rtf']['median'])}× "
            f"the baseline), {fmt(h['deliveries_per_cycle']['median'])} deliveries and "
            f"{fmt(h['wakeups_per_cycle']['median'])} wake-ups per cycle.")
    return grp.result()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--probe"]:
        _probe(int(argv[1]), argv[2])
        return 0
    ap = group_parser("levers", __doc__)
    ap.add_argument("--levers", default="", metavar="KEY,KEY",
                    help="only these levers (of: " + ", ".join(lv[0] for lv in LEVERS) + ")")
    args = ap.parse_args(argv)
    only = [k.strip() for k in args.levers.split(",") if k.strip()]
    unknown = set(only) - {lv[0] for lv in LEVERS}
    if unknown:
        ap.error(f"--levers: unknown {', '.join(sorted(unknown))}")
    return finish(run(args.quick, only or None), args)


if __name__ == "__main__":
    raise SystemExit(main())
