"""spas-topic: the part of `ros2 topic` needed to watch and poke a spas graph on a machine without
ros2cli (README "Running, watching, recording, analysing"). Same verbs, arguments and output
format as Jazzy's ros2topic, so what users know carries over; where ROS 2 is installed,
`ros2 topic` works on the same graph.

    spas-topic list [-t] [-c] [-v] [--include-hidden-topics]
    spas-topic info TOPIC [-v]
    spas-topic echo TOPIC [TYPE] [--once] [--timeout S] [--qos-reliability best_effort|reliable]
                    [--qos-durability ...] [--qos-depth N] [--field a.b] [--no-arr] [--no-str]
                    [--truncate-length N | --full-length] [--flow-style]
    spas-topic hz TOPIC [--window N] [--wall-time] [--duration S]
    spas-topic pub TOPIC [TYPE] [VALUES] [--once | --times N] [--rate HZ] [-w N]
                   [--qos-reliability ...] [--qos-durability ...]

Like ros2cli's direct node (there is no daemon), the tool's node (hidden: `_spas_topic_<pid>`)
first discovers the graph, polling it every 10 ms rather than sleeping a fixed time: `echo` and
`hz` until the topic has a publisher, `pub` until it has a subscription, `info` until it has
either (then 0.3 s more for the endpoint counts), `list` until another node is known and
nothing new has appeared for 1 s (with no other node, the whole 3 s). A topic not found is
given up on after about 1 s once other nodes are known and discovery finds nothing new (at most
3 s while it still does, or finds no other node; `--spin-time S` sets the limit instead):
`echo`/`hz` of a spas contract topic, or with TYPE, then subscribe anyway and wait, as ros2
does ("does not appear to be published yet"); any other topic is an error (exit 1) naming the
closest topic names of the graph and of the contract. Types: a spas contract topic's type is
known without discovery (spas_msgs_py); any other comes from the graph or the TYPE argument
("pkg/msg/Type").

Discovery is Fast DDS's: a new process finds a running one on localhost in ~0.05 s, but on this
machine about one call in two only at the running process's next periodic participant
announcement (every 3 s by default), i.e. up to ~3 s later (seen with a single publisher on an
idle machine; with the publisher announcing every 0.5 s, at most 0.49 s in 12 calls).

Output: echo prints each message as YAML followed by `---` (rosidl_runtime_py's
message_to_yaml, reimplemented here since rosidl_runtime_py is not installable from PyPI); hz
prints, once a second, `average rate: R` then `min: Xs max: Ys std dev: Zs window: N` like ros2;
pub fills a message from a YAML mapping (`header: auto` and `stamp: now` as in ros2) and prints
`publishing #n: <message>`.

spas extensions (not in ros2topic): `pub` takes TYPE optionally for contract topics; `hz
--duration S` stops after S seconds; `echo` and `pub` pick a durability that matches the graph's
endpoints (transient local for /estop) when no --qos-durability is given.
"""

from __future__ import annotations

import argparse
import array
import difflib
import importlib
import io
import math
import os
import sys
import time
from collections import OrderedDict, deque

DEFAULT_SPIN_TIME_S = 3.0  # the longest discovery wait without --spin-time
SETTLE_S = 1.0  # list: the graph is taken as known once unchanged this long
INFO_SETTLE_S = 0.3  # info: the topic's endpoint counts once unchanged this long
MISSING_S = 1.0  # a topic not found this long, with the graph quiet QUIET_S, is missing
QUIET_S = 0.5
NO_PEERS_S = 1.2  # no other node at all after this long: nothing is running here (a launched
# run's processes announce themselves every 0.5 s, config/fastdds.xml; --spin-time waits longer)
POLL_S = 0.01  # graph polling period (discovery runs in DDS threads: no spinning needed)
HZ_QUEUE_DEPTH = 100  # hz: 1.5 s of a 66.7 Hz stream queued while the tool is not scheduled
DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000


# ----------------------------------------------------------------------------- types


def message_class(type_name: str) -> type:
    """The Python class of "pkg/msg/Type" (or "pkg/Type"): the contract's, else imported."""
    from spas_msgs_py import msg_types

    try:
        return msg_types.message_class(type_name)
    except ValueError:
        pass
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type: expected 'pkg/msg/Type', got {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f"message type: {type_name!r} is not installed") from None


def _nested_class(namespaced_type) -> type:
    module = importlib.import_module(".".join(namespaced_type.namespaces))
    return getattr(module, namespaced_type.name)


# ----------------------------------------------------------------------------- msg <-> dict
# After rosidl_runtime_py.convert.message_to_ordereddict / set_message.set_message_fields
# (Jazzy), which ros2topic uses: same output, same accepted input.


def _abbreviate(value, field_type) -> str:
    from rosidl_parser.definition import (
        AbstractString,
        AbstractWString,
        Array,
        BasicType,
        BoundedSequence,
        NamedType,
        NamespacedType,
    )

    vt = field_type.value_type
    if isinstance(vt, BasicType):
        name = vt.typename
    elif isinstance(vt, AbstractString):
        name = "string"
    elif isinstance(vt, AbstractWString):
        name = "wstring"
    elif isinstance(vt, NamedType):
        name = vt.name
    elif isinstance(vt, NamespacedType):
        name = "/".join(vt.namespaced_name())
    else:
        name = "unknown"
    if isinstance(field_type, Array):
        return f"<array type: {name}[{field_type.size}]>"
    if isinstance(field_type, BoundedSequence):
        return f"<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>"
    return f"<sequence type: {name}, length: {len(value)}>"


def message_to_dict(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False) -> OrderedDict:
    """A rosidl message as an OrderedDict of plain Python values (field order kept)."""
    out = OrderedDict()
    for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        out[name] = _convert(getattr(msg, name), field_type, truncate_length, no_arr, no_str)
    return out


def _convert(value, field_type, truncate_length, no_arr, no_str):
    import numpy

    if isinstance(value, bytes):
        if truncate_length is not None and len(value) > truncate_length:
            return "".join(chr(c) for c in value[:truncate_length]) + "..."
        return "".join(chr(c) for c in value)
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        if no_arr and field_type is not None:
            return _abbreviate(value, field_type)
        kind = tuple if isinstance(value, tuple) else list
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        items = [_convert(v, None, truncate_length, no_arr, no_str) for v in items]
        return kind(items + ["..."] if cut else items)
    if isinstance(value, numpy.number):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    return message_to_dict(value, truncate_length, no_arr, no_str)


def message_to_yaml(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """The YAML `ros2 topic echo` prints for a message (block style unless flow_style)."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_representer(OrderedDict, lambda d, data: d.represent_mapping(
        "tag:yaml.org,2002:map", data.items()))
    data = message_to_dict(msg, truncate_length, no_arr, no_str)
    return yaml.dump(data, Dumper=Dumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style)


def set_message_fields(msg, values, expand_header_auto: bool = True,
                       expand_time_now: bool = True) -> list:
    """Fill `msg` from a mapping (YAML input of `pub`); returns setters for `auto`/`now` stamps.

    Raises TypeError/AttributeError/ValueError naming the field on bad input.
    """
    import numpy
    from rosidl_parser.definition import AbstractNestedType, NamespacedType

    setters: list = []

    def fill(msg, values, path):
        if not isinstance(values, dict):
            raise TypeError(f"{path or 'message'}: expected a mapping, got "
                            f"{type(values).__name__} {values!r}")
        slots = dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))
        for name, given in values.items():
            where = f"{path}.{name}" if path else str(name)
            if name not in slots:
                raise AttributeError(f"{where}: {type(msg).__name__} has no field {name!r} "
                                     f"(fields: {list(slots)})")
            current = getattr(msg, name)
            kind = type(current)
            qualified = f"{kind.__module__}.{kind.__name__}"
            if kind is array.array:
                value = array.array(current.typecode, given)
            elif kind is numpy.ndarray:
                value = numpy.array(given, dtype=current.dtype)
            elif type(given) is kind:
                value = given
            elif qualified == "std_msgs.msg._header.Header" and given == "auto" \
                    and expand_header_auto:
                setters.append(lambda stamp, h=current: setattr(h, "stamp", stamp))
                continue
            elif qualified == "builtin_interfaces.msg._time.Time" and given == "now" \
                    and expand_time_now:
                setters.append(lambda stamp, m=msg, n=name: setattr(m, n, stamp))
                continue
            elif hasattr(current, "get_fields_and_field_types"):
                value = kind()
                fill(value, given, where)
            else:
                try:
                    value = kind(given)
                except (TypeError, ValueError) as exc:
                    raise TypeError(f"{where}: cannot make a {kind.__name__} of {given!r} "
                                    f"({exc})") from None
            slot = slots[name]
            if isinstance(slot, AbstractNestedType) and isinstance(slot.value_type,
                                                                   NamespacedType):
                element = _nested_class(slot.value_type)
                items = list(value)
                for i, item in enumerate(items):
                    sub = element()
                    fill(sub, item, f"{where}[{i}]")
                    items[i] = sub
                value = items
            try:
                setattr(msg, name, value)
            except (AssertionError, TypeError, ValueError) as exc:
                raise TypeError(f"{where}: {given!r} does not fit ({exc})") from None

    fill(msg, values, "")
    return setters


# ----------------------------------------------------------------------------- QoS


def _copy_profile(profile):
    from rclpy.qos import QoSProfile

    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=profile.reliability, durability=profile.durability,
                      deadline=profile.deadline, lifespan=profile.lifespan,
                      liveliness=profile.liveliness,
                      liveliness_lease_duration=profile.liveliness_lease_duration)


def _apply_overrides(profile, args):
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSReliabilityPolicy

    if args.qos_reliability is not None:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability is not None:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_history is not None:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_depth is not None:
        profile.depth = args.qos_depth
    return profile


def _preset(name: str):
    from rclpy.qos import QoSPresetProfiles

    return _copy_profile(QoSPresetProfiles.get_from_short_key(name))


def subscribe_qos(node, topic: str, args):
    """ros2 echo's choice: the preset (sensor_data), reliable only if every publisher is,
    transient local only if every publisher is; explicit --qos-* options win."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

    profile = _preset(args.qos_profile)
    if any(v is not None for v in (args.qos_reliability, args.qos_durability, args.qos_depth,
                                   args.qos_history)):
        return _apply_overrides(profile, args)
    pubs = node.get_publishers_info_by_topic(topic)
    if not pubs:  # none yet: a latched contract topic (/estop) still gets its last value
        from spas_msgs_py import topics

        spec = topics.find_topic(topic)
        if spec is not None and spec.role == topics.ROLE_LATCHED:
            profile.reliability = QoSReliabilityPolicy.RELIABLE
            profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    if pubs:
        profile.reliability = (QoSReliabilityPolicy.RELIABLE if all(
            p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for p in pubs)
            else QoSReliabilityPolicy.BEST_EFFORT)
        profile.durability = (QoSDurabilityPolicy.TRANSIENT_LOCAL if all(
            p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            else QoSDurabilityPolicy.VOLATILE)
    return profile


def publish_qos(node, topic: str, args):
    """The preset (default: reliable, volatile, depth 10) with the --qos-* options; without
    --qos-durability, transient local when a subscription on the graph asks for it (/estop)."""
    from rclpy.qos import QoSDurabilityPolicy

    profile = _apply_overrides(_preset(args.qos_profile), args)
    if args.qos_durability is None and any(
            s.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
            for s in node.get_subscriptions_info_by_topic(topic)):
        profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    return profile


# ----------------------------------------------------------------------------- the node


class ToolNode:
    """A hidden node in its own context; the verbs wait for what they need on the graph with
    `wait_for` (one endpoint of one topic) or `discover` (the whole graph)."""

    def __init__(self, args, node_name: str | None = None, events: bool = False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        self.context = rclpy.Context()
        rclpy.init(args=None, context=self.context)
        self.node = rclpy.create_node(
            node_name or f"_spas_topic_{os.getpid()}", context=self.context,
            start_parameter_services=False, enable_rosout=False,
            parameter_overrides=[Parameter("use_sim_time",
                                           value=bool(getattr(args, "use_sim_time", False)))])
        self.executor = (_events_executor(self.context) if events
                         else SingleThreadedExecutor(context=self.context))
        self.executor.add_node(self.node)
        self.started = time.monotonic()

    def _graph(self) -> tuple:
        """What discovery has found so far: nodes, and topics with their endpoint counts."""
        node = self.node
        return (tuple(sorted(node.get_node_names_and_namespaces())),
                tuple((name, tuple(types), node.count_publishers(name),
                       node.count_subscribers(name))
                      for name, types in sorted(node.get_topic_names_and_types())))

    def wait_for(self, topic: str, endpoint: str, limit_s: float | None) -> bool:
        """Poll the graph until `topic` has a publisher (`endpoint="publishers"`), a
        subscription (`"subscriptions"`) or either (`"any"`); True once it has. Gives up after
        `limit_s` if given (--spin-time), else, once another node is known, after `MISSING_S`
        with the graph quiet for `QUIET_S` (nothing new discovered: a missing topic is said to
        be missing in about a second), after `NO_PEERS_S` when no other node is known at all
        (nothing is running), and at the latest after DEFAULT_SPIN_TIME_S (while discovery
        still finds new nodes or topics)."""
        node = self.node
        count = {"publishers": node.count_publishers,
                 "subscriptions": node.count_subscribers,
                 "any": lambda t: node.count_publishers(t) + node.count_subscribers(t)}[endpoint]
        own = node.get_fully_qualified_name()
        last, changed = None, self.started
        while self.ok():
            if count(topic):
                return True
            now = time.monotonic()
            waited = now - self.started
            if limit_s is not None:
                if waited >= limit_s:
                    return False
            else:
                graph = self._graph()
                if graph != last:
                    last, changed = graph, now
                peers = any(f"{n[1].rstrip('/')}/{n[0]}" != own for n in graph[0])
                if waited >= DEFAULT_SPIN_TIME_S or (not peers and waited >= NO_PEERS_S) or (
                        peers and waited >= MISSING_S and now - changed >= QUIET_S):
                    return False
            time.sleep(POLL_S)
        return False

    def settle(self, seconds: float, limit_s: float) -> None:
        """Poll until the graph has not changed for `seconds` (at most `limit_s` since the
        start): the endpoint counts of a topic just found may still grow."""
        last, changed = None, time.monotonic()
        while self.ok():
            now = time.monotonic()
            graph = self._graph()
            if graph != last:
                last, changed = graph, now
            if now - changed >= seconds or now - self.started >= limit_s:
                return
            time.sleep(POLL_S)

    def waited_s(self) -> float:
        return time.monotonic() - self.started

    def discover(self, limit_s: float) -> None:
        """Poll until another node is known and the graph (nodes, topics with their endpoint
        counts) has not changed for `SETTLE_S`, at most `limit_s` (so with nothing running,
        `limit_s`: the first node can take that long to be found, see the module docstring).
        Each process is a DDS participant found on its own: with a running exp4 graph (one
        process per node) on this 2-core machine most appeared within 0.5 s, and under load
        now and then one only after 1.5-2.9 s; `--spin-time` bounds the wait."""
        own = self.node.get_fully_qualified_name()
        last, changed = None, self.started
        while self.ok():
            now = time.monotonic()
            if now - self.started >= limit_s:
                return
            graph = self._graph()
            if graph != last:
                last, changed = graph, now
            peers = [n for n in graph[0] if f"{n[1].rstrip('/')}/{n[0]}" != own]
            if peers and now - changed >= SETTLE_S:
                return
            time.sleep(POLL_S)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.ok():
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def ok(self) -> bool:
        import rclpy

        return rclpy.ok(context=self.context)

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def topic_types(self, include_hidden: bool = True) -> list[tuple[str, list[str]]]:
        from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

        return [(name, types) for name, types in self.node.get_topic_names_and_types()
                if include_hidden or not topic_or_service_is_hidden(name)]

    def resolve_type(self, topic: str, given: str | None) -> type:
        """The class of TYPE if given; else the graph's type, else the contract's; else
        TopicNotFound naming the closest topics."""
        if given:
            return message_class(given)
        types = dict(self.topic_types()).get(topic)
        if types:
            return message_class(types[0])
        from spas_msgs_py import topics

        spec = topics.find_topic(topic)
        if spec is not None:
            return message_class(spec.type)
        raise TopicNotFound(f"topic {topic!r} is " + self.missing(
            topic, "its type cannot be determined (give it as TYPE, e.g. std_msgs/msg/Float64)"))

    def closest(self, topic: str, n: int = 3) -> list[str]:
        """The names nearest to `topic` among the graph's topics and the contract's table."""
        from spas_msgs_py import topics

        names = {name for name, _types in self.topic_types()} | {t.name for t in topics.TOPICS}
        return difflib.get_close_matches(topic, sorted(names), n=n, cutoff=0.5)

    def missing(self, topic: str, what: str | None = None) -> str:
        """The message for a topic not found: where we looked, the closest names, what to do
        (`what`: the consequence, for a topic that is not a spas one either)."""
        own = self.node.get_fully_qualified_name()
        peers = [n for n in self.node.get_node_names_and_namespaces()
                 if f"{n[1].rstrip('/')}/{n[0]}" != own]
        graph = (f"the graph has {len(peers)} other node(s)" if peers else
                 "no other node on the graph (is a run going, with this ROS_DOMAIN_ID, "
                 f"{os.environ.get('ROS_DOMAIN_ID', '0')}?)")
        near = self.closest(topic)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        spas = f" and not a spas topic: {what}" if what else ""
        return (f"not on the graph after {self.waited_s():.1f} s of discovery{spas}; {graph}"
                f"{hint} (--spin-time S waits longer)")


def _events_executor(context):
    """rclpy's EventsExecutor; its constructor's faulthandler.enable() needs a real stderr
    (not a test's captured one): without one, the same executor without it."""
    from rclpy.experimental.events_executor import EventsExecutor

    try:
        return EventsExecutor(context=context)
    except io.UnsupportedOperation:
        from rclpy.impl.implementation_singleton import rclpy_implementation

        executor = rclpy_implementation.EventsExecutor(context)
        context.on_shutdown(executor.wake)
        return executor


class TopicNotFound(ValueError):
    """A topic neither on the graph nor in the contract (the message names the closest)."""


def _check_topic_name(name: str) -> None:
    """ValueError for a name rclpy would refuse (relative names are taken as absolute)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException as exc:
        reason = str(exc).splitlines()[0].rstrip(":").split(": ", 1)[-1]
        raise ValueError(f"topic name {name!r} is invalid: {reason}") from None


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


# ----------------------------------------------------------------------------- verbs


def cmd_list(args) -> int:
    tool = ToolNode(args)
    try:
        tool.discover(DEFAULT_SPIN_TIME_S if args.spin_time is None else args.spin_time)
        rows = sorted(tool.topic_types(args.include_hidden_topics))
        if args.count_topics:
            print(len(rows))
            return 0
        if args.verbose:
            for publishers in (True, False):
                print(("Published" if publishers else "Subscribed") + " topics:")
                for name, types in rows:
                    count = (tool.node.count_publishers(name) if publishers
                             else tool.node.count_subscribers(name))
                    if count:
                        what = "publisher" if publishers else "subscriber"
                        print(f" * {name} [{', '.join(types)}] {count} {what}"
                              f"{'s' if count > 1 else ''}")
                print()
            return 0
        for name, types in rows:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
        return 0
    finally:
        tool.close()


def cmd_info(args) -> int:
    tool = ToolNode(args)
    try:
        if tool.wait_for(args.topic_name, "any", args.spin_time):
            tool.settle(INFO_SETTLE_S, DEFAULT_SPIN_TIME_S if args.spin_time is None
                        else max(args.spin_time, tool.waited_s() + INFO_SETTLE_S))
        types = dict(tool.topic_types()).get(args.topic_name)
        if types is None:
            print(f"Unknown topic '{args.topic_name}': {tool.missing(args.topic_name)}",
                  file=sys.stderr)
            return 1
        end = "\n\n" if args.verbose else "\n"
        print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        print(f"Publisher count: {tool.node.count_publishers(args.topic_name)}", end=end)
        if args.verbose:
            for info in tool.node.get_publishers_info_by_topic(args.topic_name):
                print(info, end=end)
        print(f"Subscription count: {tool.node.count_subscribers(args.topic_name)}", end=end)
        if args.verbose:
            for info in tool.node.get_subscriptions_info_by_topic(args.topic_name):
                print(info, end=end)
        return 0
    finally:
        tool.close()


def cmd_echo(args) -> int:
    tool = ToolNode(args)
    try:
        published = tool.wait_for(args.topic_name, "publishers", args.spin_time)
        cls = tool.resolve_type(args.topic_name, args.message_type)
        if not published:
            _not_published_yet(args.topic_name)
        profile = subscribe_qos(tool.node, args.topic_name, args)
        fields = [f for f in (args.field or "").split(".") if f]
        truncate = None if args.full_length else args.truncate_length
        done = []

        def on_message(msg):
            for name in fields:
                msg = getattr(msg, name)
            if hasattr(msg, "get_fields_and_field_types"):
                text = message_to_yaml(msg, truncate, args.no_arr, args.no_str, args.flow_style)
            else:
                text = f"{_convert(msg, None, truncate, args.no_arr, args.no_str)}\n"
            sys.stdout.write(text + "---\n")
            sys.stdout.flush()
            done.append(True)

        tool.node.create_subscription(cls, args.topic_name, on_message, profile)
        end = None if args.timeout is None else time.monotonic() + args.timeout
        while tool.ok() and not (args.once and done) and (end is None or time.monotonic() < end):
            tool.executor.spin_once(timeout_sec=0.2 if end is None else
                                    min(0.2, max(0.0, end - time.monotonic())))
        return 0
    finally:
        tool.close()


class RateMeter:
    """ros2 topic hz's statistics: intervals between receipts (ns), over the last `window`."""

    def __init__(self, window: int):
        self.intervals = deque(maxlen=window)
        self.last_ns = None
        self.printed_ns = None

    def add(self, now_ns: int) -> None:
        if self.last_ns is not None and now_ns >= self.last_ns:
            self.intervals.append(now_ns - self.last_ns)
        self.last_ns = now_ns

    def report(self) -> str | None:
        """The ros2 hz text once a second of receipts has passed since the last one."""
        if not self.intervals:
            return None
        if self.printed_ns is None:
            self.printed_ns = self.last_ns
            return None
        if self.last_ns < self.printed_ns + 1_000_000_000:
            return None
        self.printed_ns = self.last_ns
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        rate = 1e9 / mean if mean > 0 else 0.0
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        return (f"average rate: {rate:.3f}\n\tmin: {min(self.intervals) * 1e-9:.3f}s max: "
                f"{max(self.intervals) * 1e-9:.3f}s std dev: {std * 1e-9:.5f}s window: {n}")


def cmd_hz(args) -> int:
    """Receipt times of raw messages (no deserialization, nothing converted in Python) on
    rclpy's EventsExecutor (its C++ loop takes the messages; the callback only reads the time),
    with a best-effort queue deep enough (HZ_QUEUE_DEPTH) that a tool not scheduled for a
    while still counts every message that arrived; ros2 hz's statistics over them."""
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    tool = ToolNode(args, events=True)
    try:
        published = tool.wait_for(args.topic_name, "publishers", args.spin_time)
        cls = tool.resolve_type(args.topic_name, None)
        if not published:
            _not_published_yet(args.topic_name)
        meter = RateMeter(args.window_size)
        if args.use_wtime or not args.use_sim_time:
            now = time.time_ns
        else:
            def now():
                return tool.node.get_clock().now().nanoseconds

        profile = QoSProfile(history=qos_profile_sensor_data.history, depth=HZ_QUEUE_DEPTH,
                             reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability)
        tool.node.create_subscription(cls, args.topic_name, lambda _data: meter.add(now()),
                                      profile, raw=True)
        end = None if args.duration is None else time.monotonic() + args.duration
        while tool.ok() and (end is None or time.monotonic() < end):
            tool.executor.spin_once(timeout_sec=0.05 if end is None else
                                    min(0.05, max(0.0, end - time.monotonic())))
            text = meter.report()
            if text:
                print(text, flush=True)
        return 0
    finally:
        tool.close()


def _not_published_yet(topic: str) -> None:
    print(f"WARNING: topic [{topic}] does not appear to be published yet", file=sys.stderr,
          flush=True)


def _split_pub_args(args) -> tuple[str | None, str]:
    """(TYPE, VALUES) from the positionals after TOPIC: TYPE has a '/', VALUES is YAML."""
    rest = [a for a in (args.message_type, args.values) if a is not None]
    if rest and "/" in rest[0] and not rest[0].lstrip().startswith(("{", "[")) \
            and ":" not in rest[0]:
        return rest[0], rest[1] if len(rest) > 1 else "{}"
    if len(rest) > 1:
        raise ValueError(f"pub: unexpected argument {rest[1]!r} after the values")
    return None, rest[0] if rest else "{}"


def cmd_pub(args) -> int:
    import yaml

    type_name, values_text = _split_pub_args(args)
    values = yaml.safe_load(values_text)
    if values is None:
        values = {}
    if not isinstance(values, dict):
        print("The passed value needs to be a dictionary in YAML format", file=sys.stderr)
        return 1
    times = 1 if args.once else args.times
    wait_for = (args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None
                else int(times != 0))
    tool = ToolNode(args, node_name=args.node_name)
    try:
        # a subscription's QoS (transient local for /estop) decides the publisher's durability
        tool.wait_for(args.topic_name, "subscriptions", args.spin_time)
        cls = tool.resolve_type(args.topic_name, type_name)
        msg = cls()
        try:
            setters = set_message_fields(msg, values)
        except (AttributeError, TypeError, ValueError) as exc:
            print(f"Failed to populate field: {exc}", file=sys.stderr)
            return 1
        pub = tool.node.create_publisher(cls, args.topic_name,
                                         publish_qos(tool.node, args.topic_name, args))
        polls = 0
        while pub.get_subscription_count() < wait_for:
            if polls % 10 == 0:
                print(f"Waiting for at least {wait_for} matching subscription(s)...", flush=True)
            if args.max_wait_time_secs is not None and polls * 0.1 >= args.max_wait_time_secs:
                print(f"Timed out waiting for subscribers: Expected {wait_for} subcribers but "
                      f"only got {pub.get_subscription_count()} subscribers", file=sys.stderr)
                return 1
            tool.spin_for(0.1)
            polls += 1
        print("publisher: beginning loop", flush=True)
        count = 0
        period = 1.0 / args.rate
        next_at = time.monotonic()
        while tool.ok() and (times == 0 or count < times):
            stamp = tool.node.get_clock().now().to_msg()
            for setter in setters:
                setter(stamp)
            count += 1
            if args.print and count % args.print == 0:
                print(f"publishing #{count}: {msg!r}\n", flush=True)
            pub.publish(msg)
            if times and count >= times:
                break
            next_at += period
            tool.spin_for(max(0.0, next_at - time.monotonic()))
        # A reliable message published right after matching is not yet delivered when the
        # process exits (seen: `pub --once` to the bridge lost with 0.1 s of keep-alive): wait
        # for the subscribers' acknowledgements, then keep alive as ros2 does.
        from rclpy.duration import Duration

        pub.wait_for_all_acked(Duration(seconds=2.0))
        tool.spin_for(args.keep_alive)
        return 0
    finally:
        tool.close()


# ----------------------------------------------------------------------------- CLI


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not > 0")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text} is not > 0")
    return value


def _nonnegative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} is < 0")
    return value


def _node_arguments(parser) -> None:
    parser.add_argument("--spin-time", type=_positive_float, default=None, metavar="S",
                        help="wait at most S seconds for discovery (default: until the topic "
                        f"is found, or, for a topic not found, about {MISSING_S:g} s once "
                        f"nothing new appears, at most {DEFAULT_SPIN_TIME_S:g} s)")
    parser.add_argument("-s", "--use-sim-time", action="store_true",
                        help="the tool's node uses simulated time (/clock)")


def _qos_arguments(parser, what: str, default: str) -> None:
    from rclpy.qos import (
        QoSDurabilityPolicy,
        QoSHistoryPolicy,
        QoSPresetProfiles,
        QoSReliabilityPolicy,
    )

    parser.add_argument("--qos-profile", choices=QoSPresetProfiles.short_keys(),
                        default=default, help=f"QoS preset profile to {what} with "
                        f"(default: {default})")
    parser.add_argument("--qos-depth", metavar="N", type=int,
                        help=f"queue size to {what} with (overrides the profile's)")
    parser.add_argument("--qos-history", choices=QoSHistoryPolicy.short_keys(),
                        help=f"history policy to {what} with (overrides the profile's)")
    parser.add_argument("--qos-reliability", choices=QoSReliabilityPolicy.short_keys(),
                        help=f"reliability to {what} with (default: compatible with the "
                        "running endpoints)")
    parser.add_argument("--qos-durability", choices=QoSDurabilityPolicy.short_keys(),
                        help=f"durability to {what} with (default: compatible with the "
                        "running endpoints)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spas-topic", description="Various topic related sub-commands (a subset of "
        "`ros2 topic`, same arguments and output).")
    verbs = parser.add_subparsers(dest="verb", metavar="Call `spas-topic <command> -h` for "
                                  "more detailed usage.")
    verbs.required = True

    p = verbs.add_parser("list", help="Output a list of available topics")
    _node_arguments(p)
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the topic type")
    p.add_argument("-c", "--count-topics", action="store_true",
                   help="Only display the number of topics discovered")
    p.add_argument("--include-hidden-topics", action="store_true",
                   help="Consider hidden topics as well")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="List full details about each topic")
    p.set_defaults(func=cmd_list)

    p = verbs.add_parser("info", help="Print information about a topic")
    _node_arguments(p)
    p.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="Prints detailed information like the node name, node namespace, "
                   "topic type, GUID and QoS profile of the publishers and subscribers")
    p.set_defaults(func=cmd_info)

    p = verbs.add_parser("echo", help="Output messages from a topic")
    _node_arguments(p)
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("message_type", nargs="?",
                   help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    _qos_arguments(p, "subscribe", "sensor_data")
    p.add_argument("--field", help="Echo a selected field of a message ('.' for sub-fields, "
                   "e.g. 'pose.pose.position')")
    p.add_argument("--full-length", "-f", action="store_true",
                   help="Output all elements of arrays, bytes and strings")
    p.add_argument("--truncate-length", "-l", type=_nonnegative_int,
                   default=DEFAULT_TRUNCATE_LENGTH, help="The length to truncate arrays, bytes "
                   f"and strings to (default: {DEFAULT_TRUNCATE_LENGTH})")
    p.add_argument("--no-arr", action="store_true", help="Don't print array fields of messages")
    p.add_argument("--no-str", action="store_true",
                   help="Don't print string fields of messages")
    p.add_argument("--flow-style", action="store_true", help="Print collections in flow style")
    p.add_argument("--once", action="store_true",
                   help="Print the first message received and then exit.")
    p.add_argument("--timeout", type=_positive_float, metavar="N",
                   help="Set a timeout in seconds for waiting")
    p.set_defaults(func=cmd_echo)

    p = verbs.add_parser("hz", help="Print the average publishing rate to screen")
    _node_arguments(p)
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("--window", "-w", dest="window_size", type=_positive_int,
                   default=DEFAULT_WINDOW_SIZE, metavar="WINDOW",
                   help=f"window size, in # of messages (default: {DEFAULT_WINDOW_SIZE})")
    p.add_argument("--wall-time", dest="use_wtime", action="store_true",
                   help="calculate the rate with wall time (the default unless "
                   "--use-sim-time)")
    p.add_argument("--duration", type=_positive_float, metavar="S",
                   help="stop after S seconds (spas extension)")
    p.set_defaults(func=cmd_hz)

    p = verbs.add_parser("pub", help="Publish a message to a topic")
    _node_arguments(p)
    p.add_argument("topic_name", help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument("message_type", nargs="?", help="Type of the ROS message (e.g. "
                   "'std_msgs/msg/Float64'); optional for spas contract topics")
    p.add_argument("values", nargs="?", help="Values to fill the message with in YAML format "
                   "(e.g. 'data: 1.0'), otherwise the message has default values")
    p.add_argument("-r", "--rate", metavar="N", type=_positive_float, default=1.0,
                   help="Publishing rate in Hz (default: 1)")
    p.add_argument("-p", "--print", metavar="N", type=int, default=1,
                   help="Only print every N-th published message (default: 1)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("-1", "--once", action="store_true", help="Publish one message and exit")
    group.add_argument("-t", "--times", type=_nonnegative_int, default=0,
                       help="Publish this number of times and then exit")
    p.add_argument("-w", "--wait-matching-subscriptions", type=_nonnegative_int, default=None,
                   help="Wait until finding the specified number of matching subscriptions. "
                   "Defaults to 1 when using -1/--once/--times, otherwise to 0.")
    p.add_argument("--max-wait-time-secs", type=_positive_float, default=None,
                   help="Maximum wait time in seconds for --wait-matching-subscriptions")
    p.add_argument("--keep-alive", metavar="N", type=_positive_float, default=0.1,
                   help="Keep publishing node alive for N seconds after the last msg "
                   "(default: 0.1)")
    p.add_argument("-n", "--node-name", help="Name of the created publishing node")
    _qos_arguments(p, "publish", "default")
    p.set_defaults(func=cmd_pub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import yaml
    from rclpy.executors import ExternalShutdownException

    try:
        if getattr(args, "topic_name", None) is not None:
            args.topic_name = _absolute(args.topic_name)
            _check_topic_name(args.topic_name)
        return args.func(args)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ValueError as exc:
        print(f"spas-topic {args.verb}: {exc}", file=sys.stderr)
        return 1
    except yaml.YAMLError as exc:  # pub VALUES
        print(f"spas-topic {args.verb}: the values are not YAML: "
              f"{' '.join(str(exc).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
