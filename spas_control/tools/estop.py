"""spas-estop: read or reset the protective stop of a running graph, for machines
without ros2cli. On a ROS 2 install the same is `ros2 topic echo /estop` and
`ros2 service call /estop/reset std_srvs/srv/Trigger`.

  spas-estop status   the latched /estop value and, if a stop is active, its cause
                      (the safety_monitor repeats it on /diagnostics every status_period_s,
                      1 s, while the stop is active: status waits up to 1.5 s for it)
  spas-estop reset    call /estop/reset; prints the monitor's reply. Refused while the cause is
                      still present (force over the limit, a joint outside its limits, a burst
                      of invalid input going on, a silent stream); exit code 1 then.

Uses ROS_DOMAIN_ID (the launcher prints the one it picked). Exit codes: 0 done / clear, 1 stop
active or reset refused, 2 nothing answered within --timeout.
"""

from __future__ import annotations

import argparse
import sys
import time

CAUSE_WAIT_S = 1.5  # the safety monitor repeats an active stop's cause every 1 s

def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="spas-estop", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("command", choices=("status", "reset"))
    p.add_argument("--timeout", type=float, default=5.0, metavar="S",
                   help="wall time to wait for the graph to answer, s (default 5)")
    args = p.parse_args(argv)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from spas_msgs_py import convert, qos, topics
    from spas_msgs_py.msg_types import message_class

    rclpy.init()
    node = rclpy.create_node("spas_estop", start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    seen: dict = {}
    try:
        node.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP,
                                 lambda m: seen.__setitem__("estop", bool(m.data)),
                                 qos.profile_for(topics.ROLE_LATCHED, "realtime"))
        node.create_subscription(
            message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: [seen.__setitem__("cause", e.message)
                       for e in convert.diagnostics_from_msg(m).entries
                       if e.name == "safety_monitor"], qos.profile_for(topics.ROLE_STATUS,
                                                                     "realtime"))
        end = time.monotonic() + args.timeout
        if args.command == "status":
            while "estop" not in seen and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            if "estop" not in seen:
                print(f"spas-estop: no /estop within {args.timeout:g} s (is the graph running, "
                      "with this ROS_DOMAIN_ID?)", file=sys.stderr)
                return 2
            if seen["estop"]:
                until = time.monotonic() + min(args.timeout, CAUSE_WAIT_S)
                while "cause" not in seen and time.monotonic() < until:
                    executor.spin_once(timeout_sec=0.05)
                print("/estop: ACTIVE (" + seen.get(
                    "cause", f"cause unknown: no safety_monitor entry within {CAUSE_WAIT_S:g} s")
                    + ")")
            else:
                print("/estop: clear")
            return 1 if seen["estop"] else 0
        client = node.create_client(message_class(topics.TRIGGER_TYPE), topics.ESTOP_RESET)
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f"spas-estop: {topics.ESTOP_RESET} not available within {args.timeout:g} s",
                  file=sys.stderr)
            return 2
        future = client.call_async(message_class(topics.TRIGGER_TYPE).Request())
        while not future.done() and time.monotonic() < end + args.timeout:
            executor.spin_once(timeout_sec=0.05)
        if not future.done():
            print("spas-estop: no reply to the reset", file=sys.stderr)
            return 2
        reply = future.result()
        print(("reset granted: " if reply.success else "reset refused: ") + reply.message)
        return 0 if reply.success else 1
    finally:
        executor.shutdown(timeout_sec=0.5)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
