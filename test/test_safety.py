"""The protective stop's rules (spas_control.safety) and the fault plans (spas_control.faults),
with numbers a reader can check: the ATI Gamma SI-65-5's 65 N / 5 N*m rating, a 3-sample burst,
a 150 ms stream timeout."""

import math

import numpy as np
import pytest

from spas_control import faults as fl
from spas_control.safety import (
    Cause,
    ProtectiveStop,
    StreamWatch,
    joint_fault,
    wrench_fault,
)


def test_a_wrench_within_the_rating_is_usable_and_beyond_it_is_not():
    assert wrench_fault([64.9, -64.9, 0.0, 4.99, -4.99, 0.0]) is None
    assert "65.1 N beyond the rated 65 N" in wrench_fault([0.0, 65.1, 0.0, 0.0, 0.0, 0.0])
    assert "5.01 N*m beyond the rated 5 N*m" in wrench_fault([0.0, 0.0, 0.0, 0.0, 0.0, -5.01])
    assert wrench_fault([math.nan, 0, 0, 0, 0, 0]) == "non-finite force.x"
    assert wrench_fault([0, 0, 0, 0, math.inf, -math.inf]) == "non-finite torque.y, torque.z"
    assert "shape" in wrench_fault([0.0] * 5)


def test_joint_limits_with_a_margin():
    lo, hi = np.full(6, -1.0), np.full(6, 1.0)
    assert joint_fault(np.zeros(6), lo, hi) is None
    assert joint_fault(np.full(6, 0.95), lo, hi, margin_rad=0.1).startswith("joint 1 at 0.9500")
    q = np.zeros(6)
    q[3] = -1.2
    assert joint_fault(q, lo, hi) == "joint 4 at -1.2000 rad outside [-1.0000, 1.0000] rad"
    q[4] = math.inf
    assert "non-finite joint position(s) [4]" == joint_fault(q, lo, hi)


def test_a_stream_behind_the_newest_sample_and_a_stopped_clock_are_silent():
    w = StreamWatch(timeout_ns=150_000_000, clock_timeout_s=0.3)
    for k in range(11):  # 11 samples of 15 ms: 0 ... 150 ms
        w.clock(k * 15_000_000, wall_s=k * 0.015)
        w.saw("/arm1/joint_states", k * 15_000_000)
        if k == 0:
            w.saw("/arm1/joint_command", 0)
    assert w.silent(wall_s=0.16) == []  # the command is exactly 150 ms behind: not yet
    w.clock(165_000_000, wall_s=0.165)
    w.saw("/arm1/joint_states", 165_000_000)
    assert w.silent(wall_s=0.17) == [("/arm1/joint_command",
                                      "165 ms behind the newest sample (0.165 s)")]
    w.saw("/arm1/joint_command", 165_000_000)
    assert w.silent(wall_s=0.40) == []  # the clock advanced 0.235 s ago: fine
    w.clock(165_000_000, wall_s=0.5)  # a repeated value does not count as advancing
    assert w.silent(wall_s=0.47)[0][0] == "/clock"
    assert "not advanced for 305 ms wall (stuck at 0.165 s)" in w.silent(wall_s=0.47)[0][1]


def test_a_wall_clock_decision_is_stamped_after_the_newest_sample_by_at_most_a_cycle():
    """The 2160 ms case of a fault matrix: the liveness timer decides 4 ms after /clock 2160
    arrived; the bridge had already published 2175 and applied zero from 2190."""
    from spas_control.analysis.faults import applies_within_one_cycle

    ms = 1_000_000
    w = StreamWatch(timeout_ns=150 * ms, clock_timeout_s=0.3)
    assert w.sim_time_at(1.0, 15 * ms) == 0  # no /clock yet
    w.clock(2160 * ms, wall_s=10.0)
    decided = w.sim_time_at(10.004, 15 * ms)
    assert decided == 2164 * ms
    # stamped with the sample itself it read one cycle early; as decided, it is within one
    assert not applies_within_one_cycle(2160 * ms, 2190 * ms, 15 * ms)
    assert applies_within_one_cycle(decided, 2190 * ms, 15 * ms)
    # a stuck /clock: nothing says simulated time went further than one cycle
    assert w.sim_time_at(10.4, 15 * ms) == 2175 * ms
    assert w.sim_time_at(9.0, 15 * ms) == 2160 * ms  # never before the newest sample


def test_the_stop_latches_and_a_reset_is_refused_while_the_cause_is_present():
    stop = ProtectiveStop()
    cause = Cause("force_limit", "/arm1/ft_sensor/wrench", "|F| = 12.00 N above the limit 10 N")
    assert stop.reset([]) == (True, "no protective stop active")
    assert stop.trip(cause, 2_000_000_000) and stop.active and stop.since_ns == 2_000_000_000
    later = Cause("burst", "/arm2/joint_states", "3 consecutive invalid samples")
    assert not stop.trip(later, 2_015_000_000)  # the first cause is kept
    assert stop.cause is cause and stop.trips == 2
    granted, message = stop.reset([cause])
    assert not granted and stop.active
    assert message == ("refused: cause still present: force_limit (/arm1/ft_sensor/wrench): "
                       "|F| = 12.00 N above the limit 10 N")
    granted, message = stop.reset([])
    assert granted and not stop.active and stop.resets == 1
    assert message.startswith("protective stop cleared (was force_limit")


# -- fault plans ----------------------------------------------------------------------------


def test_fault_plans_parse_with_defaults_and_relay_what_they_corrupt():
    faults = fl.parse_faults([
        {"time": 2.0, "kind": "nan_wrench", "arm": 1, "duration": 0.15},
        {"time": 2.0, "kind": "spike_wrench", "arm": 2, "duration": 0.1},
        {"time": 1.0, "kind": "drop", "topic": "/arm1/joint_command", "duration": 0.5},
        {"time": 1.0, "kind": "freeze_clock", "duration": 0.5},
        {"time": 3.0, "kind": "kill", "node": "arm1/force_position_controller"},
        {"time": 3.0, "kind": "fulcrum_shift", "offset": [0.04, 0, 0]},
    ], arm_count=2, duration_s=3.5)
    assert faults[1].force_n == 100.0 and faults[4].relayed_topic is None
    assert fl.relayed_topics(faults) == ["/arm1/ft_sensor/wrench_raw", "/arm1/joint_command",
                                         "/arm2/ft_sensor/wrench_raw", "/clock"]
    assert fl.relay_input("/clock") == "/_faults/clock"
    nan = faults[0]
    assert not nan.active(1.999) and nan.active(2.0) and nan.active(2.149)
    assert not nan.active(2.15)
    assert fl.Fault("freeze_clock", 1.0).active(100.0)  # duration 0: to the end
    assert fl.corrupt_wrench(faults[1], [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]) == [100.0, 2.0, 3.0,
                                                                             0.1, 0.2, 0.3]
    assert all(math.isnan(v) for v in fl.corrupt_wrench(nan, [0.0] * 6)[:3])
    assert faults[5].describe() == "fulcrum_shift by [40.0, 0.0, 0.0] mm at 3 s"


@pytest.mark.parametrize("item, message", [
    ({"time": 1.0, "kind": "melt"}, "faults[0].kind: expected one of nan_wrench"),
    ({"kind": "nan_wrench", "arm": 1}, "faults[0].time: missing"),
    ({"time": 4.0, "kind": "nan_wrench", "arm": 1}, "not before the end of the run (3.5 s)"),
    ({"time": 1.0, "kind": "nan_wrench", "arm": 3}, "faults[0].arm: expected an arm 1..2"),
    ({"time": 1.0, "kind": "nan_wrench", "arm": 1, "topic": "/x"}, "unknown key(s) ['topic']"),
    ({"time": 1.0, "kind": "drop", "topic": "/nope"}, "faults[0].topic: expected a topic"),
    ({"time": 1.0, "kind": "kill", "node": "arm1/nothing"}, "faults[0].node: expected a node"),
    ({"time": 1.0, "kind": "signal", "signal": "SIGKILL"}, "faults[0].signal: expected one of"),
    ({"time": 1.0, "kind": "delay", "topic": "/clock"}, "faults[0].delay_s: expected a finite"),
    ({"time": -1.0, "kind": "freeze_clock"}, "faults[0].time: expected >= 0"),
    ({"time": 1.0, "kind": "fulcrum_shift", "offset": [0, 0]}, "faults[0].offset: expected"),
])
def test_a_bad_fault_plan_names_the_entry_and_key(item, message):
    with pytest.raises(ValueError) as err:
        fl.parse_faults([item], arm_count=2, duration_s=3.5, topics={"/clock", "/arm1/x"},
                        nodes={"sim_bridge", "arm1/force_position_controller"})
    assert message in str(err.value)


# -- configuration errors: one line naming the file and key, exit 2 ----------


def _launch_refuses(tmp_path, capsys, args):
    from spas_control.launch import cli

    run_dir = tmp_path / "run"
    code = cli.main([*args, "--run-dir", str(run_dir)])
    err = capsys.readouterr().err.strip()
    print(f"exit {code}: {err}")
    assert code == 2 and not run_dir.exists() and len(err.splitlines()) == 1
    return err


def test_malformed_yaml_unknown_keys_wrong_types_and_ranges_exit_2_naming_file_and_key(
        tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: {duration: 2.0\ncontroller: [\n")
    assert _launch_refuses(tmp_path, capsys, [str(bad)]).startswith(f"spas-launch: {bad}: ")
    err = _launch_refuses(tmp_path, capsys, ["exp4", "--set", "safety.force_limt_n=5.0"])
    assert "safety.force_limt_n: unknown key" in err and "safety.force_limit_n" in err
    err = _launch_refuses(tmp_path, capsys, ["exp4", "--set", "safety.force_limit_n=strong"])
    assert "safety.force_limit_n" in err and "strong" in err
    err = _launch_refuses(tmp_path, capsys, ["exp4", "--set", "safety.force_limit_n=-1.0"])
    assert "safety.force_limit_n" in err and "-1.0" in err
    err = _launch_refuses(tmp_path, capsys, [
        "exp4", "--set", "faults=[{time: 1.0, kind: nan_wrench, arm: 7}]"])
    assert "faults[0].arm: expected an arm 1..2, got 7" in err


def test_a_missing_urdf_is_a_configuration_error_naming_the_platform_file_and_key(tmp_path):
    import yaml

    from spas_control.params import ConfigurationError
    from spas_description.platform import load_platform
    from spas_msgs_py.paths import config_path

    data = yaml.safe_load(config_path("platform.yaml").read_text())
    data["arms"]["arm2"]["urdf"] = "arm9.urdf"
    path = tmp_path / "platform.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigurationError) as err:
        load_platform(path)
    assert str(err.value).startswith(f"{path}: arms.arm2.urdf: 'arm9.urdf' not found")


def test_the_fault_row_timeline_shows_each_applied_cycle_and_marks_a_missing_one():
    from types import SimpleNamespace

    from spas_control.analysis.faults import _timeline
    from spas_msgs_py import topics

    ms = 1_000_000
    stamps = np.array([2010, 2025, 2040, 2070, 2085]) * ms  # 2055 never reached the bag
    velocity = np.array([[0.5] * 6, [0.5] * 6, [0.4] * 6, [0.0] * 6, [0.0] * 6])
    data = SimpleNamespace(stamp_ns=stamps, values={"velocity": velocity})
    bag = SimpleNamespace(get=lambda t: data if t == topics.sim_applied_command(1) else None)
    text, gap = _timeline(bag, 1, 2025 * ms, 2085 * ms, 15 * ms)
    assert text == "2025:0.50 2040:0.40 (gap) 2070:0.00 2085:0.00" and gap
    text, gap = _timeline(bag, 1, 2070 * ms, 2085 * ms, 15 * ms)
    assert text == "2070:0.00 2085:0.00" and not gap
    assert _timeline(bag, 2, 0, 10**10, 15 * ms) == ("", False)


def test_an_arms_detection_is_the_latest_decision_it_did_not_move_on_from():
    from spas_control.analysis.faults import arm_detection

    ms = 1_000_000
    ctl = "arm1/force_position_controller"
    stale = (2070 * ms, ctl, "zero command (stale): wrench 60 ms old", 10)
    shutdown = (2433 * ms, ctl, "zero command (shutdown): the controller is stopping", 20)
    recovered = [(11, 2085 * ms, ctl)]  # the stale burst ended: the arm moved on
    # the one-off stale zero is not it; the shutdown decision, estimated 3 ms after the arm
    # already applied zero at 2430 ms, was not late: detection = safe
    assert arm_detection("arm1/", 2430 * ms, None, [stale, shutdown], recovered) == 2430 * ms
    # without the recovery the stale zero is the detection, and a 360 ms late stop shows
    assert arm_detection("arm1/", 2430 * ms, None, [stale], []) == 2070 * ms
    # a decision that is not followed by the safe state within a cycle stays the detection
    late = (2100 * ms, ctl, "zero command (shutdown): the controller is stopping", 30)
    assert arm_detection("arm1/", 2430 * ms, None, [stale, late], recovered) == 2100 * ms
    # the protective stop counts for every arm; another arm's bursts do not
    other = (2200 * ms, "arm2/force_position_controller", "zero command (stale): x", 40)
    assert arm_detection("arm1/", 2430 * ms, 2040 * ms, [other], []) == 2040 * ms


def test_a_zero_the_controller_moved_on_from_is_not_the_detection_and_samples_set_the_grid():
    from spas_control.analysis.faults import applies_within_one_cycle, arm_detection

    ms = 1_000_000
    ctl = "arm1/force_position_controller"
    stale = (2235 * ms, ctl, "zero command (stale): wrench 60 ms old", 5)
    # no "recovered" entry, but the controller commanded motion again at 2250..2295 ms
    moving = [2250 * ms, 2265 * ms, 2280 * ms, 2295 * ms]
    assert arm_detection("arm1/", 2325 * ms, None, [stale], [], moving) == 2325 * ms
    assert arm_detection("arm1/", 2325 * ms, None, [stale], [], []) == 2235 * ms
    # a decision on a sample: one cycle from its stamp
    assert applies_within_one_cycle(2040 * ms, 2055 * ms, 15 * ms)
    assert not applies_within_one_cycle(2040 * ms, 2070 * ms, 15 * ms)
    # between samples (a stopping controller at 2410.99 ms): from the next sample, 2415 ms
    assert applies_within_one_cycle(2410_990_613, 2430 * ms, 15 * ms)
    assert not applies_within_one_cycle(2410_990_613, 2445 * ms, 15 * ms)
