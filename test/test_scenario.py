"""Scenario files (docs/CONVENTIONS.md "Scenario files", README "Scenario keys"): every shipped
file validates and gives every node its parameters; exp1-exp4 are Table III's four switch
combinations of the paper's experiment; a wrong key, a wrong type or an out-of-range value is
refused naming the key and where it came from, and the CLI exits 2 before starting anything;
`--set` values are YAML; the parameter files carry floats as floats, as rcl reads them."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from spas_control.launch import cli
from spas_control.launch.node_params import node_parameters
from spas_control.launch.params_files import params_file_path, write_params_files
from spas_control.launch.scenario import load_scenario
from spas_control.launch.scenario_file import parse_set
from spas_control.launch.schema import ScenarioError

SHIPPED = ("exp1", "exp2", "exp3", "exp4", "grasp", "push", "free_motion")
TABLE_III = {"exp1": (False, False), "exp2": (False, True), "exp3": (True, False),
             "exp4": (True, True)}  # (force feedback, Kalman estimation)
F_PAPER = np.array([0.433, 0.0634, -0.4153])


def by_fqn(nodes):
    return {n.fqn: n.parameters for n in nodes}


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_validates_and_gives_each_node_its_parameters(name, tmp_path):
    scenario = load_scenario(name)
    nodes = by_fqn(node_parameters(scenario, run_dir=tmp_path, bag_dir=tmp_path / "bag"))
    print(f"{name}: {len(nodes)} nodes, {scenario.duration_s} s, {scenario.mode}")
    assert scenario.name == name and scenario.warnings == []
    expected = {"/sim_bridge", "/fulcrum_estimator", "/experiment", "/recorder",
                "/safety_monitor"} | {
        f"/arm{a}/{k}" for a in (1, 2) for k in ("wrench_compensator", "trajectory_generator",
                                                 "force_position_controller")}
    if scenario.detector_enabled:
        expected |= {"/arm1/tissue_detector", "/arm2/tissue_detector"}
    assert expected == set(nodes)
    for fqn, params in nodes.items():  # one mode and cycle; no node needs use_sim_time
        assert params.get("mode", scenario.mode) == scenario.mode, fqn
        assert params.get("control_period_s", 0.015) == 0.015, fqn
        assert "use_sim_time" not in params, fqn  # sample stamps, not a sim-time clock
        if fqn.startswith("/arm"):
            assert params["arm"] == int(fqn[4]), fqn


@pytest.mark.parametrize("name", sorted(TABLE_III))
def test_exp1_to_exp4_are_table_iii_switches_on_the_papers_experiment(name, tmp_path):
    """H1/H2 start poses (platform), F, pi/6 about world Y in 1.5 s with >= 1 s hold, no tissue,
    15 ms cycle, noise on, 35 mm prior error; only the two switches differ."""
    scenario = load_scenario(name)
    force_feedback, kalman = TABLE_III[name]
    nodes = by_fqn(node_parameters(scenario, run_dir=tmp_path))
    motion = scenario.data["scenario"]["motion"]
    hold_s = scenario.duration_s - motion["start"] - motion["duration"]
    print(f"{name}: force_feedback {force_feedback}, kalman {kalman}, motion {motion}, "
          f"hold {hold_s:g} s")
    assert motion["axis"] == [0.0, 1.0, 0.0] and motion["angle"] == pytest.approx(math.pi / 6)
    assert motion["duration"] == 1.5 and hold_s >= 1.0
    bridge = nodes["/sim_bridge"]
    assert bridge["tissue.enabled"] is False and bridge["control_period_s"] == 0.015
    assert bridge["scenario.fulcrum"] == F_PAPER.tolist()
    assert bridge["sensor.noise_force_n"] == 0.05 and bridge["sensor.noise_torque_nm"] == 0.002
    assert nodes["/fulcrum_estimator"]["kalman"] is kalman
    assert nodes["/fulcrum_estimator"]["prior_error_m"] == 0.035
    for arm in (1, 2):
        ctrl = nodes[f"/arm{arm}/force_position_controller"]
        assert (ctrl["force_feedback"], ctrl["kalman"]) == (force_feedback, kalman)


def test_the_controllers_start_from_the_estimators_prior(tmp_path):
    """Prior: F + 0.035 m along each start shaft. Kalman off: each arm its own point, 35 mm from
    F; Kalman on: both the mean (x0). Moving scenario.fulcrum by d moves the priors by d (the
    start poses move with the fulcrum, the shaft axes do not turn)."""
    def priors(overrides):
        s = load_scenario("exp4", overrides)
        nodes = by_fqn(node_parameters(s, run_dir=tmp_path))
        return np.array([nodes[f"/arm{a}/force_position_controller"]["fulcrum_prior_m"]
                         for a in (1, 2)])

    own = priors(["estimator.kalman=false"])
    fused = priors([])
    d = np.array([0.01, -0.02, 0.015])
    moved = priors([f"scenario.fulcrum={(F_PAPER + d).tolist()}", "estimator.kalman=false"])
    distances = np.linalg.norm(own - F_PAPER, axis=1)
    print(f"own priors {own.tolist()} at {distances.tolist()} m from F; fused {fused[0]}; "
          f"moved by {(moved - own).tolist()}")
    np.testing.assert_allclose(distances, 0.035, atol=1e-12)
    np.testing.assert_array_equal(fused[0], fused[1])
    np.testing.assert_allclose(fused[0], own.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(moved - own, [d, d], atol=1e-6)


def test_the_estimator_gets_the_prior_and_no_node_gets_the_true_fulcrum(tmp_path):
    """Only the launcher knows scenario.fulcrum: the estimator gets the prior points (each arm's
    own point, the controllers' Kalman-off start) and x0, their mean (the controllers' Kalman-on
    start); of all nodes only the simulator gets the scenario's fulcrum."""
    for kalman in (True, False):
        s = load_scenario("exp4", [f"estimator.kalman={str(kalman).lower()}"])
        nodes = by_fqn(node_parameters(s, run_dir=tmp_path))
        est = nodes["/fulcrum_estimator"]
        ctrl = np.array([nodes[f"/arm{a}/force_position_controller"]["fulcrum_prior_m"]
                         for a in (1, 2)])
        points = np.reshape(est["start_pivots_m"], (2, 3))
        np.testing.assert_allclose(np.linalg.norm(points - F_PAPER, axis=1), 0.035, atol=1e-12)
        np.testing.assert_array_equal(est["fulcrum_prior_m"], points.mean(axis=0))
        np.testing.assert_array_equal(ctrl, [points.mean(axis=0)] * 2 if kalman else points)
        for fqn, params in nodes.items():
            if fqn != "/sim_bridge":
                assert not any(F_PAPER.tolist() == v for v in params.values()), fqn
                assert "fulcrum_true_m" not in params and "scenario.fulcrum" not in params, fqn


def test_set_values_are_yaml_and_a_mapping_merges():
    assert parse_set("scenario.seed=3") == ("scenario.seed", 3)
    assert parse_set("estimator.prior_error=0.055") == ("estimator.prior_error", 0.055)
    assert parse_set("controller.force_feedback=false") == ("controller.force_feedback", False)
    assert parse_set("scenario.fulcrum=[0.44, 0.06, -0.41]") == ("scenario.fulcrum",
                                                                [0.44, 0.06, -0.41])
    assert parse_set("scenario.motion={angle: 0.3}") == ("scenario.motion", {"angle": 0.3})
    assert parse_set("scenario.motion=") == ("scenario.motion", None)
    assert parse_set("scenario.name=a=b") == ("scenario.name", "a=b")
    for bad in ("scenario.seed", "=3", "a..b=1"):
        with pytest.raises(ScenarioError, match="--set"):
            parse_set(bad)
    with pytest.raises(ScenarioError, match="scenario.fulcrum: value '\\[1,' is not YAML"):
        parse_set("scenario.fulcrum=[1,")
    s = load_scenario("exp4", ["scenario.motion={angle: 0.3}", "scenario.seed=7"])
    assert s.data["scenario"]["motion"] == {"axis": [0.0, 1.0, 0.0], "angle": 0.3,
                                            "duration": 1.5, "start": 0.5}
    assert s.values["scenario.seed"] == 7 and s.source_of("scenario.seed") == "--set"
    assert load_scenario("exp4", ["scenario.motion="]).data["scenario"][
        "motion"] is None


def refused(overrides=(), scenario="exp4"):
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario, overrides)
    print(f"refused: {info.value}")
    return str(info.value)


def test_a_wrong_key_a_wrong_type_or_a_value_out_of_range_is_refused_naming_it(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("scenario: {duration: 2.0}\ntissue: {stifness: 300.0}\n")
    text = refused(scenario=str(path))
    assert text.startswith(f"{path}: tissue.stifness: unknown key") and "tissue.stiffness" in text
    path.write_text("scenario: {duration: 2.0}\nplant: {x: 1}\n")
    assert refused(scenario=str(path)).startswith(f"{path}: plant: unknown section")
    path.write_text("scenario: {duration: 2.0}\ncontroller: {force_feedback: 'yes'}\n")
    assert refused(scenario=str(path)).startswith(
        f"{path}: controller.force_feedback: expected true or false, got 'yes'")
    assert refused(["controller.kalman=false"]).startswith("--set: controller.kalman: unknown")
    assert refused(["scenario.abdomen_stiffness=soft"]).startswith(
        "--set: scenario.abdomen_stiffness: expected a finite number > 0 (N/m), got 'soft'")
    assert "allowed [-0.5, 0.5]" in refused(["estimator.prior_error=0.9"])
    assert "expected one of ['lockstep', 'realtime'], got 'fast'" in refused(
        ["scenario.mode=fast"])
    assert "F_small_n < F_medium_n < F_large_n" in refused(["controller.F_small_n=2.0"])
    assert "0.0155 s is not a whole number of physics steps" in refused(
        ["sim.control_period_s=0.0155"])
    assert refused(["scenario.fulcrum=[0.9, 0.07, -0.4]"]).startswith(
        "--set: scenario.fulcrum: arm1's start pose moved with the fulcrum")
    assert re.match(r"--set: sim.arm_count: \S*config/platform.yaml has no \['arm3'\] \(its "
                    r"arms: \['arm1', 'arm2'\]\)", refused(["sim.arm_count=3"]))
    assert refused(["scenario.motion={duration: 0.2}"]).startswith(
        "--set: scenario.motion: 0.2 s is too short for a rotation of 0.523599 rad")
    path.write_text(yaml.safe_dump({"scenario": {"duration": 1.0, "motion": {
        "axis": [0, 1, 0], "angle": 0.5, "duration": 1.5}}}))
    assert refused(scenario=str(path)).startswith(
        f"{path}: scenario.motion: ends at 1.5 s, after scenario.duration = 1 s")


def test_a_shorter_duration_cuts_the_run_with_a_warning():
    s = load_scenario("grasp", ["scenario.duration=1.5"])
    print(s.warnings)
    assert s.warnings == ["3 action(s) at or after scenario.duration = 1.5 s: not run"]
    assert [a["label"] for a in s.data["actions"]] == ["down"]


def test_params_files_are_read_by_rcl_with_floats_as_floats(tmp_path):
    """An integer in the scenario (K_a = 400) is a double parameter, as the node declares it."""
    import rclpy
    from rclpy.node import Node

    s = load_scenario("exp4", ["scenario.abdomen_stiffness=400", "scenario.seed=2"])
    nodes = node_parameters(s, run_dir=tmp_path, nodes=["sim_bridge", "wrench_compensator"])
    write_params_files(nodes, tmp_path)
    bridge, compensator = (next(n for n in nodes if n.fqn == fqn)
                           for fqn in ("/sim_bridge", "/arm1/wrench_compensator"))
    got = {}
    for inst in (bridge, compensator):
        context = rclpy.Context()
        rclpy.init(context=context, args=["--ros-args", "--params-file",
                                          str(params_file_path(tmp_path, inst))])
        try:
            node = Node(inst.kind, namespace=inst.namespace or None, context=context,
                        automatically_declare_parameters_from_overrides=True)
            got[inst.fqn] = {p.name: p for p in node._parameters.values()}
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
    b, c = got["/sim_bridge"], got["/arm1/wrench_compensator"]
    print({k: (p.type_.name, p.value) for k, p in b.items()})
    assert (b["scenario.abdomen_stiffness"].type_.name, b["scenario.abdomen_stiffness"].value) \
        == ("DOUBLE", 400.0)
    assert b["scenario.fulcrum"].type_.name == "DOUBLE_ARRAY"
    assert list(b["scenario.fulcrum"].value) == F_PAPER.tolist()
    assert (b["scenario.seed"].type_.name, b["scenario.seed"].value) == ("INTEGER", 2)
    assert (b["tissue.enabled"].type_.name, b["tissue.enabled"].value) == ("BOOL", False)
    assert (b["control_period_s"].type_.name, b["stop_after_s"].type_.name) == ("DOUBLE",
                                                                                "DOUBLE")
    assert (c["arm"].value, c["mode"].value, c["use_sim_time"].value) == (1, "lockstep", False)


def test_the_cli_refuses_a_bad_scenario_with_exit_2_before_starting_anything(tmp_path, capsys):
    run_dir = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "spas_control.launch.cli", "exp4", "--set",
                           "tissue.stifness=300", "--run-dir", str(run_dir)],
                          capture_output=True, text=True, timeout=120)
    print(f"exit {proc.returncode}: {proc.stderr.strip()}")
    assert proc.returncode == 2
    assert "spas-launch: --set: tissue.stifness: unknown key" in proc.stderr
    assert not run_dir.exists() and "started" not in proc.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: {duration: 2.0, abdomen_stiffness: [350]}\n")
    assert cli.main([str(bad), "--run-dir", str(run_dir)]) == 2
    err = capsys.readouterr().err
    print(err.strip())
    assert f"{bad}: scenario.abdomen_stiffness: expected a finite number > 0 (N/m)" in err
    assert not run_dir.exists()


def test_effective_scenario_yaml_survives_a_long_set_value():
    """A long --set value stays on its comment line: the written scenario.yaml reloads."""
    import yaml

    from spas_control.launch.scenario import load_scenario
    from spas_control.launch.scenario_file import parse_set

    motion = ("scenario.motion={axis: [0.7071067811865476, -0.7071067811865476, 0.0], "
              "angle: 0.5235987755982988, duration: 3.0, start: 0.5}")
    sc = load_scenario("exp4", [parse_set(motion), parse_set("scenario.duration=5.0")])
    assert yaml.safe_load(sc.to_yaml())["scenario"]["motion"]["duration"] == 3.0


def test_set_reads_an_exponent_without_a_dot_as_a_float():
    """YAML 1.2 floats: `--set estimator.Q_m2=1e-6` is 1e-06, not the string '1e-6'."""
    from spas_control.launch.scenario_file import parse_set

    assert parse_set("estimator.Q_m2=1e-6") == ("estimator.Q_m2", 1e-6)
    assert parse_set("a=[1e3, 2]") == ("a", [1000.0, 2])


def test_a_platform_file_that_is_not_there_is_refused_naming_it(tmp_path, monkeypatch):
    from spas_description.platform import PLATFORM_ENV

    monkeypatch.setenv(PLATFORM_ENV, str(tmp_path / "mine.yaml"))
    assert refused() == f"platform file {tmp_path / 'mine.yaml'} (SPAS_PLATFORM): no such file"
