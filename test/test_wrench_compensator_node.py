"""Graph test of the wrench_compensator node with real rclpy publishers and subscribers: a joint
state and a raw wrench equal to the instrument's weight come out as ≈ 0 with the same stamp and
frame; an added 1 N lateral force at 0.2 m comes out as (1 N, 0.2 N·m); bad input is counted,
never published."""

import time

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.nodes.wrench_compensator import WrenchCompensator
from spas_control.wrench import CompensationParams, gravity_wrench
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

ARM = 1
PERIOD = 15_000_000
NS = "/arm1"
FRAME = frames.ft_sensor_frame(ARM)


class Rig:
    """The compensator under test and a peer node that plays the bridge and listens."""

    def __init__(self, context, overrides=()):
        params = [Parameter("arm", value=ARM), *overrides]
        self.node = WrenchCompensator(context=context, namespace=NS, parameter_overrides=params)
        self.peer = Node("peer", context=context, namespace=NS)
        profile = qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE)
        wrench_type = message_class(topics.WRENCH_TYPE)
        self.js_pub = self.peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                                 topics.JOINT_STATES, profile)
        self.raw_pub = self.peer.create_publisher(wrench_type, topics.WRENCH_RAW, profile)
        self.received = []
        self.peer.create_subscription(wrench_type, topics.WRENCH,
                                      lambda m: self.received.append(convert.wrench_from_msg(m)),
                                      profile)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.spin_until(lambda: self.raw_pub.get_subscription_count() > 0
                        and self.js_pub.get_subscription_count() > 0
                        and self.node.pub.get_subscription_count() > 0)

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return done()

    def settle(self, n=10):
        for _ in range(n):
            self.executor.spin_once(timeout_sec=0.02)

    def joint_state(self, q, stamp_ns):
        names = frames.joint_names(ARM)
        msg = convert.joint_state_to_msg(names, stamp=stamp_ns)
        msg.position = [float(v) for v in (*q, 0.0)]  # may carry Inf on purpose
        self.js_pub.publish(msg)

    def wrench(self, w, stamp_ns, frame=FRAME):
        msg = convert.wrench_to_msg(np.zeros(6), frame, stamp_ns)
        f, m = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in w)  # may carry NaN on purpose
        self.raw_pub.publish(msg)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def arm1():
    setup = load_platform().arms["arm1"]
    q = setup.q_start
    R = setup.model.sensor_pose(q)[:3, :3]
    weight = gravity_wrench(R, setup.instrument.mass_kg, setup.instrument.com_m)
    return q, R, weight


def test_a_raw_wrench_equal_to_the_weight_comes_out_zero_with_its_stamp(ros_context, arm1):
    q, _R, weight = arm1
    rig = Rig(ros_context)
    try:
        stamp = 1_234_015_000_000
        rig.joint_state(q, stamp)
        rig.wrench(weight, stamp)
        assert rig.spin_until(lambda: len(rig.received) == 1)
        out = rig.received[0]
        print(f"\nweight in {FRAME}: {np.round(weight, 4).tolist()} -> compensated "
              f"{np.abs(out.wrench).max():.2e} max |component|")
        assert np.abs(out.wrench).max() < 1e-9
        assert out.stamp_ns == stamp and out.frame_id == FRAME
    finally:
        rig.close()


def test_a_lateral_force_at_the_port_comes_out_as_force_and_moment_d_z_cross_f(
        ros_context, arm1):
    q, _R, weight = arm1
    rig = Rig(ros_context)
    try:
        F = np.array([1.0, 0.0, 0.0])  # 1 N along sensor x, at d = 0.2 m along the shaft
        external = np.concatenate([F, 0.2 * np.cross([0.0, 0.0, 1.0], F)])
        for k in range(3):
            stamp = 15_000_000 * (k + 1)
            rig.joint_state(q, stamp)
            rig.wrench(weight + external, stamp)
        assert rig.spin_until(lambda: len(rig.received) == 3)
        for k, out in enumerate(rig.received):
            np.testing.assert_allclose(out.wrench, [1, 0, 0, 0, 0.2, 0], atol=1e-9)
            assert out.stamp_ns == 15_000_000 * (k + 1)
    finally:
        rig.close()


def test_a_wrench_that_overtakes_its_joint_state_waits_for_it(ros_context, arm1):
    q, _R, weight = arm1
    rig = Rig(ros_context)
    try:
        rig.wrench(weight, 30_000_000)
        rig.settle()
        assert rig.received == []
        rig.joint_state(q, 30_000_000)
        assert rig.spin_until(lambda: len(rig.received) == 1)
        assert rig.received[0].stamp_ns == 30_000_000
        assert np.abs(rig.received[0].wrench).max() < 1e-9
    finally:
        rig.close()


def test_non_finite_input_is_counted_and_never_published(ros_context, arm1):
    q, _R, weight = arm1
    rig = Rig(ros_context)
    try:
        bad = weight.copy()
        bad[2] = np.nan
        rig.joint_state(q, 15_000_000)
        for k in range(3):
            rig.wrench(bad if k != 1 else np.full(6, np.inf), 15_000_000)
        rig.joint_state(np.array([np.inf, *q[1:]]), 30_000_000)
        rig.wrench(weight, 15_000_000, frame="arm2_ft_sensor")
        rig.spin_until(lambda: sum(rig.node.rejects.by_cause.values()) == 5)
        assert rig.node.rejects.by_cause == {"wrench_raw": 3, "joint_state": 1, "frame": 1}
        assert rig.received == []
        rig.wrench(weight, 15_000_000)  # a good sample after the burst goes through
        assert rig.spin_until(lambda: len(rig.received) == 1)
        assert rig.node.rejects.run == 0 and np.isfinite(rig.received[0].wrench).all()
    finally:
        rig.close()


def test_a_calibration_file_replaces_the_nominal_values(ros_context, arm1, tmp_path):
    q, R, _weight = arm1
    cal = CompensationParams(bias=[0.5, -0.3, 0.2, 0.01, 0.02, -0.03], mass_kg=0.3,
                             com_sensor_m=[0.0, 0.001, 0.08])
    path = cal.save(tmp_path / "arm1.yaml")
    rig = Rig(ros_context, [Parameter("calibration_file", value=str(path))])
    try:
        rig.joint_state(q, 45_000_000)
        rig.wrench(cal.bias + gravity_wrench(R, cal.mass_kg, cal.com_sensor_m), 45_000_000)
        assert rig.spin_until(lambda: len(rig.received) == 1)
        assert np.abs(rig.received[0].wrench).max() < 1e-9
    finally:
        rig.close()


@pytest.mark.parametrize("overrides, match", [
    ([Parameter("arm", value=0)], "parameter 'arm'.*out of range. Min: 1"),
    ([Parameter("arm", value=7)],
     r"parameter 'arm' = 7: \S*config/platform.yaml has no \['arm7'\]"),
    ([Parameter("calibration_file", value="/nonexistent/arm1.yaml")],
     "parameter 'calibration_file': calibration file /nonexistent/arm1.yaml: cannot read"),
    ([Parameter("mode", value="fast")], "parameter 'mode' = 'fast' is not one of"),
    ([Parameter("platform_file", value="/nonexistent/platform.yaml")],
     "parameter 'platform_file' = '/nonexistent/platform.yaml': platform file "
     "/nonexistent/platform.yaml: no such file"),
])
def test_bad_parameters_stop_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        WrenchCompensator(context=ros_context, namespace=NS, parameter_overrides=overrides)


def test_the_description_is_a_parameter_not_only_the_environment(ros_context, tmp_path):
    """`platform_file` names the robot description: a platform of four arms (each arm's copy
    turned about F) serves arm 3, which the package's two-arm platform has not."""
    from spas_description.platform import write_turned_copies

    path = write_turned_copies(tmp_path / "platform")
    node = WrenchCompensator(context=ros_context, namespace="/arm3", parameter_overrides=[
        Parameter("arm", value=3), Parameter("platform_file", value=str(path))])
    try:
        assert node.get_parameter("platform_file").value == str(path)
    finally:
        node.destroy_node()
    with pytest.raises(ConfigError, match=r"parameter 'arm' = 3: \S*config/platform.yaml has no"):
        WrenchCompensator(context=ros_context, namespace="/arm3",
                          parameter_overrides=[Parameter("arm", value=3)])


def test_the_executable_exits_2_naming_the_parameter():
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "spas_control.nodes.wrench_compensator",
                          "--ros-args", "-r", "__ns:=/arm1", "-p", "calibration_file:=nope.yaml"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert "calibration_file" in run.stderr and "nope.yaml: cannot read" in run.stderr


def test_the_bias_observer_re_zeroes_a_still_arm_and_holds_while_it_moves(ros_context, arm1):
    """bias_observer on (τ = 0.15 s, no still time): a 0.2 N drift on F_x of a still arm comes
    out as 0.2·a^k N after k samples, a = τ/(τ + dt) (spas_control.bias_observer); while a joint
    moves at 0.1 rad/s (> 0.01 rad/s) the estimate is held and the output stays constant."""
    q, _R, weight = arm1
    dt, tau = 0.015, 0.15
    rig = Rig(ros_context, [Parameter("bias_observer", value=True),
                            Parameter("bias_time_constant_s", value=tau),
                            Parameter("bias_still_time_s", value=0.0)])
    drift = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    try:
        def sample(k, speed):
            stamp = 15_000_000 * (k + 1)
            msg = convert.joint_state_to_msg(frames.joint_names(ARM), stamp=stamp)
            msg.position = [float(v) for v in (*q, 0.0)]
            msg.velocity = [speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            rig.js_pub.publish(msg)
            rig.wrench(weight + drift, stamp)
        for k in range(20):
            sample(k, 0.0)
        assert rig.spin_until(lambda: len(rig.received) == 20)
        a = tau / (tau + dt)
        fx = np.array([out.wrench[0] for out in rig.received])
        np.testing.assert_allclose(fx, 0.2 * a ** np.arange(1, 21), rtol=1e-9, atol=1e-12)
        for k in range(20, 25):
            sample(k, 0.1)
        assert rig.spin_until(lambda: len(rig.received) == 25)
        np.testing.assert_allclose([o.wrench[0] for o in rig.received[20:]], fx[-1], rtol=1e-12)
    finally:
        rig.close()


def test_the_seals_axial_friction_is_removed_from_fz_at_the_shafts_axial_speed(ros_context,
                                                                               arm1):
    """friction_axial_* of the preset's seal (1 N, 5 N·s/m, 1 mm/s): a raw reading of the weight
    plus the seal's force along the shaft at the joint state's axial speed comes out as 0."""
    from spas_control.trocar_friction import AxialFriction

    q, _R, weight = arm1
    setup = load_platform().arms["arm1"]
    qdot = np.array([0.0, 0.05, -0.05, 0.0, 0.02, 0.0])
    T = setup.model.sensor_pose(q)
    v = float((setup.model.shaft_point_jacobian(q, 0.0) @ qdot)[:3] @ T[:3, 2])
    seal = AxialFriction(1.0, 5.0, 0.001)
    rig = Rig(ros_context, [Parameter("friction_axial_coulomb_n", value=1.0),
                            Parameter("friction_axial_viscous_n_s_per_m", value=5.0)])
    try:
        msg = convert.joint_state_to_msg(frames.joint_names(ARM), stamp=PERIOD)
        msg.position = [float(x) for x in (*q, 0.0)]
        msg.velocity = [float(x) for x in (*qdot, 0.0)]
        rig.js_pub.publish(msg)
        rig.wrench(weight + np.array([0, 0, seal.force_n(v), 0, 0, 0]), PERIOD)
        assert rig.spin_until(lambda: len(rig.received) == 1)
        print(f"\naxial speed {v * 1e3:.2f} mm/s, seal force {seal.force_n(v):.3f} N -> "
              f"{np.abs(rig.received[0].wrench).max():.1e} N max |component|")
        assert abs(v) > 0.001 and abs(seal.force_n(v)) > 1.0  # sliding, beyond the band
        np.testing.assert_allclose(rig.received[0].wrench, 0.0, atol=1e-9)
    finally:
        rig.close()
