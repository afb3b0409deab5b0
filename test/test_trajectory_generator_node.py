"""Graph tests of the trajectory_generator node with real rclpy publishers and subscribers: a peer
plays the arm's joint states (the cycle trigger) and sends goals; the node answers every sample
with the reference of its stamp, holds when a goal is refused, and reaches a goal at its time."""

import math
import time

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.geometry import rotation_about_axis, transform
from spas_control.nodes.trajectory_generator import TrajectoryGenerator, cone_angle_rad
from spas_control.trajectory import fulcrum_tip_pose, insertion_depth
from spas_description import PAPER_FULCRUM_M
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.msg_types import message_class
from spas_msgs_py.paths import config_path
from spas_node.runtime import ConfigError

ARM = 1
NS = "/arm1"
PERIOD_NS = 15_000_000
Y = (0.0, 1.0, 0.0)


class Rig:
    def __init__(self, context, overrides=()):
        params = [Parameter("arm", value=ARM), *overrides]
        self.node = TrajectoryGenerator(context=context, namespace=NS, parameter_overrides=params)
        self.peer = Node("peer", context=context, namespace=NS)
        sensor = qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE)
        command = qos.profile_for(topics.ROLE_COMMAND, qos.LOCKSTEP_MODE)
        self.js_pub = self.peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                                 topics.JOINT_STATES, sensor)
        self.goal_pub = self.peer.create_publisher(message_class(topics.TRAJECTORY_TYPE),
                                                   topics.TRAJECTORY_GOAL, command)
        self.refs, self.diagnostics = {}, []
        self.peer.create_subscription(
            message_class(topics.POSE_TYPE), topics.TRAJECTORY_REFERENCE,
            lambda m: self.refs.__setitem__(*reversed(_ref(m))), sensor)
        self.peer.create_subscription(
            message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: self.diagnostics.extend(convert.diagnostics_from_msg(m).entries),
            qos.profile_for(topics.ROLE_STATUS, qos.LOCKSTEP_MODE))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.spin_until(lambda: self.js_pub.get_subscription_count() > 0
                        and self.goal_pub.get_subscription_count() > 0
                        and self.node.pub.get_subscription_count() > 0)
        self.setup = load_platform().arms["arm1"]

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return done()

    def sample(self, k):
        """Joint state k (the start pose, stamp k·15 ms); returns the node's reference."""
        stamp = k * PERIOD_NS
        self.js_pub.publish(convert.joint_state_to_msg(
            frames.joint_names(ARM), [*self.setup.q_start, 0.0], stamp=stamp))
        assert self.spin_until(lambda: stamp in self.refs), f"no reference for sample {k}"
        return self.refs[stamp]

    def goal(self, points, stamp_ns=0, joint=None):
        n = len(self.diagnostics)
        self.goal_pub.publish(convert.trajectory_to_msg(points, joint or frames.tip_frame(ARM),
                                                        frames.FULCRUM, stamp_ns))
        assert self.spin_until(lambda: len(self.diagnostics) > n), "no diagnostic for the goal"
        return self.diagnostics[-1]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def _ref(msg):
    out = convert.pose_stamped_from_msg(msg)
    assert out.frame_id == frames.FULCRUM
    return out.pose, out.stamp_ns


def rotated(T, angle_rad, axis=Y):
    """The reference frame turned rigidly about an axis through the fulcrum."""
    R = rotation_about_axis(axis, angle_rad) @ T[:3, :3]
    return fulcrum_tip_pose(R, insertion_depth(T))


def test_before_any_goal_it_holds_the_current_sensor_pose_and_insertion(ros_context):
    rig = Rig(ros_context)
    try:
        T = rig.sample(0)
        q = rig.setup.q_start
        T_sensor = rig.setup.model.sensor_pose(q)
        tip = rig.setup.model.tip_pose(q)[:3, 3]
        depth = float(T_sensor[:3, 2] @ (tip - np.array(PAPER_FULCRUM_M)))
        print(f"\nhold: insertion {depth * 1e3:.1f} mm beyond the prior, shaft "
              f"{math.degrees(cone_angle_rad(T)):.1f} deg from the port axis")
        np.testing.assert_allclose(T[:3, :3], T_sensor[:3, :3], atol=1e-12)  # roll included
        assert insertion_depth(T) == pytest.approx(depth, abs=1e-12)
        for k in (1, 2, 3):
            np.testing.assert_allclose(rig.sample(k), T, atol=0)
    finally:
        rig.close()


def test_a_re_sent_sample_gets_the_same_reference_whatever_goal_came_in_between(ros_context):
    """Lockstep re-sends an unanswered sample after `republish_period_s` of wall time; a goal
    that arrives between the first answer and the re-send must not change the re-sent answer
    (it starts with the next sample), else a loaded machine changes the run."""
    rig = Rig(ros_context)
    try:
        rig.sample(0)
        T1 = rig.sample(1)
        assert "accepted" in rig.goal([(rotated(T1, 0.2), 1.0)], stamp_ns=PERIOD_NS).message
        del rig.refs[PERIOD_NS]
        np.testing.assert_array_equal(rig.sample(1), T1)  # the re-send: the same pose
        T2 = rig.sample(2)
        assert not np.array_equal(T2, T1)  # the motion started
    finally:
        rig.close()


def test_invalid_goals_are_refused_with_a_diagnostic_and_the_reference_holds(ros_context):
    rig = Rig(ros_context)
    try:
        T0 = rig.sample(0)
        bad_msg = convert.trajectory_to_msg([(rotated(T0, 0.1), 1.0)], frames.tip_frame(ARM))
        bad_msg.points[0].transforms[0].translation.x = float("nan")
        cases = {
            "out of the cone": [(rotated(T0, 1.2), 3.0)],  # 57° + 69° from the port axis
            "too fast": [(rotated(T0, math.pi / 6), 0.5)],  # the limits need 0.86 s
            "too deep": [(fulcrum_tip_pose(T0[:3, :3], 0.3), 5.0)],
            "off its axis": [(transform(T0[:3, :3], T0[:3, 3] + [0.01, 0, 0]), 1.0)],
        }
        reasons = {}
        for name, points in cases.items():
            entry = rig.goal(points)
            assert entry.level == DiagnosticLevel.WARN, name
            reasons[name] = entry.message
        n = len(rig.diagnostics)
        rig.goal_pub.publish(bad_msg)
        assert rig.spin_until(lambda: len(rig.diagnostics) > n)
        reasons["NaN"] = rig.diagnostics[-1].message
        reasons["other joint"] = rig.goal([(rotated(T0, 0.1), 1.0)], joint="arm2_tip").message
        for name, reason in reasons.items():
            print(f"\n{name}: {reason}", end="")
        assert "beyond max_cone_angle_rad" in reasons["out of the cone"]
        assert "shorter than the fastest move" in reasons["too fast"]
        assert "outside [0.03, 0.25] m" in reasons["too deep"]
        assert "off its z axis" in reasons["off its axis"]
        assert "is NaN" in reasons["NaN"] and "arm2_tip" in reasons["other joint"]
        assert rig.node.refused == 6 and rig.node.accepted == 0
        for k in range(1, 5):
            np.testing.assert_allclose(rig.sample(k), T0, atol=0)  # still holding
    finally:
        rig.close()


def test_a_valid_goal_reaches_its_pose_at_its_time_within_the_limits(ros_context):
    """π/6 about the fulcrum's Y axis in 1.5 s (section V); the goal (stamp 0) arrives after
    sample 1, so it starts at 15 ms and ends at sample 101 (1.515 s)."""
    rig = Rig(ros_context)
    try:
        T0 = rig.sample(0)
        rig.sample(1)
        T_goal = rotated(T0, math.pi / 6)
        entry = rig.goal([(T_goal, 1.5)])
        assert entry.level == DiagnosticLevel.OK, entry.message
        refs = {k: rig.sample(k) for k in range(2, 106)}  # 1.5 s = 100 cycles after sample 1
        angles = {k: float(np.linalg.norm(
            np.arccos(np.clip((np.trace(T[:3, :3] @ T0[:3, :3].T) - 1) / 2, -1, 1))))
            for k, T in refs.items()}
        rate = max(abs(angles[k + 1] - angles[k]) for k in range(2, 105)) / 0.015
        print(f"\nangle at 0.75 s {angles[51]:.4f} rad (pi/12 = {math.pi / 12:.4f}), at 1.5 s "
              f"{angles[101]:.6f} rad; peak rate {rate:.3f} rad/s (limit 1.0)")
        np.testing.assert_allclose(refs[101], T_goal, atol=1e-12)  # 1.5 s after sample 1
        np.testing.assert_allclose(refs[105], T_goal, atol=1e-12)  # and held there
        assert angles[51] == pytest.approx(math.pi / 12, abs=1e-9)  # symmetric trapezoid
        assert rate <= 1.0 and angles[100] < angles[101]
        assert all(insertion_depth(T) == pytest.approx(insertion_depth(T0), abs=1e-12)
                   for T in refs.values())
        np.testing.assert_allclose(rig.sample(0), T0, atol=0)  # a repeated stamp: same answer
    finally:
        rig.close()


def test_a_goal_must_wait_for_the_motion_in_progress(ros_context):
    rig = Rig(ros_context)
    try:
        T0 = rig.sample(0)
        assert rig.goal([(rotated(T0, 0.3), 1.0)]).level == DiagnosticLevel.OK
        rig.sample(1)
        busy = rig.goal([(T0, 1.0)])
        assert busy.level == DiagnosticLevel.WARN and "busy" in busy.message
        later = rig.goal([(T0, 1.0)], stamp_ns=2 * 1_000_000_000)  # scheduled after the end
        assert later.level == DiagnosticLevel.OK, later.message
        np.testing.assert_allclose(rig.sample(67), rotated(T0, 0.3), atol=1e-12)  # 1.005 s
        np.testing.assert_allclose(rig.sample(200), T0, atol=1e-12)  # 3 s: back
    finally:
        rig.close()


def test_shaft_goals_tilt_without_spinning_about_the_shaft(ros_context):
    rig = Rig(ros_context, [Parameter("goal_orientation", value="shaft")])
    try:
        T0 = rig.sample(0)
        R_tilted = rotation_about_axis(Y, 0.3) @ T0[:3, :3]
        spun = R_tilted @ rotation_about_axis((0, 0, 1), 1.0)  # same shaft, other roll
        assert rig.goal([(fulcrum_tip_pose(spun, insertion_depth(T0)), 1.0)]).level == \
            DiagnosticLevel.OK
        T = rig.sample(100)
        z0, z1 = T0[:3, 2], T[:3, 2]
        np.testing.assert_allclose(z1, R_tilted[:, 2], atol=1e-12)
        axis = np.cross(z0, z1) / np.linalg.norm(np.cross(z0, z1))
        R_min = rotation_about_axis(axis, math.acos(float(z0 @ z1)))
        np.testing.assert_allclose(T[:3, :3], R_min @ T0[:3, :3], atol=1e-12)
    finally:
        rig.close()


def test_the_shipped_parameter_file_loads_for_both_arms(ros_context):
    """config/trajectory_generator.yaml through rcl's --params-file (its `/**/` wildcard)."""
    for ns in ("/arm1", "/arm2"):
        node = TrajectoryGenerator(context=ros_context, namespace=ns, cli_args=[
            "--ros-args", "--params-file", str(config_path("trajectory_generator.yaml"))])
        assert node.p["arm"] == int(ns[-1]) and node.p["max_cone_angle_rad"] == 1.55
        assert node.get_parameter("use_sim_time").value is False  # runs on sample stamps
        node.destroy_node()


@pytest.mark.parametrize("overrides, match", [
    ([Parameter("insertion_min_m", value=0.3)], "min must be < max"),
    ([Parameter("fulcrum_prior_m", value=[0.4, 0.0])], "parameter 'fulcrum_prior_m'"),
    ([Parameter("angular_velocity_rad_s", value=0.0)], "angular_velocity_rad_s"),
    ([Parameter("goal_orientation", value="roll")], "is not one of"),
])
def test_bad_parameters_stop_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        TrajectoryGenerator(context=ros_context, namespace=NS,
                            parameter_overrides=[Parameter("arm", value=ARM), *overrides])
