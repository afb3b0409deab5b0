"""The experiment plan (spas_control.experiment_plan): a scenario's motion and timed actions
become goals relative to each arm's reference and gripper commands, fired on the stamps of the
samples, and the run ends at scenario.duration. Numbers checkable by hand: the paper's motion
is π/6 about the fulcrum's Y axis in 1.5 s (section V.C)."""

import math

import numpy as np
import pytest

from spas_control.experiment_plan import (
    NS_PER_S,
    PlanRunner,
    load_plan,
    plan_from_scenario,
    seconds_to_ns,
)
from spas_control.geometry import rotation_about_axis
from spas_control.trajectory import fulcrum_tip_pose, insertion_depth

# A shaft tilted 0.3 rad from world -z about x (pointing into the body), tip 0.14 m deep.
R0 = rotation_about_axis([1, 0, 0], math.pi - 0.3)
T0 = fulcrum_tip_pose(R0, 0.14)
PAPER = {"scenario": {"duration": 5.0,
                      "motion": {"axis": [0, 1, 0], "angle": math.pi / 6, "duration": 1.5,
                                 "start": 0.5}}}
K = 15_000_000  # one 15 ms cycle, ns


def test_the_paper_motion_is_one_rotation_goal_per_arm_about_the_fulcrum_axis():
    plan = plan_from_scenario(PAPER, arms=(1, 2))
    assert [(a.arm, a.time_ns, a.source) for a in plan.actions] == [
        (1, 500_000_000, "scenario.motion"), (2, 500_000_000, "scenario.motion")]
    (T_goal, t), = plan.actions[0].goal_poses(T0)
    np.testing.assert_allclose(T_goal[:3, :3], rotation_about_axis([0, 1, 0], math.pi / 6) @ R0,
                               atol=1e-15)
    assert insertion_depth(T_goal) == pytest.approx(0.14, abs=1e-15)  # same insertion
    assert t == 1.5
    # the rotation is about an axis through the fulcrum: the tip stays 0.14 m from it
    assert np.linalg.norm(T_goal[:3, 3]) == pytest.approx(0.14, abs=1e-15)
    assert plan.duration_ns == 5 * NS_PER_S and plan.summary().startswith("5 s, arms [1, 2]")


def test_a_goal_of_several_points_chains_rotation_and_insertion_relative_to_the_reference():
    scenario = {"scenario": {"duration": 10}, "actions": [
        {"time": 1, "arm": 1, "goal": {"points": [
            {"insertion_delta": 0.02, "time": 1.0},                        # 20 mm deeper
            {"axis": [0, 0, 2], "angle": 0.5, "time": 2.5},                # turn about z
            {"insertion": 0.1, "axis": [0, 0, 1], "angle": -0.5, "time": 3.0}]}}]}
    (action,) = plan_from_scenario(scenario, arms=(1, 2)).actions
    poses = action.goal_poses(T0)
    depths = [round(insertion_depth(T), 15) for T, _ in poses]
    assert depths == [0.16, 0.16, 0.1] and [t for _, t in poses] == [1.0, 2.5, 3.0]
    np.testing.assert_allclose(poses[1][0][:3, :3], rotation_about_axis([0, 0, 1], 0.5) @ R0,
                               atol=1e-15)
    np.testing.assert_allclose(poses[2][0][:3, :3], R0, atol=1e-15)  # turned back
    assert action.duration_ns == 3 * NS_PER_S


def test_actions_fire_on_the_first_stamp_at_or_after_their_time():
    scenario = {"scenario": {"duration": 2.0}, "actions": [
        {"time": 0.5, "arm": "all", "gripper": 1.0},
        {"time": 0.1, "arm": 2, "goal": {"insertion_delta": -0.01, "duration": 0.3},
         "label": "withdraw"},
        {"time": 1.2, "arm": 1, "gripper": 0}]}
    runner = PlanRunner(plan_from_scenario(scenario, arms=(1, 2)))
    fired = []
    for k in range(140):  # 2.1 s of 15 ms samples
        t = k * K
        fired += [(k, "gripper", c.arm, c.closure) for c in runner.on_clock(t)]
        for arm in (1, 2):
            goals, _ = runner.on_reference(arm, t, T0)
            fired += [(k, "goal", g.arm, g.stamp_ns) for g in goals]
        if runner.finished(t):
            break
    # 0.1 s -> sample 7 (0.105 s); 0.5 s -> 34 (0.51 s); 1.2 s -> 80 (1.2 s exactly); end at
    # 2.0 s -> sample 134 (2.01 s): the first stamp at or after each time.
    assert fired == [(7, "goal", 2, 7 * K), (34, "gripper", 1, 1.0), (34, "gripper", 2, 1.0),
                     (80, "gripper", 1, 0.0)]
    assert k == 134 and runner.pending() == []
    assert runner.goals_sent == 1 and runner.gripper_sent == 3


def test_with_a_lead_a_goal_is_sent_early_stamped_with_its_start_sample():
    """lead 0.1 s, 15 ms cycle: the paper's motion due at 0.5 s is sent on sample 27 (0.405 s,
    the first with 0.405 + 0.1 >= 0.5) and stamped 0.51 s, the first sample at or after 0.5 s,
    so the generator starts it there however late the message arrives."""
    runner = PlanRunner(plan_from_scenario(PAPER, arms=(1,)), lead_s=0.1, period_s=0.015)
    sent = [(k, g.stamp_ns) for k in range(60) for g in runner.on_reference(1, k * K, T0)[0]]
    assert sent == [(27, 34 * K)]


def test_a_goal_waits_for_its_arm_reference_and_is_reported_reached_or_not():
    runner = PlanRunner(plan_from_scenario(PAPER, arms=(1, 2)), grace_s=0.5)
    start = seconds_to_ns(0.5)
    assert runner.on_clock(start) == []
    goals, _ = runner.on_reference(1, start, T0)
    assert [g.arm for g in goals] == [1] and [a.arm for a in runner.pending()] == [2]
    goal_pose = goals[0].points[-1][0]
    # arm 1's reference arrives at the goal 1.5 s later: reached; arm 2 only gets its goal at
    # 0.6 s and its reference never moves: not reached 0.5 s after its end (2.1 + 0.5 s).
    g2, _ = runner.on_reference(2, seconds_to_ns(0.6), T0)
    assert g2[0].stamp_ns == seconds_to_ns(0.6)
    _, early = runner.on_reference(1, start + seconds_to_ns(1.5) - K, goal_pose)
    _, on_time = runner.on_reference(1, start + seconds_to_ns(1.5), goal_pose)
    _, waiting = runner.on_reference(2, seconds_to_ns(2.6) - K, T0)
    _, late = runner.on_reference(2, seconds_to_ns(2.6), T0)
    assert early == [] and waiting == []
    assert [(r.arm, r.outcome) for r in on_time + late] == [(1, "reached"), (2, "not reached")]
    assert late[0].rotation_error_rad == pytest.approx(math.pi / 6, abs=1e-12)
    assert runner.open_goals() == []


def test_goals_of_one_arm_run_one_after_the_other():
    # The generator refuses a goal while a motion runs, so the next goal waits for the end of
    # the previous one: sent at 0 (ends at 1.005 s = 67 cycles), the second is due at 1.0 s
    # but fires at 1.005 s; a goal that starts before the previous one ends is refused.
    scenario = {"scenario": {"duration": 3}, "actions": [
        {"time": 0, "arm": 1, "goal": {"axis": [0, 1, 0], "angle": 0.1, "duration": 1.005}},
        {"time": 1.005, "arm": 1, "goal": {"axis": [0, 1, 0], "angle": -0.1, "duration": 1}}]}
    runner = PlanRunner(plan_from_scenario(scenario, arms=(1,)))
    sent = [k for k in range(100) if runner.on_reference(1, k * K, T0)[0]]
    assert sent == [0, 67]
    scenario["actions"][1]["time"] = 1.0
    with pytest.raises(ValueError, match=r"^actions\[1\].time: arm 1's goal at 1 s starts "
                                         r"before its goal of actions\[0\] ends at 1.005 s"):
        plan_from_scenario(scenario, arms=(1,))


def test_a_shorter_duration_drops_the_actions_after_the_new_end():
    plan = plan_from_scenario(PAPER, arms=(1, 2))
    short = plan.with_duration(0.4)
    assert short.duration_ns == 400_000_000 and short.actions == ()
    assert plan.dropped_by(short) == 2


def test_arms_default_to_sim_arm_count_and_a_file_loads(tmp_path):
    import yaml

    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump({**PAPER, "sim": {"arm_count": 3}, "controller": {"K_J": 5}}))
    plan = load_plan(path)
    assert plan.arms == (1, 2, 3) and len(plan.actions) == 3
    with pytest.raises(ValueError, match="plan file .*missing.yaml: cannot read"):
        load_plan(tmp_path / "missing.yaml")


@pytest.mark.parametrize("scenario, match", [
    ({"scenario": {}}, r"^scenario.duration: required"),
    ({"scenario": {"duration": 0}}, r"^scenario.duration: must be > 0"),
    ({"scenario": {"duration": 2, "motion": {"axis": [0, 1, 0], "angle": 1}}},
     r"^scenario.motion.duration: required"),
    ({"scenario": {"duration": 2, "motion": {"axis": [0, 0, 0], "angle": 1, "duration": 1}}},
     r"^scenario.motion.axis: a rotation axis must not be zero"),
    ({"scenario": {"duration": 2, "motion": {"axis": [0, 1, 0], "angle": 1, "duration": 1,
                                             "start": 2}}},
     r"^scenario.motion.start: 2 s is not before the end of the run"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 3, "gripper": 1}]},
     r"^actions\[0\].time: 3 s is not before the end"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "arm": 3, "gripper": 1}]},
     r"^actions\[0\].arm: arm 3 is not in this run's arms \[1, 2\]"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "gripper": 1.5}]},
     r"^actions\[0\].gripper: 1.5 is outside \[0, 1\]"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "gripper": 1, "goal": {}}]},
     r"^actions\[0\]: expected exactly one of goal or gripper"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "goal": {"angle": 0.1,
                                                                    "duration": 1}}]},
     r"^actions\[0\].goal.axis: required with a non-zero angle"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "goal": {"insertion": 0.1}}]},
     r"^actions\[0\].goal.duration: required"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "goal": {"tilt": 0.1,
                                                                    "duration": 1}}]},
     r"^actions\[0\].goal: unknown key\(s\) \['tilt'\]"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "goal": {"points": [
        {"insertion_delta": 0.01, "time": 1}, {"insertion_delta": 0.01, "time": 1}]}}]},
     r"^actions\[0\].goal.points\[1\].time: 1.0 s is not after the previous point's 1.0 s"),
    ({"scenario": {"duration": 2}, "actions": [{"time": 1, "goal": {
        "insertion": 0.1, "insertion_delta": 0.01, "duration": 1}}]},
     r"^actions\[0\].goal: give insertion \(absolute\) or insertion_delta, not both"),
    ({"scenario": {"duration": 2}, "actions": [{"time": True, "gripper": 1}]},
     r"^actions\[0\].time: expected a number, got True"),
])
def test_a_bad_plan_is_refused_naming_the_key(scenario, match):
    with pytest.raises(ValueError, match=match):
        plan_from_scenario(scenario, arms=(1, 2))
