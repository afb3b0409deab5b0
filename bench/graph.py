"""What the graph benchmarks (bench.lockstep, bench.realtime) share: one scenario run of the
launcher in a worker process of its own, measured from outside the nodes.

A case runs as `python -m bench.<group> --case JSON --case-output PATH` (so its peak RSS, its
import cost and its executor are its own and the previous run leaves nothing behind); the worker
calls `spas_control.launch.compose.run_scenario` (composed, on the executor the case names, or
one process per node) with a run directory in a temporary directory, and writes a JSON record:

- the launcher's RunResult: completed, exit code, simulated time of the run phase
  (`sim_time_s - sim_start_s`), `run_s` (wall s from "all nodes up" to the end), start-up s;
  real-time factor = simulated s of the run phase / run_s (the launcher's own figure);
- CPU s of the run phase: the worker's own CPU time (time.process_time) plus, with separate
  processes, every descendant's user + system time (/proc/PID/stat) from the launcher's line
  "all N nodes up and matched" to the end (children reaped: getrusage(RUSAGE_CHILDREN));
- peak RSS: composed, the worker's ru_maxrss (every node is in it); separate processes, each
  descendant's VmHWM (/proc/PID/status, polled every 0.1 s; the peak so far, so the last reading
  before exit is its peak) summed over the node processes, and the worker (the launcher and its
  graph probe) beside it;
- the load average before and after.

The run-phase start is the launcher's own line ("all N nodes constructed" composed, "all N
nodes up and matched" with processes), seen through the Printer's output stream.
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
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            self.poll()

    def poll(self) -> None:
        for pid in descendants(os.getpid()):
            st = proc_status(pid)
            if st is not None:
                with self._lock:
                    old = self.peak.get(pid)
                    # a new label: the child has exec'd its node (between fork and exec it
                    # shows the launcher's command line and memory), and exec resets VmHWM
                    if old is None or old[0] != st[0] or st[1] > old[1]:
                        self.peak[pid] = st

    def mark(self) -> None:
        """Record the descendants' CPU s now (their CPU before the run phase)."""
        total = 0.0
        for pid in descendants(os.getpid()):
            c = proc_cpu_s(pid)
            total += c or 0.0
        self.cpu_at_mark = total

    def stop(self) -> dict:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with self._lock:
            rows = sorted(self.peak.values(), key=lambda r: -r[1])
        return {"processes": len(rows), "sum_mib": round(sum(r[1] for r in rows), 1),
                "per_process_mib": [[n, round(m, 1)] for n, m in rows]}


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


def run_case(case: dict, on_start=None, on_run_start=None) -> dict:
    """One scenario run of the launcher in this process (the worker side; module docstring).

    case: scenario, composed (bool), stack (bool: separate processes with the stack composed,
    `--stack-composed`), executor ("events"/"single"), mode, duration (s or None), overrides
    ([[key, value], ...]), env (set by `spawn`, not read here). on_start(nodes, executor): the
    composed launcher's hook; on_run_start(): called at the start of the run phase (the
    launcher's line).
    """
    from spas_control.launch.compose import run_scenario

    composed = bool(case["composed"])
    poller = None if composed else RssPoller()
    mark: dict = {}

    def run_start() -> None:
        mark["cpu_self"] = time.process_time()
        mark["wall"] = time.monotonic()
        if poller is not None:
            poller.mark()
        if on_run_start is not None:
            on_run_start()

    watch = LaunchWatch(run_start)
    load_before = load_average()
    with tempfile.TemporaryDirectory(prefix="spas-bench-run-") as tmp:
        result = run_scenario(case["scenario"], [tuple(kv) for kv in case.get("overrides", [])],
                              composed=composed, mode=case.get("mode"),
                              duration=case.get("duration"), run_dir=Path(tmp) / "run",
                              out=watch, on_start=on_start if composed else None,
                              executor=case.get("executor", "events"),
                              timeout_s=case.get("timeout_s"), bag=case.get("bag"),
                              stack=bool(case.get("stack")))
    cpu_self = time.process_time() - mark.get("cpu_self", 0.0)
    rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = {
        "case": case,
        "completed": bool(result.completed),
        "exit_code": int(result.exit_code),
        "reason": result.reason.splitlines()[0] if result.reason else "",
        "sim_s": None if result.sim_time_s is None else result.sim_time_s - result.sim_start_s,
        "run_s": result.run_s,
        "startup_s": result.startup_s,
        "load_before": load_before,
        "load_after": load_average(),
        "launch_lines": watch.lines[-3:],
    }
    out["rtf"] = (out["sim_s"] / result.run_s) if out["sim_s"] and result.run_s > 0 else None
    if composed:
        out["cpu_s"] = cpu_self
        out["rss"] = {"processes": 1, "sum_mib": round(rss_self, 1),
                      "per_process_mib": [["composed", round(rss_self, 1)]]}
    else:
        rss = poller.stop()
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        children_cpu = ru.ru_utime + ru.ru_stime - (poller.cpu_at_mark or 0.0)
        out["cpu_s"] = cpu_self + children_cpu
        out["cpu_children_s"] = children_cpu
        out["rss"] = rss
        out["rss_launcher_mib"] = round(rss_self, 1)
    out["cpu_per_sim_s"] = (out["cpu_s"] / out["sim_s"]) if out["sim_s"] else None
    return out


WALL_CLOCK_TOPICS = ("/diagnostics",)
"""Topics whose content depends on wall time even in lockstep (the bridge's diagnostics are
published on a steady-clock timer); the recorder's own latency channels (/recorder/...) too."""

LAUNCH_TOPICS = ("/sim/start",)
"""Topics that say how the graph was launched, not what it computed: the launcher publishes
/sim/start to separate processes only (the composed graph starts without it)."""


def bag_differences(path_a, path_b, until_ns: int) -> dict:
    """Decoded fields of two bags compared exactly (spas_control.analysis.bag.read_bag), the
    messages stamped up to `until_ns` (the scenario's end: the separate processes keep
    publishing until the launcher has stopped them, the composed graph stops at once): per
    topic, "identical" or what differs; `WALL_CLOCK_TOPICS`, `LAUNCH_TOPICS` and /recorder/
    are skipped."""
    import numpy as np

    from spas_control.analysis.bag import read_bag

    a, b = read_bag(path_a), read_bag(path_b)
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
