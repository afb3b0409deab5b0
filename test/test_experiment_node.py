"""Graph tests of the experiment node with real rclpy nodes: it runs a plan on
simulated time against the real trajectory_generator nodes — the scenario.motion goal of every
arm starts on the first sample at or after its start, the generators accept it and their
references reach it; the gripper command goes out on its sample — and at scenario.duration it
logs "scenario complete", shuts down its context, and the executable exits 0."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.geometry import rotation_about_axis
from spas_control.nodes.experiment import Experiment
from spas_control.nodes.trajectory_generator import TrajectoryGenerator
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

K = 15_000_000  # one 15 ms cycle, ns
PLATFORM = load_platform()
PLAN = {
    "scenario": {"name": "test", "duration": 0.6,
                 "motion": {"axis": [0.0, 1.0, 0.0], "angle": 0.1, "duration": 0.4,
                            "start": 0.05}},
    "actions": [{"time": 0.1, "arm": 1, "gripper": 1.0, "label": "close"}],
    "controller": {"K_J": 10.0},  # other sections are the launcher's and the nodes': ignored
}


@pytest.fixture
def plan_file(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(PLAN))
    return path


@pytest.fixture
def experiment_context():
    """The experiment shuts down its own context at the end: give it one of its own."""
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def test_the_motion_goes_to_every_arm_and_the_run_ends_at_the_duration(
        ros_context, experiment_context, plan_file):
    experiment = Experiment(context=experiment_context, parameter_overrides=[
        Parameter("plan_file", value=str(plan_file)), Parameter("use_sim_time", value=True)])
    generators = [TrajectoryGenerator(context=ros_context, namespace=topics.arm_namespace(a),
                                      parameter_overrides=[Parameter("arm", value=a)])
                  for a in (1, 2)]
    peer = Node("peer", context=ros_context)
    profile = qos.profile_for(topics.ROLE_SENSOR, "lockstep")
    command = qos.profile_for(topics.ROLE_COMMAND, "lockstep")
    clock = peer.create_publisher(message_class(topics.CLOCK_TYPE), topics.CLOCK, profile)
    js = {a: peer.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                   topics.joint_states(a), profile) for a in (1, 2)}
    refs, goals, gripper = {1: [], 2: []}, {1: [], 2: []}, []
    for a in (1, 2):
        peer.create_subscription(message_class(topics.POSE_TYPE), topics.trajectory_reference(a),
                                 lambda m, a=a: refs[a].append(convert.pose_stamped_from_msg(m)),
                                 profile)
        peer.create_subscription(message_class(topics.TRAJECTORY_TYPE), topics.trajectory_goal(a),
                                 lambda m, a=a: goals[a].append(convert.trajectory_from_msg(m)),
                                 command)
    peer.create_subscription(message_class(topics.FLOAT64_TYPE), topics.gripper_command(1),
                             lambda m: gripper.append((last_clock[0], m.data)), command)
    last_clock = [None]
    graph = SingleThreadedExecutor(context=ros_context)
    for n in (*generators, peer):
        graph.add_node(n)
    exp_exec = SingleThreadedExecutor(context=experiment_context)
    exp_exec.add_node(experiment)

    def spin(done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            graph.spin_once(timeout_sec=0.005)
            if rclpy.ok(context=experiment_context):
                exp_exec.spin_once(timeout_sec=0.005)
        return done()

    try:
        assert spin(lambda: clock.get_subscription_count() >= 1  # matched: the experiment,
                    and all(p.get_subscription_count() >= 1 for p in js.values())  # generators,
                    and all(g.pub.get_subscription_count() >= 2 for g in generators)  # peer+exp
                    and all(p.get_subscription_count() >= 2  # generator + peer
                            for p in experiment.goal_pub.values()))
        k = 0
        while rclpy.ok(context=experiment_context) and k < 60:
            t = k * K
            last_clock[0] = k
            clock.publish(convert.clock_to_msg(t))
            for a in (1, 2):
                msg = convert.joint_state_to_msg(frames.joint_names(a), stamp=t)
                msg.position = [*PLATFORM.arms[f"arm{a}"].q_start.tolist(), 0.0]
                js[a].publish(msg)
            assert spin(lambda t=t: all(r and r[-1].stamp_ns == t for r in refs.values()))
            spin(lambda: False, limit_s=0.03)  # let the experiment's answers land
            k += 1
        # The motion starts at 0.05 s: the first sample at or after it is k = 4 (0.06 s); the
        # gripper at 0.1 s: k = 7 (0.105 s); the end at 0.6 s: k = 40 (0.6 s exactly).
        assert not rclpy.ok(context=experiment_context) and k == 41
        print(f"\nexperiment: goals at samples "
              f"{[g.stamp_ns / K for a in (1, 2) for g in goals[a]]}, gripper {gripper}, "
              f"ended after sample {k - 1} ({(k - 1) * K / 1e9:.3f} s); generators accepted "
              f"{[g.accepted for g in generators]}, refused {[g.refused for g in generators]}")
        assert gripper == [(7, 1.0)]
        for a in (1, 2):
            (goal,) = goals[a]
            assert goal.stamp_ns == 4 * K and goal.frame_id == frames.FULCRUM
            assert goal.joint_name == frames.tip_frame(a)
            (T_goal, t_goal), = goal.points
            T_hold = refs[a][0].pose
            np.testing.assert_allclose(T_goal[:3, :3],
                                       rotation_about_axis([0, 1, 0], 0.1) @ T_hold[:3, :3],
                                       atol=1e-9)
            assert np.linalg.norm(T_goal[:3, 3]) == pytest.approx(
                np.linalg.norm(T_hold[:3, 3]), abs=1e-12)  # same insertion
            assert t_goal == pytest.approx(0.4)
            # the generator's reference is the goal from its end at 0.06 + 0.4 = 0.46 s, i.e.
            # from sample k = 31 (0.465 s) on
            by_k = {r.stamp_ns // K: r.pose for r in refs[a]}
            np.testing.assert_allclose(by_k[31], T_goal, atol=1e-9)
            assert not np.allclose(by_k[30], T_goal, atol=1e-6)
        assert [g.accepted for g in generators] == [1, 1]
        reports = experiment.runner.reports
        assert sorted((r.arm, r.outcome, r.stamp_ns // K) for r in reports) == [
            (1, "reached", 31), (2, "reached", 31)]
    finally:
        graph.shutdown()
        exp_exec.shutdown()
        for n in (*generators, peer, experiment):
            n.destroy_node()


def test_the_executable_exits_0_when_the_scenario_is_complete(ros_context, tmp_path):
    path = tmp_path / "grip.yaml"
    path.write_text(yaml.safe_dump({"scenario": {"duration": 0.3},
                                    "actions": [{"time": 0.15, "gripper": 0.5}]}))
    proc = subprocess.Popen(
        [sys.executable, "-m", "spas_control.nodes.experiment", "--ros-args",
         "-p", f"plan_file:={path}", "-p", "use_sim_time:=true"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    peer = Node("clock_peer", context=ros_context)
    profile = qos.profile_for(topics.ROLE_SENSOR, "lockstep")
    clock = peer.create_publisher(message_class(topics.CLOCK_TYPE), topics.CLOCK, profile)
    closures = []
    for a in (1, 2):
        peer.create_subscription(message_class(topics.FLOAT64_TYPE), topics.gripper_command(a),
                                 lambda m, a=a: closures.append((a, m.data)),
                                 qos.profile_for(topics.ROLE_COMMAND, "lockstep"))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(peer)
    try:
        end = time.monotonic() + 30.0  # a guard against a hang, not a timing assertion
        while clock.get_subscription_count() < 1 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        k = 0
        while proc.poll() is None and time.monotonic() < end:
            clock.publish(convert.clock_to_msg(min(k, 25) * K))  # then holds at 0.375 s
            executor.spin_once(timeout_sec=0.02)
            k += 1
        out = proc.communicate(timeout=10)[0]
        for _ in range(10):
            executor.spin_once(timeout_sec=0.01)
        tail = [line for line in out.splitlines() if "complete" in line]
        print(f"\nexperiment process exit code {proc.returncode}: {tail}; gripper {closures}")
        assert proc.returncode == 0
        assert any("scenario complete at t = 0.300 s" in line for line in tail)
        assert sorted(closures) == [(1, 0.5), (2, 0.5)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        executor.shutdown()
        peer.destroy_node()


@pytest.mark.parametrize("overrides, match", [
    ([], "parameter 'plan_file': required"),
    ([Parameter("plan_file", value="/nonexistent/run.yaml")],
     "parameter 'plan_file': plan file /nonexistent/run.yaml: cannot read"),
])
def test_a_missing_plan_stops_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        Experiment(context=ros_context, parameter_overrides=overrides)


def test_a_bad_plan_names_the_key(ros_context, tmp_path):
    path = tmp_path / "bad.yaml"
    bad = {"scenario": {"duration": 1.0, "motion": {"axis": [0, 1, 0], "angle": math.pi / 6}}}
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match=r"bad.yaml: scenario.motion.duration: required"):
        Experiment(context=ros_context,
                   parameter_overrides=[Parameter("plan_file", value=str(path))])
