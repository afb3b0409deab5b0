"""spas-topic against a real publisher in another process: `list -t` shows the topics with their
types as `ros2 topic list -t` does, `info` the type and endpoint counts, `echo --once` the message
as ros2's YAML, `hz` the 66.7 Hz (15 ms cycle) the publisher runs at in ros2's format, and
`pub --once` reaches the other process's subscriber; run as a user runs it, `echo` of a topic
that exists answers within a ceiling and one that does not says so naming the closest topic.
Plus the message <-> YAML conversion on its own.
"""

import os
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from spas_control.tools import topic, topic_messages
from spas_msgs_py import convert, frames

pytestmark = pytest.mark.graph

GUARD_S = 15.0  # bound on waits for the other process; not a timing claim
RATE_HZ = 1000.0 / 15.0  # the control cycle
PERIOD_NS = 15_000_000

PUBLISHER = textwrap.dedent(f"""
    import sys, time, numpy as np, rclpy
    from rclpy.executors import SingleThreadedExecutor
    from spas_msgs_py import convert, frames, qos, topics
    from spas_msgs_py.msg_types import message_class
    rclpy.init()
    node = rclpy.create_node("fake_bridge")
    rt = qos.REALTIME_MODE
    wrench = node.create_publisher(message_class(topics.WRENCH_TYPE), topics.wrench(1),
                                   qos.profile_for(topics.ROLE_SENSOR, rt))
    estimate = node.create_publisher(message_class(topics.POSE_COVARIANCE_TYPE),
                                     topics.FULCRUM_ESTIMATE,
                                     qos.profile_for(topics.ROLE_SENSOR, rt))
    node.create_subscription(message_class(topics.FLOAT64_TYPE), topics.gripper_command(1),
                             lambda m: print(f"gripper {{m.data}}", flush=True),
                             qos.profile_for(topics.ROLE_COMMAND, rt))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    k, period, next_at = 0, 1.0 / {RATE_HZ}, time.monotonic()
    try:
        while rclpy.ok():
            t = k * {PERIOD_NS}
            wrench.publish(convert.wrench_to_msg([1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
                                                 frames.ft_sensor_frame(1), t))
            estimate.publish(convert.pose_with_covariance_to_msg(
                [0.433, 0.0634, -0.4153], np.eye(3) * 1e-6, frames.WORLD, t))
            k += 1
            next_at += period
            while time.monotonic() < next_at:
                executor.spin_once(timeout_sec=max(0.0, next_at - time.monotonic()))
    except KeyboardInterrupt:
        pass
""")


@pytest.fixture(scope="module")
def publisher():
    from spas_control.launch.supervisor import dds_environment

    # the transport and discovery settings of a launched run's processes (config/fastdds.xml:
    # they announce themselves every 0.5 s, so a tool started later finds them at once)
    env = {**os.environ, **dds_environment(network=False, environ={})}
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "ready"
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run(capsys, *argv) -> str:
    assert topic.main(list(argv)) == 0
    return capsys.readouterr().out


def test_list_with_types_like_ros2(publisher, capsys):
    lines = run(capsys, "list", "-t").splitlines()
    assert "/arm1/ft_sensor/wrench [geometry_msgs/msg/WrenchStamped]" in lines
    assert "/fulcrum/estimate [geometry_msgs/msg/PoseWithCovarianceStamped]" in lines
    assert "/arm1/gripper/command [std_msgs/msg/Float64]" in lines
    assert lines == sorted(lines)
    # the console script, as a user runs it
    out = subprocess.run([sys.executable, "-m", "spas_control.tools.topic", "list"],
                         capture_output=True, text=True, timeout=GUARD_S)
    assert out.returncode == 0 and "/arm1/ft_sensor/wrench" in out.stdout.splitlines()


def test_info_prints_type_and_counts(publisher, capsys):
    assert run(capsys, "info", "/arm1/ft_sensor/wrench").splitlines() == [
        "Type: geometry_msgs/msg/WrenchStamped", "Publisher count: 1", "Subscription count: 0"]
    assert topic.main(["info", "/no/such/topic", "--spin-time", "0.2"]) == 1


def test_echo_once_prints_the_estimate_as_yaml(publisher, capsys):
    out = run(capsys, "echo", "--once", "/fulcrum/estimate")
    text, end = out.rsplit("---\n", 1)
    assert end == ""
    msg = yaml.safe_load(text)
    assert msg["header"]["frame_id"] == "world"
    assert msg["pose"]["pose"]["position"] == {"x": 0.433, "y": 0.0634, "z": -0.4153}
    assert msg["pose"]["covariance"][0] == 1e-6 and len(msg["pose"]["covariance"]) == 36
    assert "  stamp:\n    sec: " in text  # ros2's block style
    out = run(capsys, "echo", "--once", "/arm1/ft_sensor/wrench", "--field", "wrench.force",
              "--qos-reliability", "best_effort")
    assert out == "x: 1.0\ny: 2.0\nz: 3.0\n---\n"


def test_hz_prints_the_publishing_rate_like_ros2(publisher, capsys):
    out = run(capsys, "hz", "/arm1/ft_sensor/wrench", "--duration", "1.6")
    reports = re.findall(r"average rate: (\d+\.\d{3})\n\tmin: (\d+\.\d{3})s max: (\d+\.\d{3})s "
                         r"std dev: (\d+\.\d{5})s window: (\d+)", out)
    assert reports, out
    rate, low, high, _std, window = reports[-1]
    print(f"\nhz of a {RATE_HZ:g} Hz publisher: average rate {rate}, min {low}s, max {high}s, "
          f"window {window}")
    assert float(rate) == pytest.approx(RATE_HZ, rel=0.1)
    assert float(low) <= 1 / RATE_HZ <= float(high)


def test_pub_once_reaches_the_other_process(publisher, capsys):
    out = run(capsys, "pub", "--once", "/arm1/gripper/command", "std_msgs/msg/Float64",
              "{data: 1.0}")
    assert out.splitlines()[-2:] == ["publishing #1: std_msgs.msg.Float64(data=1.0)", ""]
    out = run(capsys, "pub", "--once", "/arm1/gripper/command", "data: 0.25")  # type known
    assert "publishing #1: std_msgs.msg.Float64(data=0.25)" in out
    seen = []
    end = time.monotonic() + GUARD_S
    while len(seen) < 2 and time.monotonic() < end:
        seen.append(publisher.stdout.readline().strip())
    assert seen == ["gripper 1.0", "gripper 0.25"]


def test_yaml_round_trip_and_field_errors():
    msg = convert.joint_state_to_msg(frames.joint_names(1), np.arange(7.0), np.zeros(7),
                                     np.ones(7), 1_500_000_000)
    data = yaml.safe_load(topic_messages.message_to_yaml(msg))
    assert data["header"]["stamp"] == {"sec": 1, "nanosec": 500_000_000}
    assert data["position"] == list(np.arange(7.0))
    back = topic_messages.message_class("sensor_msgs/msg/JointState")()
    assert topic_messages.set_message_fields(back, data) == []
    assert back == msg
    stamped = topic_messages.message_class("geometry_msgs/PointStamped")()
    setters = topic_messages.set_message_fields(stamped, {"header": "auto", "point": {"x": 1}})
    assert len(setters) == 1 and stamped.point.x == 1.0
    with pytest.raises(AttributeError, match="point.w: .* no field 'w'"):
        topic_messages.set_message_fields(stamped, {"point": {"w": 1.0}})
    with pytest.raises(TypeError, match="data: cannot make a float"):
        topic_messages.set_message_fields(
            topic_messages.message_class("std_msgs/msg/Float64")(), {"data": "x"})
    assert topic_messages.message_to_yaml(msg, no_arr=True).splitlines()[-1] == \
        "effort: '<sequence type: double, length: 7>'"


def _spas_topic(*argv) -> tuple[subprocess.CompletedProcess, float]:
    """The console script as a user runs it (same ROS_DOMAIN_ID: the environment), timed."""
    script = os.path.join(os.path.dirname(sys.executable), "spas-topic")
    cmd = [script] if os.path.exists(script) else [sys.executable, "-m",
                                                   "spas_control.tools.topic"]
    start = time.monotonic()
    out = subprocess.run(cmd + list(argv), capture_output=True, text=True, timeout=GUARD_S)
    return out, time.monotonic() - start


def test_answers_within_a_ceiling_and_names_the_closest_topic(publisher):
    """Ceilings, not measurements: the old tool took 6.8 s to refuse a missing topic and 3 s
    and more to echo one; now it polls the graph, and the graph's processes (here the
    publisher, with a launched run's settings) announce themselves every 0.5 s, so a tool
    started later does not wait for Fast DDS's default 3 s announcement."""
    out, missing_s = _spas_topic("echo", "/arm1/ft_sensor/wrenc")
    print(f"\nspas-topic echo of a missing topic: {missing_s:.2f} s, exit {out.returncode}: "
          f"{out.stderr.strip()}")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "not on the graph" in out.stderr and "/arm1/ft_sensor/wrench" in out.stderr
    assert missing_s <= 3.0
    times = []
    for _ in range(3):  # every call, not the best of them
        out, echo_s = _spas_topic("echo", "--once", "/arm1/ft_sensor/wrench", "--field",
                                  "wrench.force")
        assert out.returncode == 0 and out.stdout == "x: 1.0\ny: 2.0\nz: 3.0\n---\n", out
        times.append(echo_s)
    print(f"spas-topic echo --once of a published topic: {', '.join(f'{t:.2f}' for t in times)} s")
    assert max(times) <= 2.0


def test_a_missing_topic_with_nothing_running_is_said_within_a_ceiling():
    """No node at all on the domain: the tool says so after NO_PEERS_S, not after the full
    discovery wait (a ceiling, not a measurement)."""
    import domain_coordinator

    with domain_coordinator.domain_id() as empty:
        env = {**os.environ, "ROS_DOMAIN_ID": str(empty)}
        script = os.path.join(os.path.dirname(sys.executable), "spas-topic")
        cmd = [script] if os.path.exists(script) else [sys.executable, "-m",
                                                       "spas_control.tools.topic"]
        start = time.monotonic()
        out = subprocess.run(cmd + ["echo", "/does/not/exist"], capture_output=True, text=True,
                             timeout=GUARD_S, env=env)
        took = time.monotonic() - start
    print(f"\nnothing running: {took:.2f} s, exit {out.returncode}: {out.stderr.strip()}")
    assert out.returncode == 1 and "no other node on the graph" in out.stderr
    assert took <= 3.0
