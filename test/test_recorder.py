"""The recorder on a real rclpy graph: what a publisher sends is what two independent readers of the
bag decode — rosbags (our analysis) and the MCAP project's own `mcap_ros2` — field by field, with
simulated-time timestamps (header stamps; the latest /clock for a message without one); the
metadata carries the Jazzy type hashes the publishers announce on the graph; and a recorder
process stopped by SIGINT or SIGTERM leaves a finalised bag with every message it was sent.
"""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap_ros2.reader import read_ros2_messages
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.analysis.bag import command_latency_topic, read_bag
from spas_control.nodes.recorder import Recorder
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError

pytestmark = pytest.mark.graph

GUARD_S = 10.0  # bound on each wait so a failure fails instead of hanging; not a timing claim
N_SAMPLES = 40
PERIOD_NS = 15_000_000
GRIPPER_AT = 25  # the gripper command is sent after sample 25's /clock reached the recorder
FULCRUM = np.array([0.433, 0.0634, -0.4153])


def spin_until(executor, done, limit_s=GUARD_S):
    end = time.monotonic() + limit_s
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    return done()


class Source(Node):
    """Publishes a lockstep-like stream on a few contract topics, with the contract's QoS."""

    TOPICS = (topics.CLOCK, topics.joint_states(1), topics.wrench(1), topics.FULCRUM_ESTIMATE,
              topics.tissue_state(1), topics.gripper_command(1), topics.trajectory_goal(1),
              topics.DIAGNOSTICS, topics.joint_command(1), topics.sim_applied_command(1))

    def __init__(self, mode="lockstep", **kwargs):
        super().__init__("source", **kwargs)
        self.pubs = {}
        for name in self.TOPICS:
            spec = topics.find_topic(name)
            self.pubs[name] = self.create_publisher(message_class(spec.type), name,
                                                    qos.profile_for(spec.role, mode))

    def sample(self, k: int) -> dict:
        """The messages of sample k (values depend on k so that every one is distinct)."""
        t = k * PERIOD_NS
        q = np.linspace(-0.3, 0.3, 7) + 0.001 * k
        return {
            topics.CLOCK: convert.clock_to_msg(t),
            topics.joint_states(1): convert.joint_state_to_msg(
                frames.joint_names(1), q, 0.01 * q, -q, t),
            topics.wrench(1): convert.wrench_to_msg(
                [0.1 * k, -0.2, 9.81, 0.01, -0.02 * k, 0.003], frames.ft_sensor_frame(1), t),
            topics.FULCRUM_ESTIMATE: convert.pose_with_covariance_to_msg(
                FULCRUM + [1e-4 * k, 0.0, 0.0], np.diag([1e-6, 2e-6, 3e-6]) * (k + 1),
                frames.WORLD, t),
            topics.tissue_state(1): convert.tissue_state_to_msg(
                k % 4, np.roll([0.7, 0.1, 0.1, 0.1], k % 4), t),
            topics.joint_command(1): convert.joint_state_to_msg(
                frames.arm_joint_names(1), np.zeros(6), np.full(6, 0.01 * k), np.zeros(6), t),
        }


def test_bag_reads_the_same_in_rosbags_and_mcap_as_was_published(ros_context, tmp_path):
    out = tmp_path / "bag"
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("scenario: {name: recorder_test, mode: lockstep}\n")
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter("output_dir", value=str(out)), Parameter("scenario_file", value=str(scenario))])
    source = Source(context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    assert spin_until(executor, lambda: all(p.get_subscription_count() > 0
                                            for p in source.pubs.values()))
    hashes = {name: str(source.get_publishers_info_by_topic(name)[0].topic_type_hash)
              for name in source.TOPICS}
    sent = {name: [] for name in source.TOPICS}
    for k in range(N_SAMPLES):
        for name, msg in source.sample(k).items():
            source.pubs[name].publish(msg)
            sent[name].append(msg)
        if k == 3:  # a goal with a zero stamp ("start on receipt") after /clock 3 is in
            assert spin_until(executor, lambda: recorder.sim_time_ns == 3 * PERIOD_NS)
            goal = convert.trajectory_to_msg([(np.eye(4), 0.5)], frames.tip_frame(1))
            source.pubs[topics.trajectory_goal(1)].publish(goal)
            sent[topics.trajectory_goal(1)].append(goal)
            diag = convert.diagnostics_to_msg([convert.DiagnosticEntry(
                "sim_bridge: loop", 0, "lockstep", {"deadline_misses": "0"})], 3 * PERIOD_NS)
            source.pubs[topics.DIAGNOSTICS].publish(diag)
            sent[topics.DIAGNOSTICS].append(diag)
            # Sample 0's message taken after /clock 3 (as a cycle's applied command can be):
            # its zero stamp is sample 0's, not "on receipt".
            late = convert.joint_state_to_msg(frames.arm_joint_names(1), velocity=np.ones(6),
                                              stamp=0)
            source.pubs[topics.sim_applied_command(1)].publish(late)
            sent[topics.sim_applied_command(1)].append(late)
        if k == GRIPPER_AT:
            assert spin_until(executor, lambda: recorder.sim_time_ns == GRIPPER_AT * PERIOD_NS)
            msg = convert.gripper_command_to_msg(1.0)
            source.pubs[topics.gripper_command(1)].publish(msg)
            sent[topics.gripper_command(1)].append(msg)
        for _ in range(3):
            executor.spin_once(timeout_sec=0.005)
    expected = sum(len(v) for v in sent.values())
    latency_ids = {c.id for c in recorder.latency_conns.values()}
    assert spin_until(executor, lambda: sum(
        n for i, n in recorder.writer.counts.items() if i not in latency_ids) >= expected)
    recorder.destroy_node()
    source.destroy_node()

    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    bag_hash = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
                for t in meta["topics_with_message_count"]}
    for name in source.TOPICS:
        assert counts[name] == len(sent[name]), name  # reliable: nothing dropped
        assert bag_hash[name] == hashes[name], name  # the definitions are the graph's types
    assert yaml.safe_load(meta["custom_data"]["spas.scenario"])["scenario"]["name"] == \
        "recorder_test"
    assert (out / "scenario.yaml").read_text() == scenario.read_text()

    # Reader 1: the MCAP project's ROS 2 decoder (knows nothing of rosbags or spas).
    mcap_msgs = {}
    for m in read_ros2_messages(str(out / "bag.mcap")):
        mcap_msgs.setdefault(m.channel.topic, []).append((m.log_time_ns, m.ros_msg))
    # Reader 2: rosbags, through our analysis reader.
    bag = read_bag(out)

    clock_log = [t for t, _ in mcap_msgs[topics.CLOCK]]
    assert clock_log == [k * PERIOD_NS for k in range(N_SAMPLES)]  # /clock by its own value
    js = bag.topics[topics.joint_states(1)]
    for (log_ns, m), msg, k in zip(mcap_msgs[topics.joint_states(1)], sent[topics.joint_states(1)],
                                   range(N_SAMPLES)):
        assert log_ns == k * PERIOD_NS == js.stamp_ns[k]  # header stamp = bag timestamp
        assert list(m.name) == list(msg.name) == list(js.names)
        for field in ("position", "velocity", "effort"):
            assert list(getattr(m, field)) == list(getattr(msg, field)) == \
                js.values[field][k].tolist()
    wrench = bag.topics[topics.wrench(1)].values["wrench"]
    for (_log, m), msg, row in zip(mcap_msgs[topics.wrench(1)], sent[topics.wrench(1)], wrench):
        values = [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                  m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
        assert values == convert.wrench_from_msg(msg).wrench.tolist() == row.tolist()
        assert m.header.frame_id == frames.ft_sensor_frame(1)
    estimate = bag.topics[topics.FULCRUM_ESTIMATE]
    for (_log, m), msg, k in zip(mcap_msgs[topics.FULCRUM_ESTIMATE],
                                 sent[topics.FULCRUM_ESTIMATE], range(N_SAMPLES)):
        p = m.pose.pose.position
        assert [p.x, p.y, p.z] == estimate.values["position"][k].tolist() == \
            convert.pose_with_covariance_from_msg(msg).mean.tolist()
        assert list(m.pose.covariance) == list(msg.pose.covariance)
        assert np.array_equal(estimate.values["covariance"][k],
                              np.asarray(msg.pose.covariance).reshape(6, 6)[:3, :3])
    state = bag.topics[topics.tissue_state(1)]
    for (_log, m), msg, k in zip(mcap_msgs[topics.tissue_state(1)], sent[topics.tissue_state(1)],
                                 range(N_SAMPLES)):
        assert list(m.effort) == list(msg.effort) == state.values["effort"][k].tolist()
        assert int(np.argmax(state.values["velocity"][k])) == k % 4
    # Unstamped messages and a goal's zero stamp: the latest /clock at receipt (simulated
    # time).
    [(gripper_log, gripper)] = mcap_msgs[topics.gripper_command(1)]
    assert gripper.data == 1.0 and gripper_log == GRIPPER_AT * PERIOD_NS
    [(goal_log, goal)] = mcap_msgs[topics.trajectory_goal(1)]
    assert goal_log == 3 * PERIOD_NS and goal.header.stamp.sec == 0
    assert bag.topics[topics.trajectory_goal(1)].values["end_ns"].tolist() == \
        [3 * PERIOD_NS + 500_000_000]
    [(late_log, late)] = mcap_msgs[topics.sim_applied_command(1)]
    assert late_log == 0 and bag.topics[topics.sim_applied_command(1)].stamp_ns.tolist() == [0]
    [(_log, diag)] = mcap_msgs[topics.DIAGNOSTICS]
    assert diag.status[0].name == "sim_bridge: loop"
    assert diag.status[0].values[0].value == "0"
    # The recorder's own latency channel: at most one record per command whose sample's /clock
    # it had already received (here both are sent at once, so not necessarily every one), s.
    latency = bag.topics[command_latency_topic(1)]
    assert 1 <= len(latency) <= N_SAMPLES
    assert set(latency.stamp_ns.tolist()) <= {k * PERIOD_NS for k in range(N_SAMPLES)}
    assert latency.names == ("latency",) and np.all(latency.values["position"] >= 0)
    assert len(bag.topics[command_latency_topic(2)]) == 0  # arm 2 sent no command


def test_a_recorder_matched_after_the_first_lockstep_messages_still_records_them(
        ros_context, tmp_path):
    """Lockstep QoS is transient local (spas_msgs_py.qos): a writer whose match with the
    recorder comes late (seen under load: a controller's first 7-13 commands) sends it the
    samples it published before, so the bag is whole from sample 0."""
    source = Source(context=ros_context)
    early = [source.sample(k) for k in range(5)]
    for msgs in early:  # no recorder yet: nobody matched
        source.pubs[topics.joint_command(1)].publish(msgs[topics.joint_command(1)])
    out = tmp_path / "bag"
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter("output_dir", value=str(out)),
        Parameter("topics", value=[topics.joint_command(1)])])
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    assert spin_until(executor, lambda: recorder.received[topics.joint_command(1)] >= 5)
    recorder.destroy_node()
    source.destroy_node()
    stamps = read_bag(out).get(topics.joint_command(1)).stamp_ns
    assert stamps.tolist() == [k * PERIOD_NS for k in range(5)]


def test_refuses_an_existing_bag_and_unknown_topics(ros_context, tmp_path):
    (tmp_path / "old").mkdir()
    with pytest.raises(ConfigError, match="output_dir.*exists already"):
        Recorder(context=ros_context,
                 parameter_overrides=[Parameter("output_dir", value=str(tmp_path / "old"))])
    with pytest.raises(ConfigError, match="topics.*'/no/such/topic'"):
        Recorder(context=ros_context, parameter_overrides=[
            Parameter("output_dir", value=str(tmp_path / "new")),
            Parameter("topics", value=["/clock", "/no/such/topic"])])
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_a_finalised_bag_with_every_message(ros_context, tmp_path, signum):
    out = tmp_path / "bag"
    proc = subprocess.Popen(
        [sys.executable, "-m", "spas_control.nodes.recorder", "--ros-args",
         "-p", f"output_dir:={out}", "-p", "mode:=lockstep",
         "-p", f"topics:=[{topics.CLOCK},{topics.wrench(1)}]"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        source = Source(context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(source)
        pubs = [source.pubs[topics.CLOCK], source.pubs[topics.wrench(1)]]
        assert spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in pubs),
                          limit_s=30.0), "the recorder never subscribed"
        # Our publishers see its subscriptions; give its side of discovery time to see ours
        # (a volatile reader drops what a writer sent before the reader knew the writer).
        spin_until(executor, lambda: False, limit_s=1.0)
        for k in range(N_SAMPLES):
            messages = source.sample(k)
            for p in pubs:
                p.publish(messages[p.topic_name])
            executor.spin_once(timeout_sec=0.002)
        spin_until(executor, lambda: False, limit_s=0.5)  # let reliable delivery finish
        proc.send_signal(signum)
        output, _ = proc.communicate(timeout=GUARD_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, output
    assert "bag closed" in output
    bag = read_bag(out)
    assert len(bag.topics[topics.wrench(1)]) == N_SAMPLES
    assert bag.topics[topics.CLOCK].stamp_ns.tolist() == [k * PERIOD_NS for k in range(N_SAMPLES)]
    mcap_count = sum(1 for _ in read_ros2_messages(str(out / "bag.mcap")))
    assert mcap_count == 2 * N_SAMPLES  # the MCAP summary and index were written
