"""The executor of sweeps and studies: dask.distributed (docs/sweeps.md "Executor").

`open_client(workers, scheduler)`: a LocalCluster of `workers` processes with one thread each
(default: one per CPU), or a Client of a running scheduler (`tcp://HOST:PORT`, started with
`dask scheduler` / `dask worker`). `run_tasks` submits one task per run (runs.dask_task) and
yields results as they finish; a worker lost mid-run is the scheduler's to retry (its
`distributed.scheduler.allowed-failures`), the task being idempotent (runs.execute).
On KeyboardInterrupt it sets the sweep's distributed Event (each task then stops its
launcher), waits up to STOP_WAIT_S for the tasks, and stops any launcher still alive whose
attempt directory is on this machine (`stop_leftovers`), then raises Interrupted.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import time
import uuid
from pathlib import Path

STOP_WAIT_S = 40.0


class Interrupted(Exception):
    """The sweep was stopped (Ctrl-C, SIGTERM); `results` finished before it."""

    def __init__(self, results: list[dict]):
        super().__init__("interrupted")
        self.results = results


class SchedulerError(RuntimeError):
    """The scheduler address given does not answer."""


def open_client(workers: int | None = None, scheduler: str | None = None):
    """(client, cluster or None): module docstring."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except OSError as exc:
            raise SchedulerError(f"no dask scheduler at {scheduler}: {exc}") from None
    # The workers are in the terminal's process group: started with SIGINT ignored, a Ctrl-C
    # reaches only this process, which stops them (run_tasks) instead of each dying loudly.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


class Pool:
    """The client of `open_client(workers, scheduler)`, opened on first use, closed on exit."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        self.workers, self.scheduler = workers, scheduler
        self._client = self._cluster = None

    def client(self):
        if self._client is None:
            self._client, self._cluster = open_client(self.workers, self.scheduler)
        return self._client

    def size(self) -> int:
        """How many workers the pool has (opens it)."""
        return len(self.client().scheduler_info(n_workers=-1).get("workers", {})) or 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        try:
            if self._client is not None:
                self._client.close(timeout=10)
        finally:
            if self._cluster is not None:
                self._cluster.close(timeout=10)
        self._client = self._cluster = None


def _raise_interrupt(_signum, _frame):
    raise KeyboardInterrupt


def run_tasks(client, tasks: list[dict], out_dir: Path, on_result) -> None:
    """Run the tasks, calling on_result(result) as each finishes (module docstring)."""
    from distributed import Event, as_completed

    from spas_control.sweep.runs import dask_task, failed_result

    name = f"spas-sweep-stop-{uuid.uuid4().hex[:8]}"
    stop = Event(name, client=client)
    futures = {}
    for t in tasks:
        futures[client.submit(dask_task, {**t, "stop": name}, key=f"spas-run-{t['key']}-{name}",
                              pure=False)] = t
    finished = []
    previous = {sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGINT,
                                                                      signal.SIGTERM)}
    try:
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:  # KilledWorker: lost too often; a task's own error
                result = failed_result(futures[fut], f"{type(exc).__name__}: {exc}")
            finished.append(fut)
            on_result(result)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C would leave orphans
        print("stopping the runs (their launchers shut down in order) ...", file=sys.stderr,
              flush=True)
        stop.set()  # running tasks stop their launchers; cancelled ones never start
        client.cancel([f for f in futures if f not in finished])
        stop_leftovers(out_dir, wait_s=STOP_WAIT_S)
        raise Interrupted([]) from None
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _launchers(root: Path, here: str) -> dict[int, Path]:
    """{pid: attempt dir} of the live launchers / analyses of this machine's attempts."""
    pids = {}
    for pid_file in root.glob(f"*{here}*/pid"):
        try:
            pid = int(pid_file.read_text())
        except (OSError, ValueError):
            continue
        if _alive(pid):
            pids[pid] = pid_file.parent
    return pids


def stop_leftovers(out_dir: Path, wait_s: float = 0.0, grace_s: float = 15.0) -> list[int]:
    """Stop every launcher (or analysis) still running from an attempt directory of this
    machine under out_dir/attempts/: wait up to wait_s for them to end (none seen for 2 s),
    then SIGINT to their process groups, SIGKILL after grace_s more; remove the attempt
    directories of runs that no longer run. The pids it saw."""
    import shutil
    import socket

    root = Path(out_dir) / "attempts"
    here = f"-{socket.gethostname()}-"
    seen: set[int] = set()
    end, quiet = time.monotonic() + wait_s, time.monotonic()
    while time.monotonic() < end:
        live = _launchers(root, here)
        seen |= set(live)
        if live:
            quiet = time.monotonic()
        elif time.monotonic() - quiet > 2.0:
            break
        time.sleep(0.2)
    for sig, limit_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, 5.0)):
        live = _launchers(root, here)
        seen |= set(live)
        for p in live:
            try:
                os.killpg(p, sig)
            except (ProcessLookupError, PermissionError):
                pass
        stop_at = time.monotonic() + limit_s
        while _launchers(root, here) and time.monotonic() < stop_at:
            time.sleep(0.2)
    for attempt in root.glob(f"*{here}*"):
        if not any(d == attempt for d in _launchers(root, here).values()):
            shutil.rmtree(attempt, ignore_errors=True)
    return sorted(seen)


def execute_runs(pool: Pool, tasks: list[dict], out_dir: Path, report=None) -> list[dict]:
    """Every task's result in task order: cached ones read back (`cached: true`), the others
    run on the pool (opened only when something is left to run); `report(result, done,
    total)` is called as each finishes. Interrupted carries the results so far, in task
    order."""
    from spas_control.sweep.runs import cached

    results: dict[str, dict] = {}
    for t in tasks:
        hit = cached(out_dir, t["key"])
        if hit is not None:
            results[t["key"]] = {**hit, "cached": True, "group_label": t["group_label"],
                                 "group": t["group"]}
    todo = list({t["key"]: t for t in tasks if t["key"] not in results}.values())
    stop_leftovers(out_dir)
    if not todo:
        return [results[t["key"]] for t in tasks]

    def on_result(r):
        results[r["key"]] = {**r, "cached": False}
        if report is not None:
            report(r, sum(not x["cached"] for x in results.values()), len(todo))

    try:
        run_tasks(pool.client(), todo, out_dir, on_result)
    except Interrupted:
        for t in todo:  # what finished, also while the sweep was stopping
            if t["key"] not in results and (hit := cached(out_dir, t["key"])) is not None:
                results[t["key"]] = {**hit, "cached": False}
        raise Interrupted([results[t["key"]] for t in tasks if t["key"] in results]) from None
    stop_leftovers(out_dir)  # a lost worker's launcher, if it outlived its worker
    return [results[t["key"]] for t in tasks]
