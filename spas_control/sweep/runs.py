"""One run of a sweep, as a worker executes it, and the cache (docs/sweeps.md "Cache").

`execute(task)` runs a lockstep `spas-launch` subprocess (its own session, so a Ctrl-C at the
terminal reaches only the sweep; without ROS_DOMAIN_ID, so the launcher reserves a free domain
with domain_coordinator; localhost discovery, the launcher's default) in a fresh attempt
directory, then `spas-analyze --json` on its bag, and moves the attempt to `runs/<key>/` with
one atomic rename: a task run twice (a lost worker's, retried) never mixes two attempts.
A stop request (`should_stop()` true) sends SIGINT to the launcher's process group (its own
shutdown escalation stops the nodes), SIGKILL after STOP_GRACE_S. With util-linux `setpriv` the
launcher also gets SIGINT when the worker thread that started it dies (kill -9 of a worker);
with coreutils' `env --default-signal` it never inherits an ignored SIGINT.

The cache key (`run_key`) hashes the scenario after overrides (`Scenario.data`), the layout and
the code version (`code_version`); a finished `ok` run is found again under `runs/<key>/`.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import uuid
from functools import lru_cache
from pathlib import Path

from spas_control.tools import tool_command

STOP_GRACE_S = 15.0  # the launcher's escalation: SIGINT, SIGTERM after 5 s, SIGKILL after 5 more
LOG_TAIL_LINES = 25
ANALYZE_TIMEOUT_S = 300.0


@lru_cache(maxsize=1)
def code_version() -> str:
    """The git commit of the checkout spas runs from (+ a hash of its uncommitted diff), else
    the installed package's version."""
    root = Path(__file__).resolve().parents[2]

    def git(*args) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              check=True, timeout=30).stdout

    try:
        if Path(git("rev-parse", "--show-toplevel").strip()).resolve() != root:
            raise ValueError("not this package's checkout")
        head = git("rev-parse", "HEAD").strip()
        diff = git("diff", "HEAD", "--", ".")
    except (OSError, ValueError, subprocess.SubprocessError):
        from importlib.metadata import PackageNotFoundError, version

        try:
            return f"spas {version('spas')}"
        except PackageNotFoundError:
            return "spas (unknown version)"
    return head + (f"+{hashlib.sha256(diff.encode()).hexdigest()[:12]}" if diff else "")


def run_key(scenario_data: dict, layout: str, version: str) -> str:
    """The cache key of a run: sha256 of (scenario after overrides, layout, code version)."""
    text = json.dumps({"scenario": scenario_data, "layout": layout, "code": version},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cached(out_dir: Path, key: str) -> dict | None:
    """The finished `ok` result of run `key` under out_dir/runs/, or None."""
    try:
        result = json.loads((Path(out_dir) / "runs" / key / "result.json").read_text())
    except (OSError, ValueError):
        return None
    return result if result.get("status") == "ok" else None


def set_arg(key: str, value) -> str:
    """`key=value` for spas-launch --set (JSON is YAML: 200.0 stays a float)."""
    return f"{key}={json.dumps(value)}"


def launch_command(task: dict, attempt: Path) -> list[str]:
    cmd = [*tool_command("spas-launch", "spas_control.launch.cli"), task["scenario"],
           "--lockstep", "--layout", task["layout"], "--bag", str(attempt / "bag"),
           "--run-dir", str(attempt / "run")]
    if task.get("timeout_s"):
        cmd += ["--timeout", str(task["timeout_s"])]
    return cmd + ["--set", *(set_arg(k, v) for k, v in task["overrides"])]


def _tail(path: Path, n: int = LOG_TAIL_LINES) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def _stop_group(proc: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """SIGINT to the process group (the launcher's orderly shutdown), SIGKILL if it outlives
    grace_s."""
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


@lru_cache(maxsize=1)
def _wrappers() -> tuple[str, ...]:
    """setpriv --pdeathsig INT (SIGINT when the worker thread dies) and env --default-signal
    (SIGINT not ignored even if the worker ignores it), where this machine has them."""
    out: tuple[str, ...] = ()
    if shutil.which("setpriv"):
        out += ("setpriv", "--pdeathsig", "INT", "--")
    try:
        subprocess.run(["env", "--default-signal=INT", "true"], check=True, timeout=10,
                       capture_output=True)
        out += ("env", "--default-signal=INT")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _run(cmd: list[str], log: Path, should_stop, timeout_s: float | None = None) -> int | None:
    """Run cmd in its own session with output to log; its exit code, None when stopped."""
    cmd = [*_wrappers(), *cmd]
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)  # the launcher reserves a free domain per run
    with open(log, "ab") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
    (log.parent / "pid").write_text(str(proc.pid))
    end = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while True:
            try:
                return proc.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                pass
            if should_stop() or (end is not None and time.monotonic() > end):
                _stop_group(proc)
                return None
    except BaseException:  # the worker itself stopping: no orphan
        _stop_group(proc)
        raise
    finally:
        (log.parent / "pid").unlink(missing_ok=True)


def _finish(attempt: Path, final: Path, result: dict, keep_bags: bool) -> dict:
    """Write result.json into the attempt and rename the attempt into place (atomic)."""
    if not keep_bags:
        shutil.rmtree(attempt / "bag", ignore_errors=True)
    else:
        result["bag"] = str(final / "bag")
    result["run_dir"] = str(final)
    tmp = attempt / "result.json.tmp"
    tmp.write_text(json.dumps(result, indent=1, allow_nan=True))
    os.replace(tmp, attempt / "result.json")
    final.parent.mkdir(parents=True, exist_ok=True)
    if final.exists() and cached(final.parent.parent, final.name) is None:
        shutil.rmtree(final, ignore_errors=True)  # an earlier failure: the latest attempt wins
    try:
        os.rename(attempt, final)
    except OSError:  # another attempt of the same task got there first: keep it
        shutil.rmtree(attempt, ignore_errors=True)
        done = cached(final.parent.parent, final.name)
        return done if done is not None else result
    return result


RESULT_KEYS = ("key", "group", "group_label", "seed", "overrides")


def _result(task: dict, status: str, reason: str | None = None) -> dict:
    return {**{k: task[k] for k in RESULT_KEYS}, "status": status, "exit_code": None,
            "reason": reason, "metrics": None, "analysis": None, "host": socket.gethostname(),
            "log_tail": None, "wall_s": None, "domain": None}


def failed_result(task: dict, reason: str) -> dict:
    """The result of a task that did not return one (its worker lost too often, an error)."""
    return _result(task, "failed", reason)


def execute(task: dict, should_stop=lambda: False) -> dict:
    """Run one task (a dict: key, scenario, overrides, layout, out_dir, keep_bags, timeout_s,
    seed, group) and return its result (module docstring)."""
    out = Path(task["out_dir"])
    done = cached(out, task["key"])
    if done is not None:
        return done
    attempt = out / "attempts" / f"{task['key']}-{socket.gethostname()}-{os.getpid()}-" \
                                 f"{uuid.uuid4().hex[:8]}"
    attempt.mkdir(parents=True)
    log = attempt / "launch.log"
    result = _result(task, "ok")
    started = time.monotonic()
    code = _run(launch_command(task, attempt), log, should_stop)
    result["exit_code"] = code
    found = re.search(r"ROS_DOMAIN_ID=(\d+)", log.read_text(errors="replace"))
    result["domain"] = int(found.group(1)) if found else None  # the one the launcher reserved
    if code is None:
        shutil.rmtree(attempt, ignore_errors=True)
        return {**result, "status": "interrupted", "reason": "stopped by the sweep",
                "wall_s": time.monotonic() - started}
    if code == 0 or (code == 3 and (attempt / "bag").exists()):
        analysis = _analyze(attempt, should_stop)
        if isinstance(analysis, dict):
            result["analysis"] = analysis
            from spas_control.sweep.summary import table_iii

            result["metrics"] = table_iii(analysis, task["scenario_data"])
        elif analysis is None:
            shutil.rmtree(attempt, ignore_errors=True)
            return {**result, "status": "interrupted", "reason": "stopped by the sweep",
                    "wall_s": time.monotonic() - started}
        else:
            code = code or 1
            result["reason"] = analysis
    if code != 0:
        result["status"] = "failed"
        result["reason"] = result["reason"] or _launch_reason(code, log)
        result["log_tail"] = _tail(log)
    result["wall_s"] = time.monotonic() - started
    return _finish(attempt, out / "runs" / task["key"], result, task["keep_bags"])


def _launch_reason(code: int, log: Path) -> str:
    last = _tail(log, 1).strip()
    return f"spas-launch exit {code}" + (f": {last}" if last else "")


def _analyze(attempt: Path, should_stop):
    """The run object of `spas-analyze --json` on the attempt's bag; a str saying why not; None
    when stopped."""
    log = attempt / "analyze.log"
    cmd = [*tool_command("spas-analyze", "spas_control.tools.analyze"), str(attempt / "bag"),
           "--json", "--no-progress", "--out", str(attempt / "analysis")]
    code = _run(cmd, log, should_stop, ANALYZE_TIMEOUT_S)
    if code is None:
        return None if should_stop() else f"spas-analyze timed out after {ANALYZE_TIMEOUT_S} s"
    try:
        runs = json.loads((attempt / "analysis" / "metrics.json").read_text())["runs"]
        return runs[0]
    except (OSError, ValueError, KeyError, IndexError):
        return f"spas-analyze exit {code}: {_tail(log, 3)}"


def dask_task(task: dict) -> dict:
    """`execute` as a dask task: stops when the sweep's distributed Event `task['stop']` is
    set (the Ctrl-C of spas-sweep)."""
    from distributed import Event

    stop = Event(task["stop"]) if task.get("stop") else None
    last = [0.0, False]

    def should_stop() -> bool:
        if stop is None:
            return False
        now = time.monotonic()
        if now - last[0] > 1.0:  # one scheduler round trip a second
            last[0] = now
            try:
                last[1] = stop.is_set()
            except Exception:  # the scheduler gone: the sweep has ended
                last[1] = True
        return last[1]

    return execute(task, should_stop)


def make_tasks(scenario: str, runs, layout: str, out_dir: Path, keep_bags: bool = False,
               timeout_s: float | None = None) -> list[dict]:
    """A task per run (spec.Run), each scenario validated as spas-launch would (load_scenario:
    ScenarioError names the key), with its cache key."""
    from spas_control.launch.scenario import load_scenario
    from spas_control.launch.schema import ScenarioError

    version = code_version()
    tasks = []
    for i, run in enumerate(runs):
        overrides = [*run.overrides, ("scenario.mode", "lockstep")]
        try:
            data = load_scenario(scenario, overrides).data
        except ScenarioError as exc:
            raise ScenarioError(f"run {i + 1} ({run.group_label}, seed {run.seed}): {exc}",
                                exc.key) from None
        tasks.append({"key": run_key(data, layout, version), "scenario": scenario,
                      "overrides": overrides, "layout": layout, "out_dir": str(out_dir),
                      "keep_bags": keep_bags, "timeout_s": timeout_s, "seed": run.seed,
                      "group": [list(g) for g in run.group], "group_label": run.group_label,
                      "scenario_data": data})
    return tasks
