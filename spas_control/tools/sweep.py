"""spas-sweep: many lockstep runs of one scenario over a grid and/or random sample of `--set`
overrides and a list of seeds, on dask.distributed (docs/sweeps.md).

    spas-sweep SPEC.yaml [--workers N | --scheduler tcp://HOST:PORT] [--output DIR] [--list]

Each run is a `spas-launch --lockstep` subprocess on a worker (its own ROS domain, localhost
discovery), scored by `spas-analyze --json`. Writes OUTPUT/sweep.json (every run), sweep.md
(per group: mean / worst / std of the Table III metrics, the exp4 goals), heatmap.png and
boxplots.png; OUTPUT/runs/<key>/ holds each finished run (the cache: a rerun skips it).
Exit 0 every run finished; 1 some failed (recorded, the sweep went on); 2 a bad spec or
scenario (named, nothing run); 130 interrupted (what finished is kept).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from spas_control.tools import number_type

EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    from spas_control.sweep.spec import KEYS

    keys = "\n".join(f"  {k:<10} {v}" for k, v in KEYS.items())
    p = argparse.ArgumentParser(
        prog="spas-sweep", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a scenario over a grid / random sample of overrides and seeds, each "
                    "run a lockstep spas-launch subprocess on a dask.distributed worker; "
                    "summarise the Table III metrics per group against the exp4 goals.",
        epilog=f"spec keys (docs/sweeps.md):\n{keys}\n\nexamples:\n"
               "  spas-sweep config/sweeps/exp4_seeds.yaml --workers 2\n"
               "  dask scheduler --port 8786 & dask worker tcp://127.0.0.1:8786 --nthreads 1 &\n"
               "  spas-sweep config/sweeps/generality.yaml --scheduler tcp://127.0.0.1:8786")
    p.add_argument("spec", metavar="SPEC", help="sweep spec YAML (config/sweeps/*.yaml)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=number_type(1, kind=int), metavar="N",
                       help="LocalCluster worker processes, one thread each (default: one "
                            f"per CPU, {os.cpu_count()} here)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="a running dask scheduler instead of a LocalCluster (its workers "
                            "need this Python environment and OUTPUT at the same path)")
    p.add_argument("--output", metavar="DIR", help="output directory (overrides the spec's)")
    p.add_argument("--list", action="store_true",
                   help="validate and list the runs (cached or not), run nothing")
    return p


def progress_line(r: dict, done: int, total: int) -> str:
    m = r.get("metrics") or {}
    head = f"[{done}/{total}] {r['group_label']}, seed {r['seed']}: {r['status']}"
    wall = f" ({r['wall_s']:.1f} s)" if r.get("wall_s") is not None else ""
    if r["status"] != "ok":
        return f"{head}{wall}: {r['reason']}"

    def f(k, d=2):
        return "n/a" if m.get(k) is None else f"{m[k]:.{d}f}"

    return (f"{head}{wall}: peak |F_H| {f('peak_sensor')} N, steady {f('steady_sensor')} N, "
            f"error end {f('error_end', 1)} mm")


def write_outputs(out: Path, spec, results: list[dict], info: dict) -> list[Path]:
    """sweep.json (atomic), sweep.md, heatmap.png, boxplots.png."""
    from spas_control.sweep import summary

    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "sweep.json.tmp"
    slim = [{k: v for k, v in r.items() if k not in ("analysis", "scenario_data")}
            for r in results]
    tmp.write_text(json.dumps({**info, "runs": slim}, indent=1))
    os.replace(tmp, out / "sweep.json")
    n_ok = sum(r["status"] == "ok" for r in results)
    header = [f"# Sweep {spec.source}", "",
              f"scenario {spec.scenario}, layout {spec.layout}, code {info['code_version']}; "
              f"{len(results)} runs: {n_ok} ok, {len(results) - n_ok} not, "
              f"{sum(bool(r.get('cached')) for r in results)} from the cache; "
              f"wall time {info['wall_s']:.1f} s on {info['executor']}"]
    (out / "sweep.md").write_text(summary.markdown(header, results))
    written = [out / "sweep.json", out / "sweep.md"]
    h = spec.heatmap
    for path in (summary.heatmap(results, h["metric"], h["x"], h["y"], out / "heatmap.png"),
                 summary.boxplots(results, out / "boxplots.png")):
        if path is not None:
            written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from spas_control.launch.schema import ScenarioError
    from spas_control.sweep import executor, runs
    from spas_control.sweep import spec as spec_mod

    try:
        spec = spec_mod.load_spec(args.spec)
        out = Path(args.output or spec.output).expanduser().resolve()
        tasks = runs.make_tasks(spec.scenario, spec_mod.expand(spec), spec.layout, out,
                                spec.keep_bags, spec.timeout_s)
    except (spec_mod.SpecError, ScenarioError) as exc:
        print(f"spas-sweep: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    hits = sum(runs.cached(out, t["key"]) is not None for t in tasks)
    print(f"spas-sweep: {len(tasks)} runs of {spec.scenario} ({spec.layout}), {hits} cached, "
          f"{len(tasks) - hits} to run; output {out}", flush=True)
    if args.list:
        try:
            for t in tasks:
                hit = "cached" if runs.cached(out, t["key"]) else "to run"
                print(f"  {t['key']}  {t['group_label']}, seed {t['seed']}: {hit}")
        except BrokenPipeError:  # `spas-sweep --list ... | head`
            sys.stdout = open(os.devnull, "w")
        return 0
    where = (args.scheduler or f"LocalCluster, {args.workers or os.cpu_count()} workers"
             if hits < len(tasks) else "nothing to run (all cached)")
    info = {"spec": spec.source, "scenario": spec.scenario, "layout": spec.layout,
            "code_version": runs.code_version(), "executor": where}
    started = time.monotonic()

    def report(r, done, total):
        print(progress_line(r, done, total), flush=True)

    status = 0
    try:
        with executor.Pool(args.workers, args.scheduler) as pool:
            results = executor.execute_runs(pool, tasks, out, report)
    except executor.Interrupted as exc:
        results, status = exc.results, EXIT_INTERRUPTED
        print(f"spas-sweep: interrupted: {len(results)} of {len(tasks)} runs kept; rerun to "
              "resume", file=sys.stderr)
    except executor.SchedulerError as exc:
        print(f"spas-sweep: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    info["wall_s"] = time.monotonic() - started
    for path in write_outputs(out, spec, results, info):
        print(f"spas-sweep: wrote {path}")
    failed = [r for r in results if r["status"] != "ok"]
    if failed and not status:
        print(f"spas-sweep: {len(failed)} run(s) failed (sweep.md lists them)", file=sys.stderr)
        status = EXIT_FAILED
    return status


if __name__ == "__main__":
    raise SystemExit(main())
