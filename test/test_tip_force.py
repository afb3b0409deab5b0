"""The tip-force solver (spas_control/tip_force.py) on synthetic wrenches: a case checkable by
hand, exact recovery of random noiseless cases, an off-axis tip, torsion as residual, the
noisy case's error against its analytic value, and refused input."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spas_control.geometry import transform
from spas_control.tip_force import design_matrix, estimate_tip_force, solve_tip_force

NOISE_F_N, NOISE_M_NM = 0.05, 0.002  # the scenarios' sensor noise (config/experiments/*.yaml)


def wrench_of(F_m, d, F_P, r_P):
    """[f; m] of F_m at d·z and F_P at r_P (sensor frame): M = r × F."""
    z = np.array([0.0, 0.0, 1.0])
    F_m, F_P, r_P = (np.asarray(v, dtype=float) for v in (F_m, F_P, r_P))
    return np.concatenate([F_m + F_P, np.cross(d * z, F_m) + np.cross(r_P, F_P)])


def test_a_case_checkable_by_hand():
    # F_m = (1, 0, 0) N at d = 0.2 m, F_P = (0, 0.5, -1) N at L = 0.3 m:
    # f = (1, 0.5, -1); m = 0.2·(0, 1, 0) + 0.3·(-0.5, 0, 0) = (-0.15, 0.2, 0)
    w = np.array([1.0, 0.5, -1.0, -0.15, 0.2, 0.0])
    est = solve_tip_force(w, 0.2, [0.0, 0.0, 0.3])
    assert est.valid and est.lever_m == pytest.approx(0.1)
    np.testing.assert_allclose(est.tip_force_sensor_n, [0.0, 0.5, -1.0], atol=1e-12)
    np.testing.assert_allclose(est.abdominal_force_sensor_n, [1.0, 0.0, 0.0], atol=1e-12)
    assert est.residual_force_n < 1e-12 and est.residual_moment_nm < 1e-12
    assert design_matrix(0.2, [0.0, 0.0, 0.3]).shape == (6, 5)


def test_random_noiseless_wrenches_are_recovered_exactly_in_world():
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        R = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        p_S = rng.uniform(-0.5, 0.5, 3)
        d = rng.uniform(0.1, 0.25)
        L = d + rng.uniform(0.02, 0.2)  # tip 20-200 mm beyond the fulcrum
        F_m_s = np.array([*rng.uniform(-2.0, 2.0, 2), 0.0])  # abdominal, up to 2 N per axis
        F_P_s = rng.uniform(-3.0, 3.0, 3)
        w = wrench_of(F_m_s, d, F_P_s, [0.0, 0.0, L])
        T = transform(R, p_S)
        p_F = p_S + d * R[:, 2] + R @ np.array([*rng.uniform(-0.01, 0.01, 2), 0.0])  # off axis
        out = estimate_tip_force(w, T, p_F, p_S + L * R[:, 2])
        worst = max(worst, np.abs(out.tip_force_world_n - R @ F_P_s).max(),
                    np.abs(out.abdominal_force_world_n - R @ F_m_s).max())
        assert out.solution.residual_moment_nm < 1e-9
    print(f"noiseless: worst force error {worst:.2e} N over 200 random cases")
    assert worst < 1e-9


def test_an_off_axis_tip_is_solved_exactly_by_least_squares():
    r_P = np.array([0.004, -0.002, 0.3])  # e.g. a jaw 4 mm off the shaft axis
    F_m, F_P = [0.7, -1.2, 0.0], [0.3, 0.8, -1.5]
    est = solve_tip_force(wrench_of(F_m, 0.2, F_P, r_P), 0.2, r_P)
    np.testing.assert_allclose(est.tip_force_sensor_n, F_P, atol=1e-9)
    np.testing.assert_allclose(est.abdominal_force_sensor_n, F_m, atol=1e-9)
    assert est.residual_force_n < 1e-9 and est.residual_moment_nm < 1e-9


def test_torsion_about_the_shaft_is_the_residual():
    w = wrench_of([1.0, 0.0, 0.0], 0.2, [0.0, 0.5, -1.0], [0.0, 0.0, 0.3])
    w[5] += 0.01  # 0.01 N·m about z: neither force can make it
    est = solve_tip_force(w, 0.2, [0.0, 0.0, 0.3])
    np.testing.assert_allclose(est.tip_force_sensor_n, [0.0, 0.5, -1.0], atol=1e-12)
    assert est.residual_moment_nm == pytest.approx(0.01, abs=1e-12)


def test_sensor_noise_error_matches_its_analytic_value():
    """σ_F = 0.05 N, σ_M = 0.002 N·m, d = 0.2 m, L = 0.3 m (arm 2's start: ~0.1 m inserted).
    P_x = (m_y − d·f_x)/(L − d): σ = √(σ_M² + d²σ_F²)/(L − d) = 0.102 N, the same for P_y;
    P_z = f_z: 0.05 N. RMS of |error| = √(2·0.102² + 0.05²) = 0.153 N."""
    rng = np.random.default_rng(3)
    d, L = 0.2, 0.3
    F_m, F_P = np.array([1.5, -1.0, 0.0]), np.array([0.4, -0.3, -1.5])  # 1.8 N wall, 1.6 N tip
    clean = wrench_of(F_m, d, F_P, [0.0, 0.0, L])
    errors = []
    for _ in range(4000):
        noise = np.concatenate([rng.normal(0, NOISE_F_N, 3), rng.normal(0, NOISE_M_NM, 3)])
        est = solve_tip_force(clean + noise, d, [0.0, 0.0, L], NOISE_F_N, NOISE_M_NM)
        errors.append(est.tip_force_sensor_n - F_P)
    errors = np.array(errors)
    rms = math.sqrt(np.mean(np.sum(errors ** 2, axis=1)))
    lateral = math.sqrt(NOISE_M_NM ** 2 + d ** 2 * NOISE_F_N ** 2) / (L - d)
    expected = math.sqrt(2 * lateral ** 2 + NOISE_F_N ** 2)
    print(f"noisy (0.05 N, 0.002 N·m; d = 0.2 m, L = 0.3 m): tip force error RMS {rms:.4f} N "
          f"(analytic {expected:.4f} N), per axis {np.sqrt(np.mean(errors ** 2, axis=0))} N, "
          f"max {np.linalg.norm(errors, axis=1).max():.3f} N")
    assert rms == pytest.approx(expected, rel=0.1)
    assert np.abs(errors.mean(axis=0)).max() < 0.01  # unbiased


def test_the_tip_at_the_fulcrum_is_not_solved():
    est = solve_tip_force(np.ones(6), 0.2, [0.0, 0.0, 0.203])
    assert not est.valid and "cannot be told apart" in est.reason
    assert not est.tip_force_sensor_n.any()


@pytest.mark.parametrize("bad", [[math.nan, 0, 0, 0, 0, 0], [0.0] * 5, [math.inf] * 6])
def test_bad_wrenches_are_refused(bad):
    with pytest.raises(ValueError, match="wrench_sensor"):
        solve_tip_force(bad, 0.2, [0.0, 0.0, 0.3])
    with pytest.raises(ValueError, match="tip_point_sensor_m"):
        solve_tip_force(np.zeros(6), 0.2, [0.0, math.nan, 0.3])


def test_the_tip_force_filter_is_a_first_order_low_pass_that_restarts_without_an_estimate():
    from spas_control.tip_force import TipForceFilter

    dt = 0.015
    lp = TipForceFilter(math.log(2.0) / (2.0 * math.pi * dt))  # alpha = 1/2 per cycle
    np.testing.assert_allclose(lp.step([2.0, 0.0, 0.0], dt), [2.0, 0.0, 0.0])  # starts there
    np.testing.assert_allclose(lp.step([0.0, 0.0, 0.0], dt), [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(lp.step([0.0, 0.0, 4.0], dt), [0.5, 0.0, 2.0], atol=1e-15)
    np.testing.assert_array_equal(lp.step(None, dt), np.zeros(3))  # no estimate: zeros ...
    np.testing.assert_allclose(lp.step([0.0, 3.0, 0.0], dt), [0.0, 3.0, 0.0])  # ... restart
    with pytest.raises(ValueError, match="cutoff_hz"):
        TipForceFilter(0.0)
