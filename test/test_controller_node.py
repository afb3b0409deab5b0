"""Graph tests of the force_position_controller node with real rclpy nodes:

- a large reference error saturates the arm at its URDF joint velocity limits, never beyond;
- a non-finite input answers its sample with an explicit zero command and a /diagnostics WARN
  naming the input; the next good sample is commanded again;
- realtime: a joint state more than 3 cycles older than the wrench, or a wrench more than 3
  cycles older than /clock, gives zero commands;
- a short lockstep closed loop (sim_bridge + wrench_compensators + controllers + references)
  rotates both instruments about the fulcrum towards a goal with bounded abdominal forces.
"""

import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.force_position import rotation_log
from spas_control.geometry import axis_point_distance, rotation_about_axis
from spas_control.nodes.force_position_controller import ForcePositionControllerNode
from spas_control.trajectory import fulcrum_tip_pose
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

PERIOD_NS = 15_000_000
PLATFORM = load_platform()
F = PLATFORM.fulcrum_m


def start_reference(arm: int, rotation=None):
    """The arm's start pose as a reference about F (sensor orientation, tip depth beyond F),
    optionally rotated about an axis through F."""
    setup = PLATFORM.arms[f"arm{arm}"]
    T = setup.model.sensor_pose(setup.q_start)
    depth = setup.instrument.tip_distance_m - axis_point_distance(T, F)[1]
    R = T[:3, :3] if rotation is None else rotation @ T[:3, :3]
    return fulcrum_tip_pose(R, depth)


class Rig:
    """Controller(s) under test and a peer node playing the rest of the graph."""

    def __init__(self, context, mode="lockstep", overrides=(), arms=(1,)):
        self.mode = mode
        self.controllers = [ForcePositionControllerNode(
            context=context, namespace=topics.arm_namespace(a),
            parameter_overrides=[Parameter("arm", value=a), Parameter("mode", value=mode),
                                 *overrides]) for a in arms]
        self.peer = Node("peer", context=context)
        sensor = qos.profile_for(topics.ROLE_SENSOR, mode)
        self.pubs = {}
        for name, type_, topic in (("clock", topics.CLOCK_TYPE, topics.CLOCK),
                                   ("js", topics.JOINT_STATE_TYPE, topics.joint_states(1)),
                                   ("wrench", topics.WRENCH_TYPE, topics.wrench(1)),
                                   ("ref", topics.POSE_TYPE, topics.trajectory_reference(1)),
                                   ("est", topics.POSE_COVARIANCE_TYPE,
                                    topics.FULCRUM_ESTIMATE),
                                   ("case", topics.JOINT_STATE_TYPE, topics.FULCRUM_CASE),
                                   ("meas", topics.POINT_TYPE, topics.fulcrum_measurement(1))):
            self.pubs[name] = self.peer.create_publisher(message_class(type_), topic, sensor)
        self.commands, self.diagnostics = [], []
        self.peer.create_subscription(
            message_class(topics.JOINT_STATE_TYPE), topics.joint_command(1),
            lambda m: self.commands.append(convert.joint_state_from_msg(m)),
            qos.profile_for(topics.ROLE_COMMAND, mode))
        self.peer.create_subscription(
            message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: self.diagnostics.extend(convert.diagnostics_from_msg(m).entries),
            qos.profile_for(topics.ROLE_STATUS, mode))
        self.executor = SingleThreadedExecutor(context=context)
        for n in (*self.controllers, self.peer):
            self.executor.add_node(n)
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0
                                           for k, p in self.pubs.items()
                                           if k in ("js", "wrench", "ref")))

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def sample(self, stamp, q=None, wrench=(0.0,) * 6, reference=None, joint_state=True):
        """Publish one sample's inputs (values may carry NaN on purpose)."""
        setup = PLATFORM.arms["arm1"]
        q = setup.q_start if q is None else q
        self.pubs["clock"].publish(convert.clock_to_msg(stamp))
        if joint_state:
            js = convert.joint_state_to_msg(frames.joint_names(1), stamp=stamp)
            js.position = [float(v) for v in (*q, 0.0)]
            self.pubs["js"].publish(js)
        if reference is not None:  # before the wrench, as the generator answers joint_states
            self.reference(reference, stamp)
        if self.mode == "realtime":  # the wrench triggers the cycle: let the others land first
            latest = self.controllers[0].latest
            assert self.spin_until(lambda: all(
                latest.get(k, (None,))[0] == stamp
                for k, sent in (("joint_states", joint_state), ("reference", reference))
                if sent is not None and sent is not False))
        w = convert.wrench_to_msg(np.zeros(6), frames.ft_sensor_frame(1), stamp)
        f, m = w.wrench.force, w.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in wrench)
        self.pubs["wrench"].publish(w)

    def reference(self, T, stamp):
        msg = convert.pose_stamped_to_msg(np.asarray(T)[:4, :4], frames.FULCRUM, stamp) \
            if np.isfinite(T).all() else _nan_pose(stamp)
        self.pubs["ref"].publish(msg)

    def close(self):
        self.executor.shutdown()
        for n in (*self.controllers, self.peer):
            n.destroy_node()


def _nan_pose(stamp):
    msg = convert.pose_stamped_to_msg(np.eye(4), frames.FULCRUM, stamp)
    msg.pose.position.x = math.nan
    return msg


LOCKSTEP_NO_ESTIMATOR = (Parameter("wait_for_estimate", value=False),)


def test_a_large_reference_error_is_commanded_at_the_urdf_velocity_limits(ros_context):
    rig = Rig(ros_context, overrides=LOCKSTEP_NO_ESTIMATOR)
    try:
        qdot_max = PLATFORM.arms["arm1"].model.qdot_max
        ratios = []
        for k, angle in enumerate((0.8, -0.8, 0.3)):  # rad about the fulcrum's x, y, z
            axis = np.eye(3)[k]
            stamp = PERIOD_NS * (k + 1)
            rig.sample(stamp, reference=start_reference(1, rotation_about_axis(axis, angle)))
            assert rig.spin_until(lambda k=k: len(rig.commands) == k + 1)
            cmd = rig.commands[-1]
            assert cmd.stamp_ns == stamp and cmd.names == frames.arm_joint_names(1)
            ratios.append(np.abs(cmd.velocity) / qdot_max)
        print(f"\nqdot_max (URDF) {qdot_max.tolist()} rad/s; max |qdot_i|/qdot_max_i for 0.8 rad "
              f"about x, -0.8 about y, 0.3 about z: {[round(float(r.max()), 12) for r in ratios]}")
        for r in ratios:
            assert r.max() <= 1.0 + 1e-12  # never beyond a limit
            assert r.max() == pytest.approx(1.0, abs=1e-12)  # the binding joint is at it
        assert int(rig.controllers[0].counts["limited"]) == 3
    finally:
        rig.close()


def test_a_non_finite_input_gives_a_zero_command_and_a_diagnostic(ros_context):
    rig = Rig(ros_context, overrides=LOCKSTEP_NO_ESTIMATOR)
    try:
        goal = start_reference(1, rotation_about_axis([0, 1, 0], 0.1))
        bad_wrench = np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0])
        rig.sample(PERIOD_NS, wrench=bad_wrench, reference=goal)
        rig.sample(2 * PERIOD_NS, reference=np.full((4, 4), math.nan))
        rig.sample(3 * PERIOD_NS, q=np.full(6, math.inf), reference=goal)
        rig.sample(4 * PERIOD_NS, reference=goal)
        assert rig.spin_until(lambda: len(rig.commands) == 4
                              and any(d.message == "recovered" for d in rig.diagnostics))
        speeds = [float(np.abs(c.velocity).max()) for c in rig.commands]
        warn = [d for d in rig.diagnostics if d.level == DiagnosticLevel.WARN]
        print(f"\nmax |qdot| per sample (NaN wrench, NaN reference, Inf joint, good): "
              f"{speeds}; WARN: {warn[0].message!r}; counts {rig.controllers[0].counts}")
        assert [c.stamp_ns for c in rig.commands] == [PERIOD_NS * k for k in (1, 2, 3, 4)]
        assert speeds[:3] == [0.0, 0.0, 0.0] and speeds[3] > 0.01
        assert len(warn) == 1 and "wrench" in warn[0].message and "NaN" in warn[0].message
        assert warn[0].name == "arm1/force_position_controller"
        assert rig.controllers[0].counts["invalid"] == 3
    finally:
        rig.close()


def test_without_kalman_the_arm_pivots_about_its_own_measurement_of_the_sample(ros_context):
    # The estimator's rule (fulcrum_estimator.py): estimate(t_k) = "done with t_k"; case(t_k)
    # marks the arm used when it published measurement(t_k): then the controller waits for it.
    rig = Rig(ros_context, overrides=(Parameter("kalman", value=False),))
    try:
        assert rig.spin_until(lambda: rig.pubs["case"].get_subscription_count() > 0
                              and rig.pubs["meas"].get_subscription_count() > 0
                              and rig.pubs["est"].get_subscription_count() > 0)
        node, goal = rig.controllers[0], start_reference(1)
        measured = F + np.array([0.0, 0.0, 0.01])
        for k, used in ((1, True), (2, False)):
            t = k * PERIOD_NS
            rig.sample(t, reference=goal)
            rig.pubs["est"].publish(convert.pose_with_covariance_to_msg(
                F + 0.02, np.eye(3) * 1e-4, frames.WORLD, t))
            rig.pubs["case"].publish(convert.fusion_case_to_msg(0, [used, True], t))
            if used:
                rig.spin_until(lambda: False, limit_s=0.2)
                assert rig.commands == []  # waits for measurement(t1)
                rig.pubs["meas"].publish(convert.point_to_msg(measured, frames.WORLD, t))
            assert rig.spin_until(lambda k=k: len(rig.commands) == k)
            assert node.fulcrum_source == "measurement"
            np.testing.assert_array_equal(node.p_F_hat, measured)  # not the estimate F + 2 cm
        print(f"\nkalman off: pivot {node.p_F_hat.tolist()} m = the arm's measurement of t1, "
              f"kept at t2 (case: not used), commands of samples "
              f"{[c.stamp_ns // PERIOD_NS for c in rig.commands]}")
    finally:
        rig.close()


def test_with_a_channel_offset_the_arm_pivots_about_the_estimate_plus_its_offset(ros_context):
    """estimator.model channels: /fulcrum/estimate is the port centre c and arm 1's channel sits
    at c + o_1; the controller's p̂_F is exactly estimate(t_k) + channel_offset_m."""
    offset = [0.0, -0.01, 0.0]
    rig = Rig(ros_context, overrides=(Parameter("channel_offset_m", value=offset),))
    try:
        assert rig.spin_until(lambda: rig.pubs["est"].get_subscription_count() > 0)
        node, estimate = rig.controllers[0], F + np.array([0.001, 0.002, 0.003])
        rig.sample(PERIOD_NS, reference=start_reference(1))
        rig.pubs["est"].publish(convert.pose_with_covariance_to_msg(
            estimate, np.eye(3) * 1e-4, frames.WORLD, PERIOD_NS))
        assert rig.spin_until(lambda: len(rig.commands) == 1)
        assert node.fulcrum_source == "estimate"
        np.testing.assert_array_equal(node.p_F_hat, estimate + np.array(offset))
    finally:
        rig.close()


def test_a_re_sent_sample_is_answered_again_without_integrating_twice(ros_context):
    rig = Rig(ros_context, overrides=LOCKSTEP_NO_ESTIMATOR)
    try:
        node = rig.controllers[0]
        lateral = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # 2 N across the shaft: ΔP_F grows
        rig.sample(PERIOD_NS, wrench=lateral, reference=start_reference(1))
        assert rig.spin_until(lambda: len(rig.commands) == 1)
        dP = node.law.delta_P_F_m
        rig.sample(PERIOD_NS, wrench=lateral, reference=start_reference(1))  # the bridge re-sends
        assert rig.spin_until(lambda: len(rig.commands) == 2)
        rig.spin_until(lambda: False, limit_s=0.2)
        print(f"\nre-sent sample: {len(rig.commands)} identical answers; |ΔP_F| "
              f"{1e3 * np.linalg.norm(dP):.4f} mm after one 15 ms cycle at 2 N (fuzzy gain, "
              f"steady, 0.4 Medium + 0.6 Large: 0.4·4 + 0.6·10 = 7.6 mm/(N·s): 7.6·2·0.015 = "
              f"0.228 mm), not integrated again")
        assert np.linalg.norm(dP) == pytest.approx(0.0076 * 2.0 * 0.015, rel=1e-9)
        assert len(rig.commands) == 2 and rig.commands[0].stamp_ns == rig.commands[1].stamp_ns
        np.testing.assert_array_equal(rig.commands[0].velocity, rig.commands[1].velocity)
        assert np.linalg.norm(dP) > 0 and np.array_equal(node.law.delta_P_F_m, dP)
    finally:
        rig.close()


def test_realtime_stale_sensor_input_gives_explicit_zero_commands(ros_context):
    rig = Rig(ros_context, mode="realtime")
    try:
        goal = start_reference(1, rotation_about_axis([0, 1, 0], 0.1))
        # /clock(t1) comes before any wrench: a zero; then wrench(t1) is computed.
        rig.sample(PERIOD_NS, reference=goal)
        assert rig.spin_until(lambda: len(rig.commands) == 2)
        # The joint state stops at t1 while wrenches keep coming: fine up to 3 cycles.
        for k in range(2, 7):
            rig.sample(k * PERIOD_NS, joint_state=False)
            assert rig.spin_until(lambda k=k: len(rig.commands) == k + 1)
        # /clock runs on with no wrench: fine 1 cycle later, a zero 5 cycles later.
        rig.pubs["clock"].publish(convert.clock_to_msg(7 * PERIOD_NS))
        rig.pubs["clock"].publish(convert.clock_to_msg(11 * PERIOD_NS))
        assert rig.spin_until(lambda: len(rig.commands) == 8)
        speeds = [float(np.abs(c.velocity).max()) for c in rig.commands]
        stamps = [c.stamp_ns // PERIOD_NS for c in rig.commands]
        print(f"\nrealtime, joint state frozen at cycle 1, no wrench after cycle 6: commands "
              f"of cycles {stamps} -> max |qdot| {np.round(speeds, 4).tolist()} rad/s")
        assert stamps == [1, 1, 2, 3, 4, 5, 6, 11]
        assert speeds[0] == 0.0  # no wrench yet
        assert all(s > 0.01 for s in speeds[1:5])  # joint state 0..3 cycles old
        assert speeds[5:] == [0.0, 0.0, 0.0]  # 4 and 5 cycles old; wrench 5 cycles old
        assert rig.controllers[0].counts["stale"] == 4
    finally:
        rig.close()


@pytest.mark.parametrize("overrides, match", [
    ([Parameter("K_J", value=100.0)], "K_J"),
    ([Parameter("fulcrum_prior_m", value=[0.4, 0.0])], "fulcrum_prior_m"),
    ([Parameter("channel_offset_m", value=[0.0, 0.01])], "channel_offset_m"),
    ([Parameter("F_small_n", value=2.0)], "F_small_n < F_medium_n"),
    ([Parameter("mode", value="fast")], "parameter 'mode' = 'fast' is not one of"),
])
def test_bad_parameters_stop_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        ForcePositionControllerNode(context=ros_context, namespace="/arm1",
                                    parameter_overrides=overrides)


# ----------------------------------------------------------------------------- closed loop

ANGLE, AXIS = math.pi / 12, np.array([0.0, 1.0, 0.0])
RUN = {"scenario": {"duration": 1.05, "motion": {"axis": AXIS.tolist(), "angle": ANGLE,
                                                 "duration": 0.75, "start": 0.06}}}


def run_closed_loop(context, plan_file, prior_error_m, force_feedback, estimator=None):
    """The graph of a run in one process, in lockstep: sim_bridge, per arm wrench_compensator,
    trajectory_generator and force_position_controller, the experiment node sending RUN's
    motion (π/12 about the fulcrum's Y in 0.75 s, 1.05 s in all), and with `estimator`
    ("kalman" or "no kalman") the fulcrum_estimator. Every arm starts pivoting about
    estimator.start_pivots for a prior `prior_error_m` deep along the start shafts; without an
    estimator it keeps that pivot. Returns (rotation vectors turned, peak |F| of
    /sim/armN/abdominal_force, final p̂_F per arm, cycles, wall s)."""
    from spas_control.estimator import start_pivots
    from spas_control.nodes.experiment import Experiment
    from spas_control.nodes.fulcrum_estimator import FulcrumEstimatorNode
    from spas_control.nodes.trajectory_generator import TrajectoryGenerator
    from spas_control.nodes.wrench_compensator import WrenchCompensator
    from spas_sim.bridge_node import SimBridge

    kalman = estimator != "no kalman"
    pivots = start_pivots(F, prior_error_m, kalman)
    exp_context = rclpy.Context()  # the experiment ends the run by shutting down its own
    rclpy.init(context=exp_context)
    bridge = SimBridge(context=context,
                       parameter_overrides=[Parameter("tissue.enabled", value=False)])
    nodes, controllers = [bridge], []
    for arm in (1, 2):
        ns, prior = topics.arm_namespace(arm), Parameter("fulcrum_prior_m",
                                                         value=pivots[arm - 1].tolist())
        arm_p = Parameter("arm", value=arm)
        controllers.append(ForcePositionControllerNode(context=context, namespace=ns,
                                                       parameter_overrides=[
            arm_p, prior, Parameter("force_feedback", value=force_feedback),
            Parameter("kalman", value=kalman),
            Parameter("wait_for_estimate", value=estimator is not None)]))
        nodes += [WrenchCompensator(context=context, namespace=ns, parameter_overrides=[arm_p]),
                  TrajectoryGenerator(context=context, namespace=ns,
                                      parameter_overrides=[arm_p, prior]),
                  controllers[-1]]
    if estimator is not None:
        nodes.append(FulcrumEstimatorNode(context=context, parameter_overrides=[
            Parameter("prior_error_m", value=prior_error_m),
            Parameter("kalman", value=kalman)]))
    experiment = Experiment(context=exp_context, parameter_overrides=[
        Parameter("plan_file", value=str(plan_file))])
    peer = Node("closed_loop_peer", context=context)
    nodes.append(peer)
    peak, last_q = {1: 0.0, 2: 0.0}, {}
    profile = qos.profile_for(topics.ROLE_SENSOR, "lockstep")
    for arm in (1, 2):
        peer.create_subscription(
            message_class(topics.VECTOR_TYPE), topics.sim_abdominal_force(arm),
            lambda m, a=arm: peak.__setitem__(a, max(peak[a], float(np.linalg.norm(
                convert.vector_from_msg(m).vector)))), profile)
        peer.create_subscription(
            message_class(topics.JOINT_STATE_TYPE), topics.joint_states(arm),
            lambda m, a=arm: last_q.__setitem__(a, convert.joint_state_from_msg(m)), profile)
    executor = SingleThreadedExecutor(context=context)
    for n in nodes:
        executor.add_node(n)
    exp_executor = SingleThreadedExecutor(context=exp_context)
    exp_executor.add_node(experiment)
    wall = time.monotonic()
    try:
        limit = wall + 60.0  # a guard against a hang, not a timing assertion
        while rclpy.ok(context=exp_context) and time.monotonic() < limit:
            executor.spin_once(timeout_sec=0.01)
            exp_executor.spin_once(timeout_sec=0)
        wall = time.monotonic() - wall
        assert not rclpy.ok(context=exp_context), f"stalled at {bridge.scene.sim_time_s} s"
        turned = {}
        for arm in (1, 2):
            model = PLATFORM.arms[f"arm{arm}"].model
            R0 = model.sensor_pose(PLATFORM.arms[f"arm{arm}"].q_start)[:3, :3]
            R = model.sensor_pose(last_q[arm].position[:6])[:3, :3]
            turned[arm] = rotation_log(R @ R0.T)
        return (turned, peak, {c.arm: c.p_F_hat.copy() for c in controllers}, bridge.cycles,
                wall)
    finally:
        executor.shutdown()
        exp_executor.shutdown()
        for n in (*nodes, experiment):
            n.destroy_node()
        rclpy.try_shutdown(context=exp_context)


def test_closed_loop_rotates_both_instruments_about_the_fulcrum_with_bounded_force(
        ros_context, tmp_path):
    import yaml

    plan = tmp_path / "run.yaml"
    plan.write_text(yaml.safe_dump(RUN))
    cases = (("exact prior, no estimator", 0.0, True, None),
             ("15 mm, no estimator, force feedback off", 0.015, False, None),
             ("15 mm, no estimator, force feedback on", 0.015, True, None),
             ("15 mm, estimator kalman, force feedback on", 0.015, True, "kalman"),
             ("15 mm, estimator no kalman, force feedback on", 0.015, True, "no kalman"))
    runs = {name: run_closed_loop(ros_context, plan, e, ff, est) for name, e, ff, est in cases}
    print("\nclosed loop, lockstep, one process (bridge, compensators, trajectory generators, "
          "controllers, experiment): pi/12 about the fulcrum's Y in 0.75 s from 0.06 s, 1.05 s "
          "simulated; K_a 350 N/m, clearance 0.5 mm, no sensor noise; prior deeper along the "
          "start shafts")
    for name, (turned, peak, p_F, cycles, wall) in runs.items():
        print(f"  {name}: {cycles} cycles in {wall:.1f} s wall; "
              + "; ".join(f"arm{a} turned {turned[a] @ AXIS:.4f} rad about Y, peak |F| "
                          f"{peak[a]:.3f} N, pivot error {1e3 * np.linalg.norm(p_F[a] - F):.1f}"
                          f" mm" for a in (1, 2)))
        for arm in (1, 2):
            assert np.linalg.norm(turned[arm] - ANGLE * AXIS) < 0.01  # within 0.6 deg
            assert peak[arm] < 3.0
    exact, off, on = (runs[c[0]][1] for c in cases[:3])
    for arm in (1, 2):
        assert exact[arm] < 0.1  # the shaft turns inside its 0.5 mm clearance
        assert on[arm] < off[arm]  # Table III's pattern: force feedback lowers the force
