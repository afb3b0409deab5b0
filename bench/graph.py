"""What the graph benchmarks (bench.lockstep, bench.realtime, bench.wakeups) share: one scenario
run of the launcher in a worker process of its own, measured from outside the nodes.

A case runs as `python -m bench.<group> --case JSON --case-output PATH` (so its peak RSS, its
import cost and its executor are its own and the previous run leaves nothing behind); the worker
calls `spas_control.launch.compose.run_scenario` with the case's `layout` ("stack", the
launcher's default: the bridge alone and every other node, the recorder included, in one
process; "isolated": one process per node; "composed": one process), a run directory in a
temporary directory and, with `record`, a bag (the recorder on) in it or at the case's `bag`
path, and writes a JSON record:

The rest of its protocol: bench/README.md "bench.graph".
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.harness import load_average

REPO = Path(__file__).resolve().parent.parent
_TICK = os.sysconf("SC_CLK_TCK")


# ------------------------------------------------------------------------- /proc reading


def _children_map() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        ppid = int(stat[stat.rindex(")") + 2:].split()[1])
        kids.setdefault(ppid, []).append(int(entry))
    return kids


def descendants(pid: int) -> list[int]:
    """Every process below `pid` (children, grandchildren, ...), by scanning /proc."""
    kids, out, todo = _children_map(), [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def proc_cpu_s(pid: int) -> float | None:
    """User + system CPU s of a live process (/proc/PID/stat utime + stime)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def proc_label(pid: int) -> str:
    """A node process's label from its command line (`__ns:=/arm1 __node:=x` -> arm1/x)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            args = f.read().decode(errors="replace").split("\0")
    except OSError:
        return str(pid)
    if "spas_control.launch.container" in args:
        return "stack"  # --stack-composed: the composed stack's process
    node = next((a.split(":=", 1)[1] for a in args if a.startswith("__node:=")), None)
    ns = next((a.split(":=", 1)[1] for a in args if a.startswith("__ns:=")), "/")
    if node is None:
        return Path(args[0]).name if args and args[0] else str(pid)
    return f"{ns.strip('/')}/{node}" if ns.strip("/") else node


def proc_status(pid: int) -> tuple[str, float] | None:
    """(label, VmHWM MiB) of a live process."""
    hwm = None
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    hwm = int(line.split()[1]) / 1024.0
                    break
    except OSError:
        return None
    return None if hwm is None else (proc_label(pid), hwm)


class RssPoller:
    """Polls the descendants of this process every `period_s`: the peak RSS (VmHWM) of each,
    and their CPU s at the moment `mark()` is called (the start of the run phase)."""

    def __init__(self, period_s: float = 0.1):
        self.period_s = period_s
        self.peak: dict[int, tuple[str, float]] = {}
        self.cpu_at_mark: float | None = None
        self.cpu_mark: dict[int, float] = {}  # per pid, at mark()
        self.cpu_last: dict[int, float] = {}  # per pid, the last reading
        self.series: list[tuple[float, float, dict]] = []  # (monotonic, own CPU, {pid: CPU})
        self.t_mark: float | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            self.poll()

    def poll(self) -> None:
        sample: dict[int, float] = {}
        for pid in descendants(os.getpid()):
            st = proc_status(pid)
            cpu = proc_cpu_s(pid)
            if cpu is not None:
                sample[pid] = cpu
            if cpu is not None and self.cpu_at_mark is not None:
                with self._lock:
                    self.cpu_last[pid] = max(cpu, self.cpu_last.get(pid, 0.0))
            if st is not None:
                with self._lock:
                    old = self.peak.get(pid)
                    # a new label: the child has exec'd its node (between fork and exec it
                    # shows the launcher's command line and memory), and exec resets VmHWM
                    if old is None or old[0] != st[0] or st[1] > old[1]:
                        self.peak[pid] = st
        if self.t_mark is not None:
            with self._lock:
                self.series.append((time.monotonic(), time.process_time(), sample))

    def mark(self) -> None:
        """Record the descendants' CPU s now (their CPU before the run phase)."""
        total = 0.0
        for pid in descendants(os.getpid()):
            c = proc_cpu_s(pid)
            total += c or 0.0
            if c is not None:
                self.cpu_mark[pid] = c
        self.cpu_at_mark = total
        self.t_mark = time.monotonic()
        with self._lock:
            self.series.append((self.t_mark, time.process_time(), dict(self.cpu_mark)))

    def cpu_until(self, t_end: float) -> tuple[float, dict]:
        """CPU s from mark() to `t_end` (monotonic): the worker's own plus every descendant's
        (per label beside), each interpolated linearly between the polls around `t_end`."""
        with self._lock:
            series = list(self.series)
        if len(series) < 2:
            return float("nan"), {}

        def at(get) -> float:
            prev = None
            for t, own, per in series:
                v = get(own, per)
                if v is None:
                    continue
                if t >= t_end:
                    if prev is None:
                        return v
                    (t0, v0) = prev
                    return v0 + (v - v0) * (t_end - t0) / (t - t0) if t > t0 else v
                prev = (t, v)
            return prev[1] if prev else 0.0

        own = at(lambda o, _p: o) - series[0][1]
        per = {}
        for pid, c0 in self.cpu_mark.items():
            per[self.peak.get(pid, (str(pid),))[0]] = at(lambda _o, p, pid=pid: p.get(pid)) - c0
        return own + sum(per.values()), per

    def stop(self) -> dict:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with self._lock:
            rows = sorted(self.peak.values(), key=lambda r: -r[1])
            cpu = {self.peak[pid][0]: self.cpu_last[pid] - c0
                   for pid, c0 in self.cpu_mark.items()
                   if pid in self.cpu_last and pid in self.peak}
        return {"processes": len(rows), "sum_mib": round(sum(r[1] for r in rows), 1),
                "per_process_mib": [[n, round(m, 1)] for n, m in rows],
                "per_process_cpu_s": sorted(([n, round(c, 3)] for n, c in cpu.items()),
                                            key=lambda r: -r[1])}


class LaunchWatch:
    """The launcher Printer's output stream: keeps the lines and calls `on_run_start` at the
    launcher's line that ends start-up."""

    MARKERS = ("nodes constructed in", "nodes up and matched in")

    def __init__(self, on_run_start):
        self.on_run_start = on_run_start
        self.lines: list[str] = []
        self.started = False

    def write(self, text: str) -> int:
        for line in text.splitlines():
            if line.startswith("[launch]"):
                self.lines.append(line)
                if not self.started and any(m in line for m in self.MARKERS):
                    self.started = True
                    self.on_run_start()
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


# ------------------------------------------------------------------------------ the worker


def case_layout(case: dict) -> str:
    """The case's layout: `layout`, else the older keys composed (bool) / stack (bool)."""
    if case.get("layout"):
        return case["layout"]
    if case.get("composed"):
        return "composed"
    return "stack" if case.get("stack") else "isolated"


def loop_record(loop) -> dict | None:
    """The launcher's LoopReport as JSON: counts, stops and latency percentiles (ms)."""
    if loop is None:
        return None
    out = {"mode": loop.mode, "cycles": loop.cycles, "deadline_misses": loop.deadline_misses,
           "stalls": loop.stalls, "stops": [[t, c] for t, c in loop.stops],
           "latency_n": len(loop.latency_s)}
    if loop.latency_s:
        out["latency_ms"] = {"p50": loop.percentile_ms(50), "p99": loop.percentile_ms(99),
                             "max": 1e3 * max(loop.latency_s)}
    return out


def run_case(case: dict, on_start=None, on_run_start=None) -> dict:
    """One scenario run of the launcher in this process (the worker side; module docstring).

    case: scenario, layout ("stack", "isolated", "composed"; or the older composed/stack
    booleans), executor ("events"/"single", composed only), mode, duration (s or None),
    overrides ([[key, value], ...]), record (bool: the recorder on, a bag in the run's
    temporary directory), bag (a path: record there, kept), timeout_s, env (set by `spawn`,
    not read here). on_start(nodes, executor): the composed launcher's hook; on_run_start():
    called at the start of the run phase (the launcher's line).
    """
    from spas_control.launch.compose import run_scenario

    layout = case_layout(case)
    composed = layout == "composed"
    poller = RssPoller()
    mark: dict = {}

    def run_start() -> None:
        mark["cpu_self"] = time.process_time()
        mark["wall"] = time.monotonic()
        poller.mark()
        if on_run_start is not None:
            on_run_start()

    watch = LaunchWatch(run_start)
    load_before = load_average()
    with tempfile.TemporaryDirectory(prefix="spas-bench-run-") as tmp:
        bag = case.get("bag") or (str(Path(tmp) / "bag") if case.get("record") else None)
        result = run_scenario(case["scenario"], [tuple(kv) for kv in case.get("overrides", [])],
                              layout=layout, mode=case.get("mode"),
                              duration=case.get("duration"), run_dir=Path(tmp) / "run",
                              out=watch, on_start=on_start if composed else None,
                              executor=case.get("executor", "events"),
                              timeout_s=case.get("timeout_s"), bag=bag)
        bag_bytes = (sum(f.stat().st_size for f in Path(bag).rglob("*") if f.is_file())
                     if bag and Path(bag).exists() else None)
    cpu_self = time.process_time() - mark.get("cpu_self", 0.0)
    rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = {
        "case": case,
        "layout": layout,
        "completed": bool(result.completed),
        "exit_code": int(result.exit_code),
        "reason": result.reason.splitlines()[0] if result.reason else "",
        "sim_s": None if result.sim_time_s is None else result.sim_time_s - result.sim_start_s,
        "run_s": result.run_s,
        "startup_s": result.startup_s,
        "load_before": load_before,
        "load_after": load_average(),
        "launch_lines": watch.lines[-3:],
        "loop": loop_record(getattr(result, "loop", None)),
        "bag_bytes": bag_bytes,
    }
    out["rtf"] = (out["sim_s"] / result.run_s) if out["sim_s"] and result.run_s > 0 else None
    rss = poller.stop()
    # CPU of the run phase: from the launcher's line to the end of the scenario (run_s after
    # it), shutdown excluded; and to the processes' exit (shutdown included) beside it
    run_cpu, run_per = poller.cpu_until(mark.get("wall", 0.0) + result.run_s)
    if composed:
        out["cpu_to_exit_s"] = cpu_self
        out["rss"] = {"processes": 1, "sum_mib": round(rss_self, 1),
                      "per_process_mib": [["composed", round(rss_self, 1)]],
                      "per_process_cpu_s": [["composed", round(run_cpu, 3)]]}
    else:
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        children_cpu = ru.ru_utime + ru.ru_stime - (poller.cpu_at_mark or 0.0)
        out["cpu_to_exit_s"] = cpu_self + children_cpu
        rss["per_process_cpu_s"] = sorted(([n, round(c, 3)] for n, c in run_per.items()),
                                          key=lambda r: -r[1])
        out["rss"] = rss
        out["rss_launcher_mib"] = round(rss_self, 1)
        out["cpu_launcher_s"] = run_cpu - sum(run_per.values())
    out["cpu_s"] = run_cpu
    out["cpu_per_sim_s"] = (out["cpu_s"] / out["sim_s"]) if out["sim_s"] else None
    return out


WALL_CLOCK_TOPICS = ("/diagnostics",)
"""Topics whose content depends on wall time even in lockstep (the bridge's diagnostics are
published on a steady-clock timer); the recorder's own latency channels (/recorder/...) too."""

LAUNCH_TOPICS = ("/sim/start",)
"""Topics that say how the graph was launched, not what it computed: the launcher publishes
/sim/start to separate processes only (the composed graph starts without it)."""


def bag_differences(path_a, path_b, until_ns: int | None = None) -> dict:
    """Decoded fields of two bags compared exactly (spas_control.analysis.bag.read_bag), the
    messages stamped up to `until_ns` (None: every message, to the last one; a lockstep run
    ends on the same sample in every layout): per topic, "identical" or what differs;
    `WALL_CLOCK_TOPICS`, `LAUNCH_TOPICS` and /recorder/ are skipped."""
    import numpy as np

    from spas_control.analysis.bag import read_bag

    a, b = read_bag(path_a), read_bag(path_b)
    if until_ns is None:
        until_ns = 2**63 - 1
    out: dict = {}
    for name in sorted(set(a.topics) | set(b.topics)):
        if name in WALL_CLOCK_TOPICS + LAUNCH_TOPICS or name.startswith("/recorder/"):
            continue
        ta, tb = a.topics.get(name), b.topics.get(name)
        if ta is None or tb is None:
            out[name] = "only in one bag"
            continue
        ka, kb = ta.stamp_ns <= until_ns, tb.stamp_ns <= until_ns
        if not np.array_equal(ta.stamp_ns[ka], tb.stamp_ns[kb]):
            out[name] = f"stamps differ ({int(ka.sum())} vs {int(kb.sum())} messages)"
            continue
        diff = []
        for k in sorted(set(ta.values) | set(tb.values)):
            va, vb = ta.values.get(k), tb.values.get(k)
            if va is None or vb is None or len(va) != len(ta) or len(vb) != len(tb) \
                    or not np.array_equal(va[ka], vb[kb], equal_nan=va.dtype.kind == "f"):
                diff.append(k)
        out[name] = "identical" if not diff else "differs: " + ", ".join(diff)
    return out


def spawn(module: str, case: dict, timeout_s: float = 900.0) -> dict:
    """Run one case in a fresh worker process (`python -m <module> --case ...`), its record.
    `case["env"]` (optional): environment variables set for the worker and its launcher."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = Path(f.name)
    try:
        cmd = [sys.executable, "-m", module, "--case", json.dumps(case), "--case-output",
               str(path)]
        env = {**os.environ, **case.get("env", {}), "PYTHONPATH": str(REPO)}
        env.pop("ROS_DOMAIN_ID", None)  # the launcher reserves a free domain per run
        proc = subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, env=env, timeout=timeout_s)
        if proc.returncode != 0 or not path.stat().st_size:
            raise RuntimeError(f"{module} --case {json.dumps(case)} failed "
                               f"(exit {proc.returncode}):\n{proc.stderr[-3000:]}")
        return json.loads(path.read_text())
    finally:
        path.unlink(missing_ok=True)


def worker_main(argv, run) -> int | None:
    """If argv is a worker call (`--case JSON --case-output PATH`), run it and return 0."""
    if "--case" not in argv:
        return None
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--case", required=True)
    ap.add_argument("--case-output", required=True, type=Path)
    args = ap.parse_args(argv)
    record = run(json.loads(args.case))
    args.case_output.write_text(json.dumps(record))
    return 0
