"""The teleoperation mapping and force feedback (spas_control/teleoperation.py) on numbers
checkable by hand: scaled and rotated displacement, clutch re-anchoring without a jump, every
limit (depth, cone, tip speed, roll speed), jump rejection, a stale and a non-finite master
(held, counted, no motion), a moving fulcrum estimate, and the feedback filter.

Geometry of most cases: p̂_F at the origin, port axis world −z, the tip 0.1 m straight down the
port axis; dt = 15 ms, so the 50 mm/s tip speed limit is 0.75 mm per cycle."""

import math

import numpy as np
import pytest

from spas_control.geometry import rot_y, rot_z, rotation_about_axis
from spas_control.teleoperation import (
    FeedbackParams,
    ForceFeedback,
    MappingParams,
    MasterSample,
    TeleopMapping,
    twist_angle,
)
from spas_control.trajectory import insertion_depth

DT = 0.015
F0 = np.zeros(3)
R_DOWN = np.diag([1.0, -1.0, -1.0])  # sensor frame with z = world −z
TIP0 = np.array([0.0, 0.0, -0.1])


def mapping(**kw):
    return TeleopMapping(MappingParams(**kw), R_DOWN, TIP0)


def at(x_mm=0.0, y_mm=0.0, z_mm=0.0, clutched=True, R=None, problem=""):
    return MasterSample(np.array([x_mm, y_mm, z_mm]) * 1e-3, R, clutched, problem)


def run(m, samples, p_F=F0):
    return [m.step(s, p_F, DT) for s in samples]


def check_reference(out, p_F=F0):
    """The reference is finite, its shaft passes through p̂_F and ends at the tip target."""
    T = out.reference
    assert np.isfinite(T).all()
    np.testing.assert_allclose(p_F + T[:3, 3], out.tip_target_world_m, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], insertion_depth(T) * T[:3, 2], atol=1e-12)


def test_the_stylus_displacement_is_scaled_and_rotated_into_the_world():
    # device x is world y (R_world_device = Rz(pi/2)); 1 mm per cycle -> 0.3 mm of tip
    m = mapping(R_world_device=rot_z(math.pi / 2))
    outs = run(m, [at(x) for x in range(11)])  # anchor at 0, then 10 steps of 1 mm
    assert all(o.following and not o.rejected and not o.limited for o in outs)
    np.testing.assert_allclose(outs[-1].tip_target_world_m, [0.0, 0.003, -0.1], atol=1e-12)
    check_reference(outs[-1])
    u = np.array([0.0, 0.003, -0.1]) / math.hypot(0.003, 0.1)
    np.testing.assert_allclose(outs[-1].reference[:3, 2], u, atol=1e-12)
    assert outs[-1].insertion_m == pytest.approx(math.hypot(0.003, 0.1), abs=1e-12)
    # the first reference is the start pose itself (no motion at the anchor)
    np.testing.assert_allclose(outs[0].reference[:3, :3], R_DOWN, atol=1e-12)


def test_releasing_holds_and_closing_again_re_anchors_without_a_jump():
    m = mapping()
    run(m, [at(0), at(1), at(2)])  # 0.6 mm of tip along x
    held = run(m, [at(x, clutched=False) for x in range(3, 60)])  # 57 mm unclutched
    again = run(m, [at(60), at(61)])  # clutch closes 58 mm away from where it opened
    for o in held + again[:1]:
        np.testing.assert_allclose(o.tip_target_world_m, [0.0006, 0.0, -0.1], atol=1e-12)
        assert not o.rejected
    assert not any(o.following for o in held) and again[0].following
    np.testing.assert_allclose(again[1].tip_target_world_m, [0.0009, 0.0, -0.1], atol=1e-12)


def test_a_10_cm_master_jump_is_held_counted_and_never_followed():
    m = mapping()
    run(m, [at(0), at(1)])
    before = m.target.copy()
    jump = m.step(at(101), F0, DT)  # 100 mm in one cycle
    assert jump.rejected == "jump" and "100.0 mm" in jump.reason and not jump.following
    np.testing.assert_allclose(jump.tip_target_world_m, before, atol=0)
    check_reference(jump)
    after = m.step(at(102), F0, DT)  # the next step counts from the jumped-to sample
    np.testing.assert_allclose(after.tip_target_world_m, before + [0.0003, 0, 0], atol=1e-12)
    assert m.rejects == {"invalid": 0, "stale": 0, "jump": 1}
    # a spike out and back: two jumps, no motion
    spike = run(m, [at(202), at(102)])
    assert [o.rejected for o in spike] == ["jump", "jump"] and m.rejects["jump"] == 3
    np.testing.assert_allclose(spike[-1].tip_target_world_m, after.tip_target_world_m, atol=0)


def test_a_non_finite_pose_is_held_counted_and_never_reaches_a_reference():
    m = mapping()
    run(m, [at(0), at(1)])
    before = m.target.copy()
    bad = run(m, [at(math.nan), MasterSample(np.array([0.0, math.inf, 0.0]), None, True),
                  at(5, R=np.full((3, 3), math.nan)), MasterSample(None, None, True)])
    for o in bad:
        assert o.rejected == "invalid" and not o.following
        np.testing.assert_allclose(o.tip_target_world_m, before, atol=0)
        check_reference(o)
    assert m.rejects["invalid"] == 4
    rec = run(m, [at(30), at(31)])  # recovery re-anchors: no jump to 30 mm
    np.testing.assert_allclose(rec[0].tip_target_world_m, before, atol=0)
    np.testing.assert_allclose(rec[1].tip_target_world_m, before + [0.0003, 0, 0], atol=1e-12)


def test_a_stale_master_holds_the_arm_and_the_fresh_one_re_anchors():
    m = mapping()
    run(m, [at(0), at(9)])  # goal 2.7 mm ahead, the tip 0.75 mm on its way
    lagging = m.target.copy()
    stale = run(m, [at(9, problem="stale: no master pose for 60 ms")] * 3)
    for o in stale:  # held where it is: it does not keep catching up with the old goal
        assert o.rejected == "stale"
        np.testing.assert_allclose(o.tip_target_world_m, lagging, atol=0)
    assert m.rejects["stale"] == 3
    fresh = run(m, [at(40), at(41)])
    np.testing.assert_allclose(fresh[0].tip_target_world_m, lagging, atol=0)
    np.testing.assert_allclose(fresh[1].tip_target_world_m, lagging + [0.0003, 0, 0], atol=1e-12)


def test_the_tip_speed_limit():
    m = mapping()
    outs = run(m, [at(0), at(9), at(9), at(9), at(9), at(9)])  # goal 2.7 mm away at once
    xs = [o.tip_target_world_m[0] * 1e3 for o in outs]
    np.testing.assert_allclose(xs, [0.0, 0.75, 1.5, 2.25, 2.7, 2.7], atol=1e-9)
    assert [("speed" in o.limited) for o in outs] == [False, True, True, True, False, False]
    assert m.limits["speed"] == 3


@pytest.mark.parametrize("push_mm, depth_m", [(1000, 0.25), (-1000, 0.03)])
def test_the_insertion_depth_range(push_mm, depth_m):
    """Pushing along the shaft stops at insertion_max_m, pulling at insertion_min_m: the tip
    never leaves the port. Master steps of 5 mm at scale 1, no speed limit to speak of."""
    m = mapping(motion_scale=1.0, max_tip_speed_m_s=100.0)
    step = 5 if push_mm > 0 else -5
    outs = run(m, [at(0, 0, 0)] + [at(0, 0, -z) for z in range(step, push_mm, step)])
    depths = [o.insertion_m for o in outs]
    assert min(depths) >= min(depth_m, 0.1) - 1e-12 and max(depths) <= max(depth_m, 0.1) + 1e-12
    assert depths[-1] == pytest.approx(depth_m, abs=1e-12) and "depth" in outs[-1].limited
    check_reference(outs[-1])


def test_the_cone_about_the_port_axis():
    m = mapping(motion_scale=1.0, max_tip_speed_m_s=100.0)
    outs = run(m, [at(0)] + [at(x) for x in range(5, 400, 5)])  # 0.4 m sideways
    cones = [o.cone_rad for o in outs]
    assert max(cones) <= math.pi / 4 + 1e-12
    assert cones[-1] == pytest.approx(math.pi / 4, abs=1e-12) and "cone" in outs[-1].limited
    assert outs[-1].insertion_m == pytest.approx(0.25, abs=1e-12)  # and the depth range
    check_reference(outs[-1])


def test_a_start_outside_the_cone_is_not_pulled_in_and_only_tightens():
    tip = 0.1 * np.array([math.sin(1.0), 0.0, -math.cos(1.0)])  # 57 deg off the axis
    m = TeleopMapping(MappingParams(motion_scale=1.0, max_tip_speed_m_s=100.0),
                      rot_y(math.pi - 1.0) @ np.eye(3), tip)
    first = m.step(at(0), F0, DT)
    np.testing.assert_allclose(first.tip_target_world_m, tip, atol=1e-15)
    out = run(m, [at(5), at(10)])[-1]  # outwards: held at 1.0 rad
    assert out.cone_rad == pytest.approx(1.0, abs=1e-12)
    inward = run(m, [at(x) for x in range(5, -35, -5)])  # inwards is free ...
    assert inward[-1].cone_rad < 0.9
    back = run(m, [at(x) for x in range(-25, 15, 5)])  # ... and the bound follows: not out again
    assert all(o.cone_rad <= inward[-1].cone_rad + 1e-12 for o in back)


def test_a_shaft_turned_by_less_than_1e_12_rad_is_not_turned_half_round():
    # the target 1e-13 rad off the current shaft (what the cone limit leaves while the depth
    # changes): the reference keeps its shaft, never flipped through the fulcrum
    u = rotation_about_axis([0.0, 1.0, 0.0], 1e-13) @ R_DOWN[:, 2]
    m = TeleopMapping(MappingParams(), R_DOWN, 0.1 * u)
    out = m.step(at(0, clutched=False), F0, DT)
    check_reference(out)
    assert out.reference[:3, 2] @ u == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(out.reference[:3, 3], 0.1 * u, atol=1e-16)


def test_the_tip_stays_in_the_world_when_the_fulcrum_estimate_moves():
    m = mapping()
    run(m, [at(0)])
    p_F = np.array([0.005, 0.0, 0.0])  # the estimate moves 5 mm, the master is still
    out = m.step(at(0), p_F, DT)
    np.testing.assert_allclose(out.tip_target_world_m, TIP0, atol=0)
    check_reference(out, p_F)
    np.testing.assert_allclose(out.reference[:3, 2], (TIP0 - p_F) / np.linalg.norm(TIP0 - p_F),
                               atol=1e-12)


def test_stylus_roll_turns_the_instrument_about_its_shaft():
    m = mapping(follow_roll=True, max_roll_speed_rad_s=100.0)
    outs = run(m, [at(0, R=rot_z(0.1 * k)) for k in range(4)])  # 0.1 rad per cycle
    np.testing.assert_allclose(outs[-1].reference[:3, :3],
                               rotation_about_axis([0, 0, -1], 0.3) @ R_DOWN, atol=1e-12)
    np.testing.assert_allclose(outs[-1].tip_target_world_m, TIP0, atol=0)
    slow = mapping(follow_roll=True)  # 1 rad/s: 0.015 rad per cycle
    o = run(slow, [at(0, R=rot_z(0.0)), at(0, R=rot_z(0.1))])[-1]
    assert "roll_speed" in o.limited
    assert twist_angle(R_DOWN.T @ o.reference[:3, :3], [0, 0, 1]) == pytest.approx(0.015)
    jump = run(slow, [at(0, R=rot_z(0.6))])[-1]  # 0.5 rad in a cycle > 0.3 rad
    assert jump.rejected == "jump"
    without = mapping()  # follow_roll false: the roll is ignored
    o = run(without, [at(0, R=rot_z(0.0)), at(0, R=rot_z(0.2))])[-1]
    np.testing.assert_allclose(o.reference[:3, :3], R_DOWN, atol=1e-12)


def test_twist_angle():
    assert twist_angle(rot_z(0.4), np.array([0.0, 0.0, 1.0])) == pytest.approx(0.4)
    assert twist_angle(rot_y(0.3), np.array([0.0, 0.0, 1.0])) == pytest.approx(0.0)
    assert twist_angle(rot_z(-2.0) @ rot_y(0.2), np.array([0.0, 0.0, 1.0])) == pytest.approx(
        -2.0, abs=0.02)


@pytest.mark.parametrize("kw, field", [({"motion_scale": 0.0}, "motion_scale"),
                                       ({"insertion_min_m": 0.3}, "insertion_min_m"),
                                       ({"max_tip_speed_m_s": math.nan}, "max_tip_speed_m_s"),
                                       ({"R_world_device": np.ones((3, 3))}, "R_world_device"),
                                       ({"port_axis_world": (0, 0, 0)}, "port_axis_world")])
def test_bad_parameters_are_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        MappingParams(**kw)


# ----------------------------------------------------------------------------- feedback

def test_feedback_rotates_scales_and_low_pass_filters():
    fb = ForceFeedback(FeedbackParams(force_scale=0.5, max_rate_n_s=1e6), rot_z(math.pi / 2))
    first = fb.step([0.0, 2.0, 0.0], True, DT)  # world y is device x; 0.5 * 2 N = 1 N
    alpha = 1.0 - math.exp(-2.0 * math.pi * 5.0 * DT)  # 0.3757
    np.testing.assert_allclose(first, [alpha, 0.0, 0.0], atol=1e-12)
    for _ in range(200):
        out = fb.step([0.0, 2.0, 0.0], True, DT)
    np.testing.assert_allclose(out, [1.0, 0.0, 0.0], atol=1e-9)


def test_feedback_saturates_and_limits_its_rate():
    fb = ForceFeedback(FeedbackParams(cutoff_hz=1e3), np.eye(3))  # no filter to speak of
    outs = [fb.step([0.0, 6.0, 8.0], True, DT) for _ in range(10)]  # 10 N
    steps = np.diff([0.0] + [float(np.linalg.norm(o)) for o in outs])
    assert steps.max() <= 30.0 * DT + 1e-12  # 0.45 N per cycle
    np.testing.assert_allclose(outs[-1], [0.0, 1.8, 2.4], atol=1e-12)  # 3 N, direction kept


@pytest.mark.parametrize("force, clutched", [([0.0, 6.0, 8.0], False), (None, True)])
def test_feedback_ramps_to_exactly_zero_when_released_or_without_an_estimate(force, clutched):
    fb = ForceFeedback(FeedbackParams(cutoff_hz=1e3), np.eye(3))
    for _ in range(10):
        fb.step([0.0, 6.0, 8.0], True, DT)  # at 3 N
    outs = [float(np.linalg.norm(fb.step(force, clutched, DT))) for _ in range(8)]
    np.testing.assert_allclose(outs, [2.55, 2.1, 1.65, 1.2, 0.75, 0.3, 0.0, 0.0], atol=1e-12)
    assert outs[-1] == 0.0
