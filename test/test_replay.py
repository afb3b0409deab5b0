"""spas-replay on a short recorded exp4 run (1 s lockstep, composed, 67 cycles):

- `--offline` with the run's parameters reproduces the recorded /fulcrum/estimate of eqs.
  (6)-(7) within 1e-9 m (same inputs, same parameters, same code: the difference is 0);
- with another Q of eq. (6) (1e-6 m² instead of the tuned 3e-8) the offline estimate differs
  from the recorded one and the metrics table shows it;
- with the tissue detector in the run (exp4 + `detector.enabled`), the offline detector of
  eq. (5) decodes the same states as the recorded /armN/tissue/state (0 of 67 differ) and the
  estimator gated by it again reproduces the estimate; another window n of eq. (5) (1 instead
  of 10) decodes other states;
- play mode publishes the recorded messages (raw CDR) onto the graph, /clock included, and a
  subscriber receives every recorded stamp; a fulcrum_estimator node (the run's parameters,
  sim time) fed by the played /clock, joint states and wrenches publishes the recorded
  estimate again (all 67 stamps, difference 0 m).
"""

from __future__ import annotations

import threading
import time

import pytest

from spas_control.tools import replay


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    from spas_control.launch.compose import run_scenario

    base = tmp_path_factory.mktemp("replay")
    result = run_scenario("exp4", composed=True, duration=1.0, bag=base / "bag",
                          run_dir=base / "run", quiet=True)
    assert result.exit_code == 0, result.reason
    return base / "bag"


@pytest.fixture(scope="module")
def detector_bag(tmp_path_factory):
    from spas_control.launch.compose import run_scenario

    base = tmp_path_factory.mktemp("replay_detector")
    result = run_scenario("exp4", ["detector.enabled=true"], composed=True, duration=1.0,
                          bag=base / "bag", run_dir=base / "run", quiet=True)
    assert result.exit_code == 0, result.reason
    return base / "bag"


def test_offline_same_parameters_reproduces_estimate(bag, capsys):
    report = replay.offline(bag)
    print(f"\nsame parameters: max diff {report['max_diff_m']!r} m over "
          f"{report['stamps_compared']} samples; fused end error recorded "
          f"{report['est_error_mm']['recorded']['fused']['end']:.3f} mm, offline "
          f"{report['est_error_mm']['offline']['fused']['end']:.3f} mm")
    assert report["stamps_compared"] >= 60  # 1 s of 15 ms cycles
    assert report["stamps_unmatched"] == 0
    assert report["max_diff_m"] <= 1e-9
    rec, off = report["est_error_mm"]["recorded"], report["est_error_mm"]["offline"]
    assert off["fused"]["end"] == pytest.approx(rec["fused"]["end"], abs=1e-6)
    assert report["parameters"]["Q_m2"] == pytest.approx(1e-7)  # config/kalman_tuning.yaml


def test_offline_other_Q_differs(bag):
    report = replay.offline(bag, ["estimator.Q_m2=1e-6"])
    rec, off = report["est_error_mm"]["recorded"], report["est_error_mm"]["offline"]
    print(f"\nQ_m2 = 1e-6: max diff {report['max_diff_m']:.3e} m; fused end error recorded "
          f"{rec['fused']['end']:.3f} mm, offline {off['fused']['end']:.3f} mm")
    assert report["parameters"]["Q_m2"] == 1e-6
    assert report["max_diff_m"] > 1e-6  # a micrometre at least
    assert off["fused"]["end"] != pytest.approx(rec["fused"]["end"], abs=1e-3)
    text = replay.offline_markdown(report)
    assert "estimator.Q_m2=1e-06" in text and "| fused |" in text


def test_offline_cli_and_refusals(bag, capsys):
    assert replay.main([str(bag), "--offline"]) == 0
    out = capsys.readouterr().out
    assert "max |offline - recorded /fulcrum/estimate|: 0.000e+00 m" in out
    assert replay.main([str(bag), "--offline", "--set", "detector.window=5"]) == 2
    assert "detector.window" in capsys.readouterr().err
    assert replay.main([str(bag), "--offline", "--set", "estimator.bogus=1"]) == 2
    assert "estimator.bogus" in capsys.readouterr().err
    assert replay.main([str(bag), "--offline", "--set", "controller.K_J=1"]) == 2
    assert "controller.K_J" in capsys.readouterr().err


def test_offline_detector_reproduces_states_and_estimate(detector_bag):
    report = replay.offline(detector_bag)
    print(f"\ndetector run, same parameters: max diff {report['max_diff_m']!r} m; states "
          f"differing {report['detector']}")
    assert report["parameters"]["use_tissue_state"] is True
    assert report["max_diff_m"] <= 1e-9
    for arm in ("arm1", "arm2"):
        assert report["detector"][arm]["samples"] >= 60
        assert report["detector"][arm]["states_differing"] == 0
    assert report["detector_parameters"]["window"] == 10


def test_offline_detector_other_window_differs(detector_bag, tmp_path):
    # The shipped model stays in S1 all through this contact-free run whatever the window, so
    # the re-run also gets a model whose S1 moves on to S2 (A[S1] = [0.1, 0.9, 0, 0], S2 emitting
    # like S1): the recorded states (shipped model, n = 10) must then differ.
    import yaml

    from spas_msgs_py.paths import config_path

    data = yaml.safe_load(config_path("tissue_hmm.yaml").read_text())
    data["A"][0] = [0.1, 0.9, 0.0, 0.0]
    data["B"][1] = data["B"][0]
    eager = tmp_path / "eager_hmm.yaml"
    eager.write_text(yaml.safe_dump(data))
    report = replay.offline(detector_bag, ["detector.window=1", f"detector.model_file={eager}"])
    print(f"\ndetector.window = 1, eager model: states differing {report['detector']}")
    assert report["detector_parameters"]["window"] == 1
    assert sum(d["states_differing"] for d in report["detector"].values()) > 0
    assert "states differ from the recorded" in replay.offline_markdown(report)


def test_play_publishes_recorded_messages(bag, ros_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from spas_control.analysis.bag import read_bag
    from spas_msgs_py import qos, topics
    from spas_msgs_py.msg_types import message_class

    recorded = read_bag(bag, [topics.wrench(1), topics.CLOCK])
    want_wrench = set(recorded.topics[topics.wrench(1)].stamp_ns.tolist())
    want_clock = set(recorded.topics[topics.CLOCK].stamp_ns.tolist())
    got_wrench, got_clock = set(), set()
    node = Node("replay_listener", context=ros_context)
    profile = qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE)
    node.create_subscription(
        message_class(topics.WRENCH_TYPE), topics.wrench(1),
        lambda m: got_wrench.add(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), profile)
    node.create_subscription(
        message_class(topics.CLOCK_TYPE), topics.CLOCK,
        lambda m: got_clock.add(m.clock.sec * 10**9 + m.clock.nanosec), profile)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    sent = []
    player = threading.Thread(target=lambda: sent.append(replay.play(
        bag, rate=10.0, topic_names=[topics.wrench(1), topics.CLOCK], delay_s=2.0,
        context=ros_context, out=open("/dev/null", "w"))))  # noqa: SIM115
    player.start()
    deadline = time.monotonic() + 10.0
    # until both streams are complete: the last /clock and the last wrench share a stamp, and
    # whichever was published last may still be in flight when the player returns
    while time.monotonic() < deadline and (player.is_alive() or got_wrench != want_wrench
                                           or got_clock != want_clock):
        executor.spin_once(timeout_sec=0.05)
    player.join(timeout=5.0)
    executor.shutdown()
    node.destroy_node()
    print(f"\nplay: {sent} messages published; received {len(got_wrench)} of "
          f"{len(want_wrench)} wrench stamps, {len(got_clock)} of {len(want_clock)} clock")
    assert sent and sent[0] >= len(want_wrench) + len(want_clock)
    assert got_wrench == want_wrench
    assert got_clock == want_clock


def test_play_feeds_the_estimator_node(bag, ros_context):
    import numpy as np
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from spas_control.analysis.bag import read_bag
    from spas_control.launch.compose import parameter_overrides
    from spas_control.nodes.fulcrum_estimator import FulcrumEstimatorNode
    from spas_msgs_py import qos, topics
    from spas_msgs_py.msg_types import message_class

    recorded = read_bag(bag)
    params = dict(replay.estimator_node_parameters(recorded.scenario), use_sim_time=True)
    estimator = FulcrumEstimatorNode(context=ros_context,
                                     parameter_overrides=parameter_overrides(params))
    got = {}
    listener = Node("replay_estimate_listener", context=ros_context)

    def on_estimate(m):
        p = m.pose.pose.position
        got.setdefault(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (p.x, p.y, p.z))

    listener.create_subscription(message_class(topics.POSE_COVARIANCE_TYPE),
                                 topics.FULCRUM_ESTIMATE, on_estimate,
                                 qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(estimator)
    executor.add_node(listener)
    names = [topics.CLOCK] + [f(i) for i in (1, 2) for f in (topics.joint_states, topics.wrench)]
    player = threading.Thread(target=lambda: replay.play(
        bag, rate=5.0, topic_names=names, delay_s=0.5, context=ros_context,
        out=open("/dev/null", "w")))  # noqa: SIM115
    rec = recorded.topics[topics.FULCRUM_ESTIMATE]
    player.start()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (player.is_alive() or len(got) < len(rec)):
        executor.spin_once(timeout_sec=0.05)
    player.join(timeout=5.0)
    executor.shutdown()
    estimator.destroy_node()
    listener.destroy_node()
    stamps = rec.stamp_ns.tolist()
    assert sorted(got) == stamps
    diff = max(float(np.linalg.norm(np.array(got[s]) - rec.values["position"][k]))
               for k, s in enumerate(stamps))
    print(f"\nplayed into fulcrum_estimator: {len(got)} of {len(stamps)} estimates, max diff "
          f"{diff!r} m")
    assert diff <= 1e-9


def test_play_refuses_bad_input(bag, tmp_path):
    with pytest.raises(ValueError, match="rate"):
        replay.play(bag, rate=0.0)
    with pytest.raises(ValueError, match="/nope"):
        replay.read_raw(bag, ["/nope"])
    with pytest.raises(ValueError, match="does not exist"):
        replay.read_raw(tmp_path / "missing")


def test_offline_on_a_bag_cut_short_reads_up_to_the_cut(bag, tmp_path, capsys):
    """The recorder killed mid-run: no footer, no metadata.yaml; the scenario.yaml it copied
    at the start is there. --offline re-runs what was recorded, warns how much, exit 0."""
    import shutil

    cut = tmp_path / "killed"
    cut.mkdir()
    shutil.copy(bag / "scenario.yaml", cut / "scenario.yaml")
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    (cut / mcap.name).write_bytes(data[:len(data) // 2])
    assert replay.main([str(cut), "--offline", "--json"]) == 0
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    assert f"spas-replay: warning: {cut}: bag truncated: read " in captured.err
    assert "; the rest is lost" in captured.err
    print(f"\n{captured.err.strip()}")
