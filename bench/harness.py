"""What every benchmark group shares: timing with repeats, robust statistics, peak memory, the
machine and versions, and the results files (bench/results.json, bench/RESULTS.md).

Timing (`time_interleaved`): a call is repeated in batches; the batch size is calibrated so that
one batch lasts about `batch_s` of wall time, then `repeats` batches are timed and each gives one
figure, µs per call (batch time / batch size). The batches of all the rows of a table are
interleaved (one batch of each row in turn, `repeats` rounds), so the other users' load spreads
over every row alike. Reported: the median over the batches and their spread, the interquartile
range (q1–q3) and min–max.

Two clocks per batch: the process's CPU time (time.process_time_ns) and wall time
(time.perf_counter_ns). Figures and target verdicts use CPU time, the benchmark's own work: on
this shared machine wall time also counts the time the process waited for a core while other
developers' jobs ran (the wall figures are reported beside them; the difference is that wait).
The garbage collector stays enabled (unlike timeit): its cost is part of a real cycle. The loop
and the closure that carries the arguments are included; the "python call" baseline of
bench.components measures exactly that overhead.

Memory: peak resident set size of the benchmark process (`getrusage(RUSAGE_SELF).ru_maxrss`,
KiB on Linux; /proc/self/status VmHWM is the same figure). Each group runs in its own process
under `bench.run`, so the figure is per group.

The rest of its protocol: bench/README.md "bench.harness".
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import resource
import sys
import time
from collections.abc import Callable
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
RESULTS_JSON = BENCH_DIR / "results.json"
SCHEMA = 1
TARGET_STEP_US = 100.0
"""The per-component target: every per-cycle step ≤ 100 µs."""


# ------------------------------------------------------------------------------------ timing


def _calibrate(fn: Callable[[], object], batch_s: float) -> int:
    """Calls of `fn` that last about `batch_s` (grown until a batch lasts batch_s/10)."""
    clock = time.perf_counter_ns
    fn()  # first call: caches, lazy imports
    number = 1
    while True:
        t0 = clock()
        for _ in range(number):
            fn()
        elapsed = clock() - t0
        if elapsed >= batch_s * 1e8 or number >= 1 << 24:
            break
        number *= 4
    return max(1, int(number * batch_s * 1e9 / max(elapsed, 1)))


def time_interleaved(fns: dict, repeats: int, batch_s: float) -> dict:
    """{key: {"cpu": [...], "wall": [...]}}: µs per call of every `fns[key]()`, one figure per
    batch, the batches interleaved: `repeats` rounds of one batch of each function in turn, so
    a burst of load from the machine's other users hits every row alike (module docstring)."""
    if repeats < 1 or batch_s <= 0.0:
        raise ValueError(f"repeats >= 1 and batch_s > 0 required, got {repeats}, {batch_s}")
    wall, cpu = time.perf_counter_ns, time.process_time_ns
    numbers = {k: _calibrate(fn, batch_s) for k, fn in fns.items()}
    out: dict = {k: {"cpu": [], "wall": []} for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            number = numbers[k]
            t0, c0 = wall(), cpu()
            for _ in range(number):
                fn()
            c1, t1 = cpu(), wall()
            out[k]["wall"].append((t1 - t0) / number / 1e3)
            out[k]["cpu"].append((c1 - c0) / number / 1e3)
    return out


def summaries(samples: dict) -> dict:
    """{"cpu": summary, "wall": summary} of a {"cpu": [...], "wall": [...]}."""
    return {clock: summary(values) for clock, values in samples.items()}


def summary(samples) -> dict:
    """median, q1, q3, min, max and n of a list of figures."""
    import numpy as np

    x = np.asarray(samples, dtype=float)
    if x.size == 0:
        raise ValueError("summary: no samples")
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return {"median": float(med), "q1": float(q1), "q3": float(q3), "min": float(x.min()),
            "max": float(x.max()), "n": int(x.size)}


def fmt(x: float, digits: int = 3) -> str:
    """`digits` significant figures, no exponent for the ranges seen here; "n/a" for a figure
    a group did not measure (None)."""
    if x is None:
        return "n/a"
    if x == 0.0 or not (abs(x) < 1e15):
        return f"{x:g}"
    from math import floor, log10

    decimals = max(0, digits - 1 - int(floor(log10(abs(x)))))
    return f"{x:.{decimals}f}"


def fmt_plus(x: float) -> str:
    """"+ 1.23" or "− 1.23": a fitted intercept written after a slope term."""
    return f"{'+' if x >= 0 else '−'} {fmt(abs(x))}"


def fmt_spread(s: dict) -> tuple[str, str, str]:
    """(median, "q1–q3", "min–max") of a `summary`, 3 significant figures."""
    return (fmt(s["median"]), f"{fmt(s['q1'])}–{fmt(s['q3'])}",
            f"{fmt(s['min'])}–{fmt(s['max'])}")


def target_text(median_us: float, target_us: float = TARGET_STEP_US) -> str:
    return "met" if median_us <= target_us else "missed"


# ------------------------------------------------------------------------------- environment


def platform_module():
    """The platform module (platform file, SPAS_PLATFORM, turned arm copies): in
    spas_description, or in spas_sim at the commits before it moved there."""
    try:
        from spas_description import platform
    except ImportError:
        from spas_sim import platform
    return platform


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, MiB (ru_maxrss is KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _proc_field(path: str, key: str) -> str:
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def machine_info() -> dict:
    mem_kib = _proc_field("/proc/meminfo", "MemTotal").split()
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    return {
        "nproc": affinity,
        "cpu_count": os.cpu_count(),
        "cpu_model": _proc_field("/proc/cpuinfo", "model name") or platform.processor(),
        "memory_gib": round(int(mem_kib[0]) / 2**20, 1) if mem_kib else None,
        "kernel": platform.release(),
        "machine": platform.machine(),
    }


def _dist(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def versions() -> dict:
    """Versions of what the figures depend on (package metadata; nothing heavy is imported)."""
    return {
        "python": platform.python_version(),
        "numpy": _dist("numpy"),
        "pybullet": _dist("pybullet"),
        "pinocchio": _dist("pin"),
        "filterpy": _dist("filterpy"),
        "hmmlearn": _dist("hmmlearn"),
        "rclpy": _dist("rclpy"),
        "ros_distribution": "jazzy" if _dist("ros-jazzy-rclpy") else None,
        "ros-jazzy-rclpy": _dist("ros-jazzy-rclpy"),
        "rmw_fastrtps_cpp": _dist("ros-rmw-fastrtps-cpp"),
    }


def source_info() -> str:
    """What code was measured: $SPAS_BENCH_SOURCE (e.g. a `git archive` snapshot's commit),
    else the repository's HEAD and whether its tree had uncommitted changes."""
    import subprocess

    given = os.environ.get("SPAS_BENCH_SOURCE", "").strip()
    if given:
        return given
    repo = BENCH_DIR.parent
    try:
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if not head:
        return "unknown (not a git checkout)"
    return f"commit {head}" + (" with uncommitted changes in the tree" if dirty else "")


def load_average() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def now_iso() -> str:
    return datetime.datetime.now(datetime.timezone.utc).astimezone().isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------- results


class GroupRun:
    """Collects one group's tables and figures; `result()` adds date, wall time, peak RSS and
    the load average before and after (the other users of the machine are part of the noise)."""

    def __init__(self, name: str, quick: bool, params: dict):
        self.name = name
        self.quick = quick
        self.params = params
        self.tables: list[dict] = []
        self.data: dict = {}
        self.notes: list[str] = []
        self.headlines: list[str] = []  # the group's verdicts, shown first in RESULTS.md
        self._t0 = time.perf_counter()
        self._date = now_iso()
        self._load_before = load_average()

    def table(self, title: str, columns: list[str], rows: list[list], notes: str = "") -> None:
        self.tables.append({"title": title, "columns": list(columns),
                            "rows": [[str(c) for c in r] for r in rows], "notes": notes})

    def result(self) -> dict:
        return {
            "group": self.name,
            "date": self._date,
            "quick": self.quick,
            "params": self.params,
            "wall_s": round(time.perf_counter() - self._t0, 2),
            "peak_rss_mib": round(peak_rss_mib(), 1),
            "load_average_before": self._load_before,
            "load_average_after": load_average(),
            "machine": machine_info(),
            "versions": versions(),
            "source": source_info(),
            "tables": self.tables,
            "notes": self.notes,
            "headlines": self.headlines,
            "data": self.data,
        }


def read_results(path: Path = RESULTS_JSON) -> dict:
    try:
        with open(path) as f:
            doc = json.load(f)
        if doc.get("schema") == SCHEMA and isinstance(doc.get("groups"), dict):
            return doc
    except (OSError, ValueError):
        pass
    return {"schema": SCHEMA, "groups": {}}


def write_group(result: dict, path: Path = RESULTS_JSON) -> Path:
    """Merge one group's result into `path` and re-render RESULTS.md beside it."""
    path = Path(path)
    doc = read_results(path)
    doc["updated"] = now_iso()
    doc["machine"] = machine_info()
    doc["versions"] = versions()
    doc["groups"][result["group"]] = result
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    md = path.with_name("RESULTS.md")
    md.write_text(render_markdown(doc))
    return md


def _md_table(t: dict) -> list[str]:
    lines = [f"**{t['title']}**", "", "| " + " | ".join(t["columns"]) + " |",
             "|" + "|".join("---" for _ in t["columns"]) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in t["rows"]]
    if t.get("notes"):
        lines += ["", t["notes"]]
    return lines + [""]


def render_group(result: dict, headlines: bool = False) -> str:
    """Markdown of one group; `headlines`: its verdicts first (the console; RESULTS.md gathers
    them in its Summary)."""
    r = result
    lines = [f"## {r['group']}", ""]
    if headlines and r.get("headlines"):
        lines += [f"- **{h}**" for h in r["headlines"]] + [""]
    lines += [f"{r['date']}; {'quick (smoke) run' if r['quick'] else 'full run'}; "
              f"{r['source'] + '; ' if r.get('source') else ''}"
              f"wall {r['wall_s']} s; peak RSS {r['peak_rss_mib']} MiB (this group's process); "
              f"load average (1, 5, 15 min) {r['load_average_before']} before, "
              f"{r['load_average_after']} after; parameters "
              + ", ".join(f"{k} = {v}" for k, v in r["params"].items()) + ".", ""]
    for t in r["tables"]:
        lines += _md_table(t)
    for n in r.get("notes", []):
        lines += [f"- {n}"]
    return "\n".join(lines).rstrip() + "\n"


def _load_line(groups: dict) -> str:
    """What the recorded load averages say (not a claim made in advance)."""
    before = [g["load_average_before"][0] for g in groups.values()
              if g.get("load_average_before")]
    span = (f"{min(before):g}–{max(before):g}" if before else "not recorded")
    return ("- load: 1-min load average before each group " + span + " (the groups run one "
            "after the other, so it includes the previous group's own work; the graph groups "
            "also record each run's); the wall-clock figures of the graph (lockstep, realtime) "
            "move most with load, so they are repeated and given as median and spread, with "
            "CPU time beside them")


def render_markdown(doc: dict) -> str:
    from bench import GROUPS, targets

    m, v = doc.get("machine", {}), doc.get("versions", {})
    lines = [
        "# spas benchmark results",
        "",
        "Written by `make bench` (`python -m bench.run`); do not edit by hand. What each group "
        "measures: bench/README.md. Benchmarks are not tests: no figure here is asserted.",
        "",
        f"- updated: {doc.get('updated', '?')}",
        f"- machine: {m.get('nproc')} CPUs available ({m.get('cpu_count')} online), "
        f"{m.get('cpu_model')}, {m.get('memory_gib')} GiB memory, Linux {m.get('kernel')} "
        f"{m.get('machine')}; it may be shared with other jobs (see each group's load "
        "average)",
        f"- versions: Python {v.get('python')}, numpy {v.get('numpy')}, pybullet "
        f"{v.get('pybullet')}, pinocchio {v.get('pinocchio')}, filterpy {v.get('filterpy')}, "
        f"hmmlearn {v.get('hmmlearn')}, ROS 2 {v.get('ros_distribution')} from PyPI wheels "
        f"(ros-jazzy-rclpy {v.get('ros-jazzy-rclpy')}, rclpy {v.get('rclpy')}, "
        f"rmw_fastrtps_cpp {v.get('rmw_fastrtps_cpp')})",
        _load_line(doc.get("groups", {})),
        "- figures: the process's CPU time per call or step (wall time beside it), median over "
        "repeated, interleaved batches, spread as the interquartile range q1–q3 and min–max; "
        "ratios against baselines measured in the same run (bench/harness.py)",
        "",
    ]
    groups = doc.get("groups", {})
    heads = [(g.name, h) for g in GROUPS if g.name in groups
             for h in groups[g.name].get("headlines", [])]
    if heads:
        lines += ["## Summary", ""] + [f"- {name}: {h}" for name, h in heads] + [""]
    target_rows = targets.rows(groups)
    if target_rows:
        lines += ["## Targets", ""]
        lines += _md_table({"title": "The targets against the figures below "
                            "(bench/targets.py)", "columns": targets.COLUMNS,
                            "rows": target_rows,
                            "notes": "From each group's last full run; the groups may have "
                                     "been run at different commits (see each group's "
                                     "source line)."})
    for g in GROUPS:
        if g.name in groups:
            lines += [render_group(groups[g.name])]
    planned = [g for g in GROUPS if g.module is None]
    if planned:
        lines += ["## not measured yet", ""]
        lines += [f"- {g.name} ({g.issue_items}): {g.measures}; waits for "
                  f"{g.waits_for}." for g in planned]
        lines += [""]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ main


def first_paragraph(doc: str) -> str:
    return " ".join(doc.strip().split("\n\n")[0].split())


def group_parser(name: str, doc: str) -> argparse.ArgumentParser:
    """The common options of `python -m bench.<name>`; `doc`: the module docstring."""
    ap = argparse.ArgumentParser(prog=f"python -m bench.{name}",
                                 description=first_paragraph(doc))
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: few, short repeats (seconds); writes nothing unless "
                         "--results is given")
    ap.add_argument("--results", type=Path, default=None,
                    help=f"results JSON to merge this group into (default for a full run: "
                         f"{RESULTS_JSON.relative_to(BENCH_DIR.parent)}; RESULTS.md is written "
                         f"beside it)")
    ap.add_argument("--no-write", action="store_true", help="print only, write no file")
    return ap


def finish(result: dict, args: argparse.Namespace) -> int:
    """Print a group's tables and merge it into the results file the arguments name."""
    print(render_group(result, headlines=True))
    path = args.results if args.results is not None else (None if args.quick else RESULTS_JSON)
    if path is not None and not args.no_write:
        md = write_group(result, path)
        print(f"wrote {path} and {md}", file=sys.stderr)
    return 0


def group_main(name: str, doc: str, run: Callable[[bool], dict], argv=None) -> int:
    """`python -m bench.<name>`: run, print the tables, merge into the results file."""
    args = group_parser(name, doc).parse_args(argv)
    return finish(run(args.quick), args)
