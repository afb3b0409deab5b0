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

The verbs and the command line are here; the tool's node and its discovery in `topic_graph`,
message ↔ YAML in `topic_messages`, the QoS in `topic_qos`. Output as ros2's: echo prints each
message as YAML followed by `---`; hz prints, once a second, `average rate: R` then
`min: Xs max: Ys std dev: Zs window: N`; pub prints `publishing #n: <message>`. A topic not found
is an error (exit 1) naming the closest topic names, except `echo`/`hz` of a contract topic (or
with TYPE), which wait for it as ros2 does.

spas extensions (not in ros2topic): `pub` takes TYPE optionally for contract topics; `hz
--duration S` stops after S seconds; `echo` and `pub` pick a durability that matches the graph's
endpoints (transient local for /estop) when no --qos-durability is given.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque

from spas_control.tools.topic_graph import (
    DEFAULT_SPIN_TIME_S,
    INFO_SETTLE_S,
    MISSING_S,
    ToolNode,
    absolute_name,
    check_topic_name,
)
from spas_control.tools.topic_messages import (
    DEFAULT_TRUNCATE_LENGTH,
    field_to_yaml,
    message_to_yaml,
    set_message_fields,
)
from spas_control.tools.topic_qos import publish_qos, subscribe_qos

HZ_QUEUE_DEPTH = 100  # hz: 1.5 s of a 66.7 Hz stream queued while the tool is not scheduled
DEFAULT_WINDOW_SIZE = 10000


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
                text = f"{field_to_yaml(msg, truncate, args.no_arr, args.no_str)}\n"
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
            args.topic_name = absolute_name(args.topic_name)
            check_topic_name(args.topic_name)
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
