"""The visualizer: the scene's numbers by hand (spas_control.visual_scene), its Marker encoding
read back (spas_msgs_py.markers), and a recorded run checked against its own inputs.

- A diagonal covariance diag(1, 4, 9) mm² gives the 3σ ellipsoid semi-axes 3, 6 and 9 mm along
  x, y, z (marker diameters 6, 12, 18 mm); the same covariance turned by 30° about z keeps the
  axes and turns the ellipsoid with it.
- A force (3, 4, 0) N at 0.02 m/N is an arrow of 0.1 m ending 60 mm along x and 80 mm along y
  from its anchor, labelled "5.00 N"; below min_force_n no arrow is drawn.
- A tip is drawn in its Table I state's colour, grey without a tissue state.
- exp4 for 0.5 s in lockstep (composed, detector on, visualizer on, recorded): every
  /spas/markers message decoded from the bag has its links, joints, shaft and tip within 1e-6
  m of FK of the recorded joint states of its stamp, the estimate sphere at the recorded
  /fulcrum/estimate of its stamp and the ellipsoid's diameters 2·3·sqrt(eigenvalues of the
  recorded covariance), each arrow 0.02 m/N × the recorded compensated force in world; unique
  ids, each always the same kind of marker.
- With `visualizer.enabled` unset a run has no visualizer and its recorder the same topics.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from spas_control.visual_scene import (
    TISSUE_RGBA,
    UNKNOWN_RGBA,
    ArmInputs,
    SceneInputs,
    SceneStyle,
    VisualScene,
    covariance_ellipsoid,
    force_arrow,
)
from spas_msgs_py import cdr, frames, topics
from spas_msgs_py.enums import TissueState
from spas_msgs_py.markers import Primitive, marker_array_from_cdr, marker_array_to_cdr
from spas_msgs_py.paths import config_path
from spas_msgs_py.rotations import quaternion_to_rotation
from spas_msgs_py.values import PositionEstimate, StampedVector, StampedWrench, TissueEstimate

MM2 = 1e-6  # m² per mm²


@pytest.fixture(scope="module")
def platform():
    from spas_description.platform import load_platform

    return load_platform()


@pytest.fixture(scope="module")
def scene(platform):
    return VisualScene([(a.model, a.instrument.shaft_diameter_m) for a in platform.arms.values()])


def by_ns(primitives) -> dict:
    return {(p.ns, p.id): p for p in primitives}


# ------------------------------------------------------------------- numbers by hand


def test_diagonal_covariance_gives_3_sigma_semi_axes_along_the_axes():
    R, semi = covariance_ellipsoid(np.diag([1.0, 4.0, 9.0]) * MM2, 3.0)
    assert semi == pytest.approx([3e-3, 6e-3, 9e-3], abs=1e-15)
    assert np.abs(R) == pytest.approx(np.eye(3))
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_a_turned_covariance_turns_the_ellipsoid():
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    R0 = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R, semi = covariance_ellipsoid(R0 @ np.diag([1.0, 4.0, 9.0]) @ R0.T * MM2, 3.0)
    assert semi == pytest.approx([3e-3, 6e-3, 9e-3], abs=1e-12)
    assert np.abs(np.sum(R * R0, axis=0)) == pytest.approx(np.ones(3))  # same axes, ± each
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_arrow_length_is_the_force_times_the_scale():
    points, newtons = force_arrow([0.1, 0.2, 0.3], [3.0, 4.0, 0.0], 0.02)
    assert newtons == 5.0
    assert points[1] - points[0] == pytest.approx([0.06, 0.08, 0.0], abs=1e-15)
    assert np.linalg.norm(points[1] - points[0]) == pytest.approx(0.1)


def test_scene_ellipsoid_arrow_label_and_tip_colours(platform, scene):
    arm1, arm2 = platform.arms["arm1"], platform.arms["arm2"]
    F = platform.fulcrum_m
    # a force of (3, 4, 0) N in world: the sensor-frame force that R_world_sensor turns into it
    R_s = arm1.model.sensor_pose(arm1.q_start)[:3, :3]
    wrench = StampedWrench(np.r_[R_s.T @ [3.0, 4.0, 0.0], 0.0, 0.0, 0.0], "arm1_ft_sensor", 15)
    weak = StampedWrench(np.r_[0.01, 0.0, 0.0, 0.0, 0.0, 0.0], "arm2_ft_sensor", 15)
    touching = TissueEstimate(TissueState.TT, np.array([0.0, 0.0, 1.0, 0.0]), True, 30)
    estimate = PositionEstimate(F, np.diag([1.0, 4.0, 9.0]) * MM2, np.eye(3), "world", 15)
    out = by_ns(scene.primitives(SceneInputs(
        [ArmInputs(arm1.q_start, 30, wrench, None, touching), ArmInputs(arm2.q_start, 30, weak)],
        estimate, StampedVector(F, "world", 15), None)))
    ellipsoid = out["fulcrum/covariance", 0]
    assert ellipsoid.kind == "sphere" and ellipsoid.stamp_ns == 15
    assert ellipsoid.scale == pytest.approx([6e-3, 12e-3, 18e-3])  # diameters: 2 × 3σ
    arrow, label = out["arm1/abdominal_force", 0], out["arm1/abdominal_force", 1]
    assert np.linalg.norm(arrow.points[1] - arrow.points[0]) == pytest.approx(0.1)  # 5 N
    assert arrow.points[1] - arrow.points[0] == pytest.approx([0.06, 0.08, 0.0], abs=1e-12)
    assert label.text == "5.00 N" and label.position == pytest.approx(arrow.points[1])
    assert ("arm2/abdominal_force", 0) not in out  # 0.01 N < min_force_n 0.02 N
    assert tuple(out["arm1/tip", 0].rgba) == TISSUE_RGBA[TissueState.TT]  # red
    assert tuple(out["arm2/tip", 0].rgba) == UNKNOWN_RGBA
    assert ("tissue", 0) not in out  # tissue_enabled false


def test_markers_read_back_as_the_same_primitives(platform, scene):
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    arm1 = platform.arms["arm1"]
    scene_with_tissue = VisualScene([(arm1.model, 0.01)], SceneStyle(tissue_enabled=True))
    F = StampedVector(platform.fulcrum_m, "world", 0)
    sent = scene_with_tissue.primitives(SceneInputs([ArmInputs(arm1.q_start, 45)], None, F, F))
    data = marker_array_to_cdr(sent, 45, 0.5)
    back = marker_array_from_cdr(data)
    assert back.stamp_ns == 45 and back.lifetime_ns == 500_000_000
    assert [(p.kind, p.ns, p.id, p.stamp_ns, p.text) for p in back.primitives] == [
        (p.kind, p.ns, p.id, p.stamp_ns, p.text) for p in sent]
    for a, b in zip(sent, back.primitives):
        for name in ("position", "orientation", "scale", "points"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (a.ns, name)
        assert b.rgba == pytest.approx(a.rgba, abs=1e-7)  # float32 on the wire
    tissue = by_ns(back.primitives)["tissue", 0]
    assert tissue.position[2] + tissue.scale[2] / 2 == pytest.approx(platform.fulcrum_m[2] - 0.15)
    msg = deserialize_message(data, MarkerArray)  # standard CDR: rclpy reads it
    assert msg.markers[0].action == 3 and len(msg.markers) == len(sent) + 1
    assert {m.header.frame_id for m in msg.markers} == {"world"}
    with pytest.raises(ValueError, match="marker arm1/tip/0: position is not finite"):
        marker_array_to_cdr([Primitive("sphere", "arm1/tip", 0, np.array([np.nan, 0.0, 0.0]))],
                            0, 0.5)


def test_config_file_holds_the_declared_defaults():
    from spas_control.nodes.visualizer import PARAMS

    values = yaml.safe_load(config_path("visualizer.yaml").read_text())["/visualizer"][
        "ros__parameters"]
    assert values == {s.name: s.default for s in PARAMS}
    assert all(type(values[s.name]) is type(s.default) for s in PARAMS)  # floats as 15.0


def test_off_by_default_the_graph_and_the_recording_are_unchanged(tmp_path):
    from spas_control.launch.node_params import node_parameters
    from spas_control.launch.scenario import load_scenario

    off = node_parameters(load_scenario("exp4"), run_dir=tmp_path, bag_dir=tmp_path / "b")
    on = node_parameters(load_scenario("exp4", ["visualizer.enabled=true",
                                                "visualizer.rate_hz=30.0"]),
                         run_dir=tmp_path, bag_dir=tmp_path / "b")
    assert "visualizer" not in {n.kind for n in off}
    assert "topics" not in next(n for n in off if n.kind == "recorder").parameters
    vis = next(n for n in on if n.kind == "visualizer")
    assert vis.parameters["rate_hz"] == 30.0 and vis.parameters["tissue_enabled"] is False
    assert next(n for n in on if n.kind == "recorder").parameters["topics"] == [
        "all", topics.MARKERS]


# ------------------------------------------------------------------- a recorded run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from spas_control.analysis.bag import read_raw_messages
    from spas_control.launch.compose import run_scenario

    base = tmp_path_factory.mktemp("visualizer")
    result = run_scenario("exp4", ["visualizer.enabled=true", "detector.enabled=true"],
                          composed=True, duration=0.5, bag=base / "bag", run_dir=base / "run",
                          quiet=True)
    assert result.exit_code == 0, result.reason
    wanted = [topics.FULCRUM_ESTIMATE, topics.SIM_FULCRUM, *(f(n) for n in (1, 2) for f in (
        topics.joint_states, topics.wrench))]
    raw = read_raw_messages(base / "bag", [topics.MARKERS, *wanted])
    by_topic: dict[str, dict] = {}
    for topic, _t, data in raw.messages:
        if topic != topics.MARKERS:
            by_topic.setdefault(topic, {})[cdr.stamp_from_cdr(data)] = data
    scenes = [marker_array_from_cdr(d) for t, _, d in raw.messages if t == topics.MARKERS]
    return scenes, by_topic


@pytest.mark.graph
def test_recorded_markers_match_the_kinematics_and_the_estimate(recorded, platform):
    scenes, inputs = recorded
    assert len(scenes) >= 6  # 15 Hz of 0.5 s simulated: samples 0, 75, ..., 480 ms (8)
    always = {(f"arm{n}/{part}", 0) for n in (1, 2) for part in ("links", "joints", "shaft",
                                                                  "tip")}
    always |= {("port", 0), ("fulcrum/true", 0), ("fulcrum/estimate", 0),
               ("fulcrum/covariance", 0)}
    kinds = {}
    assert scenes[0].stamp_ns == 0  # sample 0: drawn before the estimate of 0 is out
    for sc in scenes[1:]:
        out = by_ns(sc.primitives)
        assert len(out) == len(sc.primitives) and always <= set(out)  # unique ids, all there
        for key, prim in out.items():  # stable: an id is always the same marker
            assert kinds.setdefault(key, prim.kind) == prim.kind
        assert sc.lifetime_ns == 500_000_000
        for n, arm in enumerate(platform.arms.values(), start=1):
            links = out[f"arm{n}/links", 0]
            assert links.stamp_ns == sc.stamp_ns
            js = cdr.joint_state_from_cdr(inputs[topics.joint_states(n)][sc.stamp_ns])
            q = js.position[[js.names.index(j) for j in frames.joint_names(n)]]
            p = arm.model.frame_poses(q, [f"arm{n}_base_link", *arm.model.joint_names,
                                          f"arm{n}_flange", f"arm{n}_ft_sensor", f"arm{n}_tip"])
            assert np.abs(links.points - p[:-1, :3, 3]).max() < 1e-6
            assert np.abs(out[f"arm{n}/joints", 0].points - p[1:7, :3, 3]).max() < 1e-6
            shaft = out[f"arm{n}/shaft", 0]
            assert np.abs(shaft.position - (p[-2, :3, 3] + p[-1, :3, 3]) / 2).max() < 1e-6
            axis = quaternion_to_rotation(*shaft.orientation)[:, 2]
            assert np.abs(axis - p[-2, :3, 2]).max() < 1e-6  # along the sensor's z
            tip = out[f"arm{n}/tip", 0]
            assert np.abs(tip.position - p[-1, :3, 3]).max() < 1e-6
            assert tuple(tip.rgba) in {tuple(np.float32(TISSUE_RGBA[s]).astype(float))
                                       for s in TissueState}  # the detector's state: coloured
            arrow = out.get((f"arm{n}/abdominal_force", 0))
            if arrow is not None:
                w = cdr.wrench_from_cdr(inputs[topics.wrench(n)][arrow.stamp_ns]).wrench[:3]
                assert arrow.points[1] - arrow.points[0] == pytest.approx(
                    0.02 * p[-2, :3, :3] @ w, abs=1e-9)
        est = out["fulcrum/estimate", 0]
        recorded_est = cdr.pose_with_covariance_from_cdr(
            inputs[topics.FULCRUM_ESTIMATE][est.stamp_ns])
        assert np.abs(est.position - recorded_est.mean).max() < 1e-6
        ellipsoid = out["fulcrum/covariance", 0]
        assert ellipsoid.stamp_ns == est.stamp_ns
        lam, V = np.linalg.eigh(recorded_est.covariance)
        assert ellipsoid.scale == pytest.approx(2 * 3 * np.sqrt(lam), rel=1e-9)
        R = quaternion_to_rotation(*ellipsoid.orientation)
        assert np.abs(np.sum(R * V, axis=0)) == pytest.approx(np.ones(3), abs=1e-6)
        true = cdr.point_from_cdr(inputs[topics.SIM_FULCRUM][out["fulcrum/true", 0].stamp_ns])
        assert np.abs(out["fulcrum/true", 0].position - true.vector).max() < 1e-6
    assert any(("arm1/abdominal_force", 0) in by_ns(sc.primitives) for sc in scenes)
