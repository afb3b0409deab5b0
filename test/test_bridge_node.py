"""sim_bridge in a real rclpy graph (its commands, its outputs and bad input).

A test controller node answers each sample with a joint velocity command stamped with the
sample's stamp, exactly as force_position_controller does; everything goes over real topics.
"""

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from spas_msgs_py import convert, frames, stamps, topics
from spas_msgs_py.qos import profile_for
from spas_sim.bridge_node import SimBridge

pytestmark = pytest.mark.graph

PERIOD_NS = 15_000_000
TAU_S = 0.01  # sim.joint_time_constant_s default


def _executor(context):
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def _spin_until(executor, done, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting for the graph")
        executor.spin_once(timeout_sec=0.05)


class AnsweringController(Node):
    """Answers every sample of every arm with `policy(arm, t_ns)` (None: stay silent)."""

    def __init__(self, context, mode, policy, arms=2):
        super().__init__("test_controller", context=context)
        self.policy = policy
        self.states = {a: [] for a in range(1, arms + 1)}
        self.wrenches = {a: [] for a in range(1, arms + 1)}
        self.clock = []
        self.diagnostics = []
        self.pubs = {}
        for a in range(1, arms + 1):
            self.pubs[a] = self.create_publisher(
                JointState, topics.joint_command(a), profile_for("command", mode))
            self.create_subscription(JointState, topics.joint_states(a),
                                     lambda m, a=a: self._on_state(a, m),
                                     profile_for("sensor", mode))
            self.create_subscription(
                type(convert.wrench_to_msg(np.zeros(6), "x", 0)), topics.wrench_raw(a),
                lambda m, a=a: self.wrenches[a].append(convert.wrench_from_msg(m)),
                profile_for("sensor", mode))
        self.create_subscription(Clock, topics.CLOCK,
                                 lambda m: self.clock.append(convert.clock_from_msg(m)),
                                 profile_for("sensor", mode))
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                 lambda m: self.diagnostics.append(convert.diagnostics_from_msg(m)),
                                 profile_for("status", mode))

    def _on_state(self, arm, msg):
        js = convert.joint_state_from_msg(msg)
        if self.states[arm] and self.states[arm][-1].stamp_ns == js.stamp_ns:
            return  # a re-sent sample: already answered
        self.states[arm].append(js)
        self.answer(arm, js.stamp_ns)

    def answer(self, arm, stamp_ns, names=None, velocity=None):
        if velocity is None:
            velocity = self.policy(arm, stamp_ns)
            if velocity is None:
                return
        names = list(frames.arm_joint_names(arm)) if names is None else names
        msg = JointState(name=names, velocity=[float(v) for v in velocity],
                         position=[0.0] * len(velocity), effort=[0.0] * len(velocity))
        msg.header.stamp = stamps.stamp_to_msg(stamp_ns)
        self.pubs[arm].publish(msg)


def _bridge(context, **params):
    overrides = {"sensor.noise_force_n": 0.0, "sensor.noise_torque_nm": 0.0,
                 "tissue.enabled": False, "diagnostics_period_s": 0.1, **params}
    return SimBridge(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def _run_lockstep(context, policy, cycles, **params):
    bridge = _bridge(context, mode="lockstep", **params)
    ctrl = AnsweringController(context, "lockstep", policy)
    ex = _executor(context)
    ex.add_node(bridge)
    ex.add_node(ctrl)
    try:
        _spin_until(ex, lambda: len(ctrl.states[1]) > cycles and len(ctrl.states[2]) > cycles)
    finally:
        ex.remove_node(bridge)
        ex.remove_node(ctrl)
        bridge.destroy_node()
        ctrl.destroy_node()
    return bridge, ctrl


def test_lockstep_joint_follows_command_first_order_and_clock_advances_one_cycle(ros_context):
    v = 0.1  # rad/s on arm1_joint1 from sample 5 on

    def policy(arm, t_ns):
        return [v if (arm == 1 and t_ns >= 5 * PERIOD_NS) else 0.0] + [0.0] * 5

    bridge, ctrl = _run_lockstep(ros_context, policy, 40)
    stamps = sorted(set(ctrl.clock))
    assert stamps == [k * PERIOD_NS for k in range(len(stamps))], "clock skipped or repeated"
    assert bridge.cycles == len(stamps) - 1, "one cycle per answered sample"
    states = ctrl.states[1]
    t0 = 5 * PERIOD_NS
    worst = 0.0
    for js in states:
        t = (js.stamp_ns - t0) / 1e9
        expected = v * (1.0 - math.exp(-t / TAU_S)) if t > 0 else 0.0
        worst = max(worst, abs(js.velocity[0] - expected))
    q0 = states[5].position[0]
    t_end = (states[-1].stamp_ns - t0) / 1e9
    moved = states[-1].position[0] - q0
    expected_move = v * (t_end - TAU_S * (1.0 - math.exp(-t_end / TAU_S)))
    print(f"\n{len(stamps)} samples, clock stamps 0..{stamps[-1] / 1e6:.0f} ms in 15 ms steps; "
          f"joint1 velocity vs v(1 - exp(-t/τ)): max error {worst:.2e} rad/s; moved "
          f"{moved * 1e3:.3f} mrad, first-order model {expected_move * 1e3:.3f} mrad")
    assert worst < 0.02 * v
    assert abs(moved - expected_move) < 0.01 * expected_move
    for js in ctrl.states[2]:
        assert np.all(np.abs(js.velocity[:6]) < 1e-6), "arm2 was commanded zero"


def test_two_lockstep_runs_with_the_same_seed_are_identical(ros_context):
    def policy(arm, t_ns):
        k = t_ns // PERIOD_NS
        return [0.05 * math.sin(0.2 * k + arm), 0.03, -0.02, 0.0, 0.04 * (arm - 1.5), 0.0]

    runs = []
    for _ in range(2):
        _, ctrl = _run_lockstep(ros_context, policy, 25, **{
            "sensor.noise_force_n": 0.05, "sensor.noise_torque_nm": 0.002, "scenario.seed": 3})
        runs.append(ctrl)
    for arm in (1, 2):
        a, b = runs[0].states[arm][:25], runs[1].states[arm][:25]
        for x, y in zip(a, b):
            assert x.stamp_ns == y.stamp_ns
            assert np.array_equal(x.position, y.position)
            assert np.array_equal(x.velocity, y.velocity)
            assert np.array_equal(x.effort, y.effort)
        wa, wb = runs[0].wrenches[arm], runs[1].wrenches[arm]
        by_stamp_a = {w.stamp_ns: w.wrench for w in wa}
        by_stamp_b = {w.stamp_ns: w.wrench for w in wb}
        common = sorted(set(by_stamp_a) & set(by_stamp_b))[:25]
        assert len(common) == 25
        for t in common:
            assert np.array_equal(by_stamp_a[t], by_stamp_b[t])
    noisy = np.std([runs[0].wrenches[1][k].wrench[0] for k in range(25)])
    print(f"\n25 samples x 2 arms bit-identical across two runs (seed 3, noise on: "
          f"std Fx {noisy:.3f} N)")
    assert noisy > 0.0


def test_lockstep_with_wait_for_start_sends_nothing_until_sim_start_then_runs(ros_context):
    """The launcher's start handshake in lockstep: no sample (so no partial one in a recorder
    whose readers are still matching) until /sim/start says true; then sample 0, and the loop
    runs from it."""
    from std_msgs.msg import Bool

    bridge = _bridge(ros_context, mode="lockstep", wait_for_start=True, republish_period_s=0.05)
    ctrl = AnsweringController(ros_context, "lockstep", lambda arm, t_ns: [0.0] * 6)
    starter = Node("test_starter", context=ros_context)
    start = starter.create_publisher(Bool, topics.SIM_START, profile_for("latched", "lockstep"))
    ex = _executor(ros_context)
    for node in (bridge, ctrl, starter):
        ex.add_node(node)
    try:
        _spin_until(ex, lambda: ctrl.count_publishers(topics.CLOCK) > 0
                    and bridge.pub_clock.get_subscription_count() > 0)
        held_until = time.monotonic() + 0.5  # 10 republish periods
        while time.monotonic() < held_until:
            ex.spin_once(timeout_sec=0.05)
        held = (len(ctrl.clock), bridge.cycles)
        start.publish(Bool(data=True))
        _spin_until(ex, lambda: len(ctrl.states[1]) > 10 and len(ctrl.states[2]) > 10)
    finally:
        for node in (bridge, ctrl, starter):
            ex.remove_node(node)
            node.destroy_node()
    stamps = sorted(set(ctrl.clock))
    print(f"\nbefore /sim/start: {held[0]} samples, {held[1]} cycles in 0.5 s; after: "
          f"clock {stamps[0]}..{stamps[-1] / 1e6:.0f} ms")
    assert held == (0, 0)
    assert stamps == [k * PERIOD_NS for k in range(len(stamps))]
    assert ctrl.states[1][0].stamp_ns == 0 and bridge.cycles >= 10


def test_realtime_stopped_command_stream_stops_the_arm_within_the_watchdog(ros_context):
    v, watchdog_s = 0.2, 0.045
    stop_ns = 30 * PERIOD_NS  # the controller falls silent after this sample

    def policy(arm, t_ns):
        if t_ns > stop_ns:
            return None
        return [v if arm == 1 else 0.0] + [0.0] * 5

    bridge = _bridge(ros_context, mode="realtime", watchdog_period_s=watchdog_s)
    ctrl = AnsweringController(ros_context, "realtime", policy)
    ex = _executor(ros_context)
    ex.add_node(bridge)
    ex.add_node(ctrl)
    try:
        _spin_until(ex, lambda: ctrl.states[1] and ctrl.states[1][-1].stamp_ns > stop_ns
                    + 10 * PERIOD_NS)
    finally:
        bridge.destroy_node()
        ctrl.destroy_node()
    moving = [js for js in ctrl.states[1] if js.stamp_ns <= stop_ns]
    assert moving[-1].velocity[0] > 0.9 * v, "the arm was moving before the stream stopped"
    after = [js for js in ctrl.states[1] if js.stamp_ns > stop_ns]
    stopped = next(js for js in after if abs(js.velocity[0]) < 0.05 * v)
    t_stop = (stopped.stamp_ns - stop_ns) / 1e9
    trips = bridge.gate.arms[0].watchdog_trips
    print(f"\nrealtime: command stream stopped at {stop_ns / 1e6:.0f} ms; joint1 below 5 % of "
          f"{v} rad/s {t_stop * 1e3:.0f} ms later (watchdog {watchdog_s * 1e3:.0f} ms + joint "
          f"time constant {TAU_S * 1e3:.0f} ms); watchdog trips {trips}; deadline misses "
          f"{bridge.deadline_misses} of {bridge.cycles} cycles")
    assert trips == 1
    # Zero is applied at the first cycle after the watchdog period; the joint then decays with
    # its own time constant: stopped (< 5 %) within watchdog + one cycle + 3 τ.
    assert t_stop <= watchdog_s + PERIOD_NS / 1e9 + 3 * TAU_S + 1e-9


def test_bad_commands_are_rejected_counted_logged_once_per_burst(ros_context, capfd):
    bad_after_ns = 3 * PERIOD_NS
    sent_bad = []

    def policy(arm, t_ns):
        return [0.0] * 6

    bridge = _bridge(ros_context, mode="lockstep")
    ctrl = AnsweringController(ros_context, "lockstep", policy)
    names = list(frames.arm_joint_names(1))
    bad = [
        (names, [math.nan, 0, 0, 0, 0, 0]),
        (names, [0, math.inf, 0, 0, 0, 0]),
        (names[:5], [0.1] * 5),
        (names[:5] + ["arm1_joint7"], [0.1] * 6),
        (names, [0.1] * 5),
    ]

    def on_state(arm, msg, orig=ctrl._on_state):
        js = convert.joint_state_from_msg(msg)
        if arm == 1 and js.stamp_ns >= bad_after_ns and len(sent_bad) < len(bad):
            if ctrl.states[1] and ctrl.states[1][-1].stamp_ns == js.stamp_ns:
                return
            ctrl.states[1].append(js)
            n, vel = bad[len(sent_bad)]
            sent_bad.append(js.stamp_ns)
            ctrl.answer(1, js.stamp_ns, names=n, velocity=vel)
            return
        orig(arm, msg)

    ctrl._on_state = on_state
    ex = _executor(ros_context)
    ex.add_node(bridge)
    ex.add_node(ctrl)
    try:
        _spin_until(ex, lambda: len(ctrl.states[1]) > 12)
        _spin_until(ex, lambda: any(
            e.values.get("rejected") == str(len(bad)) for d in ctrl.diagnostics
            for e in d.entries if e.name == "sim_bridge: arm1 commands"), timeout_s=10)
    finally:
        bridge.destroy_node()
        ctrl.destroy_node()
    assert bridge.gate.arms[0].rejects.total == len(bad)
    for js in ctrl.states[1]:
        assert np.all(np.abs(js.velocity[:6]) < 1e-9), "a rejected command reached the physics"
    err = capfd.readouterr().err
    logged = err.count("command rejected")
    entry = next(e for d in ctrl.diagnostics for e in d.entries
                 if e.name == "sim_bridge: arm1 commands" and e.values["rejected"] == "5")
    print(f"\n{len(bad)} bad commands (NaN, Inf, 5 joints, unknown joint, 5 velocities for 6 "
          f"names): rejected {bridge.gate.arms[0].rejects.total}, logged {logged} time(s), "
          f"/diagnostics: rejected={entry.values['rejected']}, last reason "
          f"'{entry.values['last_reject_reason']}'")
    assert logged == 1, "one log line per burst"
