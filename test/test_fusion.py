"""Kalman measurement fusion (eqs. 6–7) and the three cases of Fig. 3; the filter bit for bit
against filterpy's KalmanFilter, and the online import without filterpy or scipy."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterpyKalmanFilter

from spas_control.fusion import FulcrumFusion, FusionResult, KalmanFilter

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


# ------------------------------------------------------- the same filter as filterpy 2.0.0


def _same_bits(a, b) -> bool:
    """Bit-identical arrays (stricter than np.array_equal: -0.0 differs from 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _spd(rng, scale: float) -> np.ndarray:
    """A random symmetric positive-definite 3x3 of size ~scale (m²)."""
    A = rng.normal(size=(3, 3))
    return scale * (A @ A.T + 0.1 * np.eye(3))


def _filters(rng, n: int):
    """Ours and filterpy's with the same random x, P, Q, F = I, H = [I; …; I] (3n x 3)."""
    x, P, Q = F_M + rng.normal(0, 0.02, 3), _spd(rng, 1e-4), _spd(rng, 1e-9)
    pair = KalmanFilter(dim_x=3, dim_z=3 * n), FilterpyKalmanFilter(dim_x=3, dim_z=3 * n)
    for kf in pair:
        kf.x, kf.P, kf.Q = x.reshape(3, 1).copy(), P.copy(), Q.copy()
        kf.F, kf.H = np.eye(3), np.tile(np.eye(3), (n, 1))
    return pair


@pytest.mark.parametrize("n", [1, 2, 4])
def test_filter_is_filterpys_bit_for_bit_in_every_case(n):
    """300 steps of predict + an update with all n arms, a random subset of them, or none
    (hold, predict only), each arm with its own random R_i: x and P equal filterpy's exactly
    after every predict and every update."""
    rng = np.random.default_rng(100 + n)
    ours, ref = _filters(rng, n)
    R_arms = [_spd(rng, 1e-6) for _ in range(n)]
    cases = {"all": 0, "some": 0, "hold": 0}
    for step in range(300):
        for kf in (ours, ref):
            kf.predict()
        assert _same_bits(ours.x, ref.x) and _same_bits(ours.P, ref.P), f"predict, step {step}"
        case = rng.choice(["all", "some", "hold"] if n > 1 else ["all", "hold"])
        cases[case] += 1
        if case == "hold":
            continue
        arms = (list(range(n)) if case == "all" else
                sorted(rng.choice(n, size=rng.integers(1, n), replace=False)))
        k = len(arms)
        z = np.concatenate([F_M + rng.normal(0, 0.003, 3) for _ in arms]).reshape(3 * k, 1)
        R = np.zeros((3 * k, 3 * k))
        for j, i in enumerate(arms):
            R[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = R_arms[i] * rng.uniform(0.5, 4.0)
        H = np.tile(np.eye(3), (k, 1))
        for kf in (ours, ref):
            kf.update(z, R=R, H=H)
        assert _same_bits(ours.x, ref.x) and _same_bits(ours.P, ref.P), f"{case}, step {step}"
    print(f"n = {n}: {cases} steps bit-identical; final P[0, 0] {ours.P[0, 0]:.6e} m²")
    assert min(cases[c] for c in (("all", "hold") if n == 1 else cases)) > 50


@pytest.mark.parametrize("n", [1, 2, 4])
def test_fusion_steps_are_the_same_as_with_filterpys_filter(n):
    """FulcrumFusion.step on ours and with filterpy's filter put in its place, fed the same
    random cycles the way the estimator feeds it (new R_i per step, None and NaN points,
    touching arms, r_scale, P += (gap − 1)·Q after a gap, P symmetrised after the step):
    the same cases, and means and covariances bit for bit."""
    rng = np.random.default_rng(200 + n)
    kw = {"x0_m": F_M + [0.035, 0.0, 0.0], "P0": 0.035**2, "Q": 1e-7,
          "R": [_spd(rng, 1e-6) for _ in range(n)]}
    ours, ref = FulcrumFusion(**kw), FulcrumFusion(**kw)
    kf = ref.kf
    ref.kf = FilterpyKalmanFilter(dim_x=3, dim_z=3 * n)
    for name in ("x", "P", "Q", "F", "H", "R"):
        setattr(ref.kf, name, getattr(kf, name).copy())
    seen = set()
    for step in range(300):
        z = [None if rng.random() < 0.1 else
             np.array([np.nan, 0, 0]) if rng.random() < 0.03 else
             F_M + rng.normal(0, 0.003, 3) for _ in range(n)]
        touching = list(rng.random(n) < 0.3)
        r_scale = list(rng.uniform(0.5, 4.0, n)) if rng.random() < 0.5 else None
        R_new = [_spd(rng, 1e-6) if rng.random() < 0.8 else None for _ in range(n)]
        gap = 1 if rng.random() < 0.9 else int(rng.integers(2, 5))
        results = []
        for fusion in (ours, ref):
            if gap > 1:
                fusion.kf.P = fusion.kf.P + (gap - 1) * fusion.kf.Q
            for i, R in enumerate(R_new):
                if R is not None:
                    fusion.R_arms[i] = R
            results.append(fusion.step(z, touching, r_scale))
            fusion.kf.P = 0.5 * (fusion.kf.P + fusion.kf.P.T)
        a, b = results
        assert (a.case, a.used, a.rejected) == (b.case, b.used, b.rejected)
        assert _same_bits(a.mean_m, b.mean_m) and _same_bits(a.covariance, b.covariance), step
        assert _same_bits(ours.kf.P, ref.kf.P)
        seen.add(a.case.split(":")[0])
    print(f"n = {n}: cases {sorted(seen)}, 300 steps bit-identical")
    assert seen == ({"fuse", "hold"} if n == 1 else {"fuse", "single", "hold"} | (
        {"subset"} if n > 2 else set()))


def test_online_import_leaves_out_filterpy_and_scipy():
    """The estimator's process imports the fusion and the node without filterpy (its package
    import pulls in scipy.stats and scipy.linalg: ~1 s and ~70 MB of the node's start-up)."""
    code = ("import sys, spas_control.fusion, spas_control.nodes.fulcrum_estimator; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'filterpy'}))")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.strip() == "[]"
