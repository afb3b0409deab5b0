"""fault_injector (one for the graph, only in runs whose scenario has `faults:`): carries out the
scenario's fault plan (spas_control.faults) at the given simulated times.

Topic faults are made in flight: the launcher remaps the producer of each relayed topic to
`/_faults<topic>` and this node republishes every message on `<topic>` with the same QoS,
unchanged outside the fault window, corrupted, dropped or delayed inside it. The window is judged
by the message's own sample stamp (`/clock` by its value), so a fault hits the same samples in
every lockstep run. `kill` sends SIGKILL to the process of the named node of this run (found by
its `__node:=`/`__ns:=` arguments and this run's ROS_DOMAIN_ID); `signal` sends SIGINT/SIGTERM to
the launcher; `fulcrum_shift` publishes `/sim/fault/fulcrum_offset` for the simulator.

Each fault, when it starts and when its window ends, gets a `/diagnostics` entry
`fault_injector` (WARN, values: kind, target, start_ns / end_ns): the bag then says when what was
injected, which is what the fault matrix measures reaction times from.

Parameters: `plan_file` (the run's scenario.yaml; its `faults:` list), `arm_count`, `mode`,
`control_period_s`, `launcher_pid` (0: the parent process).
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections import deque
from pathlib import Path

import yaml
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from spas_control import faults as fl
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError, ParamSpec, declare_all, run_node

PARAMS = (
    ParamSpec("plan_file", "", "scenario YAML whose `faults:` list is carried out"),
    ParamSpec("arm_count", 2, "number of arms", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the relayed streams", choices=qos.MODES),
    ParamSpec("control_period_s", 0.015, "control cycle, s", min=0.0005, max=0.1),
    ParamSpec("launcher_pid", 0, "process that gets `signal` faults (0: the parent)", min=0),
)


def find_node_pid(node: str, domain: str) -> int | None:
    """pid of the process running `node` ("sim_bridge", "arm1/force_position_controller") with
    ROS_DOMAIN_ID `domain`, from /proc (the launcher's `-r __node:= -r __ns:=` arguments)."""
    ns, _, kind = node.rpartition("/")
    want = (f"__node:={kind}", f"__ns:={'/' + ns if ns else '/'}")
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
            env = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        argv = [a.decode(errors="replace") for a in args]
        if all(w in argv for w in want) and f"ROS_DOMAIN_ID={domain}".encode() in env:
            return int(entry.name)
    return None


class FaultInjector(Node):
    def __init__(self, **kwargs):
        super().__init__("fault_injector", **kwargs)
        p = declare_all(self, PARAMS)
        self.p = p
        try:
            data = yaml.safe_load(Path(p["plan_file"]).read_text()) if p["plan_file"] else {}
            self.faults = fl.parse_faults((data or {}).get("faults"), arm_count=p["arm_count"])
        except (OSError, yaml.YAMLError, ValueError) as exc:
            raise ConfigError(f"parameter 'plan_file' = {p['plan_file']!r}: {exc}") from exc
        self.mode = p["mode"]
        self.now_ns = 0
        self.started: set[int] = set()
        self.ended: set[int] = set()
        self.delayed: deque = deque()  # (due wall s, publisher, msg)
        self.pubs = {}
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS,
                                              qos.profile_for(topics.ROLE_STATUS, self.mode))
        self.offset_pub = self.create_publisher(
            message_class(topics.POINT_TYPE), topics.SIM_FAULT_FULCRUM_OFFSET,
            qos.profile_for(topics.ROLE_COMMAND, self.mode))
        relayed = fl.relayed_topics(self.faults)
        for topic in relayed:
            spec = topics.find_topic(topic)
            profile = qos.profile_for(spec.role, self.mode)
            cls = message_class(spec.type)
            self.pubs[topic] = self.create_publisher(cls, topic, profile)
            self.create_subscription(cls, fl.relay_input(topic),
                                     lambda m, t=topic: self.relay(t, m), profile)
        if "/clock" not in relayed:
            self.create_subscription(message_class(topics.CLOCK_TYPE), topics.CLOCK,
                                     self.on_clock, qos.profile_for(topics.ROLE_SENSOR,
                                                                    self.mode))
        self.create_timer(min(0.005, p["control_period_s"]), self.tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"{len(self.faults)} fault(s): "
                               + "; ".join(f.describe() for f in self.faults)
                               + (f"; relaying {', '.join(relayed)}" if relayed else ""))

    # -- time and the timed faults ----------------------------------------------------------
    def on_clock(self, msg) -> None:
        try:
            self.now_ns = max(self.now_ns, convert.clock_from_msg(msg))
        except ValueError:
            return
        self.timed()

    def timed(self) -> None:
        t_s = self.now_ns / 1e9
        for i, f in enumerate(self.faults):
            if f.relayed_topic is None and i not in self.started and t_s >= f.time_s:
                self.mark(i, "start", self.now_ns)
                self.act(f)

    def act(self, f: fl.Fault) -> None:
        if f.kind == "fulcrum_shift":
            self.offset_pub.publish(convert.point_to_msg(f.offset_m, frames.WORLD, self.now_ns))
        elif f.kind == "kill":
            pid = find_node_pid(f.node, os.environ.get("ROS_DOMAIN_ID", "0"))
            if pid is None:
                self.get_logger().error(f"kill {f.node}: no such process in this run")
                return
            self.get_logger().warning(f"SIGKILL to {f.node} (pid {pid})")
            os.kill(pid, signal.SIGKILL)
        elif f.kind == "signal":
            pid = self.p["launcher_pid"] or os.getppid()
            self.get_logger().warning(f"{f.signal} to the launcher (pid {pid})")
            os.kill(pid, getattr(signal, f.signal))

    def tick(self) -> None:
        """Delayed messages that are due go out (wall time)."""
        now = time.monotonic()
        while self.delayed and self.delayed[0][0] <= now:
            _, pub, msg = self.delayed.popleft()
            pub.publish(msg)

    # -- relays ------------------------------------------------------------------------------
    def relay(self, topic: str, msg) -> None:
        try:
            stamp = (convert.clock_from_msg(msg) if topic == topics.CLOCK
                     else convert.stamp_from_msg(msg.header.stamp, f"{topic}.header.stamp"))
        except ValueError:
            stamp = self.now_ns
        if topic == topics.CLOCK:
            self.now_ns = max(self.now_ns, stamp)
            self.timed()
        t_s = stamp / 1e9
        pub = self.pubs[topic]
        for i, f in enumerate(self.faults):
            if f.relayed_topic != topic:
                continue
            if not f.active(t_s):
                if i in self.started and i not in self.ended:
                    self.mark(i, "end", stamp)
                continue
            if i not in self.started:
                self.mark(i, "start", stamp)
            if f.kind in ("drop", "freeze_clock"):
                return
            if f.kind == "delay":
                self.delayed.append((time.monotonic() + f.delay_s, pub, msg))
                return
            msg = self.corrupt(f, msg)
        pub.publish(msg)

    @staticmethod
    def corrupt(f: fl.Fault, msg):
        if f.kind in fl.WRENCH_KINDS:
            w = msg.wrench
            v = fl.corrupt_wrench(f, [w.force.x, w.force.y, w.force.z,
                                      w.torque.x, w.torque.y, w.torque.z])
            w.force.x, w.force.y, w.force.z = v[0], v[1], v[2]
        elif f.kind == "inf_joint_state":
            msg.position = [math.inf] * len(msg.position)
        elif f.kind == "malformed_command":
            msg.name = list(msg.name)[:-1]
            msg.position = list(msg.position)[:-1]
            msg.velocity = list(msg.velocity)[:-1]
            msg.effort = list(msg.effort)[:-1]
        return msg

    def mark(self, i: int, what: str, stamp_ns: int) -> None:
        f = self.faults[i]
        (self.started if what == "start" else self.ended).add(i)
        text = (f"injected {f.describe()}" if what == "start"
                else f"fault window ended: {f.describe()}")
        self.get_logger().warning(f"{text} (sample {stamp_ns / 1e9:.3f} s)")
        entry = convert.DiagnosticEntry("fault_injector", DiagnosticLevel.WARN, text,
                                        {"index": str(i), "kind": f.kind,
                                         "target": f.node or f.signal or f.relayed_topic or "",
                                         f"{what}_ns": str(stamp_ns),
                                         "wall_time": f"{time.time():.6f}"})
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp_ns))


def main(args=None) -> int:
    return run_node(FaultInjector, args, name="fault_injector")


if __name__ == "__main__":
    raise SystemExit(main())
