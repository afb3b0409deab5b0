"""Graph tests of the fulcrum_estimator node with real rclpy publishers and subscribers: a peer
plays both arms' joint states, compensated wrenches and tissue states sample by sample (as the
bridge, compensators and detectors would) and listens to every output of the node."""

import time

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.estimator import prior_mean, start_prior_points
from spas_control.nodes.fulcrum_estimator import FulcrumEstimatorNode
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel, FusionCase, TissueState
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

PERIOD_NS = 15_000_000
ARMS = (1, 2)
Z = np.array([0.0, 0.0, 1.0])


class Rig:
    """The estimator under test and a peer that feeds it and records what it publishes."""

    def __init__(self, context, overrides=()):
        # the samples put 1 N on shafts that pass the fulcrum, which no wall does (eq. 2):
        # no deflection correction, so the exact measurements stay exact. The prior is the one
        # spas-launch derives for the paper's set-up: 35 mm along each start shaft, x0 the mean.
        points = start_prior_points(load_platform().fulcrum_m, 0.035)
        given = {o.name for o in overrides}
        prior = [Parameter("fulcrum_prior_m", value=prior_mean(points).tolist()),
                 Parameter("start_pivots_m", value=points.ravel().tolist())]
        params = [Parameter("use_tissue_state", value=True),
                  Parameter("abdomen_stiffness_n_m", value=0.0),
                  *(p for p in prior if p.name not in given), *overrides]
        self.node = FulcrumEstimatorNode(context=context, parameter_overrides=params)
        self.peer = Node("peer", context=context)
        mode = next((o.value for o in overrides if o.name == "mode"), qos.LOCKSTEP_MODE)
        profile = qos.profile_for(topics.ROLE_SENSOR, mode)
        js_type = message_class(topics.JOINT_STATE_TYPE)
        self.js_pub = {a: self.peer.create_publisher(js_type, topics.joint_states(a), profile)
                       for a in ARMS}
        self.w_pub = {a: self.peer.create_publisher(message_class(topics.WRENCH_TYPE),
                                                    topics.wrench(a), profile) for a in ARMS}
        self.t_pub = {a: self.peer.create_publisher(js_type, topics.tissue_state(a), profile)
                      for a in ARMS}
        self.estimates, self.cases, self.raw_estimates, self.diagnostics = {}, {}, [], []
        self.measurements = {a: {} for a in ARMS}
        sub = self.peer.create_subscription
        sub(message_class(topics.POSE_COVARIANCE_TYPE), topics.FULCRUM_ESTIMATE,
            self._on_estimate, profile)
        sub(js_type, topics.FULCRUM_CASE, lambda m: self.cases.__setitem__(
            convert.stamp_from_msg(m.header.stamp), convert.fusion_case_from_msg(m)), profile)
        for a in ARMS:
            sub(message_class(topics.POINT_TYPE), topics.fulcrum_measurement(a),
                lambda m, a=a: self.measurements[a].__setitem__(
                    convert.stamp_from_msg(m.header.stamp), m), profile)
        sub(message_class(topics.DIAGNOSTICS_TYPE), topics.DIAGNOSTICS,
            lambda m: self.diagnostics.append(convert.diagnostics_from_msg(m)),
            qos.profile_for(topics.ROLE_STATUS, mode))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in (
            *self.js_pub.values(), *self.w_pub.values(), *self.t_pub.values()))
            and self.node.estimate_pub.get_subscription_count() > 0)
        self.platform = load_platform()

    def _on_estimate(self, msg):
        self.raw_estimates.append(msg)
        self.estimates[convert.stamp_from_msg(msg.header.stamp)] = msg

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return done()

    def sample(self, k, touching=(False, False), wrench=None, q=None, silent=(), wait=True):
        """Publish sample k of both arms at their start pose: a 1 N lateral force at the true
        fulcrum (an exact measurement), unless `wrench` / `q` (per arm, may hold NaN) say
        otherwise; then wait for the node's estimate of that stamp."""
        stamp = k * PERIOD_NS
        F = self.platform.fulcrum_m
        for i, a in enumerate(ARMS):
            setup = self.platform.arms[topics.arm_name(a)]
            qa = setup.q_start if q is None or q[i] is None else q[i]
            js = convert.joint_state_to_msg(frames.joint_names(a), stamp=stamp)
            js.position = [float(v) for v in (*qa, 0.0)]
            self.js_pub[a].publish(js)
            T = setup.model.sensor_pose(setup.q_start)
            d = float(T[:3, 2] @ (F - T[:3, 3]))
            w = np.concatenate([[1.0, 0.0, 0.0], d * np.cross(Z, [1.0, 0.0, 0.0])])
            if wrench is not None and wrench[i] is not None:
                w = wrench[i]
            msg = convert.wrench_to_msg(np.zeros(6), frames.ft_sensor_frame(a), stamp)
            f, m = msg.wrench.force, msg.wrench.torque
            f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in w)
            if a not in silent:
                self.w_pub[a].publish(msg)
            state = TissueState.TT if touching[i] else TissueState.NT
            posteriors = np.eye(4)[state]
            self.t_pub[a].publish(convert.tissue_state_to_msg(state, posteriors, stamp))
        if not wait:
            for _ in range(5):
                self.executor.spin_once(timeout_sec=0.01)
            return stamp
        assert self.spin_until(lambda: stamp in self.estimates and stamp in self.cases), \
            f"no estimate for sample {k}"
        # measurements travel on their own topics: wait for the ones the case says exist
        assert self.spin_until(lambda: all(stamp in self.measurements[a] for a, used in
                                           zip(ARMS, self.cases[stamp].arms_used) if used))
        return stamp

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def position(msg):
    p = msg.pose.pose.position
    return np.array([p.x, p.y, p.z])


def test_the_case_follows_the_tissue_states_and_both_touching_holds_the_estimate_exactly(
        ros_context):
    rig = Rig(ros_context)
    try:
        pattern = [(False, False)] * 3 + [(True, False)] * 3 + [(True, True)] * 3 + \
                  [(False, False)]
        stamps = [rig.sample(k, t) for k, t in enumerate(pattern, start=1)]
        cases = [rig.cases[s].case for s in stamps]
        used = [rig.cases[s].arms_used for s in stamps]
        print("\ncases:", [c.abbrev for c in cases])
        assert cases == [FusionCase.FUSE_ALL] * 3 + [FusionCase.FUSE_FREE] * 3 + \
            [FusionCase.HOLD] * 3 + [FusionCase.FUSE_ALL]
        assert used == [(True, True)] * 3 + [(False, True)] * 3 + [(False, False)] * 3 + \
            [(True, True)]
        # a touching arm publishes no measurement; the free one does
        assert [s in rig.measurements[1] for s in stamps] == [True] * 3 + [False] * 6 + [True]
        assert [s in rig.measurements[2] for s in stamps] == [True] * 6 + [False] * 3 + [True]
        before = rig.estimates[stamps[5]]
        var = [rig.estimates[s].pose.covariance[0] for s in stamps[5:9]]
        for s in stamps[6:9]:
            assert (position(rig.estimates[s]) == position(before)).all()  # bit for bit
        assert var[0] < var[1] < var[2] < var[3]  # predict only: the covariance grows by Q
        error_mm = np.linalg.norm(position(before) - rig.platform.fulcrum_m) * 1e3
        print(f"estimate after 6 exact samples: {error_mm:.2f} mm from F (prior 29.9 mm); held "
              f"while both touch, variance {var[0]:.3g} -> {var[3]:.3g} m²")
        assert error_mm < 2.0
    finally:
        rig.close()


def test_non_finite_input_never_produces_a_non_finite_output(ros_context):
    rig = Rig(ros_context)
    try:
        nan_w = np.array([np.nan, 0.0, 0.0, 0.0, 0.1, 0.0])
        inf_w = np.full(6, np.inf)
        q_nan = np.full(6, np.nan)
        stamps = [rig.sample(1), rig.sample(2, wrench=(nan_w, None)),
                  rig.sample(3, wrench=(inf_w, inf_w)), rig.sample(4, q=(q_nan, None)),
                  rig.sample(5)]
        assert len(rig.raw_estimates) == 5  # every sample answered once
        for msg in rig.raw_estimates:
            assert np.all(np.isfinite(position(msg))) and np.all(np.isfinite(msg.pose.covariance))
        for a in ARMS:
            for msg in rig.measurements[a].values():
                assert np.all(np.isfinite([msg.point.x, msg.point.y, msg.point.z]))
        assert rig.cases[stamps[1]].arms_used == (False, True)
        assert rig.cases[stamps[2]].arms_used == (False, False)
        assert rig.cases[stamps[3]].arms_used == (False, True)
        assert rig.spin_until(lambda: any(e.level == DiagnosticLevel.WARN and "wrench" in
                                          e.message for d in rig.diagnostics for e in d.entries))
        print("\nrejected:", rig.node.rejects.by_cause)
        assert rig.node.rejects.by_cause == {"arm1 wrench": 2, "arm2 wrench": 1,
                                             "arm1 joint_state": 1}
    finally:
        rig.close()


def test_a_repeated_sample_is_answered_again_with_the_same_estimate(ros_context):
    rig = Rig(ros_context)
    try:
        rig.sample(1)
        stamp = rig.sample(2)
        first = rig.estimates[stamp]
        n = len(rig.raw_estimates)
        rig.sample(2)  # the bridge re-sends sample 2
        assert rig.spin_until(lambda: len(rig.raw_estimates) == n + 1)
        again = rig.raw_estimates[-1]
        assert (position(again) == position(first)).all()
        assert list(again.pose.covariance) == list(first.pose.covariance)
    finally:
        rig.close()


def test_realtime_a_silent_arm_does_not_stop_the_estimate_the_other_arm_carries_it(
        ros_context):
    rig = Rig(ros_context, [Parameter("mode", value="realtime")])
    try:
        rig.sample(1)
        rig.sample(2)
        var = rig.estimates[2 * PERIOD_NS].pose.covariance[0]
        stamps = [rig.sample(k, silent=(2,), wait=False) for k in range(3, 9)]
        # sample k is processed, without arm 2, once sample k + 3 has arrived (stale_cycles 3)
        assert rig.spin_until(lambda: rig.node.sync.last_ns == stamps[2])
        assert rig.node.rejects.by_cause["stale"] == 3
        rig.spin_until(lambda: stamps[2] in rig.estimates and stamps[2] in rig.cases, 2.0)
        # best effort, depth 1: a listener may miss some; what arrives says arm 2 is unused
        late = [s for s in stamps[:3] if s in rig.cases]
        assert late and all(rig.cases[s].arms_used == (True, False) for s in late)
        assert not any(s in rig.estimates for s in stamps[3:])
        last = max(s for s in stamps[:3] if s in rig.estimates)
        print(f"\narm 2 silent: estimates continue with arm 1 alone, 3 cycles late; x variance "
              f"{var:.3g} -> {rig.estimates[last].pose.covariance[0]:.3g} m²")
    finally:
        rig.close()


def test_kalman_disabled_publishes_each_arms_raw_measurement_and_their_mean(ros_context):
    rig = Rig(ros_context, [Parameter("kalman", value=False)])
    try:
        stamp = rig.sample(1)
        points = [convert.point_from_msg(rig.measurements[a][stamp]).vector for a in ARMS]
        np.testing.assert_allclose(position(rig.estimates[stamp]), np.mean(points, axis=0),
                                   atol=1e-12)
        np.testing.assert_allclose(points, [rig.platform.fulcrum_m] * 2, atol=2e-4)
    finally:
        rig.close()


def test_the_shipped_parameter_file_loads_and_leaves_the_tuning_to_kalman_tuning_yaml(
        ros_context):
    from spas_control.estimator import EstimatorParams
    from spas_msgs_py.paths import config_path

    node = FulcrumEstimatorNode(context=ros_context, cli_args=[
        "--ros-args", "--params-file", str(config_path("fulcrum_estimator.yaml"))])
    try:
        tuned = EstimatorParams.tuned()
        p = node.estimator.params
        assert (p.Q_m2, p.R_scale, p.R_lateral_m2, p.min_lateral_force_n) == (
            tuned.Q_m2, tuned.R_scale, tuned.R_lateral_m2, tuned.min_lateral_force_n)
        assert p.abdomen_stiffness_n_m == 350.0
        assert node.get_parameter("use_sim_time").value is False  # runs on sample stamps
    finally:
        node.destroy_node()


@pytest.mark.parametrize("overrides, match", [
    ([Parameter("arm_count", value=3)],
     r"parameter 'arm_count' = 3: \S*config/platform.yaml has no \['arm3'\]"),
    ([Parameter("Q_m2", value=-1.0)], "parameter 'Q_m2'"),
    ([Parameter("fulcrum_prior_m", value=[0.4, 0.0])], "parameter 'fulcrum_prior_m'"),
    ([Parameter("start_pivots_m", value=[0.4, 0.0, -0.4, 0.4])], "parameter 'start_pivots_m'"),
    ([Parameter("model", value="channels"), Parameter("channel_offsets_m", value=[0.0, 0.01])],
     "parameter 'channel_offsets_m'"),
    ([Parameter("model", value="one")], "parameter 'model' = 'one' is not one of"),
    ([Parameter("mode", value="fast")], "parameter 'mode' = 'fast' is not one of"),
])
def test_bad_parameters_stop_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        FulcrumEstimatorNode(context=ros_context, parameter_overrides=overrides)


def test_the_channels_model_fuses_the_port_centre_each_arm_measuring_its_own_channel(
        ros_context):
    """estimator.model channels: each arm's eq. (4) point enters as the point minus its
    channel's offset, so the fused estimate is the port centre. Both arms measure F exactly
    here, through channels offset by o = +10 mm in y: the estimate goes to F − o, not F."""
    o = np.array([0.0, 0.01, 0.0])
    points = start_prior_points(load_platform().fulcrum_m, 0.035)
    rig = Rig(ros_context, [Parameter("model", value="channels"),
                            Parameter("channel_offsets_m", value=o.tolist()),
                            Parameter("fulcrum_prior_m", value=(prior_mean(points) - o).tolist())])
    try:
        stamp = [rig.sample(k) for k in range(1, 21)][-1]
        F = rig.platform.fulcrum_m
        p = position(rig.estimates[stamp])
        print(f"\nchannels: estimate {np.round(1e3 * (p - F), 2)} mm from F (the port centre "
              f"F - o = {np.round(-1e3 * o, 1)} mm)")
        assert np.linalg.norm(p - (F - o)) < 1e-3 and np.linalg.norm(p - F) > 9e-3
    finally:
        rig.close()
