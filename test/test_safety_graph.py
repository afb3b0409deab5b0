"""Graph tests of the protective stop with real rclpy nodes:

- the safety_monitor latches /estop (transient local: a subscriber that joins later still reads
  true) when |F| of a compensated wrench exceeds 10 N, names the cause on /diagnostics, refuses
  /estop/reset while the force is still over the limit and grants it once it is gone;
- two NaN raw wrenches are rejected and counted, the third in a row trips the stop;
- a controller under /estop answers every sample with an explicit zero and commands again once
  the stop clears.
"""

import math
import time

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_controller_node import Rig, start_reference

from spas_control.geometry import rotation_about_axis
from spas_control.nodes.safety_monitor import SafetyMonitor
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class

PERIOD_NS = 15_000_000


class MonitorRig:
    def __init__(self, context, **params):
        self.monitor = SafetyMonitor(context=context, parameter_overrides=[
            Parameter("mode", value="lockstep"), Parameter("watch_estimate", value=False),
            *(Parameter(k, value=v) for k, v in params.items())])
        self.peer = Node("peer", context=context)
        sensor = qos.profile_for(topics.ROLE_SENSOR, "lockstep")
        self.wrench = self.peer.create_publisher(message_class(topics.WRENCH_TYPE),
                                                 topics.wrench(1), sensor)
        self.raw = self.peer.create_publisher(message_class(topics.WRENCH_TYPE),
                                              topics.wrench_raw(1), sensor)
        self.estop, self.diagnostics = [], []
        self.peer.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP,
                                      lambda m: self.estop.append(m.data),
                                      qos.profile_for(topics.ROLE_LATCHED, "lockstep"))
        self.peer.create_subscription(
            message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: self.diagnostics.extend(convert.diagnostics_from_msg(m).entries),
            qos.profile_for(topics.ROLE_STATUS, "lockstep"))
        self.reset = self.peer.create_client(message_class(topics.TRIGGER_TYPE),
                                             topics.ESTOP_RESET)
        self.executor = SingleThreadedExecutor(context=context)
        for n in (self.monitor, self.peer):
            self.executor.add_node(n)
        assert self.spin_until(lambda: self.wrench.get_subscription_count() > 0
                               and self.raw.get_subscription_count() > 0
                               and self.reset.service_is_ready() and self.estop == [False])

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def send(self, publisher, stamp, force):
        msg = convert.wrench_to_msg(np.zeros(6), frames.ft_sensor_frame(1), stamp)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
        publisher.publish(msg)

    def call_reset(self):
        future = self.reset.call_async(message_class(topics.TRIGGER_TYPE).Request())
        assert self.spin_until(future.done)
        return future.result()

    def close(self):
        self.executor.shutdown()
        for n in (self.monitor, self.peer):
            n.destroy_node()


def test_force_over_the_limit_latches_the_stop_and_reset_waits_for_the_cause_to_go(
        ros_context):
    rig = MonitorRig(ros_context)
    try:
        rig.send(rig.wrench, 1 * PERIOD_NS, (6.0, 0.0, 8.0))  # |F| = 10.0 N: at the limit
        rig.spin_until(lambda: False, 0.3)
        assert rig.estop == [False]
        rig.send(rig.wrench, 2 * PERIOD_NS, (6.0, 0.0, 8.1))  # |F| = 10.08 N
        assert rig.spin_until(lambda: rig.estop == [False, True] and rig.diagnostics)
        stop = [e for e in rig.diagnostics if e.name == "safety_monitor"][-1]
        assert stop.message == ("protective stop: force_limit (/arm1/ft_sensor/wrench): |F| = "
                                "10.08 N above the limit 10 N at 0.030 s")
        assert stop.values["cause_kind"] == "force_limit" and stop.values["since_ns"] == "30000000"

        late = []  # a node that joins after the stop still reads it (transient local)
        rig.peer.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP,
                                     lambda m: late.append(m.data),
                                     qos.profile_for(topics.ROLE_LATCHED, "lockstep"))
        assert rig.spin_until(lambda: late == [True])

        refused = rig.call_reset()  # the force is still 10.08 N
        assert not refused.success and "cause still present: force_limit" in refused.message
        rig.send(rig.wrench, 3 * PERIOD_NS, (1.0, 0.0, 0.0))
        rig.spin_until(lambda: rig.monitor.present == {}, 2.0)
        granted = rig.call_reset()
        assert granted.success and granted.message.startswith("protective stop cleared")
        assert rig.spin_until(lambda: rig.estop == [False, True, False])
    finally:
        rig.close()


def test_an_active_stop_repeats_its_cause_and_spas_estop_status_started_later_names_it(
        ros_context):
    """ROS diagnostics are periodic: while the stop is latched the monitor repeats its cause,
    so a `spas-estop status` started after the trip can say why (it used to print only
    "ACTIVE"); after the reset the repeats stop."""
    import subprocess
    import sys

    rig = MonitorRig(ros_context, status_period_s=0.2)
    try:
        rig.send(rig.wrench, 2 * PERIOD_NS, (6.0, 0.0, 8.1))  # |F| = 10.08 N
        assert rig.spin_until(lambda: rig.estop == [False, True])
        status = subprocess.Popen([sys.executable, "-m", "spas_control.tools.estop", "status",
                                   "--timeout", "20"], stdout=subprocess.PIPE, text=True)
        assert rig.spin_until(lambda: status.poll() is not None, 60.0)
        out = status.stdout.read()
        print(out)
        assert status.returncode == 1
        assert out.startswith("/estop: ACTIVE (protective stop active since 0.030 s: "
                              "force_limit (/arm1/ft_sensor/wrench): |F| = 10.08 N")
        repeats = [e for e in rig.diagnostics if e.name == "safety_monitor"
                   and e.message.startswith("protective stop active since")]
        assert repeats and all(e.values["cause_kind"] == "force_limit" for e in repeats)
        rig.send(rig.wrench, 3 * PERIOD_NS, (1.0, 0.0, 0.0))
        rig.spin_until(lambda: rig.monitor.present == {}, 2.0)
        assert rig.call_reset().success
        rig.spin_until(lambda: False, 0.3)
        n = len(rig.diagnostics)
        rig.spin_until(lambda: False, 0.6)  # 3 status periods: no repeat once cleared
        assert not [e for e in rig.diagnostics[n:] if e.message.startswith("protective stop")]
    finally:
        rig.close()


def test_a_burst_of_three_nan_raw_wrenches_trips_the_stop_two_do_not(ros_context):
    rig = MonitorRig(ros_context)
    try:
        for k in (1, 2):
            rig.send(rig.raw, k * PERIOD_NS, (math.nan, 0.0, 0.0))
        rig.send(rig.raw, 3 * PERIOD_NS, (0.1, 0.0, 0.0))  # a good one ends the burst
        for k in (4, 5):
            rig.send(rig.raw, k * PERIOD_NS, (math.inf, 0.0, 0.0))
        assert rig.spin_until(lambda: rig.monitor.counts["invalid"] == 4)
        assert rig.estop == [False]
        rig.send(rig.raw, 6 * PERIOD_NS, (0.0, 100.0, 0.0))  # beyond the rated 65 N: the 3rd
        assert rig.spin_until(lambda: rig.estop == [False, True])
        assert rig.monitor.stop.cause.kind == "burst"
        assert "force component 100.0 N beyond the rated 65 N" in rig.monitor.stop.cause.detail
    finally:
        rig.close()


def test_a_controller_under_the_stop_commands_zero_and_resumes_after_it(ros_context):
    ff = (Parameter("wait_for_estimate", value=False),)
    rig = Rig(ros_context, overrides=ff)
    estop = rig.peer.create_publisher(message_class(topics.BOOL_TYPE), topics.ESTOP,
                                      qos.profile_for(topics.ROLE_LATCHED, "lockstep"))
    try:
        target = start_reference(1, rotation_about_axis([0.0, 1.0, 0.0], 0.3))
        rig.sample(PERIOD_NS, reference=target)
        assert rig.spin_until(lambda: len(rig.commands) == 1)
        assert np.abs(rig.commands[0].velocity).max() > 0.01  # far from the target: moving
        estop.publish(convert.estop_to_msg(True))
        assert rig.spin_until(lambda: rig.controllers[0].estop)
        for k in (2, 3):
            rig.sample(k * PERIOD_NS, reference=target)
        assert rig.spin_until(lambda: rig.commands[-1].stamp_ns == 3 * PERIOD_NS)
        after = [c for c in rig.commands[1:]]
        # lockstep: samples 2 and 3 are answered with zeros (in realtime one more zero, stamped
        # with the newest sample, goes out the moment the stop latches)
        assert [c.stamp_ns // PERIOD_NS for c in after] == [2, 3]
        assert all(np.all(c.velocity == 0.0) for c in after)
        assert rig.controllers[0].counts["estop"] >= 2
        estop.publish(convert.estop_to_msg(False))
        assert rig.spin_until(lambda: not rig.controllers[0].estop)
        rig.sample(4 * PERIOD_NS, reference=target)
        assert rig.spin_until(lambda: rig.commands[-1].stamp_ns == 4 * PERIOD_NS)
        assert np.abs(rig.commands[-1].velocity).max() > 0.01  # commanding again
    finally:
        rig.close()


def test_a_joint_beyond_its_urdf_limit_trips_the_stop(ros_context):
    from spas_description.platform import load_platform

    rig = MonitorRig(ros_context)
    js_pub = rig.peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                       topics.joint_states(1),
                                       qos.profile_for(topics.ROLE_SENSOR, "lockstep"))
    model = load_platform().arms["arm1"].model
    try:
        assert rig.spin_until(lambda: js_pub.get_subscription_count() > 0)
        q = (model.q_lower + model.q_upper) / 2.0
        js_pub.publish(convert.joint_state_to_msg(frames.joint_names(1), [*q, 0.0],
                                                  stamp=PERIOD_NS))
        q[2] = model.q_upper[2] + 0.01
        js_pub.publish(convert.joint_state_to_msg(frames.joint_names(1), [*q, 0.0],
                                                  stamp=2 * PERIOD_NS))
        assert rig.spin_until(lambda: rig.estop == [False, True])
        cause = rig.monitor.stop.cause
        assert (cause.kind, cause.where) == ("joint_limit", "/arm1/joint_states")
        assert cause.detail.startswith(f"joint 3 at {q[2]:.4f} rad outside")
    finally:
        rig.close()
