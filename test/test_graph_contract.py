"""The contract on a real rclpy graph: one node publishes one message on every topic of the table
(every contract type and every JointState encoding) with the spas_msgs_py QoS of the topic's role;
a second node receives each and converts it back to the same numbers. No mocks.

Lockstep mode (every profile reliable): each message is sent once and must arrive. Realtime mode:
sensor streams are best effort, which may drop a sample by definition, so a best-effort sample
that has not arrived is sent again (the same message) until it does; reliable ones are sent once.
"""

import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from spas_msgs_py import convert, frames, msg_types, qos, stamps, topics, values
from spas_msgs_py.enums import DiagnosticLevel, FusionCase, Observation, TissueState

pytestmark = pytest.mark.graph

TIMEOUT_S = 10.0  # wall-clock bound of each wait: a failure fails instead of hanging
ARM = 1
STAMP_NS = 12 * stamps.NS_PER_S + 345_678_901  # 12.345678901 s: every digit must survive

T_REFERENCE = np.array([  # 30 deg about y, 0.2 m along the shaft
    [np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6), 0.01],
    [0.0, 1.0, 0.0, -0.02],
    [-np.sin(np.pi / 6), 0.0, np.cos(np.pi / 6), 0.2],
    [0.0, 0.0, 0.0, 1.0],
])
WRENCH = np.array([0.5, -1.25, 9.81, 0.01, -0.02, 0.003])  # N, N*m
Q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.35])  # rad
FULCRUM = np.array([0.433, 0.0634, -0.4153])  # m, the paper's F
COVARIANCE = np.array([[4e-6, 1e-7, 0.0], [1e-7, 9e-6, -2e-7], [0.0, -2e-7, 1e-6]])  # m^2
POSTERIORS = np.array([0.05, 0.15, 0.7, 0.1])
DIAGNOSTIC = values.DiagnosticEntry("contract", DiagnosticLevel.WARN, "3 rejected",
                                     {"rejected": "3"}, "arm1")


def same(a, b) -> bool:
    """Equal values: arrays to 1e-12 (poses pass through quaternions), everything else exactly."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.abs(np.asarray(a) - np.asarray(b)).max() <= 1e-12
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


WORLD, FT_SENSOR, TIP = frames.WORLD, frames.ft_sensor_frame(ARM), frames.tip_frame(ARM)
GOAL = [(np.eye(4), 0.5), (T_REFERENCE, 2.000000001)]

# topic -> (message sent, conversion back, the values it must give)
CASES = {
    topics.CLOCK: (convert.clock_to_msg(STAMP_NS), convert.clock_from_msg, STAMP_NS),
    topics.DIAGNOSTICS: (convert.diagnostics_to_msg([DIAGNOSTIC], STAMP_NS),
                         convert.diagnostics_from_msg, ([DIAGNOSTIC], STAMP_NS)),
    topics.ESTOP: (convert.estop_to_msg(True), convert.estop_from_msg, True),
    topics.FULCRUM_ESTIMATE: (
        convert.pose_with_covariance_to_msg(FULCRUM, COVARIANCE, WORLD, STAMP_NS),
        convert.pose_with_covariance_from_msg,
        (FULCRUM, COVARIANCE, np.eye(3), WORLD, STAMP_NS)),
    topics.FULCRUM_CASE: (
        convert.fusion_case_to_msg(FusionCase.FUSE_FREE, [False, True], STAMP_NS),
        convert.fusion_case_from_msg, (FusionCase.FUSE_FREE, (False, True), STAMP_NS)),
    topics.SIM_FULCRUM: (convert.point_to_msg(FULCRUM, WORLD, STAMP_NS), convert.point_from_msg,
                         (FULCRUM, WORLD, STAMP_NS)),
    topics.joint_states(ARM): (
        convert.joint_state_to_msg(frames.joint_names(ARM), Q, 2 * Q, 3 * Q, STAMP_NS),
        convert.joint_state_from_msg, (frames.joint_names(ARM), Q, 2 * Q, 3 * Q, STAMP_NS)),
    topics.joint_command(ARM): (
        convert.joint_state_to_msg(frames.arm_joint_names(ARM), velocity=Q[:6], stamp=STAMP_NS),
        convert.joint_state_from_msg,
        (frames.arm_joint_names(ARM), np.zeros(6), Q[:6], np.zeros(6), STAMP_NS)),
    topics.gripper_command(ARM): (convert.gripper_command_to_msg(0.75),
                                  convert.gripper_command_from_msg, 0.75),
    topics.wrench_raw(ARM): (convert.wrench_to_msg(WRENCH, FT_SENSOR, STAMP_NS),
                             convert.wrench_from_msg, (WRENCH, FT_SENSOR, STAMP_NS)),
    topics.wrench(ARM): (convert.wrench_to_msg(-WRENCH, FT_SENSOR, STAMP_NS),
                         convert.wrench_from_msg, (-WRENCH, FT_SENSOR, STAMP_NS)),
    topics.tissue_observation(ARM): (
        convert.tissue_observation_to_msg(Observation.QF_PLUS, STAMP_NS),
        convert.tissue_observation_from_msg, (Observation.QF_PLUS, STAMP_NS)),
    topics.tissue_state(ARM): (
        convert.tissue_state_to_msg(TissueState.TT, POSTERIORS, STAMP_NS),
        convert.tissue_state_from_msg, (TissueState.TT, POSTERIORS, True, STAMP_NS)),
    topics.fulcrum_measurement(ARM): (
        convert.point_to_msg(FULCRUM + 0.001, WORLD, STAMP_NS), convert.point_from_msg,
        (FULCRUM + 0.001, WORLD, STAMP_NS)),
    topics.trajectory_goal(ARM): (
        convert.trajectory_to_msg(GOAL, TIP, frames.FULCRUM, STAMP_NS),
        convert.trajectory_from_msg, (GOAL, TIP, frames.FULCRUM, STAMP_NS)),
    topics.trajectory_reference(ARM): (
        convert.pose_stamped_to_msg(T_REFERENCE, frames.FULCRUM, STAMP_NS),
        convert.pose_stamped_from_msg, (T_REFERENCE, frames.FULCRUM, STAMP_NS)),
    topics.sim_abdominal_force(ARM): (
        convert.vector_to_msg(WRENCH[:3], WORLD, STAMP_NS), convert.vector_from_msg,
        (WRENCH[:3], WORLD, STAMP_NS)),
    topics.sim_tip_contact(ARM): (convert.contact_to_msg(True, STAMP_NS),
                                  convert.contact_from_msg, (True, STAMP_NS)),
    topics.sim_tip_force(ARM): (
        convert.vector_to_msg(-WRENCH[:3], WORLD, STAMP_NS), convert.vector_from_msg,
        (-WRENCH[:3], WORLD, STAMP_NS)),
    topics.sim_applied_command(ARM): (
        convert.joint_state_to_msg(frames.arm_joint_names(ARM), velocity=-Q[:6], stamp=STAMP_NS),
        convert.joint_state_from_msg,
        (frames.arm_joint_names(ARM), np.zeros(6), -Q[:6], np.zeros(6), STAMP_NS)),
    topics.sim_channel_pivot(ARM): (
        convert.point_to_msg(FULCRUM - 0.01, WORLD, STAMP_NS), convert.point_from_msg,
        (FULCRUM - 0.01, WORLD, STAMP_NS)),
    topics.sim_friction(ARM): (convert.wrench_to_msg(0.5 * WRENCH, WORLD, STAMP_NS),
                               convert.wrench_from_msg, (0.5 * WRENCH, WORLD, STAMP_NS)),
    topics.sim_sensor_bias(ARM): (convert.wrench_to_msg(0.1 * WRENCH, FT_SENSOR, STAMP_NS),
                                  convert.wrench_from_msg, (0.1 * WRENCH, FT_SENSOR, STAMP_NS)),
    topics.SIM_FAULT_FULCRUM_OFFSET: (
        convert.point_to_msg([0.04, 0.0, -0.01], WORLD, STAMP_NS), convert.point_from_msg,
        ([0.04, 0.0, -0.01], WORLD, STAMP_NS)),
    topics.SIM_START: (convert.estop_to_msg(True), convert.estop_from_msg, True),
}


def _executor(context):
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    except (ImportError, AttributeError, RuntimeError):
        return SingleThreadedExecutor(context=context)


def _spin_until(executor, done, what):
    deadline = time.monotonic() + TIMEOUT_S
    while not done():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {TIMEOUT_S} s waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def _spin_for(executor, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def test_table_covers_every_topic():
    assert set(CASES) == {spec.name for spec in topics.topic_table(1)}


@pytest.mark.parametrize("mode", qos.MODES)
def test_every_contract_message_crosses_the_graph_unchanged(ros_context, mode):
    table = topics.topic_table(1)
    publisher_node = rclpy.create_node("contract_publisher", context=ros_context)
    subscriber_node = rclpy.create_node("contract_subscriber", context=ros_context)
    executor = _executor(ros_context)
    executor.add_node(publisher_node)
    executor.add_node(subscriber_node)
    received = {}
    publishers, subscriptions = {}, {}
    try:
        for spec in table:
            profile = qos.profile_for(spec.role, mode)
            cls = msg_types.message_class(spec.type)
            publishers[spec.name] = publisher_node.create_publisher(cls, spec.name, profile)
            subscriptions[spec.name] = subscriber_node.create_subscription(
                cls, spec.name, lambda msg, name=spec.name: received.setdefault(name, msg),
                profile)
        _spin_until(executor, lambda: all(
            publishers[n].get_subscription_count() >= 1
            and subscriptions[n].get_publisher_count() >= 1 for n in publishers),
            "every publisher and subscription to match")

        best_effort = {s.name for s in table if qos.profile_for(s.role, mode) is qos.SENSOR}
        sent = {name: 0 for name in publishers}
        deadline = time.monotonic() + TIMEOUT_S
        while len(received) < len(publishers):
            for name, publisher in publishers.items():
                if name not in received and (sent[name] == 0 or name in best_effort):
                    publisher.publish(CASES[name][0])
                    sent[name] += 1
            _spin_for(executor, 0.2)
            if time.monotonic() > deadline:
                break
        missing = sorted(set(publishers) - set(received))
        assert not missing, f"{mode}: never received {missing} (sent {sent})"
        wrong = sorted(name for name, msg in received.items()
                       if not same(CASES[name][1](msg), CASES[name][2]))
        assert not wrong, f"{mode}: converted back to different numbers on {wrong}"
        reliable = [name for name in publishers if name not in best_effort]
        assert all(sent[name] == 1 for name in reliable)  # reliable ones: sent once, arrived
        print(f"{mode} ({type(executor).__name__}): {len(received)} topics received and converted "
              f"back ({len(best_effort)} best effort, {sum(sent.values())} messages sent)")
    finally:
        executor.shutdown(timeout_sec=1.0)
        publisher_node.destroy_node()
        subscriber_node.destroy_node()


def test_latched_estop_reaches_a_late_subscriber(ros_context):
    """/estop is transient-local: a subscriber that joins after the stop still learns of it."""
    publisher_node = rclpy.create_node("estop_publisher", context=ros_context)
    executor = _executor(ros_context)
    executor.add_node(publisher_node)
    late_node = None
    try:
        profile = qos.profile_for(topics.ROLE_LATCHED, "realtime")
        publisher = publisher_node.create_publisher(msg_types.topic_class(topics.ESTOP),
                                                    topics.ESTOP, profile)
        publisher.publish(convert.estop_to_msg(True))
        late_node = rclpy.create_node("estop_late_subscriber", context=ros_context)
        executor.add_node(late_node)
        received = []
        late_node.create_subscription(msg_types.topic_class(topics.ESTOP), topics.ESTOP,
                                      lambda msg: received.append(convert.estop_from_msg(msg)),
                                      profile)
        _spin_until(executor, lambda: received, "the latched /estop")
        assert received == [True]
    finally:
        executor.shutdown(timeout_sec=1.0)
        publisher_node.destroy_node()
        if late_node is not None:
            late_node.destroy_node()
