"""recorder: every topic of a run, as the serialized CDR the publishers sent, into a rosbag2 bag
in MCAP (the Jazzy default storage), written with rosbags (README "The graph").

In: the topics named by `topics` (raw subscriptions: nothing is deserialized on the way in).
Out: the bag directory `output_dir` — `<name>.mcap` and `metadata.yaml` (rosbag2 version 9),
what `ros2 bag record -s mcap` would write, each topic with its type, its message definition
(rosbags' ROS2_JAZZY type store) and the contract's offered QoS — plus a channel of its own per
arm, `/recorder/armN/command_latency` (wall time from /clock t_k to the first joint_command
stamped t_k, as this process receives them).

Timestamps are simulated time, integer ns: the message's header stamp, `/clock`'s own value,
or (types without a stamp, a goal's "start on receipt" zero stamp) the latest `/clock`. The bag
is finalised on every end (context shutdown, `destroy_node()`, SIGINT/SIGTERM after draining
what has arrived; SIGKILL loses it), and its metadata records `spas.received` (messages
received per topic) and the run's scenario. Timestamp rules, shutdown and cost:
docs/ARCHITECTURE.md "recorder".

Parameters (validated before the first message; a bad value exits with code 2): `output_dir`
(must not exist; empty: `rosbag2_<date-time>`), `topics` (`all` = spas_msgs_py.topics'
table), `arms`, `mode` (lockstep: everything reliable; realtime: sensor streams best effort),
`queue_depth`, `scenario_file` (copied into the bag as `scenario.yaml`).
"""

from __future__ import annotations

import json
import struct
import time
from datetime import datetime
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

from spas_control.analysis.bag import LATENCY_NAME, command_latency_topic
from spas_msgs_py import convert, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError, ParamSpec, declare_all, run_node

ALL_TOPICS = "all"
BAG_VERSION = 9
SCENARIO_FILE_NAME = "scenario.yaml"

PARAMS = (
    ParamSpec("output_dir", "", "bag directory to create (must not exist); empty: "
              "rosbag2_<date-time> in the working directory"),
    ParamSpec("topics", [ALL_TOPICS], "absolute topic names to record; 'all' = every topic of "
              "the contract's table for 'arms' arms"),
    ParamSpec("arms", 2, "number of arms, for 'all'", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the subscriptions: lockstep (reliable) or "
              "realtime (as published)", choices=qos.MODES),
    ParamSpec("queue_depth", 1000, "history depth of every subscription (at least the "
              "contract profile's)", min=1, max=100000),
    ParamSpec("scenario_file", "", "scenario YAML copied into the bag as scenario.yaml and "
              "stored in its metadata; empty: none"),
)

_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec (CDR LE)
_STAMP_BE = struct.Struct(">iI")
_NS = convert.NS_PER_S


def resolve_topics(names, arms: int) -> list[topics.TopicSpec]:
    """The table rows to record, in table order for `all`, duplicates removed."""
    rows, seen = [], set()
    for name in names:
        if name == ALL_TOPICS:
            found = list(topics.topic_table(arms))
        else:
            spec = topics.find_topic(name)
            if spec is None:
                raise ConfigError(f"parameter 'topics': {name!r} is not a spas contract topic "
                                  f"(spas_msgs_py.topics; use absolute names or '{ALL_TOPICS}')")
            found = [spec]
        for spec in found:
            if spec.name not in seen:
                seen.add(spec.name)
                rows.append(spec)
    return rows


def stamp_offset(typestore, type_name: str) -> bool:
    """True if the type's CDR starts with a Time (a Header first, or rosgraph_msgs/Clock)."""
    fields = typestore.fielddefs[type_name][1]
    if not fields:
        return False
    _name, (_kind, sub) = fields[0]
    return sub in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def stamp_from_cdr(data: bytes) -> int:
    """The leading builtin_interfaces/Time of a CDR message, integer ns (0 if absent)."""
    if len(data) < 12:
        return 0
    sec, nanosec = (_STAMP if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * _NS + nanosec


def bag_qos(profile: QoSProfile):
    """The rosbags Qos record of an rclpy profile (offered_qos_profiles in metadata.yaml)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def t(duration) -> QosTime:
        sec, nsec = divmod(int(duration.nanoseconds), _NS)
        return QosTime(sec, nsec)

    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               t(profile.deadline), t(profile.lifespan), QosLiveliness(int(profile.liveliness)),
               t(profile.liveliness_lease_duration), bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(role: str, mode: str, depth: int) -> QoSProfile:
    """The contract profile of the role, with a deeper history (matching depends not on it)."""
    base = qos.profile_for(role, mode)
    return QoSProfile(reliability=base.reliability, durability=base.durability,
                      history=base.history, depth=max(base.depth, depth))


class Recorder(Node):
    """Raw subscriptions into a rosbags MCAP writer (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        p = declare_all(self, PARAMS)
        self.mode = p["mode"]
        specs = resolve_topics(p["topics"], p["arms"])
        scenario_text = self._read_scenario(p["scenario_file"])
        path = Path(p["output_dir"] or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
        path = path.expanduser().resolve()
        if path.exists():
            raise ConfigError(f"parameter 'output_dir': {path} exists already; a bag is never "
                              "overwritten")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        store = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self.writer.set_custom_data("spas.mode", self.mode)
        self.writer.set_custom_data("spas.arms", str(p["arms"]))
        if scenario_text is not None:
            self.writer.set_custom_data("spas.scenario", scenario_text)
        self.writer.open()
        self.closed = False
        if scenario_text is not None:
            (path / SCENARIO_FILE_NAME).write_text(scenario_text)

        self.sim_time_ns = 0  # latest /clock
        self.clock_wall_ns: dict[int, int] = {}  # stamp -> wall ns of its first /clock
        self.answered: set[tuple[int, int]] = set()  # (arm, stamp) with a latency written
        self.latency_conns: dict[int, object] = {}  # arm -> its latency channel
        self.received: dict[str, int] = {}  # topic -> messages received (custom_data)
        try:
            self._subscribe(specs, store, p["queue_depth"])
        except Exception:
            self.close()  # a bag that was opened is always finalised
            raise
        self.get_logger().info(f"recording {len(specs)} topics ({self.mode}) into {path}")

    def _subscribe(self, specs, store, depth: int) -> None:
        commands = {topics.joint_command(a): a for a in range(1, 65)}
        for spec in specs:
            profile = qos.profile_for(spec.role, self.mode)
            conn = self.writer.add_connection(spec.name, spec.type, typestore=store,
                                              offered_qos_profiles=[bag_qos(profile)])
            if spec.name == topics.CLOCK:
                callback = self._clock_callback(conn)
            elif spec.name in commands:
                callback = self._command_callback(conn, commands[spec.name])
            elif stamp_offset(store, spec.type):
                callback = self._stamped_callback(conn, spec.type in topics.RECEIPT_STAMP_TYPES)
            else:
                callback = self._unstamped_callback(conn)
            self.received[spec.name] = 0
            self.create_subscription(message_class(spec.type), spec.name,
                                     self._counted(spec.name, callback),
                                     subscription_qos(spec.role, self.mode, depth), raw=True)
        recorded = {spec.name for spec in specs}
        if topics.CLOCK in recorded:
            for name in sorted(recorded & set(commands), key=commands.get):
                self.latency_conns[commands[name]] = self.writer.add_connection(
                    command_latency_topic(commands[name]), topics.JOINT_STATE_TYPE,
                    typestore=store)

    # -- callbacks: one closure per topic, so the hot path looks nothing up ----------------
    def _counted(self, topic: str, callback):
        received = self.received

        def on_message(data: bytes) -> None:
            received[topic] += 1
            callback(data)

        return on_message

    def _clock_callback(self, conn):
        write = self.writer.write

        def on_clock(data: bytes) -> None:
            stamp = stamp_from_cdr(data)
            if stamp not in self.clock_wall_ns:
                self.clock_wall_ns[stamp] = time.monotonic_ns()
                if len(self.clock_wall_ns) > 256:  # 10 cycles is all a command may lag here
                    del self.clock_wall_ns[next(iter(self.clock_wall_ns))]
            self.sim_time_ns = max(self.sim_time_ns, stamp)
            write(conn, stamp, data)

        return on_clock

    def _stamped_callback(self, conn, zero_is_receipt: bool):
        write = self.writer.write

        def on_stamped(data: bytes) -> None:
            write(conn, stamp_from_cdr(data), data)

        def on_goal(data: bytes) -> None:
            write(conn, stamp_from_cdr(data) or self.sim_time_ns, data)

        return on_goal if zero_is_receipt else on_stamped

    def _unstamped_callback(self, conn):
        write = self.writer.write

        def on_unstamped(data: bytes) -> None:
            write(conn, self.sim_time_ns, data)

        return on_unstamped

    def _command_callback(self, conn, arm: int):
        write = self.writer.write

        def on_command(data: bytes) -> None:
            stamp = stamp_from_cdr(data)  # the answered sample's, 0 for sample 0
            write(conn, stamp, data)
            sent = self.clock_wall_ns.get(stamp)
            if sent is not None and arm in self.latency_conns \
                    and (arm, stamp) not in self.answered:
                self.answered.add((arm, stamp))
                if len(self.answered) > 1024:
                    self.answered = {k for k in self.answered if k[1] >= stamp - 10**9}
                self._write_latency(arm, stamp, (time.monotonic_ns() - sent) / _NS)

        return on_command

    def _write_latency(self, arm: int, stamp: int, latency_s: float) -> None:
        msg = convert.joint_state_to_msg([LATENCY_NAME], [latency_s], [0.0], [0.0], stamp)
        self.writer.write(self.latency_conns[arm], stamp, serialize_message(msg))

    # -- ending -----------------------------------------------------------------------------
    @staticmethod
    def _read_scenario(value: str) -> str | None:
        if not value:
            return None
        try:
            return Path(value).expanduser().read_text()
        except OSError as exc:
            raise ConfigError(f"parameter 'scenario_file': cannot read {value!r}: {exc}") from exc

    def messages_taken(self) -> int:
        """Messages received so far (run_node drains until this stops growing on a signal)."""
        return sum(self.received.values())

    def close(self) -> None:
        """Finalise the bag (MCAP summary, metadata.yaml). Idempotent."""
        if self.closed:
            return
        self.closed = True
        self.writer.set_custom_data("spas.received", json.dumps(self.received, sort_keys=True))
        self.writer.close()
        total = sum(self.writer.counts.values())
        self.get_logger().info(f"bag closed: {total} messages in {self.path}")

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args=None) -> int:
    """`spas_node.runtime.run_node`: SIGINT/SIGTERM end the spin loop, so the bag is closed
    outside any callback (module docstring)."""
    return run_node(Recorder, args, name="recorder")


__all__ = ["Recorder", "PARAMS", "main", "resolve_topics", "stamp_from_cdr"]

if __name__ == "__main__":
    raise SystemExit(main())
