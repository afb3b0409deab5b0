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
import time
import uuid
from pathlib import Path

STOP_WAIT_S = 40.0


class Interrupted(Exception):
    """The sweep was stopped (Ctrl-C, SIGTERM); `results` finished before it."""

    def __init__(self, results: list[dict]):
        super().__init__("interrupted")
        self.results = results


def open_client(workers: int | None = None, scheduler: str | None = None):
    """(client, cluster or None): module docstring."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="20s"), None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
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
    from distributed import Event, as_completed, wait

    from spas_control.sweep.runs import dask_task, failed_result

    name = f"spas-sweep-stop-{uuid.uuid4().hex[:8]}"
    stop = Event(name, client=client)
    futures = {}
    for t in tasks:
        futures[client.submit(dask_task, {**t, "stop": name}, key=f"spas-run-{t['key']}-{name}",
                              pure=False)] = t
    finished = []
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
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
        stop.set()
        pending = [f for f in futures if f not in finished]
        wait(pending, timeout=STOP_WAIT_S)
        done = [f.result() for f in pending if f.status == "finished"]
        client.cancel(pending)
        stop_leftovers(out_dir)
        raise Interrupted([r for r in done if r["status"] != "interrupted"]) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stop_leftovers(out_dir: Path, grace_s: float = 15.0) -> list[int]:
    """Stop every launcher (or analysis) still running from an attempt directory under
    out_dir/attempts/ (SIGINT to its process group, SIGKILL after grace_s), and remove the
    attempt directories of runs that no longer run. The pids it had to stop."""
    import shutil
    import socket

    root = Path(out_dir) / "attempts"
    here = f"-{socket.gethostname()}-"
    pids = {}
    for pid_file in root.glob(f"*{here}*/pid"):
        try:
            pids[int(pid_file.read_text())] = pid_file.parent
        except (OSError, ValueError):
            continue
    live = [p for p in pids if _alive(p)]
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, 5.0)):
        for p in live:
            try:
                os.killpg(p, sig)
            except (ProcessLookupError, PermissionError):
                pass
        end = time.monotonic() + wait_s
        while any(_alive(p) for p in live) and time.monotonic() < end:
            time.sleep(0.2)
        live = [p for p in live if _alive(p)]
        if not live:
            break
    for attempt in root.glob(f"*{here}*"):
        pid_file = attempt / "pid"
        try:
            running = _alive(int(pid_file.read_text()))
        except (OSError, ValueError):
            running = False
        if not running:
            shutil.rmtree(attempt, ignore_errors=True)
    return list(pids)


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
    except Interrupted as exc:
        for r in exc.results:
            results[r["key"]] = {**r, "cached": False}
        raise Interrupted([results[t["key"]] for t in tasks if t["key"] in results]) from None
    return [results[t["key"]] for t in tasks]
