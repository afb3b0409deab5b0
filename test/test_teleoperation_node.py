"""Graph tests of the teleoperation node with real rclpy nodes: a peer plays the bridge, the
compensator, the estimator and the master (hand-made samples), and reads what the node says.

- lockstep: the reference follows the scaled stylus displacement from the arm's own tip; a NaN
  master pose and a 10 cm master jump are held (the reference does not move) and counted on
  /diagnostics; a re-sent sample is answered with the same bytes; the tip-force estimate
  separates a known tip force from a known wall force, and the stylus feels it;
- lockstep with the std_msgs/Bool clutch: open holds, closed follows; /estop holds the arm and
  the master re-anchors after it clears;
- realtime: a master that goes silent holds the arm and is counted as stale; when it comes back
  the arm re-anchors (no jump) and follows again.
"""

import math
import time

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Joy

from spas_control.nodes.teleoperation import TeleoperationNode
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

pytestmark = pytest.mark.graph

ARM = 2
PERIOD_NS = 15_000_000
PLATFORM = load_platform()
SETUP = PLATFORM.arms[f"arm{ARM}"]
Q0 = SETUP.q_start
F = np.asarray(PLATFORM.fulcrum_m, dtype=float)
T_S0 = SETUP.model.sensor_pose(Q0)
TIP0 = SETUP.model.tip_pose(Q0)[:3, 3]
STYLUS0 = np.array([0.05, -0.02, 0.1])  # m, device frame


class Rig:
    def __init__(self, context, mode="lockstep", overrides=()):
        self.mode = mode
        self.node = TeleoperationNode(context=context, namespace=topics.arm_namespace(ARM),
                                      parameter_overrides=[Parameter("arm", value=ARM),
                                                           Parameter("mode", value=mode),
                                                           *overrides])
        self.peer = Node("peer", context=context)
        sensor = qos.profile_for(topics.ROLE_SENSOR, mode)
        command = qos.profile_for(topics.ROLE_COMMAND, mode)
        self.pubs = {
            "js": self.peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                             topics.joint_states(ARM), sensor),
            "wrench": self.peer.create_publisher(message_class(topics.WRENCH_TYPE),
                                                 topics.wrench(ARM), sensor),
            "est": self.peer.create_publisher(message_class(topics.POSE_COVARIANCE_TYPE),
                                              topics.FULCRUM_ESTIMATE, sensor),
            "pose": self.peer.create_publisher(message_class(topics.POSE_TYPE),
                                               topics.master_pose(ARM), sensor),
            "buttons": self.peer.create_publisher(Joy, topics.master_buttons(ARM), command),
        }
        self.refs, self.tips, self.forces, self.diags = [], [], [], []
        self.peer.create_subscription(message_class(topics.POSE_TYPE),
                                      topics.trajectory_reference(ARM),
                                      lambda m: self.refs.append(m), sensor)
        self.peer.create_subscription(message_class(topics.WRENCH_TYPE),
                                      topics.tip_wrench_estimate(ARM),
                                      lambda m: self.tips.append(convert.wrench_from_msg(m)),
                                      sensor)
        self.peer.create_subscription(message_class(topics.WRENCH_TYPE),
                                      topics.master_force_command(ARM),
                                      lambda m: self.forces.append(convert.wrench_from_msg(m)),
                                      command)
        self.peer.create_subscription(
            message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: self.diags.extend(convert.diagnostics_from_msg(m).entries),
            qos.profile_for(topics.ROLE_STATUS, mode))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0
                                           for k, p in self.pubs.items()
                                           if k != "buttons" or self.node.use_buttons)
                               and self.node.ref_pub.get_subscription_count() > 0
                               and self.node.force_pub.get_subscription_count() > 0)

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def master(self, k, stylus, clutched=True):
        stamp = k * PERIOD_NS
        T = np.eye(4)
        T[:3, 3] = np.nan_to_num(stylus, nan=0.0)
        msg = convert.pose_stamped_to_msg(T, "master2_base", stamp)
        if np.isnan(stylus).any():
            msg.pose.position.x = math.nan
        self.pubs["pose"].publish(msg)
        joy = Joy()
        joy.header.stamp = convert.stamp_to_msg(stamp)
        joy.buttons = [int(clutched)]
        self.pubs["buttons"].publish(joy)
        if self.mode == "realtime":  # let it land before the cycle trigger
            assert self.spin_until(lambda: self.node.latest.get("pose", (None,))[0] == stamp
                                   and self.node.latest.get("buttons", (None,))[0] == stamp)

    def sample(self, k, wrench=None):
        """joint_states, wrench (zeros if None) and estimate of sample k; returns the reference
        it got."""
        stamp = k * PERIOD_NS
        wrench = np.zeros(6) if wrench is None else wrench
        n = len(self.refs)
        self.pubs["est"].publish(convert.pose_with_covariance_to_msg(F, np.eye(3) * 1e-6,
                                                                     frames.WORLD, stamp))
        self.pubs["wrench"].publish(convert.wrench_to_msg(wrench, frames.ft_sensor_frame(ARM),
                                                          stamp))
        if self.mode == "realtime":
            assert self.spin_until(lambda: self.node.latest.get("wrench", (None,))[0] == stamp
                                   and self.node.latest.get("estimate", (None,))[0] == stamp)
        js = convert.joint_state_to_msg(frames.joint_names(ARM), stamp=stamp)
        js.position = [*map(float, Q0), 0.0]
        self.pubs["js"].publish(js)
        assert self.spin_until(lambda: len(self.refs) > n and len(self.forces) > n
                               and len(self.tips) > n), f"no answer to sample {k}"
        ref = convert.pose_stamped_from_msg(self.refs[-1])
        assert ref.stamp_ns == stamp and ref.frame_id == frames.FULCRUM
        return ref.pose

    def counts(self, key):
        values = [e.values.get(key) for e in self.diags if e.name == f"arm{ARM}/teleoperation"]
        return max((int(v) for v in values if v is not None), default=0)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def tip_of(T_ref):
    return F + T_ref[:3, 3]


def test_lockstep_reference_follows_the_scaled_stylus_and_holds_bad_master_input(ros_context):
    rig = Rig(ros_context)
    try:
        rig.master(1, STYLUS0)
        first = rig.sample(1)  # the clutch closes: the anchor is the arm's own tip
        np.testing.assert_allclose(tip_of(first), TIP0, atol=1e-12)
        for k in range(2, 12):  # +1 mm per cycle along device x = world x (identity)
            rig.master(k, STYLUS0 + [0.001 * (k - 1), 0.0, 0.0])
            ref = rig.sample(k)
        np.testing.assert_allclose(tip_of(ref), TIP0 + [0.003, 0.0, 0.0], atol=1e-9)
        np.testing.assert_allclose(ref[:3, 2], ref[:3, 3] / np.linalg.norm(ref[:3, 3]),
                                   atol=1e-12)  # the shaft passes through the estimate

        rig.master(12, np.array([math.nan, 0.0, 0.0]))  # a NaN pose: held, counted
        held = rig.sample(12)
        rig.master(13, STYLUS0 + [0.010 + 0.1, 0.0, 0.0])  # re-anchors: no motion
        rig.sample(13)
        rig.master(14, STYLUS0 + [0.010 + 0.2, 0.0, 0.0])  # a 10 cm jump in one cycle: held
        jumped = rig.sample(14)
        for T in (held, jumped):
            np.testing.assert_allclose(T, ref, atol=1e-12)
        assert np.isfinite(np.array([m.pose.position.x for m in rig.refs])).all()
        assert rig.spin_until(lambda: rig.counts("rejected_invalid") == 1
                              and rig.counts("rejected_jump") == 1), rig.diags[-3:]
        assert any("rejected jump: master step 100.0 mm" in e.message for e in rig.diags)
        rig.master(15, STYLUS0 + [0.011 + 0.2, 0.0, 0.0])  # follows again from there
        np.testing.assert_allclose(tip_of(rig.sample(15)), TIP0 + [0.0033, 0.0, 0.0], atol=1e-9)

        n = len(rig.refs)  # a re-sent sample is answered again, the same bytes
        js = convert.joint_state_to_msg(frames.joint_names(ARM), stamp=15 * PERIOD_NS)
        js.position = [*map(float, Q0), 0.0]
        rig.pubs["js"].publish(js)
        assert rig.spin_until(lambda: len(rig.refs) > n)
        assert rig.refs[-1] == rig.refs[-2]
    finally:
        rig.close()


def test_lockstep_tip_force_is_separated_from_the_wall_force_and_fed_back(ros_context):
    """A 1.5 N push of the tissue up the shaft-ish (world +z and x) and a 1 N wall force at the
    fulcrum, perpendicular to the shaft: the estimate is the tip force alone, in armN_tip."""
    rig = Rig(ros_context, overrides=[Parameter("max_feedback_rate_n_s", value=1e4),
                                      Parameter("feedback_cutoff_hz", value=1e3)])
    try:
        R, p_S = T_S0[:3, :3], T_S0[:3, 3]
        z = R[:, 2]
        d = float(z @ (F - p_S))
        F_P = np.array([0.5, 0.0, 1.4])  # N, world, at the tip
        F_m = np.cross(z, [0.0, 1.0, 0.0])
        F_m /= np.linalg.norm(F_m)  # 1 N, perpendicular to the shaft, at the fulcrum
        f = R.T @ (F_m + F_P)
        m = R.T @ (np.cross(d * z, F_m) + np.cross(TIP0 - p_S, F_P))
        rig.master(1, STYLUS0)
        rig.sample(1, np.concatenate([f, m]))
        rig.master(2, STYLUS0)
        rig.sample(2, np.concatenate([f, m]))
        R_tip = SETUP.model.tip_pose(Q0)[:3, :3]
        tip = rig.tips[-1]
        assert tip.frame_id == frames.tip_frame(ARM) and tip.stamp_ns == 2 * PERIOD_NS
        np.testing.assert_allclose(R_tip @ tip.wrench[:3], F_P, atol=1e-9)
        np.testing.assert_allclose(tip.wrench[3:], 0.0, atol=0)
        force = rig.forces[-1]  # device = world (identity), scale 1, no filter to speak of
        assert force.frame_id == "master2_base"
        np.testing.assert_allclose(force.wrench[:3], F_P, atol=1e-6)
    finally:
        rig.close()


def test_realtime_a_silent_master_holds_the_arm_and_is_counted(ros_context):
    rig = Rig(ros_context, "realtime", [Parameter("stale_cycles", value=20)])  # 300 ms
    try:
        rig.master(1, STYLUS0)
        rig.sample(1)
        rig.master(2, STYLUS0 + [0.002, 0.0, 0.0])
        moved = rig.sample(2)
        np.testing.assert_allclose(tip_of(moved), TIP0 + [0.0006, 0.0, 0.0], atol=1e-9)
        time.sleep(0.6)  # the master goes silent for 40 cycles of wall time
        for k in (3, 4, 5):
            np.testing.assert_allclose(rig.sample(k), moved, atol=1e-12)
        assert rig.spin_until(lambda: any("rejected stale: no master pose for" in e.message
                                          for e in rig.diags)), rig.diags[-2:]
        rig.master(6, STYLUS0 + [0.009, 0.0, 0.0])  # back, 7 mm further: re-anchors
        np.testing.assert_allclose(rig.sample(6), moved, atol=1e-12)
        # the burst's end is reported with its count
        assert rig.spin_until(lambda: rig.counts("rejected_stale") == 3), rig.diags[-2:]
        assert any(e.message == "recovered after 3 rejected inputs" for e in rig.diags)
        rig.master(7, STYLUS0 + [0.010, 0.0, 0.0])
        np.testing.assert_allclose(tip_of(rig.sample(7)), TIP0 + [0.0009, 0.0, 0.0], atol=1e-9)
    finally:
        rig.close()


def test_lockstep_bool_clutch_and_the_protective_stop_hold_and_re_anchor(ros_context):
    """clutch_source clutch: /masterN/clutch (std_msgs/Bool, its latest value); /estop true
    holds the arm as an open clutch does, and after it clears the master re-anchors."""
    rig = Rig(ros_context, overrides=[Parameter("clutch_source", value="clutch")])
    bool_type = message_class(topics.BOOL_TYPE)
    clutch = rig.peer.create_publisher(bool_type, topics.master_clutch(ARM),
                                       qos.profile_for(topics.ROLE_COMMAND, "lockstep"))
    estop = rig.peer.create_publisher(bool_type, topics.ESTOP,
                                      qos.profile_for(topics.ROLE_LATCHED, "lockstep"))
    try:
        assert rig.spin_until(lambda: clutch.get_subscription_count() > 0
                              and estop.get_subscription_count() > 0)

        def set_flag(pub, value, attr):
            pub.publish(bool_type(data=value))
            assert rig.spin_until(lambda: getattr(rig.node, attr) is value)

        def stylus(k, x_mm):  # the pose only: the clutch is the Bool
            T = np.eye(4)
            T[:3, 3] = STYLUS0 + [x_mm * 1e-3, 0.0, 0.0]
            rig.pubs["pose"].publish(convert.pose_stamped_to_msg(T, "master2_base",
                                                                 k * PERIOD_NS))
            return rig.sample(k)

        stylus(1, 0.0)  # clutch open: holds
        np.testing.assert_allclose(tip_of(stylus(2, 5.0)), TIP0, atol=1e-12)
        set_flag(clutch, True, "clutch_bool")
        stylus(3, 5.0)  # anchors here
        np.testing.assert_allclose(tip_of(stylus(4, 6.0)), TIP0 + [0.0003, 0, 0], atol=1e-9)
        set_flag(estop, True, "estop")
        for k, x in ((5, 7.0), (6, 9.0)):  # held during the stop
            np.testing.assert_allclose(tip_of(stylus(k, x)), TIP0 + [0.0003, 0, 0], atol=1e-9)
        set_flag(estop, False, "estop")
        stylus(7, 20.0)  # re-anchors: no jump to where the stylus went
        np.testing.assert_allclose(tip_of(stylus(8, 21.0)), TIP0 + [0.0006, 0, 0], atol=1e-9)
    finally:
        rig.close()


def test_bad_parameters_exit_before_anything_moves(ros_context):
    with pytest.raises(ConfigError, match="insertion_min_m"):
        TeleoperationNode(context=ros_context, parameter_overrides=[
            Parameter("insertion_min_m", value=0.3), Parameter("insertion_max_m", value=0.2)])
    with pytest.raises(ConfigError, match="port_axis_world"):
        TeleoperationNode(context=ros_context, parameter_overrides=[
            Parameter("port_axis_world", value=[0.0, 0.0, 0.0])])
