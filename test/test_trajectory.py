"""Trapezoidal trajectories (section IV, Fig. 5) and motions about the fulcrum."""

import numpy as np
import pytest

from spas_control.geometry import (
    aim_z_at,
    axis_point_distance,
    pose_mm_zyz_to_transform,
    rotate_about_axis_through_point,
    rotation_about_axis,
    transform,
)
from spas_control.trajectory import (
    FulcrumMove,
    FulcrumTrajectory,
    MotionLimits,
    fulcrum_tip_pose,
    insertion_depth,
    min_duration,
    plan_trapezoid,
)

F_M = np.array([433.0, 63.4, -415.3]) / 1000.0
LIMITS = MotionLimits(
    angular_velocity_rad_s=1.0,
    angular_acceleration_rad_s2=2.0,
    insertion_velocity_m_s=0.05,
    insertion_acceleration_m_s2=0.2,
)


def _profiles():
    """(profile, v_max, a_max): fastest and timed, trapezoidal and triangular, both signs."""
    cases = [
        ((1.0, 0.5, 1.0), None),  # trapezoid, 2.5 s
        ((-0.1, 0.5, 1.0), None),  # triangular, 0.632 s
        ((np.pi / 6, 1.0, 2.0), 1.5),  # the paper's motion, thirds
        ((1.0, 0.5, 1.0), 2.5),  # exactly the fastest
        ((1.0, 0.52, 1.0), 2.6),  # v_max binds: longer cruise
        ((-0.1, 0.5, 1.0), 0.65),  # a_max binds: nearly triangular
        ((0.1, 0.5, 1.0), 2 * np.sqrt(0.1)),  # exactly triangular
        ((0.03, 0.05, 0.2), 4.0),  # slow insertion
    ]
    for (D, v_max, a_max), T in cases:
        yield plan_trapezoid(D, v_max, a_max, T), v_max, a_max


def test_fastest_profiles_by_hand():
    # D = 1, v_max = 0.5, a_max = 1: v²/a = 0.25 < 1, ramps 0.5 s, T = 1/0.5 + 0.5 = 2.5 s
    p = plan_trapezoid(1.0, 0.5, 1.0)
    assert (p.duration_s, p.t_acc_s, p.v_peak, p.a) == (2.5, 0.5, 0.5, 1.0)
    assert not p.triangular and p.position(0.5) == 0.125 and p.position(1.25) == 0.5
    # D = 0.1 < 0.25: triangular, t_acc = √0.1 = 0.316 s, peak 0.316 < v_max
    p = plan_trapezoid(0.1, 0.5, 1.0)
    assert p.triangular and p.t_acc_s == pytest.approx(np.sqrt(0.1)) and p.v_peak < 0.5
    assert p.duration_s == pytest.approx(min_duration(0.1, 0.5, 1.0)) == pytest.approx(0.6325, 1e-4)


def test_timed_profile_is_thirds_when_the_limits_allow():
    """π/6 in 1.5 s: cruise 1.5·mean = 0.524 rad/s, ramps 0.5 s, a = 1.047 rad/s²."""
    p = plan_trapezoid(np.pi / 6, 1.0, 2.0, 1.5)
    assert p.t_acc_s == pytest.approx(0.5, abs=1e-15)
    assert p.v_peak == pytest.approx(1.5 * (np.pi / 6) / 1.5, abs=1e-15)
    assert p.a == pytest.approx(4.5 * (np.pi / 6) / 1.5**2, abs=1e-15)


def test_triangular_when_short():
    assert plan_trapezoid(0.1, 0.5, 1.0).triangular
    assert plan_trapezoid(0.1, 0.5, 1.0, 2 * np.sqrt(0.1)).triangular
    # 0.65 s, just above the fastest 0.632 s: thirds would need a = 4.5·0.1/0.65² = 1.07 > a_max,
    # so the ramps run at a_max = 1 and are longer than a third, with a short cruise
    p = plan_trapezoid(0.1, 0.5, 1.0, 0.65)
    assert not p.triangular and p.a == pytest.approx(1.0) and 0.65 / 3 < p.t_acc_s < 0.325


@pytest.mark.parametrize(
    "args, why",
    [
        ((1.0, 0.5, 1.0, 2.4), "v_max = 0.5 and a_max = 1"),  # fastest 2.5 s
        ((0.1, 0.5, 1.0, 0.6), "a_max = 1"),  # fastest 0.632 s (triangular)
        ((0.1, 0.5, 1.0, 0.0), "shorter than the fastest"),
    ],
)
def test_impossible_duration_is_refused_with_the_reason(args, why):
    with pytest.raises(ValueError, match="duration_s") as err:
        plan_trapezoid(*args)
    assert why in str(err.value)


def test_goal_reached_exactly_at_the_end_and_held():
    for p, _, _ in _profiles():
        assert abs(p.position(p.duration_s) - p.distance) < 1e-12
        assert p.position(p.duration_s - 1e-12) == pytest.approx(p.distance, abs=1e-12)
        assert p.position(p.duration_s + 5.0) == p.distance
        assert p.velocity(p.duration_s) == 0.0 and p.position(-1.0) == 0.0


def test_continuity_of_position_and_velocity_and_limits_respected():
    """At 10 µs steps: |Δq| ≤ v_max·Δt and |Δv| ≤ a_max·Δt (no jumps), v is dq/dt, and
    |v| ≤ v_max, |a| ≤ a_max everywhere."""
    dt = 1e-5
    for p, v_max, a_max in _profiles():
        t = np.arange(-0.01, p.duration_s + 0.01, dt)
        q = np.array([p.position(x) for x in t])
        v = np.array([p.velocity(x) for x in t])
        a = np.array([p.acceleration(x) for x in t])
        tol = 1 + 1e-9
        assert np.max(np.abs(np.diff(q))) <= v_max * dt * tol
        assert np.max(np.abs(np.diff(v))) <= a_max * dt * tol
        assert np.max(np.abs(v)) <= v_max * tol and np.max(np.abs(a)) <= a_max * tol
        dq_dt = np.diff(q) / dt
        assert np.max(np.abs(dq_dt - 0.5 * (v[1:] + v[:-1]))) < a_max * dt
        # q is the integral of v (trapezoid rule) to the sampling error
        assert abs(np.sum(0.5 * (v[1:] + v[:-1])) * dt - p.distance) < 1e-6


def _paper_start():
    """H2 re-aimed at F, as the tip pose relative to the fulcrum (depth 60 mm past F)."""
    H2 = aim_z_at(pose_mm_zyz_to_transform((545.4, 126.77, -277.0, -2.513, 2.315, 1.748)), F_M)
    return fulcrum_tip_pose(H2[:3, :3], 0.060), H2


def test_paper_motion_pi_over_6_about_Y_through_the_fulcrum_sampled_every_15_ms():
    A, H2 = _paper_start()
    B = fulcrum_tip_pose(rotation_about_axis([0, 1, 0], np.pi / 6) @ A[:3, :3], 0.080)
    traj = FulcrumTrajectory(A, [(B, 1.5)], LIMITS)
    times = traj.times(0.015)
    assert len(times) == 101 and times[-1] >= 1.5
    poses = [traj.sample(t) for t in times]
    assert np.max(np.abs(poses[0] - A)) < 1e-15 and np.max(np.abs(poses[-1] - B)) < 1e-12
    angle_steps, depth_steps = [], []
    for T0, T1 in zip(poses[:-1], poses[1:]):
        # every reference keeps the tip on the shaft through the fulcrum
        assert np.linalg.norm(np.cross(T1[:3, 3], T1[:3, 2])) < 1e-12
        dR = T1[:3, :3] @ T0[:3, :3].T
        angle_steps.append(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
        depth_steps.append(insertion_depth(T1) - insertion_depth(T0))
        # rotation about the fixed world Y axis only
        assert np.allclose(dR, rotation_about_axis([0, 1, 0], angle_steps[-1]), atol=1e-12)
    print(f"π/6 about Y in 1.5 s at 15 ms: {len(times)} samples, max step "
          f"{max(angle_steps):.5f} rad (ω_max·15 ms = {1.0 * 0.015:.3f}), depth 60 → 80 mm, "
          f"max depth step {max(depth_steps) * 1e3:.3f} mm")
    assert sum(angle_steps) == pytest.approx(np.pi / 6, abs=1e-9)
    assert max(angle_steps) <= LIMITS.angular_velocity_rad_s * 0.015
    assert max(depth_steps) <= LIMITS.insertion_velocity_m_s * 0.015
    # angle and depth are synchronised: half way through, both are half way (thirds profile)
    mid = traj.sample(0.75)
    assert insertion_depth(mid) == pytest.approx(0.070, abs=1e-12)
    assert np.allclose(mid[:3, :3], rotation_about_axis([0, 1, 0], np.pi / 12) @ A[:3, :3])
    # in world: the flange follows geometry's rotation about the fulcrum
    H2_end = rotate_about_axis_through_point(H2, [0, 1, 0], np.pi / 6, F_M)
    assert np.allclose(H2_end[:3, :3], B[:3, :3], atol=1e-12)
    assert axis_point_distance(H2_end, F_M)[0] < 1e-12


def test_move_velocity_is_the_derivative_of_the_samples():
    A, _ = _paper_start()
    B = fulcrum_tip_pose(rotation_about_axis([1, -2, 0.5], 0.4) @ A[:3, :3], 0.045)
    move = FulcrumMove(A, B, LIMITS)  # fastest within the limits
    h = 1e-6
    for t in np.linspace(0.01, move.duration_s - 0.01, 37):
        T0, T1 = move.sample(t - h / 2), move.sample(t + h / 2)
        omega, rate = move.velocity(t)
        dR = T1[:3, :3] @ T0[:3, :3].T
        omega_fd = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (
            2 * h
        )
        assert np.allclose(omega_fd, omega, atol=1e-6)
        assert (insertion_depth(T1) - insertion_depth(T0)) / h == pytest.approx(rate, abs=1e-6)
        v_fd = (T1[:3, 3] - T0[:3, 3]) / h
        assert np.allclose(v_fd, move.tip_linear_velocity(t), atol=1e-6)
    # fastest: the slower of the two axes sets the common duration
    assert move.angle_profile.duration_s == move.insertion_profile.duration_s
    assert move.duration_s == pytest.approx(
        max(min_duration(0.4, 1.0, 2.0), min_duration(0.045 - 0.060, 0.05, 0.2)), abs=1e-12)
    assert np.array_equal(move.sample(move.duration_s), move.goal)


def test_multi_point_goal_continuous_and_at_rest_at_each_point():
    A, _ = _paper_start()
    B = fulcrum_tip_pose(rotation_about_axis([0, 1, 0], 0.3) @ A[:3, :3], 0.070)
    C = fulcrum_tip_pose(rotation_about_axis([1, 0, 0], -0.2) @ B[:3, :3], 0.050)
    traj = FulcrumTrajectory(A, [(B, 1.0), (C, 2.5), (A, None)], LIMITS)
    assert traj.start_times_s[:2] == [0.0, 1.0] and traj.start_times_s[2] == 2.5
    assert traj.duration_s == pytest.approx(2.5 + traj.moves[2].duration_s)
    assert np.max(np.abs(traj.sample(1.0) - B)) < 1e-12
    assert np.max(np.abs(traj.sample(2.5) - C)) < 1e-12
    assert np.max(np.abs(traj.sample(traj.duration_s + 1.0) - A)) < 1e-12
    for t_point in (1.0, 2.5):
        omega, rate = traj.velocity(t_point)
        assert np.linalg.norm(omega) == 0.0 and rate == 0.0
    dt = 1e-4
    t = np.arange(0.0, traj.duration_s + dt, dt)
    depth = np.array([insertion_depth(traj.sample(x)) for x in t])
    omega = np.array([traj.velocity(x)[0] for x in t])
    assert np.max(np.abs(np.diff(depth))) <= 0.05 * dt * (1 + 1e-9)
    assert np.max(np.abs(np.diff(omega, axis=0))) <= 2.0 * dt * (1 + 1e-9)


def test_bad_goals_are_refused():
    A, _ = _paper_start()
    B = fulcrum_tip_pose(rotation_about_axis([0, 1, 0], np.pi / 6) @ A[:3, :3], 0.060)
    with pytest.raises(ValueError, match=r"points\[0\]: rotation .* duration_s"):
        FulcrumTrajectory(A, [(B, 0.3)], LIMITS)  # π/6 needs ≥ 0.77 s
    with pytest.raises(ValueError, match=r"points\[1\] time_from_start_s"):
        FulcrumTrajectory(A, [(B, 1.5), (A, 1.0)], LIMITS)
    off_axis = transform(A[:3, :3], A[:3, 3] + [0.001, 0, 0])
    with pytest.raises(ValueError, match="off its z axis"):
        FulcrumMove(A, off_axis, LIMITS)
    with pytest.raises(ValueError, match="T_start"):
        FulcrumTrajectory(np.full((4, 4), np.nan), [(B, 1.5)], LIMITS)
    with pytest.raises(ValueError, match="points"):
        FulcrumTrajectory(A, [], LIMITS)
    with pytest.raises(ValueError, match="insertion_velocity_m_s"):
        MotionLimits(1.0, 2.0, 0.0, 0.2)
    with pytest.raises(ValueError, match="a_max"):
        plan_trapezoid(1.0, 1.0, np.inf)
    with pytest.raises(ValueError, match="distance"):
        plan_trapezoid(np.nan, 1.0, 1.0)
    with pytest.raises(ValueError, match="t_s"):
        FulcrumMove(A, B, LIMITS).sample(np.nan)


def test_a_move_starts_at_its_start_pose_bit_for_bit():
    """A generator holds a pose, then starts a move from it: the reference of the start sample
    must be the same bits whichever of the two it evaluates (else whether a goal arrived just
    before or just after that sample changes a lockstep run)."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        axis = rng.normal(size=3)
        R = rotation_about_axis(axis / np.linalg.norm(axis), rng.uniform(0.1, 0.7))
        T_A = fulcrum_tip_pose(R, rng.uniform(0.05, 0.15))
        T_B = fulcrum_tip_pose(rotation_about_axis((0.0, 1.0, 0.0), 0.1) @ R, insertion_depth(T_A))
        for T in (FulcrumMove(T_A, T_B, LIMITS).sample(0.0),
                  FulcrumTrajectory(T_A, [(T_B, None)], LIMITS).sample(0.0)):
            np.testing.assert_array_equal(T, T_A)
