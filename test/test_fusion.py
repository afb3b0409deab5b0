"""Kalman measurement fusion (eqs. 6–7) and the three cases of Fig. 3."""

import numpy as np
import pytest

from spas_control.fusion import FulcrumFusion, FusionResult

F_M = np.array([0.433, 0.0634, -0.4153])  # the paper's fulcrum (m)
MM2 = 1e-6  # 1 mm² in m²


def test_fused_variance_below_each_arms_alone():
    """σ1 = 2 mm, σ2 = 3 mm, flat prior: fused variance 1/(1/4 + 1/9) = 36/13 = 2.77 mm²."""
    kw = {"x0_m": np.zeros(3), "P0": 1.0, "Q": 0.0, "R": [4 * MM2, 9 * MM2]}
    z1, z2 = F_M + 0.001, F_M - 0.002
    both = FulcrumFusion(**kw).step([z1, z2], [False, False])
    arm1 = FulcrumFusion(**kw).step([z1, z2], [False, True])
    arm2 = FulcrumFusion(**kw).step([z1, z2], [True, False])
    v_both, v1, v2 = (np.diag(r.covariance)[0] / MM2 for r in (both, arm1, arm2))
    print(f"posterior variance: arm 1 alone {v1:.3f} mm², arm 2 alone {v2:.3f} mm², "
          f"fused {v_both:.3f} mm² (36/13 = {36 / 13:.3f})")
    assert both.case == "fuse" and arm1.case == "single:1" and arm2.case == "single:2"
    assert v_both == pytest.approx(36 / 13, rel=1e-5)
    assert v1 == pytest.approx(4.0, rel=1e-5) and v2 == pytest.approx(9.0, rel=1e-5)
    assert v_both < v1 < v2
    # the fused mean is the inverse-variance weighted mean: (9·z1 + 4·z2)/13
    assert np.allclose(both.mean_m, (9 * z1 + 4 * z2) / 13, atol=1e-9)


def test_converges_to_the_true_fulcrum_on_noisy_data():
    """Prior 35 mm off along x (Table III exp. 1 error), σ = 5 mm per arm, 1000 cycles (15 s)."""
    rng = np.random.default_rng(20)
    sigma = 0.005
    fusion = FulcrumFusion(F_M + [0.035, 0, 0], P0=0.05**2, Q=1e-10, R=sigma**2)
    errors_mm = []
    for _ in range(1000):
        z = [F_M + rng.normal(0, sigma, 3), F_M + rng.normal(0, sigma, 3)]
        result = fusion.step(z, [False, False])
        errors_mm.append(np.linalg.norm(result.mean_m - F_M) * 1e3)
    sd_mm = np.sqrt(np.diag(result.covariance)) * 1e3
    print(f"error after 1, 10, 100, 1000 cycles: {errors_mm[0]:.2f}, {errors_mm[9]:.2f}, "
          f"{errors_mm[99]:.2f}, {errors_mm[-1]:.2f} mm; posterior σ {sd_mm[0]:.3f} mm")
    assert errors_mm[-1] < 0.5
    assert np.all(np.abs(result.mean_m - F_M) * 1e3 < 4 * sd_mm)
    assert errors_mm[-1] < errors_mm[9] < errors_mm[0] < 35.0


def test_both_touching_holds_the_estimate_bit_for_bit():
    fusion = FulcrumFusion(F_M, P0=1e-4, Q=1e-8, R=1e-5)
    fusion.step([F_M + 0.003, F_M - 0.001], [False, False])
    before_mean, before_P = fusion.mean_m, fusion.covariance
    for _ in range(100):
        result = fusion.step([F_M + 0.05, F_M - 0.05], [True, True])
        assert result.case == "hold" and result.used == (False, False)
    assert result.mean_m.tobytes() == before_mean.tobytes()
    assert np.allclose(result.covariance, before_P + 100 * 1e-8 * np.eye(3), atol=1e-18)
    # no valid measurement (None from the lateral-force gate) holds too
    assert fusion.step([None, None], [False, False]).mean_m.tobytes() == before_mean.tobytes()


def test_single_arm_update_uses_only_that_arm():
    """Arm 2 touching: its (wrong) point has no effect; the update is the 1-arm formula
    x = x0 + P/(P + R)·(z1 − x0), P' = P·R/(P + R)."""
    x0, P, R = F_M, 4 * MM2, 1 * MM2
    z1 = F_M + [0.002, -0.001, 0.0005]
    results = [
        FulcrumFusion(x0, P0=P, Q=0.0, R=R).step([z1, z2], [False, True])
        for z2 in (F_M + 0.1, F_M - 0.3, None)
    ]
    for r in results:
        assert r.case == "single:1" and r.used == (True, False)
        assert np.array_equal(r.mean_m, results[0].mean_m)
        assert np.allclose(r.mean_m, x0 + P / (P + R) * (z1 - x0), atol=1e-15)
        assert np.allclose(r.covariance, P * R / (P + R) * np.eye(3), atol=1e-18)


def test_non_finite_measurement_is_rejected_and_reported():
    fusion = FulcrumFusion(F_M, P0=MM2, Q=0.0, R=MM2)
    r = fusion.step([F_M + 0.001, np.array([np.nan, 0, 0])], [False, False])
    assert isinstance(r, FusionResult)
    assert r.case == "single:1" and r.rejected == (False, True) and r.used == (True, False)
    assert np.all(np.isfinite(r.mean_m)) and np.all(np.isfinite(r.covariance))
    r = fusion.step([[np.inf, 0, 0], [0, np.nan, 0]], [False, False])
    assert r.case == "hold" and r.rejected == (True, True)


def test_quality_factor_scales_R():
    """r_scale = 4 on arm 2 (σ 1 mm → 2 mm): fused variance 1/(1 + 1/4) = 0.8 mm²."""
    r = FulcrumFusion(F_M, P0=1.0, Q=0.0, R=MM2).step([F_M, F_M], [False, False], [1.0, 4.0])
    assert np.diag(r.covariance)[0] / MM2 == pytest.approx(0.8, rel=1e-5)


def test_three_arms_subset_case():
    fusion = FulcrumFusion(np.zeros(3), P0=1.0, Q=0.0, R=[MM2, MM2, MM2])
    assert fusion.kf.dim_z == 9
    r = fusion.step([F_M, F_M, F_M], [False, True, False])
    assert r.case == "subset:1,3" and r.used == (True, False, True)
    assert np.diag(r.covariance)[0] / MM2 == pytest.approx(0.5, rel=1e-5)
    assert fusion.step([F_M, F_M, F_M], [False] * 3).case == "fuse"


def test_two_arm_filter_is_the_papers_dim_z_6_with_H_I_I():
    fusion = FulcrumFusion(F_M, P0=1e-4, Q=1e-9, R=1e-6)
    assert (fusion.kf.dim_x, fusion.kf.dim_z) == (3, 6)
    assert np.array_equal(fusion.kf.H, np.vstack([np.eye(3), np.eye(3)]))
    assert np.array_equal(fusion.kf.F, np.eye(3))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"x0_m": [0, 0]}, "x0_m"),
        ({"x0_m": [np.nan, 0, 0]}, "x0_m"),
        ({"P0": -1.0}, "P0"),
        ({"P0": np.ones((2, 2))}, "P0"),
        ({"Q": np.nan}, "Q"),
        ({"R": [MM2, np.zeros((3, 3))]}, r"R\[1\]"),
        ({"R": MM2, "n_arms": 0}, "n_arms"),
        ({"R": [MM2, MM2], "n_arms": 3}, "R"),
    ],
)
def test_bad_construction_raises_value_error_naming_the_field(kwargs, name):
    args = {"x0_m": F_M, "P0": MM2, "Q": 0.0, "R": MM2}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        FulcrumFusion(**args)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda f: f.step([F_M], [False, False]), "measurements"),
        (lambda f: f.step([F_M, F_M], [False]), "touching"),
        (lambda f: f.step([F_M, [0, 0]], [False, False]), r"measurements\[1\]"),
        (lambda f: f.step([F_M, F_M], [False, False], [1.0, 0.0]), "r_scale"),
        (lambda f: f.step([F_M, F_M], [False, False], [1.0, np.nan]), "r_scale"),
    ],
)
def test_bad_step_input_raises_value_error_naming_the_field(call, name):
    with pytest.raises(ValueError, match=name):
        call(FulcrumFusion(F_M, P0=MM2, Q=0.0, R=MM2))
