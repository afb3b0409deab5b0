"""Process supervision: every node of a scenario as its own process, as `ros2 launch` runs them
(the `stack` and `isolated` layouts; docs/ARCHITECTURE.md "Deployment layouts").

Per node: its console script (or `python -m module`) with `--ros-args` remaps and its params
file, in its own session, with the run's DDS environment (`dds_environment`), its output
prefixed with its name and copied to `<run_dir>/logs/<node>.log`. `RunPlan.stack` names the
nodes that run composed in one process (spas_control.launch.container).

Start-up is ordered in stages (`node_table.start_stages`); a stage starts once every node
started so far is up and has its inputs matched; then `/sim/start` sets the loop going.
End: the bridge (lockstep) or the experiment (realtime) ends the run; then SIGINT, SIGTERM,
SIGKILL to the children in order (safety monitor, controllers, the rest, bridge, recorder), as
on Ctrl-C, a node's death or the timeout. Exit codes: 0 completed; 1 a node died or timed out;
2 a node refused its configuration; 3 ran to its end in a protective stop or over the miss
budget; 130 interrupted. The full protocol: docs/launcher.md "Process supervision".
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, TextIO

from spas_control.launch.node_params import NodeInstance, node_parameters
from spas_control.launch.params_files import write_params_files
from spas_control.launch.scenario import Scenario
from spas_control.launch.schema import EXIT_CONFIG, ScenarioError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_STOPPED = 3  # the scenario ran to its end, but in a protective stop or over the miss budget
EXIT_INTERRUPTED = 130
SIGINT_GRACE_S = 5.0
RECORDER_DRAIN_S = 0.2  # after the graph stopped, before the recorder is told to
SIGTERM_GRACE_S = 5.0
SETTLE_S = 1.0
START_SETTLE_S = 0.5  # after the last stage matched, before /sim/start
DEATH_GRACE_S = 1.0  # a node died mid-run: wall time the stack gets to react before the stop
"""Wall time between the graph showing everything matched and the stage that starts the loop."""
LAUNCHER_NODE = "_spas_launch"
PROGRESS_PERIOD_S = 0.25  # wall s between two rewrites of the live line (a TTY only)
CLEAR_LINE = "\r\033[K"  # carriage return, erase to the end of the line
_COLOURS = ("36", "33", "32", "35", "34", "31", "96", "93", "92", "95", "94", "91")


# ================================================================================ the run plan


@dataclass
class RunPlan:
    """What one run starts: the validated scenario, the nodes with their parameters, and where
    its files go (run_dir/scenario.yaml, run_dir/params/, run_dir/logs/, the bag)."""

    scenario: Scenario
    nodes: list[NodeInstance]
    run_dir: Path
    bag_dir: Path | None = None
    params_files: dict[str, Path] = field(default_factory=dict)
    gui: bool = False
    stack: tuple[str, ...] = ()
    """fqns of the nodes composed into one process, `stack` (`compose_stack`); the others run
    one process each."""

    @property
    def has_experiment(self) -> bool:
        return any(n.kind == "experiment" for n in self.nodes)


STACK_LABEL = "stack"
STACK_APART = ("sim_bridge",)
"""Kinds that keep their own process in `compose_stack`: the physics, the stand-in for the
robot's hardware driver (its pace is the loop's; on 2 cores it gets a core of its own)."""


def process_faults(scenario: Scenario, layout: str = "composed") -> list[str]:
    """The scenario's faults that `layout` cannot run, described: a kill acts on a node's own
    process, so it needs the node alone in one (isolated; in the stack layout only the bridge
    is); a signal goes to the launcher, which must be a process apart from the nodes (not
    composed)."""
    from spas_control.faults import PROCESS_KINDS

    def runs_in(f) -> bool:
        if layout == "isolated" or f.kind not in PROCESS_KINDS:
            return True
        return layout == "stack" and (f.kind == "signal" or f.node in STACK_APART)

    return [f.describe() for f in scenario.faults if not runs_in(f)]


def default_layout(scenario: Scenario) -> str:
    """`stack`, or `isolated` for a scenario whose faults kill a node of the stack."""
    return "isolated" if process_faults(scenario, "stack") else "stack"


def refuse_process_faults(scenario: Scenario, layout_flag: str) -> None:
    """ScenarioError if the scenario has kill or signal faults the layout (`layout_flag`,
    "--layout NAME") cannot run (`process_faults`)."""
    needs = process_faults(scenario, layout_flag.split()[-1])
    if needs:
        raise ScenarioError(f"{'; '.join(needs)}: kill and signal faults need one process per "
                            f"node (--layout isolated, not {layout_flag})", "faults",
                            scenario.source)


def compose_stack(plan: RunPlan) -> RunPlan:
    """The plan with every node but `STACK_APART` composed into one process (`spas-launch
    --layout stack`, the default): on 2 cores the physics and the stack then each have a core,
    at the cost of one cross-process hop each way per cycle. A fault that kills a node of the
    stack needs a process per node (ScenarioError)."""
    import dataclasses

    refuse_process_faults(plan.scenario, "--layout stack")
    return dataclasses.replace(plan, stack=tuple(n.fqn for n in plan.nodes
                                                 if n.kind not in STACK_APART))


@dataclass
class RunResult:
    """How a run ended. exit_code as the CLI's; completed: the scenario ran to its end;
    reason: one line; sim_time_s: the last /clock seen; timings (wall s): startup_s (first
    start → graph matched), run_s (→ end of scenario or failure), shutdown_s, total_s;
    exit_codes: {node label: process exit code (negative: signal)}; nodes: the composed run's
    node objects (destroyed) or empty."""

    exit_code: int
    completed: bool
    reason: str
    run_dir: Path
    bag_dir: Path | None
    sim_time_s: float | None = None
    startup_s: float = 0.0
    run_s: float = 0.0
    shutdown_s: float = 0.0
    total_s: float = 0.0
    exit_codes: dict[str, int] = field(default_factory=dict)
    nodes: dict[str, Any] = field(default_factory=dict)
    sim_start_s: float = 0.0
    """Simulated time when the run phase began (> 0 in realtime: the clock runs from the
    bridge's start, before the graph is matched)."""
    loop: LoopReport | None = None
    """What the bridge and the safety monitor said of the loop (None: no bridge seen)."""

    def timings(self) -> str:
        rtf = ""
        if self.sim_time_s and self.run_s > 0:
            rtf = f" ({(self.sim_time_s - self.sim_start_s) / self.run_s:.2f}x real time)"
        sim = f"{self.sim_time_s:.3f} s" if self.sim_time_s is not None else "n/a"
        return (f"start-up {self.startup_s:.2f} s, run {self.run_s:.2f} s for {sim} simulated"
                f"{rtf}, shutdown {self.shutdown_s:.2f} s, total {self.total_s:.2f} s wall")


@dataclass
class LoopReport:
    """The loop as the launcher saw it: the bridge's cycle, deadline-miss and stall counts
    (its `sim_bridge: loop` /diagnostics entry, or the node itself when composed), the
    protective stops the safety monitor reported ((sample time s, cause)), and in realtime the
    sample -> command latency: from a sample's /clock to each arm's first command stamped with
    it, as the launcher's own node received them (wall s; it includes the launcher's wake-ups,
    so it is an upper bound of the controllers' own)."""

    mode: str
    cycles: int | None = None
    deadline_misses: int | None = None
    stalls: int | None = None
    stops: list[tuple[float, str]] = field(default_factory=list)
    latency_s: list[float] = field(default_factory=list)

    def percentile_ms(self, q: float) -> float | None:
        if not self.latency_s:
            return None
        import numpy as np

        return float(np.percentile(self.latency_s, q)) * 1e3

    def summary(self) -> str:
        misses = "n/a" if self.deadline_misses is None else str(self.deadline_misses)
        text = f"loop: {self.cycles if self.cycles is not None else 'n/a'} cycles"
        if self.mode == "realtime":
            text += f", {misses} deadline misses, {self.stalls or 0} ticks over 100 ms late"
            if self.latency_s:
                text += (f"; sample -> command latency p50 {self.percentile_ms(50):.1f} ms, "
                         f"p99 {self.percentile_ms(99):.1f} ms, max "
                         f"{1e3 * max(self.latency_s):.1f} ms ({len(self.latency_s)} commands, "
                         "as the launcher received them)")
        else:
            text += " (lockstep: deadlines and latency do not apply)"
        return text

    def verdict(self, max_misses: int | None) -> str | None:
        """Why a completed run did not end well (None: it did)."""
        if self.stops:
            t, cause = self.stops[0]
            more = f" (and {len(self.stops) - 1} more)" if len(self.stops) > 1 else ""
            return f"PROTECTIVE STOP at {t:.3f} s: {cause}{more}"
        if (max_misses is not None and self.deadline_misses is not None
                and self.deadline_misses > max_misses):
            return (f"{self.deadline_misses} deadline misses, over the budget of "
                    f"{max_misses} (--max-deadline-misses)")
        return None


def finish_result(result: RunResult, say, max_misses: int | None = None) -> RunResult:
    """Print the loop summary and the run's verdict as the last line; a completed run that
    ended in a protective stop or over the deadline-miss budget exits EXIT_STOPPED."""
    if result.loop is not None:
        say(result.loop.summary())
        bad = result.loop.verdict(max_misses)
        if bad is not None and result.exit_code == EXIT_OK:
            result.exit_code, result.completed = EXIT_STOPPED, False
            result.reason = f"the scenario ran to its end, but: {bad}"
        elif bad is not None:
            result.reason += f"; {bad}"
    say(("scenario complete: " if result.completed else "run ended: ") + result.reason)
    return result


def default_run_dir(scenario: Scenario, root: Path | str = "runs") -> Path:
    return Path(root) / f"{scenario.name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


def resolve_bag_dir(bag: str | Path | None, run_dir: Path) -> Path | None:
    """`--bag DIR`: DIR itself when it does not exist (as `ros2 bag record -o DIR`); inside an
    existing directory, a bag named after the run (`DIR/<run dir name>`), or `<run dir>/bag`
    when that is the run dir itself (`--bag runs` with the default run dir runs/NAME-TIME);
    an existing bag (metadata.yaml) is refused."""
    if bag is None:
        return None
    run_dir = Path(run_dir).expanduser().resolve()
    path = Path(bag).expanduser().resolve()
    if path.exists():
        if not path.is_dir():
            raise ScenarioError(f"{str(path)!r} exists and is not a directory", source="--bag")
        if (path / "metadata.yaml").exists():
            raise ScenarioError(f"{str(path)!r} is an existing bag: choose a new name or the "
                                "directory that should hold the bag", source="--bag")
        path = path / run_dir.name
    if path == run_dir:
        path = run_dir / "bag"
    if path.exists():
        raise ScenarioError(f"{str(path)!r} exists", source="--bag")
    return path


def prepare_run(scenario: Scenario, *, run_dir: Path | str | None = None,
                bag: str | Path | None = None, gui: bool = False,
                nodes: Sequence[str] | None = None) -> RunPlan:
    """Per-node parameters and the run directory: `scenario.yaml` (the effective scenario, the
    experiment node's plan file) and `params/<fqn>.yaml`. Raises ScenarioError before anything
    is started."""
    run_dir = Path(run_dir) if run_dir is not None else default_run_dir(scenario)
    run_dir = run_dir.expanduser().resolve()
    bag_dir = resolve_bag_dir(bag, run_dir)
    instances = node_parameters(scenario, run_dir=run_dir, bag_dir=bag_dir, gui=gui, nodes=nodes)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "scenario.yaml").write_text(scenario.to_yaml())
    files = write_params_files(instances, run_dir)
    return RunPlan(scenario, instances, run_dir, bag_dir, files, gui)


# ============================================================================ environment


@contextlib.contextmanager
def ros_domain():
    """(domain id, chosen here): ROS_DOMAIN_ID when set, else a free one reserved with
    domain_coordinator for the duration of the run."""
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        if not env.isdigit():
            raise ScenarioError(f"ROS_DOMAIN_ID={env!r} is not a domain id (0-232)",
                                source="environment")
        yield int(env), False
        return
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        yield int(domain), True


def dds_environment(network: bool, environ=None) -> dict[str, str]:
    """The discovery and transport variables of a run (`ros_environment`; the CLI sets them in
    its own process too, before any participant exists, so the launcher's graph probe or the
    composed graph use the same transport). Not `network`: config/fastdds.xml (UDPv4 bound to
    127.0.0.1, loopback peers, fast announcements) under SUBNET, unless the user gave a
    profile file of their own (then LOCALHOST); `network`: UDPv4 without shared memory."""
    from spas_msgs_py.paths import config_path

    environ = os.environ if environ is None else environ
    ours = str(config_path("fastdds.xml"))
    given = environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    if not network and given in (None, ours):  # ours: set by the CLI for its own process
        return {"FASTRTPS_DEFAULT_PROFILES_FILE": ours, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if not network:
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}  # a profile of the user's own
    return {"FASTDDS_BUILTIN_TRANSPORTS": environ.get("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")}


def localhost_unless_profiled(network: bool) -> None:
    """A caller of the Python API (tests, benchmarks) keeps its own participants' transport;
    without a profile its discovery is still restricted to this machine."""
    if not network and "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def ros_environment(domain: int, run_dir: Path, network: bool, colour: bool) -> dict[str, str]:
    """The environment of the run's processes (module docstring)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    # No Fast DDS shared-memory transport in the run's processes: a process that opens a
    # starting or exited participant's SHM port (each `spas-topic` call) sleeps 1/3 of the
    # port's 1 s health check holding the participant's send path, and every publish() waits:
    # 312-333 ms bridge ticks, "silent (/clock)" stops. With ROS_AUTOMATIC_DISCOVERY_RANGE=
    # LOCALHOST rmw_fastrtps sets its own UDP + SHM transports whatever the XML says, so the
    # localhost restriction comes from config/fastdds.xml (UDPv4 bound to 127.0.0.1, peers
    # 127.0.0.1) under SUBNET; a shell with LOCALHOST still discovers the run over loopback UDP.
    env.update(dds_environment(network, env))
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("ROS_LOG_DIR", str(run_dir / "ros_log"))
    if colour:
        env.setdefault("RCUTILS_COLORIZED_OUTPUT", "1")
    return env


def container_command(nodes: Sequence[NodeInstance], params_files: dict[str, Path]) -> list[str]:
    """The command line of one process running `nodes` (spas_control.launch.container)."""
    from spas_control.launch.container import node_spec

    cmd = [sys.executable, "-m", "spas_control.launch.container"]
    for n in nodes:
        cmd += ["--node", node_spec(n.module, n.kind, n.namespace, params_files[n.fqn],
                                    n.remaps)]
    return cmd


def command_for(node: NodeInstance, params_file: Path) -> list[str]:
    """The node's command line: its console script (venv first, then PATH) or `python -m`."""
    bindir = str(Path(sys.executable).parent)
    exe = shutil.which(node.kind, path=os.pathsep.join([bindir, os.environ.get("PATH", "")]))
    head = [exe] if exe else [sys.executable, "-m", node.module]
    remaps = [arg for src, dst in node.remaps for arg in ("-r", f"{src}:={dst}")]
    return head + ["--ros-args", "-r", f"__node:={node.kind}", "-r",
                   f"__ns:={node.namespace or '/'}", *remaps, "--params-file", str(params_file)]


def _signal_name(code: int) -> str:
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"{code} ({signal.Signals(-code).name})"
    return str(code)


# ================================================================================ the printer


class Printer:
    """Line-wise output of the launcher and its children, `[name] line`, coloured on a TTY;
    on a TTY also one live line below them (`status`), rewritten in place."""

    def __init__(self, out: TextIO | None = None, colour: bool | None = None,
                 live: bool | None = None):
        self.out = out if out is not None else sys.stdout
        tty = _isatty(self.out)
        self.colour = tty if colour is None else colour
        self.live = tty if live is None else live
        self.lock = threading.Lock()
        self.colours: dict[str, str] = {}
        self._status = ""  # the live line shown now ("": none)

    def _prefix(self, name: str) -> str:
        prefix = f"[{name}]"
        if self.colour:
            code = "1" if name == "launch" else self.colours.setdefault(
                name, _COLOURS[len(self.colours) % len(_COLOURS)])
            prefix = f"\033[{code}m{prefix}\033[0m"
        return prefix

    def _write(self, text: str) -> None:
        try:
            self.out.write(text)
            self.out.flush()
        except (ValueError, OSError):  # closed output: keep running
            pass

    def line(self, name: str, text: str) -> None:
        with self.lock:  # the live line is cleared, the line printed, the live line redrawn
            self._write(f"{CLEAR_LINE if self._status else ''}{self._prefix(name)} {text}\n"
                        f"{self._status}")

    def launch(self, text: str) -> None:
        self.line("launch", text)

    def status(self, text: str) -> None:
        """Show `text` as the live line (on a TTY only; cut to the terminal's width, since a
        wrapped line cannot be rewritten in place)."""
        if not self.live:
            return
        width = shutil.get_terminal_size((100, 24)).columns - 1
        line = f"{self._prefix('launch')} {text[:max(width - 9, 10)]}"
        with self.lock:
            if line != self._status:
                self._status = line
                self._write(CLEAR_LINE + line)

    @contextlib.contextmanager
    def around_status(self, fd: int = 2):
        """While the live line is on (a TTY), what this process writes to `fd` below Python
        (the rcutils log lines of composed nodes) passes through the printer, so that each
        line goes above the live line instead of onto it; else nothing changes."""
        if not self.live:
            yield
            return
        saved = os.dup(fd)
        read_end, write_end = os.pipe()
        os.dup2(write_end, fd)
        os.close(write_end)

        def pump() -> None:
            with os.fdopen(read_end, "rb", buffering=0) as pipe:
                for chunk in iter(lambda: pipe.read(65536), b""):
                    with self.lock:
                        self._write(CLEAR_LINE if self._status else "")
                        with contextlib.suppress(OSError):
                            os.write(saved, chunk)
                        self._write(self._status if chunk.endswith(b"\n") else "")

        thread = threading.Thread(target=pump, daemon=True, name=f"fd{fd}")
        thread.start()
        try:
            yield
        finally:
            os.dup2(saved, fd)  # closes the pipe's last write end: the pump reads to its end
            thread.join(timeout=2.0)
            os.close(saved)

    def end_status(self) -> None:
        """Remove the live line (the lines after it are ordinary output again)."""
        with self.lock:
            if self._status:
                self._status = ""
                self._write(CLEAR_LINE)


def _isatty(out) -> bool:
    try:
        return bool(out.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


def progress_text(sim_s: float | None, duration_s: float, rtf: float | None,
                  misses: int | None, mode: str) -> str:
    """The live line: simulated time of the duration, the real-time factor, and in realtime
    the deadline misses the bridge reported."""
    text = f"t = {'-' if sim_s is None else f'{sim_s:.2f}'} / {duration_s:.2f} s simulated"
    if rtf is not None:
        text += f", {rtf:.2f}x real time"
    if mode == "realtime":
        text += f", {'-' if misses is None else misses} deadline misses"
    return text


class Progress:
    """The run phase's live line on a Printer: `due()` at most every PROGRESS_PERIOD_S of wall
    time, then `show(sim_s, misses)`; the real-time factor is the simulated time since the start
    over the wall time since the start, both at the moment the simulated time was last seen to
    change (the bridge reports it once a second in lockstep)."""

    def __init__(self, printer: Printer, scenario: Scenario, sim_start_s: float = 0.0):
        self.printer, self.scenario, self.sim_start_s = printer, scenario, sim_start_s
        self.t_run = self._next = time.monotonic()
        self._sim, self._rtf = None, None

    def due(self) -> bool:
        if not self.printer.live:
            return False
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + PROGRESS_PERIOD_S
        return True

    def show(self, sim_s: float | None, misses: int | None) -> None:
        if sim_s is not None and sim_s != self._sim:
            self._sim, wall = sim_s, time.monotonic() - self.t_run
            self._rtf = (sim_s - self.sim_start_s) / wall if wall > 0.1 else None
        self.printer.status(progress_text(self._sim, self.scenario.duration_s, self._rtf, misses,
                                          self.scenario.mode))

    def end(self) -> None:
        self.printer.end_status()


# ================================================================================= processes


class Child:
    """One process (a node, or the composed stack: `nodes`), its output pump and its log
    file."""

    def __init__(self, label: str, nodes: list[NodeInstance], cmd: list[str], env: dict,
                 log_path: Path, printer: Printer):
        self.label, self.nodes, self.cmd = label, nodes, cmd
        self.kinds = {n.kind for n in nodes}
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self.log = open(log_path, "w", buffering=1)  # noqa: SIM115 - closed by the pump
        self.log.write("$ " + " ".join(cmd) + "\n")
        self.proc = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.pump = threading.Thread(target=self._pump, args=(printer,), daemon=True,
                                     name=f"out:{label}")
        self.pump.start()

    def _pump(self, printer: Printer) -> None:
        try:
            for raw in iter(self.proc.stdout.readline, b""):
                text = raw.decode("utf-8", errors="replace").rstrip("\n")
                printer.line(self.label, text)
                with contextlib.suppress(ValueError):
                    self.log.write(text + "\n")
        finally:
            self.proc.stdout.close()
            self.log.close()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self) -> int | None:
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, sig)


class GraphProbe:
    """The launcher's own rclpy node: graph queries for readiness, and the progress of
    simulated time: in realtime from /clock (raw; its stamps also time the sample -> command
    latency), in lockstep from the bridge's /diagnostics (a /clock delivery every cycle cost
    the launcher ~0.8 ms of CPU per cycle, on the cores the lockstep run is bound by)."""

    def __init__(self, domain: int, mode: str = "realtime"):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(LAUNCHER_NODE, context=self.context,
                                      start_parameter_services=False)
        self.sim_time_s: float | None = None
        if mode == "realtime":
            self.node.create_subscription(Clock, "/clock", self._on_clock,
                                          qos_profile_sensor_data, raw=True)
        self._start_pub = None
        self.loop: LoopReport | None = None
        self._clock_wall: dict[int, float] = {}  # sample stamp ns -> wall s of its /clock
        self._answered: set[tuple[int, int]] = set()  # (arm, stamp ns)
        self.timing = True  # latency is counted in the run phase only (not while stopping)
        try:
            self.executor = EventsExecutor(context=self.context)
        except io.UnsupportedOperation:  # it enables faulthandler, which needs a real stderr:
            from rclpy.executors import SingleThreadedExecutor  # not so under pytest's capsys

            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def watch_loop(self, mode: str, n_arms: int) -> None:
        """Follow the loop for `LoopReport`: /diagnostics (the bridge's counts, the safety
        monitor's stops) and, in realtime, every arm's joint_command (raw: only its stamp is
        read) for the sample -> command latency."""
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from spas_msgs_py import qos, topics

        self.loop = LoopReport(mode)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                      qos.profile_for(topics.ROLE_STATUS, mode))
        if mode == "realtime":
            for a in range(1, n_arms + 1):
                self.node.create_subscription(
                    JointState, topics.joint_command(a),
                    lambda data, a=a: self._on_command(a, data),
                    qos.profile_for(topics.ROLE_COMMAND, mode), raw=True)

    def _on_clock(self, data: bytes) -> None:
        if len(data) < 12:
            return
        sec, nanosec = struct.unpack_from("<iI", data, 4)  # CDR header, then the Time
        self.sim_time_s = sec + nanosec * 1e-9
        if self.loop is not None and self.loop.mode == "realtime":
            self._clock_wall[sec * 1_000_000_000 + nanosec] = time.monotonic()
            if len(self._clock_wall) > 400:  # keep ~6 s of 15 ms samples
                for k in sorted(self._clock_wall)[:200]:
                    del self._clock_wall[k]

    def _on_command(self, arm: int, data: bytes) -> None:
        if len(data) < 12 or not self.timing:
            return
        sec, nanosec = struct.unpack_from("<iI", data, 4)  # CDR header, then header.stamp
        stamp = sec * 1_000_000_000 + nanosec
        sent = self._clock_wall.get(stamp)
        if sent is not None and (arm, stamp) not in self._answered:
            self._answered.add((arm, stamp))
            self.loop.latency_s.append(time.monotonic() - sent)
            if len(self._answered) > 2000:
                self._answered = {k for k in self._answered if k[1] >= stamp - 10**10}

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == "sim_bridge: loop":
                for key in ("cycles", "deadline_misses", "stalls"):
                    with contextlib.suppress(KeyError, ValueError):
                        setattr(self.loop, key, int(values[key]))
                if self.loop.mode == "lockstep":  # no /clock subscription (__init__)
                    with contextlib.suppress(KeyError, ValueError):
                        self.sim_time_s = float(values["sim_time_s"])
            elif status.name == "safety_monitor" and status.message.startswith(
                    "protective stop: "):
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                self.loop.stops.append((stamp, status.message[len("protective stop: "):]))

    def spin(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def start(self) -> None:
        """Publish /sim/start = true (latched): a bridge waiting for it sends sample 0 (and
        in realtime starts its clock)."""
        from std_msgs.msg import Bool

        from spas_msgs_py import qos, topics

        if self._start_pub is None:
            self._start_pub = self.node.create_publisher(
                Bool, topics.SIM_START, qos.profile_for(topics.ROLE_LATCHED, "realtime"))
        self._start_pub.publish(Bool(data=True))

    def names(self) -> set[str]:
        return {(ns.rstrip("/") + "/" + name) for name, ns in
                self.node.get_node_names_and_namespaces()}

    def subscriptions(self, node: NodeInstance) -> set[str]:
        try:
            return {t for t, _ in self.node.get_subscriber_names_and_types_by_node(
                node.kind, node.namespace or "/")}
        except Exception:  # NodeNameNonExistentError until it is discovered
            return set()

    def publishers(self, topic: str) -> int:
        return self.node.count_publishers(topic)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=0.5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


# ============================================================================== the supervisor


class Supervisor:
    """Runs a `RunPlan` as separate processes (module docstring). `run()` returns a RunResult.

    startup_timeout_s: wall time allowed for each stage and for the final matching; timeout_s:
    wall time allowed for the whole run after start-up (None: 60 s + 30 × scenario.duration).
    """

    def __init__(self, plan: RunPlan, *, network: bool = False, printer: Printer | None = None,
                 startup_timeout_s: float = 60.0, timeout_s: float | None = None,
                 max_misses: int | None = None):
        self.plan = plan
        self.max_misses = max_misses
        self.network = network
        self.printer = printer or Printer()
        self.startup_timeout_s = startup_timeout_s
        self.timeout_s = (timeout_s if timeout_s is not None
                          else 60.0 + 30.0 * plan.scenario.duration_s)
        self.children: list[Child] = []
        self.interrupts = 0
        self.probe: GraphProbe | None = None
        self.sim_start_s = 0.0

    # -- signals -----------------------------------------------------------------------------
    def _on_signal(self, signum, _frame) -> None:
        self.interrupts += 1
        if self.interrupts == 1:
            self.printer.launch(f"{signal.Signals(signum).name} received: stopping the run")

    @contextlib.contextmanager
    def _signals(self):
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    # -- the run -----------------------------------------------------------------------------
    def run(self) -> RunResult:
        t0 = time.monotonic()
        plan, say = self.plan, self.printer.launch
        with self._signals(), ros_domain() as (domain, chosen):
            env = ros_environment(domain, plan.run_dir, self.network, self.printer.colour)
            say(f"scenario {plan.scenario.name!r} ({plan.scenario.source}), "
                f"{plan.scenario.mode}, {plan.scenario.duration_s:g} s simulated")
            say(f"run dir {plan.run_dir}")
            say(f"ROS_DOMAIN_ID={domain}" + (" (picked free; set ROS_DOMAIN_ID to choose)"
                                             if chosen else " (from the environment)")
                + ("" if self.network else ", discovery LOCALHOST (--network to open it)"))
            if plan.bag_dir is not None:
                say(f"bag {plan.bag_dir}")
            localhost_unless_profiled(self.network)
            self.probe = GraphProbe(domain, plan.scenario.mode)
            self.probe.watch_loop(plan.scenario.mode, plan.scenario.arm_count)
            result = None
            try:
                result = self._run(env, t0)
            finally:
                self.probe.timing = False
                t_stop = time.monotonic()
                self._stop_all()
                if result is not None:
                    result.shutdown_s = time.monotonic() - t_stop
                for _ in range(10):  # what the nodes said as they stopped (the bridge's counts)
                    self.probe.spin(0.01)
                if (result is not None and plan.scenario.mode == "lockstep"
                        and self.probe.sim_time_s is not None):
                    result.sim_time_s = self.probe.sim_time_s  # the bridge's final count
                self.probe.close()
        for c in self.children:
            c.pump.join(timeout=2.0)
        result.exit_codes = {c.label: c.poll() for c in self.children}
        if result.sim_time_s is None:
            result.sim_time_s = self.probe.sim_time_s
        result.total_s = time.monotonic() - t0
        for label, code in result.exit_codes.items():
            if code not in (0, None):
                say(f"{label} exit code {_signal_name(code)}")
        say(f"timings: {result.timings()}")
        say(f"run dir {plan.run_dir}" + (f", bag {plan.bag_dir}" if plan.bag_dir else ""))
        result.loop = self.probe.loop
        return finish_result(result, say, self.max_misses)

    def _result(self, code: int, completed: bool, reason: str, **times) -> RunResult:
        return RunResult(code, completed, reason, self.plan.run_dir, self.plan.bag_dir,
                         sim_start_s=self.sim_start_s, **times)

    def _run(self, env: dict, t0: float) -> RunResult:
        plan = self.plan
        mode = plan.scenario.mode
        stacked = [n for n in plan.nodes if n.fqn in plan.stack]
        # With a stack, both processes start at once, no settle in between: the bridge holds
        # sample 0 until /sim/start, sent once everything has matched.
        stack_stage = 0 if stacked else None

        def stage_of(n: NodeInstance) -> int:
            return 0 if stacked else n.stage(mode)

        stages = sorted({stage_of(n) for n in plan.nodes})
        started: list[NodeInstance] = []
        for stage in stages:
            if stage == stages[-1] and len(stages) > 1:
                failed = self._settle(SETTLE_S, t0)
                if failed is not None:
                    return failed
            batch = [n for n in plan.nodes if stage_of(n) == stage]
            processes = [(n.label, [n], command_for(n, plan.params_files[n.fqn]))
                         for n in batch if n.fqn not in plan.stack]
            if stage == stack_stage:
                processes.append((STACK_LABEL, stacked,
                                  container_command(stacked, plan.params_files)))
            for label, nodes, cmd in processes:
                child = Child(label, nodes, cmd, env, plan.run_dir / "logs" / f"{label}.log",
                              self.printer)
                self.children.append(child)
                self.printer.launch(f"started {label} (pid {child.pid})"
                                    + (f": {', '.join(n.label for n in nodes)}"
                                       if label == STACK_LABEL else ""))
            started += batch
            failed = self._wait(lambda b=batch, s=tuple(started): all(self._up(n) for n in b)
                                and self._matched(s),
                                f"{', '.join(n.label for n in batch)} to come up and match", t0,
                                lambda b=batch, s=tuple(started): self._missing(b, s))
            if failed is not None:
                return failed
            self.printer.launch(f"up and matched at {time.monotonic() - t0:.2f} s: "
                                f"{', '.join(n.label for n in batch)}")
        if any(n.kind == "sim_bridge" for n in plan.nodes):
            failed = self._settle(START_SETTLE_S, t0)
            if failed is not None:
                return failed
            self.probe.start()  # /sim/start: sample 0 goes out, the bridge's clock runs
        startup = time.monotonic() - t0
        self.sim_start_s = self.probe.sim_time_s or 0.0
        self.printer.launch(f"all {len(plan.nodes)} nodes up and matched in {startup:.2f} s")
        t_run = time.monotonic()
        deadline = t_run + self.timeout_s
        progress = Progress(self.printer, plan.scenario, self.sim_start_s)
        try:
            return self._run_phase(startup, t_run, deadline, progress)
        finally:
            progress.end()

    def _run_phase(self, startup: float, t_run: float, deadline: float,
                   progress: Progress) -> RunResult:
        """Spin until the run ends (a child exits, a signal, the timeout)."""
        while True:
            self.probe.spin(0.05)
            if progress.due():
                progress.show(self.probe.sim_time_s, self.probe.loop.deadline_misses)
            if self.interrupts:
                return self._result(EXIT_INTERRUPTED, False, "interrupted", startup_s=startup,
                                    run_s=time.monotonic() - t_run)
            ended = self._ended(startup, time.monotonic() - t_run)
            if ended is not None:
                if not ended.completed:
                    self._grace(DEATH_GRACE_S)
                return ended
            if time.monotonic() > deadline:
                return self._result(EXIT_FAILED, False, f"timeout: not complete after "
                                    f"{self.timeout_s:g} s wall (simulated time "
                                    f"{self.probe.sim_time_s})", startup_s=startup,
                                    run_s=time.monotonic() - t_run)

    def _wait(self, ready, what: str, t0: float, missing=None) -> RunResult | None:
        """Poll until ready(); a dead child, a signal or the start-up timeout ends the run (its
        reason then says what was still `missing()`, when given)."""
        deadline = time.monotonic() + self.startup_timeout_s
        while not ready():
            self.probe.spin(0.05)
            if self.interrupts:
                return self._result(EXIT_INTERRUPTED, False, f"interrupted while waiting for "
                                    f"{what}", startup_s=time.monotonic() - t0)
            ended = self._ended(None, 0.0)
            if ended is not None:
                ended.startup_s = time.monotonic() - t0
                return ended
            if time.monotonic() > deadline:
                why = f" (still missing: {missing()})" if missing is not None else ""
                return self._result(EXIT_FAILED, False, f"timeout: {self.startup_timeout_s:g} s "
                                    f"waiting for {what}{why}", startup_s=time.monotonic() - t0)
        return None

    def _missing(self, batch: Sequence[NodeInstance], started: Sequence[NodeInstance]) -> str:
        """What keeps a start-up stage waiting: nodes not on the graph or not subscribed to
        their trigger input, and inputs with no publisher."""
        n = self.plan.scenario.arm_count
        out = []
        for node in batch:
            if node.fqn not in self.probe.names():
                out.append(f"{node.label} not on the graph")
            elif not self._up(node):
                out.append(f"{node.label} not subscribed to {node.inputs(n)[0][0]}")
        out += [f"{node.label}: no publisher on {topic}"
                for node, topic in self._unmatched(started)]
        return "; ".join(out) or "nothing (matched just now)"

    def _ended(self, startup: float | None, run_s: float) -> RunResult | None:
        """The run's end if a child has exited: the end of the scenario (the experiment, or the
        bridge without an experiment, exits 0), else a failure naming the node. startup: None
        while starting up."""
        for child in self.children:
            code = child.poll()
            if code is None:
                continue
            label = child.label
            end = "experiment" in child.kinds or ("sim_bridge" in child.kinds and (
                not self.plan.has_experiment or self.plan.scenario.mode == "lockstep"))
            times = {"startup_s": startup if startup is not None else 0.0, "run_s": run_s}
            if end and code == 0:
                return self._result(EXIT_OK, True, f"{label} exited 0 at the end of the "
                                    "scenario", sim_time_s=self.probe.sim_time_s, **times)
            during = " during start-up" if startup is None else ""
            if code == EXIT_CONFIG and startup is None:
                return self._result(EXIT_CONFIG, False, f"required node {label} exited "
                                    f"with code 2 during start-up (configuration refused)",
                                    **times)
            return self._result(EXIT_FAILED, False, f"required node {label} exited with "
                                f"code {_signal_name(code)}{during}", **times)
        return None

    def _grace(self, seconds: float) -> None:
        """A node died mid-run: let the rest react for `seconds` (a signal cuts it short)."""
        end = time.monotonic() + seconds
        seen = self.interrupts
        while time.monotonic() < end and self.interrupts == seen:
            self.probe.spin(0.05)

    def _up(self, node: NodeInstance) -> bool:
        if node.fqn not in self.probe.names():
            return False
        inputs = node.inputs(self.plan.scenario.arm_count)
        if not inputs:
            return True
        from spas_control.faults import relay_input

        trigger, subscribed = inputs[0][0], self.probe.subscriptions(node)
        # the fault injector takes a topic it relays (a frozen /clock) from its relay input
        return trigger in subscribed or relay_input(trigger) in subscribed

    def _settle(self, seconds: float, t0: float) -> RunResult | None:
        """Spin the probe for `seconds`, still watching the children and signals."""
        end = time.monotonic() + seconds
        return self._wait(lambda: time.monotonic() >= end, "DDS matching to settle", t0)

    def _matched(self, nodes: Sequence[NodeInstance]) -> bool:
        """Every input a node subscribes, whose producer has started, has a publisher."""
        return next(self._unmatched(nodes), None) is None

    def _unmatched(self, nodes: Sequence[NodeInstance]):
        """(node, topic) of each input a node subscribes, whose producer has started, that has
        no publisher yet."""
        n = self.plan.scenario.arm_count
        running = {node.kind for node in nodes}
        for node in nodes:
            subscribed = self.probe.subscriptions(node)
            for topic, producer in node.inputs(n):
                if (producer in running and topic in subscribed
                        and self.probe.publishers(topic) < 1):
                    yield node, topic

    # -- shutdown ----------------------------------------------------------------------------
    def _stop_all(self) -> None:
        """Stop the safety monitor, the controllers (each sends a last zero command,
        acknowledged), the rest of the stack, the bridge (which applies those zeros), then the
        recorder: so the bag holds everything the graph published (stopped together, the
        recorder could quit between a sample's /clock and its joint states). Each group:
        SIGINT; SIGTERM after 5 s; SIGKILL after 5 more (a new Ctrl-C skips ahead). The
        composed stack stops first, as the monitor's group; inside it the nodes are destroyed
        in reverse start-up order, the controllers first."""
        recorders = [c for c in self.children if "recorder" in c.kinds]
        bridges = [c for c in self.children if "sim_bridge" in c.kinds]
        controllers = [c for c in self.children if "force_position_controller" in c.kinds]
        monitors = [c for c in self.children if "safety_monitor" in c.kinds]
        self._stop(monitors)  # else the controllers' exit reads as "silent" and latches a stop
        self._stop(controllers)  # their last zero commands go out while the rest still runs
        self._stop([c for c in self.children if c not in recorders + bridges + controllers
                    + monitors])
        self._stop(bridges)
        if recorders and any(c.poll() is None for c in recorders):
            time.sleep(RECORDER_DRAIN_S)  # messages already sent reach the recorder
        self._stop(recorders)

    def _stop(self, children) -> None:
        steps = ((signal.SIGINT, SIGINT_GRACE_S), (signal.SIGTERM, SIGTERM_GRACE_S),
                 (signal.SIGKILL, 5.0))
        for sig, grace in steps:
            alive = [c for c in children if c.poll() is None]
            if not alive:
                return
            if sig != signal.SIGINT:
                self.printer.launch(f"{sig.name} to {', '.join(c.label for c in alive)}")
            for c in alive:
                c.signal(sig)
            seen = self.interrupts
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(c.poll() is None for c in alive):
                if self.interrupts > seen:
                    break  # another Ctrl-C: next step now
                time.sleep(0.02)


def run_processes(plan: RunPlan, *, network: bool = False, printer: Printer | None = None,
                  startup_timeout_s: float = 60.0, timeout_s: float | None = None,
                  max_misses: int | None = None) -> RunResult:
    """Run a plan as separate processes; see `Supervisor`. max_misses: the realtime
    deadline-miss budget (None: none): a run over it exits EXIT_STOPPED."""
    return Supervisor(plan, network=network, printer=printer,
                      startup_timeout_s=startup_timeout_s, timeout_s=timeout_s,
                      max_misses=max_misses).run()


__all__ = ["RunPlan", "RunResult", "prepare_run", "compose_stack", "refuse_process_faults",
           "process_faults", "default_layout", "dds_environment", "localhost_unless_profiled",
           "container_command",
           "resolve_bag_dir", "default_run_dir", "ros_domain", "ros_environment", "command_for",
           "Printer", "Supervisor",
           "run_processes", "EXIT_OK", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_STOPPED",
           "LoopReport", "finish_result", "Progress", "progress_text"]
