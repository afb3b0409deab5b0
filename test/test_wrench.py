"""Bias and gravity compensation and the static-pose calibration (spas_control/wrench.py).

Numbers a reader can check: a 0.2 kg instrument weighs 0.2·9.81 = 1.962 N; with its COM 0.1 m
down the shaft, held horizontal, it loads the sensor with 0.1·1.962 = 0.1962 N·m.
"""

import numpy as np
import pytest

from spas_control.geometry import rot_y, rot_z, zyz_to_matrix
from spas_control.wrench import (
    CompensationParams,
    calibrate,
    compensate,
    fit_quality,
    gravity_wrench,
)

MASS_KG = 0.2
COM_M = np.array([0.0, 0.0, 0.1])
SHAFT_DOWN = np.diag([1.0, -1.0, -1.0])  # sensor z (the shaft) pointing down in world
SHAFT_HORIZONTAL = rot_y(np.pi / 2)  # sensor z along world +x
TRUE = CompensationParams(bias=[0.3, -0.2, 0.5, 0.01, -0.02, 0.005], mass_kg=0.25,
                          com_sensor_m=[0.002, -0.001, 0.12])


def random_rotations(n, seed):
    rng = np.random.default_rng(seed)
    return np.array([zyz_to_matrix(*rng.uniform(-np.pi, np.pi, 3)) for _ in range(n)])


def readings(params, Rs, noise_f_n=0.0, noise_m_nm=0.0, seed=0):
    rng = np.random.default_rng(seed)
    W = np.array([params.bias + gravity_wrench(R, params.mass_kg, params.com_sensor_m)
                  for R in Rs])
    W[:, :3] += rng.normal(0.0, noise_f_n, (len(Rs), 3)) if noise_f_n else 0.0
    W[:, 3:] += rng.normal(0.0, noise_m_nm, (len(Rs), 3)) if noise_m_nm else 0.0
    return W


def test_weight_of_a_hanging_instrument_is_along_the_shaft_with_no_moment():
    w = gravity_wrench(SHAFT_DOWN, MASS_KG, COM_M)
    np.testing.assert_allclose(w, [0, 0, 1.962, 0, 0, 0], atol=1e-12)


def test_weight_of_a_horizontal_instrument_gives_the_lever_moment():
    # gravity in the sensor frame is +x; F = 1.962 N along x, M = c × F = 0.1962 N·m about y
    w = gravity_wrench(SHAFT_HORIZONTAL, MASS_KG, COM_M)
    np.testing.assert_allclose(w, [1.962, 0, 0, 0, 0.1962, 0], atol=1e-12)


def test_compensating_a_pure_weight_gives_zero():
    params = CompensationParams(bias=[0.1, 0.2, 0.3, 0.01, 0.02, 0.03], mass_kg=MASS_KG,
                                com_sensor_m=COM_M)
    for R in [SHAFT_DOWN, SHAFT_HORIZONTAL, *random_rotations(20, seed=1)]:
        raw = params.bias + gravity_wrench(R, MASS_KG, COM_M)
        np.testing.assert_allclose(compensate(raw, R, params), np.zeros(6), atol=1e-12)


def test_compensated_wrench_is_the_external_force_and_its_moment_d_z_cross_f():
    # 1 N lateral (sensor x) at d = 0.2 m along the shaft: M = d·(z × F) = (0, 0.2, 0) N·m
    params = CompensationParams.nominal(MASS_KG, COM_M)
    R = rot_z(0.7) @ SHAFT_DOWN
    F = np.array([1.0, 0.0, 0.0])
    raw = gravity_wrench(R, MASS_KG, COM_M) + np.concatenate([F, 0.2 * np.cross([0, 0, 1], F)])
    np.testing.assert_allclose(compensate(raw, R, params), [1, 0, 0, 0, 0.2, 0], atol=1e-12)


def test_calibration_recovers_bias_mass_and_com_exactly_from_noiseless_poses():
    Rs = random_rotations(6, seed=2)
    fit = calibrate(readings(TRUE, Rs), Rs)
    np.testing.assert_allclose(fit.params.bias, TRUE.bias, atol=1e-12)
    assert fit.params.mass_kg == pytest.approx(TRUE.mass_kg, abs=1e-12)
    np.testing.assert_allclose(fit.params.com_sensor_m, TRUE.com_sensor_m, atol=1e-12)
    assert fit.quality.max_force_n < 1e-12 and fit.quality.max_moment_nm < 1e-12
    assert fit.n_poses == 6 and 1.0 <= fit.condition_number < 10.0


def test_calibration_with_sensor_noise_is_accurate_to_the_stated_figures():
    # 50 poses, noise 0.05 N / 0.002 N·m per axis (one sample per pose): expected errors are
    # about σ/√N: bias 7 mN, mass 0.05/9.81/√50 = 0.7 g, COM across the shaft
    # 0.002/(2.45·√50) = 0.1 mm; along the shaft c = (m·c)/m also carries the mass error,
    # 0.12 m · 0.7/250 = 0.3 mm.
    Rs = random_rotations(50, seed=3)
    fit = calibrate(readings(TRUE, Rs, 0.05, 0.002, seed=4), Rs)
    print(f"\nnoisy fit: bias err {np.abs(fit.params.bias - TRUE.bias).max():.4f},"
          f" mass err {abs(fit.params.mass_kg - TRUE.mass_kg) * 1e3:.3f} g,"
          f" com err {np.abs(fit.params.com_sensor_m - TRUE.com_sensor_m).max() * 1e3:.3f} mm,"
          f" rms residual {fit.quality.rms_force_n:.4f} N / {fit.quality.rms_moment_nm:.5f} N·m,"
          f" cond {fit.condition_number:.2f}")
    assert np.abs(fit.params.bias[:3] - TRUE.bias[:3]).max() < 0.03  # N
    assert np.abs(fit.params.bias[3:] - TRUE.bias[3:]).max() < 0.0015  # N·m
    assert abs(fit.params.mass_kg - TRUE.mass_kg) < 0.003  # kg
    assert np.abs(fit.params.com_sensor_m[:2] - TRUE.com_sensor_m[:2]).max() < 0.0005  # m
    assert abs(fit.params.com_sensor_m[2] - TRUE.com_sensor_m[2]) < 0.0015  # m
    # the residual is the noise: |3-axis noise| ≈ σ·√3 = 0.087 N
    assert 0.05 < fit.quality.rms_force_n < 0.12


def test_fit_quality_shows_a_wrong_mass_as_a_residual_of_its_weight():
    # 20 % too light: the residual force is 0.2·0.25·9.81 = 0.49 N in every pose
    Rs = random_rotations(10, seed=5)
    wrong = CompensationParams(bias=TRUE.bias, mass_kg=0.8 * TRUE.mass_kg,
                               com_sensor_m=TRUE.com_sensor_m)
    q = fit_quality(wrong, readings(TRUE, Rs), Rs)
    assert q.rms_force_n == pytest.approx(0.2 * 0.25 * 9.81, rel=1e-9)


def test_too_few_poses_are_refused():
    Rs = random_rotations(2, seed=6)
    with pytest.raises(ValueError, match="at least 3"):
        calibrate(readings(TRUE, Rs), Rs)


def test_one_gravity_direction_is_refused():
    # spinning the shaft about the vertical does not change gravity in the sensor frame
    Rs = np.array([rot_z(a) @ SHAFT_DOWN for a in np.linspace(0, 3, 8)])
    with pytest.raises(ValueError, match="rank"):
        calibrate(readings(TRUE, Rs), Rs)


def test_two_gravity_directions_leave_the_com_along_their_difference_undetermined():
    Rs = np.array([SHAFT_DOWN] * 4 + [SHAFT_HORIZONTAL] * 4)
    with pytest.raises(ValueError, match=r"rank 9 < 10"):
        calibrate(readings(TRUE, Rs), Rs)


def test_nearly_equal_orientations_are_refused_by_the_condition_number():
    # ±0.01 rad tilts: condition number ≈ 4/0.01 = 400 > 100
    tilts = [np.eye(3), rot_y(0.01), rot_y(-0.01), rot_z(0.01) @ rot_y(0.01)]
    Rs = np.array([zyz_to_matrix(0.3, 2.0, 0.1) @ T for T in tilts])
    with pytest.raises(ValueError, match="condition number"):
        calibrate(readings(TRUE, Rs), Rs)


def test_bad_input_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="raw"):
        compensate([0, 0, np.nan, 0, 0, 0], SHAFT_DOWN, TRUE)
    with pytest.raises(ValueError, match="raw"):
        compensate([0, 0, 0], SHAFT_DOWN, TRUE)
    with pytest.raises(ValueError, match="R_world_sensor"):
        compensate(np.zeros(6), 2 * np.eye(3), TRUE)
    with pytest.raises(ValueError, match="mass_kg"):
        CompensationParams(bias=np.zeros(6), mass_kg=-1.0, com_sensor_m=COM_M)
    with pytest.raises(ValueError, match="raw_wrenches"):
        calibrate(np.full((4, 6), np.inf), random_rotations(4, seed=7))


def test_yaml_round_trip_and_errors_name_field_and_file(tmp_path):
    path = TRUE.save(tmp_path / "arm1.yaml", extra={"fit": {"n_poses": 6}})
    back = CompensationParams.load(path)
    np.testing.assert_array_equal(back.bias, TRUE.bias)
    assert back.mass_kg == TRUE.mass_kg
    np.testing.assert_array_equal(back.com_sensor_m, TRUE.com_sensor_m)

    bad = tmp_path / "bad.yaml"
    bad.write_text("bias: [0, 0, 0, 0, 0]\nmass_kg: 0.2\ncom_sensor_m: [0, 0, 0.1]\n")
    with pytest.raises(ValueError, match=r"bias in .*bad\.yaml.*shape \(6,\)"):
        CompensationParams.load(bad)
    bad.write_text("bias: [0, 0, 0, 0, 0, 0]\nmass_kg: .nan\ncom_sensor_m: [0, 0, 0.1]\n")
    with pytest.raises(ValueError, match=r"mass_kg in .*bad\.yaml.*finite"):
        CompensationParams.load(bad)
    bad.write_text("bias: [0, 0, 0, 0, 0, 0]\nmass_kg: 0.2\n")
    with pytest.raises(ValueError, match=r"com_sensor_m in .*bad\.yaml: missing"):
        CompensationParams.load(bad)
    bad.write_text("bias: [0, 0,\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: malformed YAML"):
        CompensationParams.load(bad)
    with pytest.raises(ValueError, match=r"nope\.yaml: cannot read"):
        CompensationParams.load(tmp_path / "nope.yaml")
