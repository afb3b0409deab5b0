"""The `spas-topic` node and its discovery: a hidden node (`_spas_topic_<pid>`) in its own context
that polls the graph every 10 ms until what a verb needs is there (`ToolNode.wait_for`: one
endpoint of one topic; `discover`: the whole graph), resolves a topic's type (the contract's,
the graph's or the TYPE argument) and names the closest topics of one that is missing. The
waits and their limits: docs/tools.md "spas-topic".
"""

from __future__ import annotations

import difflib
import io
import os
import time

from spas_control.tools.topic_messages import message_class

DEFAULT_SPIN_TIME_S = 3.0  # the longest discovery wait without --spin-time
SETTLE_S = 1.0  # list: the graph is taken as known once unchanged this long
INFO_SETTLE_S = 0.3  # info: the topic's endpoint counts once unchanged this long
MISSING_S = 1.0  # a topic not found this long, with the graph quiet QUIET_S, is missing
QUIET_S = 0.5
NO_PEERS_S = 1.2  # no other node at all after this long: nothing is running here (a launched
# run's processes announce themselves every 0.5 s, config/fastdds.xml; --spin-time waits longer)
POLL_S = 0.01  # graph polling period (discovery runs in DDS threads: no spinning needed)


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


def check_topic_name(name: str) -> None:
    """ValueError for a name rclpy would refuse (relative names are taken as absolute)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException as exc:
        reason = str(exc).splitlines()[0].rstrip(":").split(": ", 1)[-1]
        raise ValueError(f"topic name {name!r} is invalid: {reason}") from None


def absolute_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name
