"""The metrics (docs/ARCHITECTURE.md) on arrays a reader can check by hand, then end to end: a run
of the real sim_bridge and wrench compensators recorded by the recorder in a real graph, analysed
from the bag (JSON of the contract, Markdown, Figs. 9 and 10 as PNG).
"""

import json
import time

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.analysis import metrics, report
from spas_control.analysis.bag import read_bag
from spas_control.analysis.metrics import (
    detection_metrics,
    error_summary_mm,
    estimate_error_m,
    hold_start_ns,
    latency_percentiles_ms,
    peak,
    run_metrics,
    steady_mean,
)
from spas_control.tools import analyze

MS = 1_000_000
S = 1_000_000_000


# ----------------------------------------------------------------------------- arrays


def test_peak_and_steady_force_over_the_last_half_second():
    t = np.arange(11) * 100 * MS  # 0.0 ... 1.0 s
    F = np.stack([0.6 * t / S, 0.8 * t / S, 0 * t], axis=1)  # |F| = t (N per s)
    magnitude = metrics.magnitudes(F)
    assert np.allclose(magnitude, t / S)
    assert peak(magnitude) == pytest.approx(1.0)
    # t >= 0.5 s: 0.5, 0.6, ..., 1.0 -> mean 0.75 N
    assert steady_mean(t, magnitude, t_end_ns=1 * S) == pytest.approx(0.75)
    assert peak([]) is None
    assert steady_mean(t, magnitude, t_end_ns=-S) is None


def test_metrics_are_scored_up_to_the_scenarios_end_not_the_recordings():
    """A 3.5 s scenario recorded until 3.96 s (the graph steps on while the launcher stops it)
    is scored up to 3.5 s; a recording shorter than its scenario, or without one, up to its
    last sample. With |F| = t, the last 0.5 s of the scenario average 3.25 N, of the recording
    3.71 N."""
    scenario = {"scenario": {"duration": 3.5}}
    assert metrics.score_end_ns(scenario, 0, 3_960 * MS) == 3_500 * MS
    assert metrics.score_end_ns(scenario, 100 * MS, 3_960 * MS) == 3_600 * MS
    assert metrics.score_end_ns(scenario, 0, 2 * S) == 2 * S
    assert metrics.score_end_ns(None, 0, 3_960 * MS) == 3_960 * MS
    assert metrics.score_end_ns({"scenario": {"duration": "x"}}, 0, S) == S
    t = np.arange(0, 3_961, 15) * MS
    magnitude = t / S
    at_scenario_end = steady_mean(t, magnitude, metrics.score_end_ns(scenario, 0, t[-1]))
    assert at_scenario_end == pytest.approx(np.mean(magnitude[(t >= 3 * S) & (t <= 3_500 * MS)]))
    assert at_scenario_end == pytest.approx(3.25, abs=0.01)
    assert steady_mean(t, magnitude, t[-1]) == pytest.approx(3.71, abs=0.01)


def test_estimate_error_is_held_between_measurements_and_rms_is_over_the_hold():
    t_true = np.arange(11) * 100 * MS
    truth = np.zeros((11, 3))
    t_est = np.array([200, 600]) * MS
    estimate = np.array([[0.010, 0.0, 0.0], [0.0, 0.0, -0.002]])  # 10 mm, then 2 mm off
    t, error = estimate_error_m(t_true, truth, t_est, estimate)
    assert t.tolist() == (np.arange(2, 11) * 100 * MS).tolist()  # nothing scored before 0.2 s
    assert np.allclose(error, [0.010] * 4 + [0.002] * 5)
    summary = error_summary_mm(t, error, hold_start_ns=500 * MS)
    # hold = 0.5 s (10 mm) and 0.6 ... 1.0 s (5 x 2 mm): sqrt((100 + 5 * 4) / 6) = sqrt(20)
    assert summary["end"] == pytest.approx(2.0)
    assert summary["rms_hold"] == pytest.approx(np.sqrt(20.0))
    assert error_summary_mm([], [], 0) == {"end": None, "rms_hold": None}


def test_detection_metrics_of_a_late_onset_and_a_late_release():
    t = np.arange(10) * 15 * MS
    truth = np.array([0, 0, 1, 1, 1, 1, 0, 0, 0, 0], bool)
    pred = np.array([0, 0, 0, 1, 1, 1, 1, 1, 0, 0], bool)
    m = detection_metrics(t, truth, t, pred)
    # TP 3, FP 2, FN 1, TN 4
    assert m["accuracy"] == pytest.approx(0.7)
    assert m["precision"] == pytest.approx(0.6)
    assert m["recall"] == pytest.approx(0.75)
    assert m["f1"] == pytest.approx(2 * 0.6 * 0.75 / 1.35)
    assert m["onset_latency_ms"] == pytest.approx(15.0)  # touching one sample late
    assert m["release_latency_ms"] == pytest.approx(30.0)  # released two samples late


def test_detection_without_true_contact_has_only_accuracy():
    t = np.arange(4) * 15 * MS
    m = detection_metrics(t, np.zeros(4, bool), t, np.array([0, 1, 0, 0], bool))
    assert m == {"accuracy": 0.75, "precision": None, "recall": None, "f1": None,
                 "onset_latency_ms": None, "release_latency_ms": None}
    assert detection_metrics([], [], t, np.zeros(4, bool))["accuracy"] is None


def test_latency_percentiles_and_hold_start():
    latencies = np.arange(1, 101) / 1000.0  # 1 ... 100 ms
    assert latency_percentiles_ms(latencies) == pytest.approx({"p50": 50.5, "p99": 99.01})
    assert latency_percentiles_ms([]) == {"p50": None, "p99": None}
    scenario = {"scenario": {"motion": {"start": 0.5, "duration": 3.5}}}
    assert hold_start_ns([1 * S, 2 * S], scenario, 0) == 4 * S  # motion ends at 4.0 s
    assert hold_start_ns([1 * S, 2 * S], None, 0) == 2 * S
    assert hold_start_ns([], None, 123) == 123  # no motion: the whole run is the hold


def test_bad_input_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="values: contains NaN"):
        steady_mean([0, 1], [1.0, np.nan], 1)
    with pytest.raises(ValueError, match="t_ns: stamps must be integer ns"):
        steady_mean([0.0, 1.0], [1.0, 2.0], 1)
    with pytest.raises(ValueError, match="vectors: expected"):
        metrics.magnitudes(np.zeros((3, 2)))


# ----------------------------------------------------------------------------- end to end

OFFSETS_M = {1: np.array([0.003, 0.0, 0.0]), 2: np.array([0.0, 0.004, 0.0])}  # 3 mm, 4 mm
FUSED_OFFSET_M = np.array([0.0, 0.0, 0.005])  # 5 mm
GOAL_AT_NS, GOAL_DURATION_S = 300 * MS, 0.2  # the hold starts at 0.5 s
RUN_NS = 1 * S


class Answerer(Node):
    """Plays the rest of the stack with known outputs: per sample, each arm's fulcrum measurement
    and the fused estimate at fixed offsets from the true fulcrum, a 'not touching' tissue state,
    one goal, and the joint commands that let the bridge advance (arm 1 turns its base joint
    slowly so the port pushes on the instrument)."""

    def __init__(self, **kwargs):
        super().__init__("answerer", **kwargs)
        from spas_msgs_py import qos, topics
        from spas_msgs_py.msg_types import message_class

        def pub(name):
            spec = topics.find_topic(name)
            return self.create_publisher(message_class(spec.type), name,
                                         qos.profile_for(spec.role, "lockstep"))

        self.cmd = {a: pub(topics.joint_command(a)) for a in (1, 2)}
        self.meas = {a: pub(topics.fulcrum_measurement(a)) for a in (1, 2)}
        self.state = {a: pub(topics.tissue_state(a)) for a in (1, 2)}
        self.estimate = pub(topics.FULCRUM_ESTIMATE)
        self.goal = pub(topics.trajectory_goal(1))
        self.last_ns = -1
        self.create_subscription(message_class(topics.POINT_TYPE), topics.SIM_FULCRUM,
                                 self.on_truth, qos.profile_for(topics.ROLE_SENSOR, "lockstep"))

    def on_truth(self, msg):
        from spas_msgs_py import convert, frames

        truth = convert.point_from_msg(msg)
        t = truth.stamp_ns
        if t == self.last_ns:
            return  # a re-sent sample: answered already
        self.last_ns = t
        for a in (1, 2):
            self.meas[a].publish(convert.point_to_msg(truth.vector + OFFSETS_M[a], frames.WORLD,
                                                      t))
            self.state[a].publish(convert.tissue_state_to_msg(0, [1.0, 0.0, 0.0, 0.0], t))
        self.estimate.publish(convert.pose_with_covariance_to_msg(
            truth.vector + FUSED_OFFSET_M, np.eye(3) * 1e-6, frames.WORLD, t))
        if t == GOAL_AT_NS:
            T = np.eye(4)
            T[2, 3] = 0.12
            self.goal.publish(convert.trajectory_to_msg([(T, GOAL_DURATION_S)],
                                                        frames.tip_frame(1), stamp=t))
        for a in (1, 2):
            qdot = np.array([0.05 if a == 1 else 0.0, 0, 0, 0, 0, 0])
            self.cmd[a].publish(convert.joint_state_to_msg(
                frames.arm_joint_names(a), np.zeros(6), qdot, np.zeros(6), t))


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    """A 1 s lockstep run of bridge + compensators + answerer, recorded (module-scoped: one run
    for the end-to-end tests)."""
    import rclpy

    from spas_control.nodes.recorder import Recorder
    from spas_control.nodes.wrench_compensator import WrenchCompensator
    from spas_sim.bridge_node import SimBridge

    out = tmp_path_factory.mktemp("run") / "e2e_bag"
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []
    try:
        nodes.append(Recorder(context=context,
                              parameter_overrides=[Parameter("output_dir", value=str(out))]))
        nodes += [WrenchCompensator(context=context, namespace=f"/arm{a}",
                                    parameter_overrides=[Parameter("arm", value=a)])
                  for a in (1, 2)]
        answerer = Answerer(context=context)
        nodes.append(answerer)
        executor = SingleThreadedExecutor(context=context)
        for n in nodes:
            executor.add_node(n)
        guard = time.monotonic() + 10.0  # against a hang; not a timing claim
        while answerer.estimate.get_subscription_count() == 0 and time.monotonic() < guard:
            executor.spin_once(timeout_sec=0.05)
        bridge = SimBridge(context=context, parameter_overrides=[
            Parameter("diagnostics_period_s", value=0.05)])
        nodes.append(bridge)
        executor.add_node(bridge)
        guard = time.monotonic() + 60.0
        while answerer.last_ns < RUN_NS and time.monotonic() < guard:
            executor.spin_once(timeout_sec=0.05)
        assert answerer.last_ns >= RUN_NS, "the lockstep run did not reach 1 s"
        for _ in range(20):
            executor.spin_once(timeout_sec=0.01)
    finally:
        for n in reversed(nodes):
            n.destroy_node()  # the recorder's closes the bag
        rclpy.try_shutdown(context=context)
    return out


def test_recorded_run_metrics_have_the_contract_shape_and_the_known_errors(recorded_run):
    result = run_metrics(read_bag(recorded_run))
    m = result.metrics
    assert set(m) == {"bag", "scenario", "sim_duration_s", "truncated", "arms", "fused", "loop",
                      "safety", "teleop"}
    assert m["teleop"] is None  # no teleoperated arm in this graph
    assert m["truncated"] is None
    assert m["safety"] == {"stops": None, "deadline_misses": 0}  # no monitor in this graph
    assert set(m["arms"]) == {"arm1", "arm2"}
    for arm in m["arms"].values():
        assert set(arm) == {"peak_force_n", "steady_force_n", "est_error_mm", "tissue",
                            "pivot_error_mm"}
        assert arm["pivot_error_mm"] == {"end": None, "rms_hold": None}  # no port body
        assert set(arm["peak_force_n"]) == set(arm["steady_force_n"]) == {"true", "sensor"}
        assert set(arm["est_error_mm"]) == {"end", "rms_hold"}
        assert set(arm["tissue"]) == {"accuracy", "precision", "recall", "f1",
                                      "onset_latency_ms", "release_latency_ms"}
    assert result.hold_start_ns == GOAL_AT_NS + round(GOAL_DURATION_S * S)  # from the goal
    # Known offsets: 3 mm and 4 mm per arm, 5 mm fused, at the end and over the hold.
    for name, mm in (("arm1", 3.0), ("arm2", 4.0)):
        assert m["arms"][name]["est_error_mm"]["end"] == pytest.approx(mm, abs=1e-9)
        assert m["arms"][name]["est_error_mm"]["rms_hold"] == pytest.approx(mm, abs=1e-9)
    assert m["fused"]["est_error_mm"]["end"] == pytest.approx(5.0, abs=1e-9)
    # No tissue contact in this run, a detector that never touched: only accuracy applies.
    assert m["arms"]["arm1"]["tissue"] == {"accuracy": 1.0, "precision": None, "recall": None,
                                           "f1": None, "onset_latency_ms": None,
                                           "release_latency_ms": None}
    assert m["loop"]["deadline_misses"] == 0  # lockstep never misses a deadline
    assert m["loop"]["latency_ms"] == {"p50": None, "p99": None}  # null in lockstep
    assert m["loop"]["cycles"] == round(m["sim_duration_s"] / 0.015) + 1  # samples 0 ... end
    assert m["sim_duration_s"] >= 1.0
    # Peak true force, recomputed from the MCAP reader's decoding of the same bag.
    forces = [np.linalg.norm([r.ros_msg.vector.x, r.ros_msg.vector.y, r.ros_msg.vector.z])
              for r in read_ros2_messages(str(recorded_run / "e2e_bag.mcap"),
                                          topics=["/sim/arm1/abdominal_force"])]
    assert m["arms"]["arm1"]["peak_force_n"]["true"] == pytest.approx(max(forces), rel=1e-12)
    assert m["arms"]["arm1"]["peak_force_n"]["true"] > 0.1  # the slow turn loads the port
    print(f"\n1 s lockstep run: arm1 peak |F| true {m['arms']['arm1']['peak_force_n']['true']:.3f}"
          f" N, sensor {m['arms']['arm1']['peak_force_n']['sensor']:.3f} N; "
          f"{m['loop']['cycles']} cycles")


def test_realtime_latency_comes_from_the_recorders_channels(recorded_run):
    bag = read_bag(recorded_run)
    bag.custom_data["spas.mode"] = "realtime"  # the same bag, read as a realtime run
    latency = run_metrics(bag).metrics["loop"]["latency_ms"]
    assert 0 <= latency["p50"] <= latency["p99"]
    per_arm = [len(bag.topics[f"/recorder/arm{a}/command_latency"]) for a in (1, 2)]
    assert all(0 < n <= len(bag.topics["/clock"]) for n in per_arm)
    print(f"\nin-process lockstep run: sample -> command p50 {latency['p50']:.3f} ms, p99 "
          f"{latency['p99']:.3f} ms over {per_arm} commands")


def test_spas_analyze_prints_json_and_markdown_and_writes_the_figures(recorded_run, tmp_path,
                                                                      capsys):
    assert analyze.main([str(recorded_run), "--json", "--plots", str(tmp_path),
                         "--out", str(tmp_path / "report")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert [r["bag"] for r in printed["runs"]] == [str(recorded_run)]
    assert printed["runs"][0]["loop"]["latency_ms"]["p50"] is None  # null, not left out
    for name in ("e2e_bag_fig10.png", "e2e_bag_fig9.png"):
        png = (tmp_path / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000, name
    md = (tmp_path / "report" / "report.md").read_text()
    assert "| est. error end, mm | 3.0 | 4.0 | 5.0 |" in md
    assert json.loads((tmp_path / "report" / "metrics.json").read_text()) == printed


def test_verify_mcap_finds_both_readers_agree_on_the_recorded_run(recorded_run, capsys):
    assert analyze.main(["--verify-mcap", str(recorded_run)]) == 0
    out = capsys.readouterr().out
    assert "rosbags and mcap_ros2 decode the same timestamps and field values" in out
    print(out.strip())


def test_table_iii_puts_the_paper_beside_ours(recorded_run):
    result = run_metrics(read_bag(recorded_run, scenario={
        "scenario": {"name": "exp4"}, "controller": {"force_feedback": True},
        "estimator": {"kalman": True}}))
    table = report.table_iii_markdown([result])
    row = table.splitlines()[-1]
    assert row.startswith("| 4 | Enabled | Enabled | 3.18 N |")
    assert "| 6.5 mm | 5.0 mm (5.0 mm, fused) |" in row  # Kalman on: the fused estimate
    result = run_metrics(read_bag(recorded_run, scenario={
        "scenario": {"name": "exp3"}, "controller": {"force_feedback": True},
        "estimator": {"kalman": False}}))
    row = report.table_iii_markdown([result]).splitlines()[-1]
    assert "| 36 mm | 4.0 mm (4.0 mm, arm2) |" in row  # Kalman off: the worse arm


def test_a_bag_cut_short_is_read_up_to_the_cut(recorded_run, tmp_path, capsys):
    """A recorder killed mid-run leaves an MCAP without summary and footer (and no
    metadata.yaml): every message written in full before the cut is read, in file order,
    the tools say how much, and exit 0; a cut before the first message is one line, exit 2."""
    from mcap.reader import NonSeekingReader

    from spas_control.analysis.bag import read_raw_messages
    from spas_control.tools import replay

    full = (recorded_run / "e2e_bag.mcap").read_bytes()
    cut_dir = tmp_path / "killed"
    cut_dir.mkdir()
    (cut_dir / "killed.mcap").write_bytes(full[:len(full) // 2])
    with open(recorded_run / "e2e_bag.mcap", "rb") as f:
        in_file_order = [(c.topic, m.log_time, m.data) for _s, c, m in
                         NonSeekingReader(f).iter_messages(log_time_order=False)]
    raw = read_raw_messages(cut_dir)
    n = len(raw.messages)
    assert 0 < n < len(in_file_order)
    assert raw.messages == in_file_order[:n]  # every complete message, nothing invented
    last_s = max(t for _topic, t, _data in raw.messages) / S
    assert raw.truncated.startswith(f"bag truncated: read {n} messages up to {last_s:.2f} s; "
                                    "the rest is lost")
    bag = read_bag(cut_dir)
    assert bag.truncated == raw.truncated and len(bag.topics["/clock"]) > 0
    assert analyze.main([str(cut_dir), "--json"]) == 0
    captured = capsys.readouterr()
    assert f"spas-analyze: warning: {cut_dir}: bag truncated: read {n} messages" in captured.err
    run = json.loads(captured.out)["runs"][0]
    assert run["truncated"] == raw.truncated
    assert run["sim_duration_s"] <= last_s
    messages, _types, _mode, truncated = replay.read_raw(cut_dir)
    assert truncated == raw.truncated and 0 < len(messages) <= n
    print(f"\ncut to {len(full) // 2} of {len(full)} bytes: {raw.truncated}")

    (cut_dir / "killed.mcap").write_bytes(full[:40])  # the header only
    assert analyze.main([str(cut_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert "nothing is readable" in err and len(err.splitlines()) == 1, err


def _table_lines(md: str) -> list[str]:
    return [line for line in md.splitlines() if line.startswith("|")]


def _cells(line: str) -> int:
    """Cells of a Markdown table row as GitHub splits it: on every `|` not escaped."""
    import re

    return len(re.findall(r"(?<!\\)\|", line)) - 1


def test_markdown_table_cells_escape_the_pipes_of_abs_f_h(recorded_run):
    result = run_metrics(read_bag(recorded_run, scenario={
        "scenario": {"name": "exp4"}, "controller": {"force_feedback": True},
        "estimator": {"kalman": True}}))
    md = report.markdown([result])
    tables, width = _table_lines(md), None
    assert tables
    for line in tables:
        if line.startswith("| Exp.") or line.startswith("| metric"):
            width = _cells(line)
        assert _cells(line) == width, line  # no cell split by a stray |
    assert "ours \\|F_H\\| (true)" in md and "peak force sensor \\|F_H\\|, N" in md
    assert report.md_cell("a|b") == "a\\|b"


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    """exp4 in lockstep, composed, with the protective stop's force limit at 0.5 N: the port
    force passes it at 0.90 s, during the rotation (the real launcher, safety_monitor and
    recorder)."""
    from spas_control.launch.compose import run_scenario

    base = tmp_path_factory.mktemp("stopped")
    result = run_scenario("exp4", ["safety.force_limit_n=0.5"], composed=True, bag=base / "bag",
                          run_dir=base / "run", quiet=True)
    assert (base / "bag").is_dir(), result.reason
    return base / "bag"


def test_a_protective_stop_is_reported_with_its_time_and_cause(stopped_run, tmp_path, capsys):
    assert analyze.main([str(stopped_run), "--json", "--plots", str(tmp_path)]) == 0
    run = json.loads(capsys.readouterr().out)["runs"][0]
    (stop,) = run["safety"]["stops"]
    assert set(stop) == {"t_s", "cause"}
    assert 0.5 < stop["t_s"] < 2.0  # during the rotation (0.5 s to 2.0 s)
    assert stop["cause"].startswith("force_limit (/arm")
    assert "above the limit 0.5 N" in stop["cause"]
    assert run["safety"]["deadline_misses"] == 0
    result = run_metrics(read_bag(stopped_run))
    md = report.markdown([result])
    row = next(line for line in md.splitlines() if line.startswith("| 4 "))
    assert f"(stopped at {stop['t_s']:.2f} s: force_limit /arm" in row
    assert f"**protective stop** at {stop['t_s']:.3f} s: force_limit (/arm" in md
    (png,) = tmp_path.glob("*_fig10.png")
    assert png.stat().st_size > 20_000
    print(f"\n{row}")


def test_fig10_draws_each_stop_as_a_labelled_vertical_line(stopped_run):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spas_control.analysis import plots

    result = run_metrics(read_bag(stopped_run))
    (stop,) = result.metrics["safety"]["stops"]
    fig, axes = plt.subplots(2, 1)
    plots._mark_stops(list(axes), result)
    for ax in axes:
        (line,) = ax.lines
        assert list(line.get_xdata()) == [pytest.approx(stop["t_s"])] * 2
    (label,) = axes[0].texts
    assert label.get_text().startswith(f"stop {stop['t_s']:.2f} s: force_limit /arm")
    plt.close(fig)
