"""Run the benchmark suite: every built group of `bench.GROUPS`, each in its own process (so
each group's peak RSS is its own), then list the planned groups. `make bench` runs this.

    python -m bench.run            full run, writes bench/results.json and bench/RESULTS.md
    python -m bench.run --quick    smoke run (seconds), prints only (unless --results PATH)
    python -m bench.run --only components,physics
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from bench import GROUPS, group
from bench.harness import first_paragraph

REPO = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.run", description=first_paragraph(__doc__))
    ap.add_argument("--quick", action="store_true",
                    help="smoke run of every group (seconds); writes nothing unless --results")
    ap.add_argument("--only", default="",
                    help="comma-separated groups to run (default: all built ones)")
    ap.add_argument("--results", type=Path, default=None,
                    help="results JSON every group merges into (default for a full run: "
                         "bench/results.json; RESULTS.md is written beside it)")
    args = ap.parse_args(argv)
    try:
        chosen = ([group(n.strip()) for n in args.only.split(",") if n.strip()]
                  if args.only else list(GROUPS))
    except ValueError as e:
        ap.error(str(e))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}
    failed, t0 = [], time.perf_counter()
    for g in chosen:
        if g.module is None:
            print(f"== {g.name}: not built yet ({g.issue_items}; waits for "
                  f"{g.waits_for})\n", flush=True)
            continue
        cmd = [sys.executable, "-m", g.module] + (["--quick"] if args.quick else [])
        if args.results is not None:
            cmd += ["--results", str(args.results.resolve())]
        print(f"== {g.name}: {' '.join(cmd[1:])}", flush=True)
        t = time.perf_counter()
        rc = subprocess.run(cmd, cwd=REPO, env=env).returncode
        print(f"== {g.name}: exit {rc}, {time.perf_counter() - t:.1f} s\n", flush=True)
        if rc != 0:
            failed.append(g.name)
    built = [g for g in chosen if g.module is not None]
    print(f"bench: {len(built) - len(failed)} of {len(built)} built groups done in "
          f"{time.perf_counter() - t0:.1f} s" + (f"; FAILED: {', '.join(failed)}" if failed
                                                 else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
