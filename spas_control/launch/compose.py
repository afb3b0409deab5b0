"""Every node of a scenario in one process (`spas-launch --composed`), and `run_scenario()`.

The same nodes as the separate-process run, with the same parameters (the dicts of
`node_params.node_parameters`, given as `parameter_overrides`), names and namespaces
(`Node(..., namespace="/armN")`), on one `rclpy.experimental.EventsExecutor` driven by a
`spin_once` loop (never `.spin()`: on these Jazzy wheels it busy-loops without running timers;
docs/CONVENTIONS.md); `executor="single"` puts them on rclpy's SingleThreadedExecutor instead
(`spas-launch --composed --executor single`; the benchmarks compare the two). Nodes are
constructed in start-up order, the bridge last, in a Context of the run's own (its
ROS_DOMAIN_ID), so the same process can run several scenarios one after the other (tests,
benchmarks).

End of the run: the experiment node shuts the context down when the scenario is complete
(without an experiment node, and in lockstep: the bridge at its `stop_after_s`, once the last
sample is answered; the loop then drains what is queued to the recorder). Completed = the
experiment says so (its `done` flag, set when it logs "scenario complete"), or, without an
experiment, the bridge's `finished`.
A node's exception in a callback ends the run (reported, exit code 1); Ctrl-C gives 130.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from spas_control.launch.scenario import Scenario, load_scenario
from spas_control.launch.schema import EXIT_CONFIG, LAYOUTS, ScenarioError
from spas_control.launch.supervisor import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    LoopReport,
    Printer,
    Progress,
    RunPlan,
    RunResult,
    compose_stack,
    finish_result,
    localhost_unless_profiled,
    prepare_run,
    refuse_process_faults,
    ros_domain,
    run_processes,
)

EXECUTORS = {"events": "EventsExecutor", "single": "SingleThreadedExecutor"}
"""`run_composed`'s executor choices: name -> the rclpy executor class."""


def node_class(module_name: str):
    """The rclpy Node subclass defined in a node module (one per module)."""
    from rclpy.node import Node

    module = importlib.import_module(module_name)
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
               if issubclass(c, Node) and c is not Node and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise ScenarioError(f"{module_name}: expected one Node subclass, found "
                            f"{[c.__name__ for c in classes]}", source="launcher")
    return classes[0]


def parameter_overrides(parameters: Mapping[str, Any]) -> list:
    """rclpy Parameters of a node's typed dict (the same values its params file carries)."""
    from rclpy.parameter import Parameter

    return [Parameter(name, value=value) for name, value in parameters.items()]


def run_composed(plan: RunPlan, *, network: bool = False, printer: Printer | None = None,
                 timeout_s: float | None = None,
                 on_start: Callable[[dict, Any], None] | None = None,
                 executor: str = "events", max_misses: int | None = None) -> RunResult:
    """Run a plan with every node in this process (module docstring).

    executor: "events" (rclpy.experimental.EventsExecutor, the default) or "single"
    (rclpy.executors.SingleThreadedExecutor), both driven by the same spin_once loop.

    on_start(nodes, executor): called once every node exists, before the first spin (tests
    and benchmarks add their own nodes to the executor there; `nodes` maps labels to nodes).
    timeout_s: wall-clock limit of the run (None: 60 s + 30 × scenario.duration).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    from spas_control.params import ConfigurationError as ConfigError
    from spas_node.runtime import freeze_start_up_objects

    if executor not in EXECUTORS:
        raise ValueError(f"executor: one of {', '.join(EXECUTORS)}, got {executor!r}")
    printer = printer or Printer()
    say = printer.launch
    scn = plan.scenario
    refuse_process_faults(scn, "--layout composed")
    timeout_s = timeout_s if timeout_s is not None else 60.0 + 30.0 * scn.duration_s
    t0 = time.monotonic()
    nodes: dict[str, Any] = {}
    with ros_domain() as (domain, chosen):
        localhost_unless_profiled(network)
        say(f"scenario {scn.name!r} ({scn.source}), {scn.mode}, {scn.duration_s:g} s simulated, "
            f"composed: {len(plan.nodes)} nodes in one process on the {EXECUTORS[executor]}")
        say(f"run dir {plan.run_dir}")
        say(f"ROS_DOMAIN_ID={domain}" + (" (picked free)" if chosen else " (from the environment)"))
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        executor_cls = EventsExecutor if executor == "events" else SingleThreadedExecutor
        executor = executor_cls(context=context)
        code, completed, reason = EXIT_FAILED, False, ""
        startup = run_s = 0.0
        sim_time = None
        try:
            try:
                for inst in plan.nodes:
                    cls = node_class(inst.module)
                    remaps = [a for src, dst in inst.remaps for a in ("-r", f"{src}:={dst}")]
                    node = cls(context=context, namespace=inst.namespace or None,
                               parameter_overrides=parameter_overrides(inst.parameters),
                               cli_args=["--ros-args", *remaps] if remaps else None)
                    nodes[inst.label] = node
                    executor.add_node(node)
            except ConfigError as exc:
                code, reason = EXIT_CONFIG, f"{inst.label}: configuration error: {exc}"
                raise _Stop from None
            freeze_start_up_objects()  # no full collection of the start-up objects mid-run
            if on_start is not None:
                on_start(nodes, executor)
            bridge = nodes.get("sim_bridge")
            if bridge is not None:
                bridge.shutdown_when_finished = False  # this loop ends the run (drain first)
                bridge.request_start()  # sample 0 once its subscribers matched
            startup = time.monotonic() - t0
            say(f"all {len(nodes)} nodes constructed in {startup:.2f} s")
            t_run = time.monotonic()
            deadline = t_run + timeout_s
            progress = Progress(printer, scn)
            with printer.around_status():  # node logs go above the live line
                try:
                    while context.ok():
                        executor.spin_once(timeout_sec=0.1)
                        if progress.due():
                            progress.show(_sim_time(nodes),
                                          getattr(bridge, "deadline_misses", None))
                        if bridge is not None and bridge.finished:
                            _drain(executor, nodes)  # the last sample's answers reach the bag
                            break
                        if time.monotonic() > deadline:
                            reason = f"timeout: not complete after {timeout_s:g} s wall"
                            break
                except ExternalShutdownException:
                    pass  # a node shut the context down inside spin_once: the end of the run
                except KeyboardInterrupt:
                    code, reason = EXIT_INTERRUPTED, "interrupted"
                except Exception:
                    reason = "a node raised in a callback:\n" + traceback.format_exc()
                finally:
                    progress.end()
            run_s = time.monotonic() - t_run
            sim_time = _sim_time(nodes)
            if not reason:
                completed = _completed(plan, nodes, sim_time)
                if completed:
                    code, reason = EXIT_OK, "the scenario ran to its end"
                else:
                    reason = f"the graph shut down before the end (simulated time {sim_time})"
        except _Stop:
            pass
        finally:
            t_stop = time.monotonic()
            for node in reversed(list(nodes.values())):
                with contextlib.suppress(Exception):
                    executor.remove_node(node)
                with contextlib.suppress(Exception):
                    node.destroy_node()
            with contextlib.suppress(Exception):
                executor.shutdown(timeout_sec=1.0)
            rclpy.try_shutdown(context=context)
            shutdown = time.monotonic() - t_stop
    result = RunResult(code, completed, reason, plan.run_dir, plan.bag_dir, sim_time, startup,
                       run_s, shutdown, time.monotonic() - t0, nodes=nodes,
                       loop=_loop_report(scn.mode, nodes))
    say(f"timings: {result.timings()}")
    say(f"run dir {plan.run_dir}" + (f", bag {plan.bag_dir}" if plan.bag_dir else ""))
    return finish_result(result, say, max_misses)


def _loop_report(mode: str, nodes: dict) -> LoopReport | None:
    """The bridge's counts and the safety monitor's stop, read off the nodes themselves."""
    bridge = nodes.get("sim_bridge")
    if bridge is None:
        return None
    report = LoopReport(mode, getattr(bridge, "cycles", None),
                        getattr(bridge, "deadline_misses", None), bridge.timing.stalls)
    stop = getattr(nodes.get("safety_monitor"), "stop", None)
    if stop is not None and getattr(stop, "trips", 0) and stop.cause is not None:
        report.stops.append(((stop.since_ns or 0) / 1e9, str(stop.cause)))
    return report


class _Stop(Exception):
    pass


def _drain(executor, nodes: dict) -> None:
    """The bridge has finished: what is queued still runs (the last sample's answers on their
    way to the recorder) until the recorder took nothing new for a moment
    (`spas_node.runtime.drain`); without a recorder, one more pass over what is ready."""
    from spas_node.runtime import drain

    recorder = nodes.get("recorder")
    if recorder is not None and hasattr(recorder, "messages_taken"):
        drain(executor, recorder, quiet_s=0.1)
    else:
        for _ in range(50):
            executor.spin_once(timeout_sec=0.0)


def _sim_time(nodes: dict) -> float | None:
    bridge = nodes.get("sim_bridge")
    scene = getattr(bridge, "scene", None)
    return None if scene is None else float(scene.sim_time_s)


def _completed(plan: RunPlan, nodes: dict, sim_time: float | None) -> bool:
    experiment = nodes.get("experiment")
    if experiment is not None:
        for name in ("completed", "done"):  # the experiment's "scenario complete" flag
            flag = getattr(experiment, name, None)
            if isinstance(flag, bool):
                return flag
    if experiment is None and "sim_bridge" in nodes:
        return bool(getattr(nodes["sim_bridge"], "finished", False))
    period = plan.scenario.control_period_s
    return sim_time is not None and sim_time >= plan.scenario.duration_s - period - 1e-9


def run_scenario(scenario: str | Path | Mapping | Scenario, overrides: Iterable = (),
                 composed: bool = True, *, mode: str | None = None,
                 duration: float | None = None, bag: str | Path | None = None,
                 run_dir: str | Path | None = None, gui: bool = False,
                 nodes: Iterable[str] | None = None, network: bool = False,
                 timeout_s: float | None = None, quiet: bool = False, out=None,
                 on_start: Callable[[dict, Any], None] | None = None,
                 executor: str = "events", stack: bool = False,
                 layout: str | None = None) -> RunResult:
    """Validate and run a scenario; returns when it completes (or fails) with a RunResult.

    scenario: a name (config/experiments/NAME.yaml), a path, a dict or a loaded Scenario;
    overrides: "key=value" strings or (key, value) pairs (`--set`); composed: every node in
    this process (True) or each in its own process (False); mode/duration: as --lockstep /
    --realtime / --duration; bag: record to this bag directory (`--bag`); run_dir: default
    runs/<name>-<time>; nodes: a subset of the node kinds; quiet: no output (out: a stream);
    executor: the composed run's executor, "events" or "single" (`run_composed`); stack: with
    composed False, every node but the bridge in one process (`supervisor.compose_stack`);
    layout: one of `LAYOUTS` ("stack", "isolated", "composed", as `spas-launch --layout`),
    given instead of composed/stack.
    Raises ScenarioError (nothing started) when the scenario does not validate.
    """
    if layout is not None:
        if layout not in LAYOUTS:
            raise ValueError(f"layout: one of {', '.join(LAYOUTS)}, got {layout!r}")
        composed, stack = layout == "composed", layout == "stack"
    extra = list(overrides)
    if mode is not None:
        extra.append(("scenario.mode", mode))
    if duration is not None:
        extra.append(("scenario.duration", float(duration)))
    node_list = list(nodes) if nodes is not None else None
    if isinstance(scenario, Scenario):
        if extra:
            raise ScenarioError("give overrides when loading, not with a loaded Scenario")
        scn = scenario
    else:
        scn = load_scenario(scenario, extra, nodes=node_list)
    plan = prepare_run(scn, run_dir=run_dir, bag=bag, gui=gui, nodes=node_list)
    if stack and not composed:
        plan = compose_stack(plan)
    stream = open(os.devnull, "w") if quiet else (out or sys.stdout)  # noqa: SIM115
    try:
        printer = Printer(stream)
        if composed:
            return run_composed(plan, network=network, printer=printer, timeout_s=timeout_s,
                                on_start=on_start, executor=executor)
        return run_processes(plan, network=network, printer=printer, timeout_s=timeout_s)
    finally:
        if quiet:
            stream.close()


__all__ = ["run_scenario", "run_composed", "node_class", "parameter_overrides", "EXECUTORS"]
