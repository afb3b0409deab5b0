"""Fulcrum measurement (eqs. 3–4): a force F at d·z gives M = d·(z × F); d and the point are
recovered, noise is reported, and a too small lateral force gives "no measurement"."""

import numpy as np
import pytest

from spas_control.fulcrum import (
    FulcrumMeasurement,
    fulcrum_distance,
    fulcrum_point,
    lateral_force,
    measure_fulcrum,
)
from spas_control.geometry import (
    aim_z_at,
    pose_mm_zyz_to_transform,
    rotation_about_axis,
    transform,
)

Z = np.array([0.0, 0.0, 1.0])
F_M = np.array([433.0, 63.4, -415.3]) / 1000.0  # the paper's fulcrum (m)


def wrench_of_force_at(d_m: float, force_n) -> np.ndarray:
    """Compensated wrench of one force applied at d·z on the shaft (moment M = r × F)."""
    force_n = np.asarray(force_n, dtype=float)
    return np.concatenate([force_n, np.cross(d_m * Z, force_n)])


def random_pose(rng) -> np.ndarray:
    R = rotation_about_axis(rng.normal(size=3), rng.uniform(0.0, np.pi))
    return transform(R, rng.uniform(-0.5, 0.5, 3))


def test_noiseless_distance_and_point_recovered_below_0p01_mm_in_1000_configurations():
    rng = np.random.default_rng(10)
    worst_d = worst_p = 0.0
    for _ in range(1000):
        T = random_pose(rng)
        d = rng.uniform(0.02, 0.4)
        direction = rng.uniform(0.0, 2 * np.pi)
        magnitude = rng.uniform(0.5, 10.0)
        F = [magnitude * np.cos(direction), magnitude * np.sin(direction), rng.uniform(-5, 5)]
        m = measure_fulcrum(wrench_of_force_at(d, F), T, min_lateral_force_n=0.4)
        assert m.valid and m.lateral_force_n == pytest.approx(magnitude)
        worst_d = max(worst_d, abs(m.distance_m - d))
        worst_p = max(worst_p, np.linalg.norm(m.point_world_m - (T[:3, 3] + d * T[:3, 2])))
        assert m.residual_nm < 1e-12
    print(f"noiseless: max |d error| = {worst_d * 1e3:.1e} mm, max |point error| = "
          f"{worst_p * 1e3:.1e} mm over 1000 random configurations")
    assert worst_d < 1e-5 and worst_p < 1e-5


def test_abdominal_force_at_the_paper_fulcrum_gives_F_from_H1():
    """H1 re-aimed at F (0.1 mm off otherwise); the wall pushes at F: eq. (4) returns F."""
    T = aim_z_at(pose_mm_zyz_to_transform((532.1, -72.6, -307.2, 2.2, 2.142, -1.745)), F_M)
    R = T[:3, :3]
    K_a, r_m = 300.0, np.array([0.004, -0.002, 0.0])  # eq. (2): F_m = K_a · r_m, world frame
    F_world = -K_a * (r_m - (r_m @ R[:, 2]) * R[:, 2])  # lateral part, on the instrument
    d_true = float((F_M - T[:3, 3]) @ R[:, 2])
    m = measure_fulcrum(wrench_of_force_at(d_true, R.T @ F_world), T)
    assert m.valid
    assert np.linalg.norm(m.point_world_m - F_M) < 1e-12
    assert m.distance_m == pytest.approx(0.2000, abs=1e-4)  # 200.0 mm, as in test_geometry


def test_sign_of_the_whole_wrench_does_not_change_d():
    w = wrench_of_force_at(0.17, [1.2, -0.7, 0.3])
    assert fulcrum_distance(-w) == pytest.approx(fulcrum_distance(w)) == pytest.approx(0.17)


def test_wrong_moment_convention_is_caught_by_the_plausibility_gate():
    w = wrench_of_force_at(0.17, [1.2, -0.7, 0.3])
    w_f_cross_r = np.concatenate([w[:3], -w[3:]])  # a sensor reporting F × r
    m = measure_fulcrum(w_f_cross_r, np.eye(4), max_distance_m=0.5)
    assert not m.valid and m.distance_m is None and "outside" in m.reason
    assert measure_fulcrum(w, np.eye(4), max_distance_m=0.1).valid is False
    assert measure_fulcrum(w, np.eye(4), max_distance_m=0.5).valid is True


def test_torsion_and_tip_force_show_up_in_the_residual():
    w = wrench_of_force_at(0.2, [2.0, 0.0, 0.0])
    w[5] += 0.01  # 0.01 N·m torsion about the shaft: d unchanged, residual 0.01 N·m
    m = measure_fulcrum(w, np.eye(4))
    assert m.distance_m == pytest.approx(0.2, abs=1e-15)
    assert m.residual_nm == pytest.approx(0.01, abs=1e-15)
    # eq. (3) with tissue: F_P = (0, 1, 0) N at the tip 0.3 m: fit d biased, residual ≠ 0
    w_tissue = wrench_of_force_at(0.2, [2.0, 0.0, 0.0]) + wrench_of_force_at(0.3, [0.0, 1.0, 0])
    m = measure_fulcrum(w_tissue, np.eye(4))
    # (z×F) = (0, 2, 0) + (-1, 0, 0); M = (0, 0.4, 0) + (-0.3, 0, 0) → d = 1.1/5 = 0.22 m
    assert m.distance_m == pytest.approx(0.22, abs=1e-15)
    # M − d·(z×F) = (-0.3 + 0.22, 0.4 − 0.44, 0) = (-0.08, -0.04, 0) → 0.0894 N·m
    assert m.residual_nm == pytest.approx(np.hypot(0.08, 0.04), abs=1e-15)


@pytest.mark.parametrize("lateral_n", [1.0, 2.0, 5.0])
def test_error_with_sensor_noise_0p05_N_0p002_Nm(lateral_n):
    """First order: σ_d = √(σ_M² + d²·σ_F²) / |z × F| (only the x, y noise components act)."""
    rng = np.random.default_rng(int(lateral_n * 100))
    sigma_F, sigma_M, d, n = 0.05, 0.002, 0.2, 4000
    T = pose_mm_zyz_to_transform((532.1, -72.6, -307.2, 2.2, 2.142, -1.745))
    errors = []
    for _ in range(n):
        direction = rng.uniform(0.0, 2 * np.pi)
        F = [lateral_n * np.cos(direction), lateral_n * np.sin(direction), 0.5]
        w = wrench_of_force_at(d, F) + np.concatenate(
            [rng.normal(0, sigma_F, 3), rng.normal(0, sigma_M, 3)]
        )
        m = measure_fulcrum(w, T)
        assert m.valid
        errors.append(m.distance_m - d)
        assert np.linalg.norm(m.point_world_m - (T[:3, 3] + m.distance_m * T[:3, 2])) < 1e-15
    errors = np.array(errors)
    rms_mm = float(np.sqrt(np.mean(errors**2))) * 1e3
    predicted_mm = np.sqrt(sigma_M**2 + d**2 * sigma_F**2) / lateral_n * 1e3
    print(f"noise 0.05 N / 0.002 N·m, lateral {lateral_n:.0f} N, d = 200 mm: "
          f"RMS error {rms_mm:.2f} mm (first-order prediction {predicted_mm:.2f} mm), "
          f"mean {np.mean(errors) * 1e3:+.2f} mm, max {np.max(np.abs(errors)) * 1e3:.1f} mm")
    assert 0.85 * predicted_mm < rms_mm < 1.2 * predicted_mm
    assert abs(np.mean(errors)) * 1e3 < 0.1 * predicted_mm + 4 * predicted_mm / np.sqrt(n)


def test_no_measurement_below_the_lateral_force_threshold():
    T = pose_mm_zyz_to_transform((532.1, -72.6, -307.2, 2.2, 2.142, -1.745))
    for w in (
        wrench_of_force_at(0.2, [0.3, 0.2, 0.0]),  # 0.36 N < 0.5 N
        wrench_of_force_at(0.2, [0.0, 0.0, 4.0]),  # axial force only: no lateral force
        np.zeros(6),
        np.array([1e-9, 0, 0, 0, 0.05, 0]),  # tiny force, large moment: would give d = 5e7 m
    ):
        m = measure_fulcrum(w, T, min_lateral_force_n=0.5)
        assert isinstance(m, FulcrumMeasurement)
        assert m.valid is False and m.distance_m is None and m.point_world_m is None
        assert "below threshold" in m.reason
    m = measure_fulcrum(wrench_of_force_at(0.2, [0.6, 0.0, 0.0]), T, min_lateral_force_n=0.5)
    assert m.valid and m.distance_m == pytest.approx(0.2)


def test_helpers():
    w = wrench_of_force_at(0.25, [3.0, 4.0, 1.0])
    assert np.allclose(lateral_force(w), [-4.0, 3.0, 0.0])
    assert fulcrum_distance(w) == pytest.approx(0.25, abs=1e-15)
    assert np.allclose(fulcrum_point(np.eye(4), 0.25), [0, 0, 0.25])
    with pytest.raises(ValueError, match="unobservable"):
        fulcrum_distance(wrench_of_force_at(0.2, [0, 0, 1.0]))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"wrench_sensor": np.zeros(5)}, "wrench_sensor"),
        ({"wrench_sensor": [np.nan, 0, 0, 0, 0, 0]}, "wrench_sensor"),
        ({"T_world_sensor": np.eye(3)}, "T_world_sensor"),
        ({"T_world_sensor": np.full((4, 4), np.inf)}, "T_world_sensor"),
        ({"min_lateral_force_n": -1.0}, "min_lateral_force_n"),
        ({"min_lateral_force_n": np.nan}, "min_lateral_force_n"),
        ({"max_distance_m": 0.0}, "max_distance_m"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(kwargs, name):
    args = {"wrench_sensor": wrench_of_force_at(0.2, [1, 0, 0]), "T_world_sensor": np.eye(4)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        measure_fulcrum(**args)


def test_trocar_friction_along_and_about_the_shaft_drops_out_of_eq3():
    """The channel's friction (docs/SIMULATOR.md S1) acts along the shaft axis at a point ON the
    axis, plus a torque about it: F_f = f·z at r = s·z gives M = s·z × f·z = 0, and τ·z. Eq. (3)
    uses z × F (blind to f·z) and (z × F)·M (blind to τ·z): d and the point are unchanged to the
    bit of arithmetic, only the residual shows the torsion. By hand: the wall's 2 N along x at
    d = 0.2 m gives M = (0, 0.4, 0); 1.5 N of friction along z and 0.005 N·m about it leave
    z × F = (0, 2, 0) and (z × F)·M = 0.8, so d = 0.8/4 = 0.2 m."""
    wall = wrench_of_force_at(0.2, [2.0, 0.0, 0.0])
    friction = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.005])  # at s·z on the axis: no moment
    m0, m = measure_fulcrum(wall, np.eye(4)), measure_fulcrum(wall + friction, np.eye(4))
    assert m.distance_m == m0.distance_m == pytest.approx(0.2, abs=1e-15)
    assert m.lateral_force_n == m0.lateral_force_n == 2.0
    np.testing.assert_array_equal(m.point_world_m, m0.point_world_m)
    assert m.residual_nm == pytest.approx(0.005, abs=1e-15)
    # any friction force along z and torque about z, at any point of the axis, any pose
    rng = np.random.default_rng(4)
    for _ in range(100):
        T = random_pose(rng)
        w = wrench_of_force_at(rng.uniform(0.05, 0.35), [*rng.uniform(-3, 3, 2), 0.0])
        f = np.array([0.0, 0.0, rng.uniform(-3, 3), 0.0, 0.0, rng.uniform(-0.01, 0.01)])
        a, b = measure_fulcrum(w, T, 0.0), measure_fulcrum(w + f, T, 0.0)
        assert b.distance_m == pytest.approx(a.distance_m, rel=1e-14, abs=1e-15)
