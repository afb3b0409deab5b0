"""spas-teleop (spas_control/tools/teleop.py): the script's parsing and interpolation, the
example script's speeds, the keyboard's keys and status line, --help and exit codes, and in a
real rclpy graph the virtual master answering /clock and driving the teleoperation node."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from spas_control.tools.teleop import (
    KeyboardState,
    ScriptError,
    force_bar,
    load_script,
    main,
    parse_script,
    status_line,
)
from spas_msgs_py.paths import config_path

PERIOD_S = 0.015


def script(*waypoints, **top):
    return {"master": 2, "waypoints": [dict(w) for w in waypoints], **top}


def wp(t, pos, clutch=True, **kw):
    return {"time": t, "position": list(pos), "clutch": clutch, **kw}


def test_positions_are_linear_between_waypoints_and_the_clutch_steps():
    s = parse_script(script(wp(0.0, [0, 0, 0], False), wp(1.0, [0.0, 0.0, 0.0]),
                            wp(2.0, [0.01, -0.02, 0.04], roll=0.5)))
    assert s.frame_id == "master2_base" and s.end_s == 2.0
    pos, roll, clutch = s.sample(1.5)
    np.testing.assert_allclose(pos, [0.005, -0.01, 0.02])
    assert roll == pytest.approx(0.25) and clutch
    assert s.sample(0.999)[2] is False and s.sample(1.0)[2] is True
    np.testing.assert_allclose(s.sample(-1.0)[0], 0.0)
    np.testing.assert_allclose(s.sample(10.0)[0], [0.01, -0.02, 0.04])


@pytest.mark.parametrize("data, key", [
    (script(wp(0.0, [0, 0, 0]), speed=1), "unknown key"),
    ({"master": 0, "waypoints": [wp(0, [0, 0, 0])]}, "master"),
    (script(), "waypoints"),
    (script({"position": [0, 0, 0], "clutch": True}), "waypoints[0].time: missing"),
    (script(wp(1.0, [0, 0, 0]), wp(1.0, [0, 0, 0])), "waypoints[1].time"),
    (script(wp(0.0, [0, 0])), "waypoints[0].position"),
    (script(wp(0.0, [0, math.nan, 0])), "waypoints[0].position"),
    (script(wp(0.0, [0, 0, 0], clutch=1)), "waypoints[0].clutch"),
    (script(dict(wp(0.0, [0, 0, 0]), force=2)), "waypoints[0]: unknown key"),
])
def test_bad_scripts_are_refused_naming_the_key(data, key):
    with pytest.raises(ScriptError, match=key.replace("[", r"\[").replace("]", r"\]")):
        parse_script(data)


def test_the_example_script_stays_within_the_node_limits():
    s = load_script(config_path("teleop", "palpate_master.yaml"))
    t = np.arange(0.0, s.end_s + 0.5, PERIOD_S)
    pos = np.array([s.sample(x)[0] for x in t])
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert step.max() < 0.01  # max_master_step_m: never a jump
    assert 0.3 * step.max() / PERIOD_S < 0.05  # the tip speed at scale 0.3, m/s
    assert not s.sample(0.0)[2] and s.sample(1.0)[2] and not s.sample(s.end_s)[2]


def test_keyboard_keys_and_status_line():
    k = KeyboardState()
    for ch in "ddwf ":
        assert k.key(ch)
    np.testing.assert_allclose(k.position_m, [0.004, 0.002, -0.002])
    assert k.clutch
    k.key("]")
    assert k.step_m == pytest.approx(0.004)
    for _ in range(5):
        k.key("]")
    assert k.step_m < 0.01  # a key never makes a master jump
    assert not k.key("x")
    assert force_bar(1.5, 3.0, 10) == "[#####.....]" and force_bar(9.0, 3.0, 4) == "[####]"
    line = status_line(k, 1.5, 0.0953)
    assert "clutch ON" in line and "1.50 N" in line and "depth 95.3 mm" in line
    assert "--" in status_line(KeyboardState(), None, None)


def test_help_exit_codes_and_a_bad_script_file(tmp_path, capsys):
    out = subprocess.run([sys.executable, "-m", "spas_control.tools.teleop", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "masterN_base" in out.stdout and "in m" in out.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("master: 2\nwaypoints:\n  - {time: 0, position: [0, 0], clutch: true}\n")
    assert main(["--script", str(bad)]) == 2
    assert "waypoints[0].position" in capsys.readouterr().err
    assert main(["--script", str(tmp_path / "missing.yaml")]) == 2
    assert main(["--keyboard"]) == 2  # pytest's stdin is not a terminal


@pytest.mark.graph
def test_the_virtual_master_answers_each_clock_and_drives_the_node(ros_context):
    """Lockstep: /clock(t_k) -> the script's pose and buttons stamped t_k -> the teleoperation
    node (which waits for them) -> the reference. 1 mm of stylus down per cycle for 10 cycles
    after the clutch closes at 15 ms: the tip 3 mm down."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from spas_control.nodes.teleoperation import TeleoperationNode
    from spas_control.tools.teleop import VirtualMaster
    from spas_description.platform import load_platform
    from spas_msgs_py import convert, frames, qos, topics
    from spas_msgs_py.msg_types import message_class

    s = parse_script(script(wp(0.0, [0, 0, 0], False), wp(0.015, [0, 0, 0]),
                            wp(0.165, [0, 0, -0.01])))
    master = VirtualMaster(s, context=ros_context)
    node = TeleoperationNode(context=ros_context, namespace="/arm2", parameter_overrides=[
        Parameter("arm", value=2), Parameter("wait_for_estimate", value=False)])
    peer = Node("peer", context=ros_context)
    sensor = qos.profile_for(topics.ROLE_SENSOR, "lockstep")
    clock_pub = peer.create_publisher(message_class(topics.CLOCK_TYPE), topics.CLOCK, sensor)
    js_pub = peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                   topics.joint_states(2), sensor)
    w_pub = peer.create_publisher(message_class(topics.WRENCH_TYPE), topics.wrench(2), sensor)
    refs = []
    peer.create_subscription(message_class(topics.POSE_TYPE), topics.trajectory_reference(2),
                             lambda m: refs.append(convert.pose_stamped_from_msg(m)), sensor)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (master, node, peer):
        executor.add_node(n)

    def spin_until(done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang
        while not done() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        return done()

    try:
        assert spin_until(lambda: clock_pub.get_subscription_count() > 0
                          and master.pose_pub.get_subscription_count() > 0
                          and js_pub.get_subscription_count() > 0)
        setup = load_platform().arms["arm2"]
        tip0 = setup.model.tip_pose(setup.q_start)[:3, 3]
        F = np.asarray(load_platform().fulcrum_m)
        for k in range(0, 12):
            stamp = k * 15_000_000
            clock_pub.publish(convert.clock_to_msg(stamp))
            js = convert.joint_state_to_msg(frames.joint_names(2), stamp=stamp)
            js.position = [*map(float, setup.q_start), 0.0]
            js_pub.publish(js)
            w_pub.publish(convert.wrench_to_msg(np.zeros(6), frames.ft_sensor_frame(2), stamp))
            assert spin_until(lambda s=stamp: refs and refs[-1].stamp_ns == s), f"sample {k}"
        assert master.published >= 12 and master.last_stamp == 11 * 15_000_000
        np.testing.assert_allclose(F + refs[-1].pose[:3, 3], tip0 + [0.0, 0.0, -0.003],
                                   atol=1e-9)
        np.testing.assert_allclose(F + refs[1].pose[:3, 3], tip0, atol=1e-12)  # anchor
    finally:
        executor.shutdown()
        for n in (master, node, peer):
            n.destroy_node()


@pytest.mark.graph
def test_the_virtual_master_as_a_node_of_the_launcher_reads_its_script_parameter(ros_context):
    """The launcher composes node modules by their one Node subclass and its parameters."""
    from rclpy.parameter import Parameter

    from spas_control.launch.compose import node_class
    from spas_control.tools.teleop import VirtualMaster
    from spas_node.runtime import ConfigError

    assert node_class("spas_control.tools.teleop") is VirtualMaster
    node = VirtualMaster(context=ros_context, parameter_overrides=[
        Parameter("script_file", value="teleop/palpate_master.yaml")])  # under config/
    try:
        assert node.pose_pub.topic_name == "/master2/pose"
        assert node.frame_id == "master2_base" and node.source.end_s == 5.6
    finally:
        node.destroy_node()
    for bad, match in (("", "empty"), ("teleop/nope.yaml", "cannot read")):
        with pytest.raises(ConfigError, match=match):
            VirtualMaster(context=ros_context,
                          parameter_overrides=[Parameter("script_file", value=bad)])
