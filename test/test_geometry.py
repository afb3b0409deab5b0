"""Geometry of section II.A: ZYZ poses (eq. 1), eq. (4), the paper's start poses H1/H2 and F."""

import numpy as np
import pytest

from spas_control.geometry import (
    aim_z_at,
    as_rotation,
    as_transform,
    axis_point_distance,
    cross3,
    det3,
    matrix_to_zyz,
    point_along_z,
    pose_mm_zyz_to_transform,
    rot_z,
    rotate_about_axis_through_point,
    rotation_about_axis,
    transform,
    transform_to_pose_mm_zyz,
    zyz_to_matrix,
)

# The paper's section V.C: start poses (mm; rad ZYZ) and the fulcrum (mm).
H1 = (532.1, -72.6, -307.2, 2.2, 2.142, -1.745)
H2 = (545.4, 126.77, -277.0, -2.513, 2.315, 1.748)
F_M = np.array([433.0, 63.4, -415.3]) / 1000.0


def _random_zyz(n: int, rng: np.random.Generator) -> np.ndarray:
    """n random (φ, θ, ψ); a quarter of them exactly at or within 1e-9 rad of θ = 0 and θ = π."""
    angles = np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, np.pi, n), rng.uniform(-np.pi, np.pi, n)]
    )
    k = n // 16
    angles[0 * k : 1 * k, 1] = 0.0
    angles[1 * k : 2 * k, 1] = np.pi
    angles[2 * k : 3 * k, 1] = rng.uniform(0.0, 1e-9, k)
    angles[3 * k : 4 * k, 1] = np.pi - rng.uniform(0.0, 1e-9, k)
    return angles


def test_zyz_round_trip_10000_random_angles_incl_singular_to_1e12():
    rng = np.random.default_rng(1)
    angles = _random_zyz(12_000, rng)
    worst = 0.0
    worst_singular = 0.0
    for i, (phi, theta, psi) in enumerate(angles):
        R = zyz_to_matrix(phi, theta, psi)
        phi2, theta2, psi2 = matrix_to_zyz(R)
        assert 0.0 <= theta2 <= np.pi
        assert -np.pi < phi2 <= np.pi and -np.pi < psi2 <= np.pi
        err = np.max(np.abs(zyz_to_matrix(phi2, theta2, psi2) - R))
        worst = max(worst, err)
        if i < 4 * (len(angles) // 16):
            worst_singular = max(worst_singular, err)
    print(f"ZYZ round trip, {len(angles)} angles: max |R' - R| = {worst:.2e} "
          f"(singular/near-singular θ: {worst_singular:.2e})")
    assert worst < 1e-12


def test_zyz_angles_are_recovered_away_from_the_singularities():
    rng = np.random.default_rng(2)
    for _ in range(1000):
        phi, psi = rng.uniform(-np.pi, np.pi, 2)
        theta = rng.uniform(0.01, np.pi - 0.01)
        got = matrix_to_zyz(zyz_to_matrix(phi, theta, psi))
        assert np.allclose(got, (phi, theta, psi), atol=1e-10)


def test_singular_cases_give_a_rotation_about_z_only():
    # θ = 0: R = Rz(φ + ψ); θ = π: R = Rz(φ − ψ)·Ry(π).
    phi, theta, psi = matrix_to_zyz(rot_z(0.7))
    assert theta == 0.0 and np.isclose(phi + psi, 0.7, atol=1e-15)
    R_pi = zyz_to_matrix(0.3, np.pi, -0.4)
    phi, theta, psi = matrix_to_zyz(R_pi)
    assert theta == pytest.approx(np.pi, abs=1e-15)
    assert np.allclose(zyz_to_matrix(phi, theta, psi), R_pi, atol=1e-15)


def test_pose_tuple_round_trip_mm_and_rad():
    for pose in (H1, H2, (433.0, 63.4, -415.3, 0.0, 0.0, 0.0)):
        T = pose_mm_zyz_to_transform(pose)
        assert np.allclose(T[:3, 3], np.array(pose[:3]) / 1000.0, atol=1e-15)
        assert np.allclose(transform_to_pose_mm_zyz(T), pose, atol=1e-12)


def test_H1_shaft_passes_0p1_mm_from_F_at_200_mm():
    distance_m, along_m = axis_point_distance(pose_mm_zyz_to_transform(H1), F_M)
    print(f"H1: F is {distance_m * 1e3:.3f} mm from the z axis, {along_m * 1e3:.2f} mm along it")
    assert distance_m * 1e3 == pytest.approx(0.1, abs=0.05)
    assert along_m * 1e3 == pytest.approx(200.0, abs=0.1)


def test_eq4_point_200_mm_along_H1_is_F_to_0p1_mm():
    p = point_along_z(pose_mm_zyz_to_transform(H1), 0.200)
    assert np.linalg.norm(p - F_M) < 0.15e-3


def test_H2_shaft_misses_F_by_21_mm_6p4_deg():
    distance_m, along_m = axis_point_distance(pose_mm_zyz_to_transform(H2), F_M)
    angle_deg = np.degrees(np.arctan2(distance_m, along_m))
    print(f"H2: F is {distance_m * 1e3:.2f} mm from the z axis ({angle_deg:.2f}°), "
          f"{along_m * 1e3:.2f} mm along it")
    assert distance_m * 1e3 == pytest.approx(21.0, abs=0.5)
    assert angle_deg == pytest.approx(6.4, abs=0.1)


def test_aim_z_at_reaims_H2_at_F_keeping_position_and_roll():
    T = pose_mm_zyz_to_transform(H2)
    A = aim_z_at(T, F_M)
    distance_m, along_m = axis_point_distance(A, F_M)
    print(f"H2 re-aimed: F is {distance_m:.1e} m from the z axis, {along_m * 1e3:.2f} mm along it")
    assert distance_m < 1e-9 and along_m > 0.0
    assert np.array_equal(A[:3, 3], T[:3, 3])
    assert np.allclose(A[:3, :3].T @ A[:3, :3], np.eye(3), atol=1e-14)
    # Minimal rotation: R_A·R_Tᵀ turns 6.4° about an axis perpendicular to the old z (no roll).
    dR = A[:3, :3] @ T[:3, :3].T
    angle = np.arccos((np.trace(dR) - 1.0) / 2.0)
    axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
    assert np.degrees(angle) == pytest.approx(6.38, abs=0.01)
    assert abs(axis @ T[:3, 2]) < 1e-12


def test_aim_z_at_edge_cases():
    T = np.eye(4)
    assert np.allclose(aim_z_at(T, [0.0, 0.0, 0.3]), T)
    behind = aim_z_at(T, [0.0, 0.0, -0.3])  # half turn about T's x axis
    assert np.allclose(behind[:3, 2], [0.0, 0.0, -1.0]) and np.allclose(behind[:3, 0], [1, 0, 0])
    with pytest.raises(ValueError, match="point_m"):
        aim_z_at(T, [0.0, 0.0, 0.0])
    nearly = aim_z_at(T, [3e-14, 0.0, 0.3])  # a 1e-13 rad turn: no turn, never a half turn
    np.testing.assert_allclose(nearly, T, atol=1e-12)


def test_rotation_about_axis_rodrigues():
    assert np.allclose(rotation_about_axis([0, 0, 2.0], np.pi / 2) @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(rotation_about_axis([0, 0, 1], 0.3), rot_z(0.3), atol=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(100):
        axis, angle = rng.normal(size=3), rng.uniform(-np.pi, np.pi)
        R = rotation_about_axis(axis, angle)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(R @ axis, axis)
        assert np.isclose(np.trace(R), 1 + 2 * np.cos(angle))


def test_rotation_about_the_fulcrum_keeps_the_shaft_through_it():
    # π/6 about the world Y axis through F (the paper's experiment motion).
    T = aim_z_at(pose_mm_zyz_to_transform(H2), F_M)
    T2 = rotate_about_axis_through_point(T, [0, 1, 0], np.pi / 6, F_M)
    d0, a0 = axis_point_distance(T, F_M)
    d1, a1 = axis_point_distance(T2, F_M)
    assert d1 < 1e-12 and a1 == pytest.approx(a0, abs=1e-12)
    dR = T2[:3, :3] @ T[:3, :3].T
    assert np.allclose(dR, rotation_about_axis([0, 1, 0], np.pi / 6), atol=1e-15)
    back = rotate_about_axis_through_point(T2, [0, 1, 0], -np.pi / 6, F_M)
    assert np.allclose(back, T, atol=1e-14)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: matrix_to_zyz(np.full((3, 3), np.nan)), "R"),
        (lambda: matrix_to_zyz(2 * np.eye(3)), "R"),
        (lambda: matrix_to_zyz(np.eye(4)), "R"),
        (lambda: transform_to_pose_mm_zyz(np.eye(3)), "T"),
        (lambda: transform_to_pose_mm_zyz(transform(np.eye(3), [np.inf, 0, 0])), "T"),
        (lambda: axis_point_distance(np.eye(4), [0, 0]), "point_m"),
        (lambda: aim_z_at(np.eye(4), [np.nan, 0, 0]), "point_m"),
        (lambda: rotation_about_axis([0, 0, 0], 1.0), "axis"),
        (lambda: rotation_about_axis([0, 0, 1], np.nan), "angle_rad"),
        (lambda: rotate_about_axis_through_point(np.eye(4), [0, 0, 1], 1.0, [1, 2]), "point_m"),
        (lambda: point_along_z(np.eye(4), float("inf")), "distance_m"),
        (lambda: pose_mm_zyz_to_transform([1, 2, 3]), "pose"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_cross3_gives_the_bits_of_np_cross_and_det3_the_determinant():
    """cross3 replaces np.cross on the per-sample path: the lockstep results stay
    bit-identical only if every product and difference is the same, signed zeros included."""
    rng = np.random.default_rng(7)
    vectors = np.vstack([rng.normal(size=(500, 3)) * 10.0 ** rng.integers(-6, 4, (500, 1)),
                         [[0.0, 0.0, 1.0], [-0.0, 0.0, -0.0], [0.0, -2.0, 0.0], [1e-300, 0, 1]]])
    for a, b in zip(vectors, vectors[::-1]):
        assert np.array_equal(np.signbit(cross3(a, b)), np.signbit(np.cross(a, b)))
        assert cross3(a, b).tobytes() == np.cross(a, b).tobytes()
    for angles in rng.uniform(-np.pi, np.pi, (50, 3)):
        R = zyz_to_matrix(*angles)
        assert det3(R) == pytest.approx(np.linalg.det(R), abs=1e-14)
        assert det3(R @ np.diag([1.0, 1.0, -1.0])) == pytest.approx(-1.0, abs=1e-12)


@pytest.mark.parametrize("R", [np.diag([1.0, 1.0, -1.0]), np.diag([1.0, 1.0, 1.0 + 2e-6]),
                               rot_z(0.3) * (1.0 + 1e-5)])
def test_a_reflection_or_a_non_orthonormal_matrix_is_not_a_rotation(R):
    with pytest.raises(ValueError, match="not a proper rotation"):
        as_rotation(R, "R")
    with pytest.raises(ValueError, match="T"):
        as_transform(transform(R, [0.0, 0.0, 0.0]), "T")
    T = transform(rot_z(0.3), [0.0, 0.0, 0.0])
    T[3, 0] = 1e-9
    with pytest.raises(ValueError, match="last row"):
        as_transform(T, "T")
