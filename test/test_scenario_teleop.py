"""Scenarios with teleoperated arms (the `teleop:` section): which nodes run, what they are
given, and what is refused naming the key (docs/teleoperation.md)."""

import pytest
import yaml

from spas_control.launch.node_params import node_parameters
from spas_control.launch.node_table import producer
from spas_control.launch.scenario import load_scenario
from spas_control.launch.schema import ScenarioError
from spas_msgs_py import topics
from spas_msgs_py.paths import config_path


def nodes_of(scenario, tmp_path, overrides=()):
    scn = load_scenario(scenario, overrides)
    return scn, {n.fqn: n for n in node_parameters(scn, run_dir=tmp_path,
                                                   bag_dir=tmp_path / "bag")}


def test_a_teleoperated_arm_gets_a_teleoperation_node_and_a_virtual_master(tmp_path):
    scn, nodes = nodes_of("teleop_palpate", tmp_path)
    assert scn.teleop_arms == (2,)
    assert "/arm2/teleoperation" in nodes and "/arm2/trajectory_generator" not in nodes
    assert "/arm1/trajectory_generator" in nodes and "/arm1/teleoperation" not in nodes
    master = nodes["/master2/virtual_master"].parameters
    assert master["master"] == 2 and master["arm"] == 2 and master["mode"] == "lockstep"
    assert master["script_file"].endswith("config/teleop/palpate_master.yaml")
    teleop = nodes["/arm2/teleoperation"].parameters
    generator = nodes["/arm1/trajectory_generator"].parameters
    assert teleop["motion_scale"] == 0.3 and teleop["control_period_s"] == 0.015
    assert teleop["fulcrum_prior_m"] == generator["fulcrum_prior_m"]  # the same start pivot
    # the recorder adds arm 2's stamped teleoperation topics (not the unstamped Bool clutch)
    assert nodes["/recorder"].parameters["topics"] == [
        "all", "/arm2/tip/wrench_estimate", "/master2/pose", "/master2/buttons",
        "/master2/force_command"]
    assert producer(topics.trajectory_reference(2), 2, scn.teleop_arms) == ("teleoperation", 2)
    assert producer(topics.trajectory_reference(1), 2, scn.teleop_arms) == (
        "trajectory_generator", 1)


def test_both_arms_teleoperated_and_a_graph_without_teleoperation_is_unchanged(tmp_path):
    _, nodes = nodes_of("teleop_bimanual", tmp_path)
    assert {f"/arm{a}/teleoperation" for a in (1, 2)} | {
        f"/master{a}/virtual_master" for a in (1, 2)} <= set(nodes)
    assert not any(fqn.endswith("trajectory_generator") for fqn in nodes)
    _, plain = nodes_of("exp4", tmp_path)
    assert not any("teleop" in fqn or "master" in fqn for fqn in plain)
    assert "topics" not in plain["/recorder"].parameters  # the contract's table, as before
    assert len(topics.topic_table(2, [2])) == len(topics.topic_table(2)) + 5  # arm 2's teleop rows


def refused(overrides, scenario="teleop_palpate"):
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario, overrides)
    print(f"refused: {info.value}")
    return str(info.value)


def test_what_a_teleop_section_may_not_say_is_refused_naming_the_key(tmp_path):
    assert refused(["actions=[{time: 1.0, arm: 2, goal: {insertion_delta: 0.01, duration: "
                    "1.0}}]"]).startswith("--set: actions[0]: a goal for arm 2, which is "
                                          "teleoperated")
    assert refused(["actions=[{time: 1.0, arm: all, goal: {insertion_delta: 0.01, duration: "
                    "1.0}}]"]).startswith("--set: actions[0]: a goal for arm 2")
    assert "scenario.motion: a goal for arm 2" in refused(
        ["scenario.motion={axis: [0, 1, 0], angle: 0.1, duration: 1.0}"])
    assert refused(["teleop.motion_scal=0.5"]).startswith("--set: teleop.motion_scal: unknown "
                                                           "key (known: ")
    assert refused(["teleop.motion_scale=big"]).startswith(
        "--set: teleop.motion_scale: expected a number, got 'big'")
    assert refused(["teleop.arms=2"]).startswith("--set: teleop.arms: expected a list of arm")
    assert refused(["teleop.arms=[2, 3]"]).startswith(
        "--set: teleop.arms: expected distinct arms of 1..2, got [2, 3]")
    assert refused(["teleop.scripts.1=teleop/palpate_master.yaml"]).startswith(
        "--set: teleop.scripts.1: arm 1 is not teleoperated")
    assert "teleop.scripts.2: no such script 'nope.yaml'" in refused(
        ["teleop.scripts.2=nope.yaml"])
    assert "teleop.scripts.2: teleop/bimanual_master1.yaml drives master 1" in refused(
        ["teleop.scripts.2=teleop/bimanual_master1.yaml"])
    unscripted = yaml.safe_load(config_path("experiments/teleop_palpate.yaml").read_text())
    del unscripted["teleop"]["scripts"]
    assert "teleop.scripts: arm(s) [2] have no script: in lockstep" in refused([], unscripted)
    # in realtime a person may drive it (spas-teleop --keyboard): no virtual master then
    scn, nodes = nodes_of(unscripted, tmp_path, ["scenario.mode=realtime"])
    assert "/arm2/teleoperation" in nodes and not any("master" in fqn for fqn in nodes)
    _, nodes = nodes_of("teleop_palpate", tmp_path, ["scenario.mode=realtime",
                                                     "teleop.scripts=null"])
    assert "/arm2/teleoperation" in nodes and not any("master" in fqn for fqn in nodes)
    assert "teleop.scripts: expected a mapping" in refused(["teleop.scripts=[a.yaml]"])
    # a fault names the nodes this run has: arm 2's teleoperation, no longer its generator
    assert "got 'arm2/trajectory_generator'" in refused(
        ["faults=[{time: 1.0, kind: kill, node: arm2/trajectory_generator}]"])
    load_scenario("teleop_palpate", ["faults=[{time: 1.0, kind: kill, node: arm2/teleoperation}]"])


def test_a_bad_script_is_refused_naming_its_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("master: 2\nwaypoints: [{time: 0.0, position: [0, 0], clutch: true}]\n")
    text = refused([f"teleop.scripts.2={bad}"])
    assert text.startswith("--set: teleop.scripts.2: ") and "waypoints[0].position" in text
