"""What every spas node shares (the control nodes and the simulator's bridge alike):
declared-and-validated parameters and the Jazzy main loop.

Parameters (after ros2_controllers' generate_parameter_library): each node lists its
parameters once as `ParamSpec`s (name, default, description, range or choices); `declare_all`
declares them with a typed `ParameterDescriptor` and validates every value before the first
cycle. A bad value raises `ConfigError` naming the parameter and the allowed range, and
`run_node` turns that into a one-line message and exit code 2, before any motion.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from spas_control.params import ConfigError, ConfigurationError, ParamSpec
from spas_control.streams import BurstCounter
from spas_msgs_py.enums import DiagnosticLevel

EXIT_CONFIG = 2
RCLError = _rclpy.RCLError

__all__ = ["BurstRejects", "ConfigError", "ParamSpec", "config_file", "declare_all", "descriptor",
           "run_node", "run_nodes"]


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The typed ROS ParameterDescriptor of a ParamSpec (range, choices, unit)."""
    d = ParameterDescriptor(name=spec.name, description=spec.text, type=_ros_type(spec.default))
    if isinstance(spec.default, float) and (spec.min is not None or spec.max is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.min if spec.min is not None else -math.inf),
            to_value=float(spec.max if spec.max is not None else math.inf), step=0.0)]
    elif (isinstance(spec.default, int) and not isinstance(spec.default, bool)
          and (spec.min is not None or spec.max is not None)):
        d.integer_range = [IntegerRange(
            from_value=int(spec.min if spec.min is not None else -(2**62)),
            to_value=int(spec.max if spec.max is not None else 2**62), step=1)]
    d.additional_constraints = ("" if spec.choices is None
                                else f"one of {list(spec.choices)}")
    return d


def _ros_type(default: Any) -> int:
    if isinstance(default, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(default, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(default, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(default, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(default, (list, tuple)):
        if default and all(isinstance(v, float) for v in default):
            return ParameterType.PARAMETER_DOUBLE_ARRAY
        if default and all(isinstance(v, int) and not isinstance(v, bool) for v in default):
            return ParameterType.PARAMETER_INTEGER_ARRAY
        if default and all(isinstance(v, str) for v in default):
            return ParameterType.PARAMETER_STRING_ARRAY
        raise TypeError(f"list parameter default {default!r}: use a non-empty homogeneous list")
    raise TypeError(f"unsupported parameter default {default!r}")


def declare_all(node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter with its descriptor, validate all, return {name: value}."""
    values = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except Exception as exc:  # rclpy raises several types for a bad override
            raise ConfigError(f"parameter '{spec.name}': {exc}") from exc
        values[spec.name] = spec.check(param.value)
    return values


class BurstRejects:
    """Log and /diagnostics side of a node's rejected input, counted by a
    `spas_control.streams.BurstCounter` (`self.rejects`): the first reject of a burst is logged
    and reported (WARN), the rest counted; `end_burst(stamp)` at the next accepted sample logs
    and reports its end (OK). The node provides `report(level, message, stamp)` and calls
    `init_rejects()` in its constructor. A burst's first report is stamped with the last
    accepted sample (0 before any): the nodes run on sample stamps, not on a clock of their
    own (they do not need `use_sim_time`)."""

    def init_rejects(self) -> None:
        self.rejects = BurstCounter()
        self.accepted_stamp = 0  # ns (or a builtin_interfaces Time) of the last accepted sample

    def reject(self, cause: str, reason) -> None:
        """Count a rejected input; log and report only the first of a burst. Returns None (the
        value a rejected input carries on)."""
        if self.rejects.reject(str(reason), cause):
            self.get_logger().warning(f"rejected {cause}: {reason} (further rejects of this "
                                      f"burst are counted, not logged)")
            self.report(DiagnosticLevel.WARN, f"rejected {cause}: {reason}",
                        self.accepted_stamp)

    def end_burst(self, stamp) -> None:
        """An input was accepted: a burst of rejects, if any, is over (logged and reported)."""
        self.accepted_stamp = stamp
        if self.rejects.run:
            self.get_logger().info(f"accepting input again after {self.rejects.run} rejected")
            self.report(DiagnosticLevel.OK,
                        f"recovered after {self.rejects.run} rejected inputs", stamp)
            self.rejects.accept()


def config_file(value: str):
    """A file named by a parameter: an absolute path as given, a relative one under the
    package's config/ directory (`calibration_file`, `model_file`, `plan_file`)."""
    from pathlib import Path

    from spas_msgs_py.paths import config_path

    path = Path(value).expanduser()
    return path if path.is_absolute() else config_path(value)


def freeze_start_up_objects() -> None:
    """Collect once, then move every object alive now into the permanent generation
    (`gc.freeze`), so the garbage collector never traverses them again. Called when a node
    (or the composed graph) is built and before it spins: the imports (numpy, pinocchio,
    rclpy, the message classes) and the construction leave ~10^5 long-lived objects, and the
    first full collection of the run then stopped every node process for 45-210 ms within the
    first ~2 s of a realtime exp4 run (measured with gc.callbacks: the estimator 208 ms, a
    trajectory generator 129 ms, the bridge 24 ms) — longer than the safety monitor's 165 ms
    liveness window, which it then tripped. After the freeze the run's collections only see
    what the run allocates (none over 3 ms in the nodes of the same run)."""
    gc.collect()
    gc.freeze()


def run_node(make_node: Callable[[], Any], args: list[str] | None = None,
             name: str = "spas") -> int:
    """Jazzy node main: init, spin, shut down cleanly; exit 2 on a configuration error.

    SIGINT/SIGTERM only set a flag that ends the spin loop between callbacks (rclpy's own
    handlers would shut the context down in the middle of one: a bridge sample half
    published, "publisher's context is invalid" tracebacks, a recorder closed mid-write)."""
    return run_nodes([make_node], args, name)


def run_nodes(makers: Sequence[Callable[[], Any]], args: list[str] | None = None,
              name: str = "spas") -> int:
    """`run_node` for several nodes in one process, on one executor (a container: the
    launcher's stack layout): constructed in order, destroyed in reverse order, the
    process's end when any of them shuts the context down (the experiment at the end of the
    scenario) or on SIGINT/SIGTERM. On a signal the nodes with a `STOP_FIRST` rank have their
    `stop_first()` called in rank order (the safety monitor stops watching, the controllers
    send their last zero commands), and a recorder (`messages_taken`) drains for up to 0.5 s
    before every node is destroyed."""
    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # a --ros-args the rcl parser refuses (a params file that is
        for sig, handler in previous.items():  # missing or not YAML): one line, exit 2
            signal.signal(sig, handler)
        print(f"[{name}] configuration error: {_rcl_message(exc)}", file=sys.stderr, flush=True)
        return EXIT_CONFIG
    nodes: list[Any] = []
    try:
        for make_node in makers:
            nodes.append(make_node())
        freeze_start_up_objects()
        executor = _executor(nodes[0].context)
        for node in nodes:
            executor.add_node(node)
        spin(executor, nodes[0].context, stop)
        if stop:  # as the launcher stops separate processes: the monitor stops watching, the
            for node in sorted((n for n in nodes if hasattr(n, "STOP_FIRST")),  # controllers
                               key=lambda n: n.STOP_FIRST):  # send their last zero commands,
                node.stop_first()  # and a recorder beside them records the zeros the bridge,
            for node in nodes:  # still running, applies

                if hasattr(node, "messages_taken"):
                    drain(executor, node, limit_s=0.5)
    except (ConfigurationError, ParameterException) as exc:  # ours, a model file's, or
        # rclpy's (a --ros-args/params-file value of the wrong type for a declared parameter)
        print(f"[{name}] configuration error: {exc}", file=sys.stderr, flush=True)
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _rcl_message(exc: Exception) -> str:
    """rcl's error without its C source locations ("..., at /project/src/parse.c:841")."""
    text = " ".join(str(exc).split())
    return text.split(", at /")[0].removeprefix("failed to initialize rcl: ")


def drain(executor, node, quiet_s: float = 0.15, limit_s: float = 2.0) -> None:
    """After a stop signal: keep taking what has already arrived (a node that counts
    `messages_taken`, the recorder) until nothing new came for `quiet_s`, at most `limit_s`, so
    messages already delivered to its readers are not dropped with the process."""
    import time

    end = time.monotonic() + limit_s
    last, quiet_since = node.messages_taken(), time.monotonic()
    while rclpy.ok(context=node.context) and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        now = node.messages_taken()
        if now != last:
            last, quiet_since = now, time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return


def spin(executor, context=None, stop=()) -> None:
    """Spin until shutdown or until `stop` is non-empty. Not `executor.spin()`: on these Jazzy
    wheels the EventsExecutor's spin() busy-loops without running timer callbacks (seen: 0
    ticks in 5 s at 100 % CPU, and SIGTERM ignored), while spin_once() dispatches timers and
    messages normally."""
    while not stop and rclpy.ok(context=context):
        executor.spin_once(timeout_sec=0.1)


def _executor(context=None):
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    except ImportError:  # pragma: no cover - Jazzy has it
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
