"""The estimator's per-cycle logic (spas_control/estimator.py) without a graph: the prior, R from
the measurement's quality, the Fig. 3 cases with the Kalman fusion of eqs. (6)-(7), Table III's
"Kalman disabled" pivots, and the stamp bookkeeping of the cycle protocol."""

import numpy as np
import pytest

from spas_control.estimator import (
    JOINT_STATE,
    TISSUE,
    WRENCH,
    ArmSample,
    EstimatorArm,
    EstimatorParams,
    FulcrumEstimator,
    arm_samples,
    input_sync,
    load_tuning,
    noise_corrected_distance,
    prior_mean,
    prior_points,
    start_pivots,
    start_prior_points,
)
from spas_control.fulcrum import measure_fulcrum
from spas_description.platform import load_platform
from spas_msgs_py.enums import FusionCase

PERIOD_NS = 15_000_000
Z = np.array([0.0, 0.0, 1.0])


def force_at(d_m, F_sensor):
    """Compensated wrench of a force F (sensor frame) at d along the shaft: M = d·(z × F)."""
    F = np.asarray(F_sensor, dtype=float)
    return np.concatenate([F, d_m * np.cross(Z, F)])


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def make(platform, **overrides):
    """An estimator of the two paper arms with hand-checkable parameters (no tuning file; no
    wall-deflection correction unless asked: these tests' forces are not a wall's), given the
    prior a launcher derives (the points 35 mm along the start shafts, x0 their mean). Returns
    it and the platform's arm setups (model, q_start)."""
    values = dict(Q_m2=1e-8, R_scale=1.0, R_lateral_m2=4e-6, R_floor_m2=1e-8,
                  min_lateral_force_n=0.5, prior_error_m=0.035, abdomen_stiffness_n_m=0.0)
    values.update(overrides)
    setups = list(platform.arms.values())
    points = start_prior_points(platform.fulcrum_m, values["prior_error_m"])
    est = FulcrumEstimator([EstimatorArm.from_setup(s) for s in setups],
                           EstimatorParams(**values), prior_mean(points), points)
    return est, setups


def exact_samples(arms, fulcrum, force_n=1.0, touching=(False, False), d_error_m=(0.0, 0.0)):
    """At the start pose: each arm feels `force_n` along its sensor x at the true fulcrum's
    distance (plus d_error_m), at rest."""
    out = []
    for arm, t, e in zip(arms, touching, d_error_m):
        T = arm.model.sensor_pose(arm.q_start)
        d = float(T[:3, 2] @ (fulcrum - T[:3, 3]))
        out.append(ArmSample(arm.q_start, np.zeros(6), force_at(d + e, [force_n, 0.0, 0.0]), t))
    return out


def test_each_prior_point_is_the_true_fulcrum_moved_along_its_start_shaft(platform):
    axes = [[0.0, 0.0, 1.0], [0.6, 0.0, -0.8]]
    P = prior_points([0.4, 0.1, -0.4], axes, 0.035)
    np.testing.assert_allclose(P, [[0.4, 0.1, -0.365], [0.421, 0.1, -0.428]], atol=1e-15)
    est, arms = make(platform)
    z = [a.model.sensor_pose(a.q_start)[:3, 2] for a in arms]
    points = platform.fulcrum_m + 0.035 * np.array(z)
    np.testing.assert_allclose(start_prior_points(platform.fulcrum_m, 0.035), points, atol=1e-15)
    np.testing.assert_allclose(est.start_pivots_m, points, atol=1e-15)
    np.testing.assert_array_equal(est.fusion.mean_m, points.mean(axis=0))
    np.testing.assert_array_equal(est.pivots_m, np.tile(points.mean(axis=0), (2, 1)))
    np.testing.assert_allclose(est.fusion.covariance, 0.035**2 * np.eye(3), atol=1e-18)
    # what a launcher gives the controllers: x0 for both arms with kalman, own points without
    np.testing.assert_allclose(start_pivots(platform.fulcrum_m, 0.035, True),
                               np.tile(points.mean(axis=0), (2, 1)), atol=1e-15)
    np.testing.assert_allclose(start_pivots(platform.fulcrum_m, 0.035, False), points,
                               atol=1e-15)
    print(f"\nprior points 35 mm along the start shafts: x0 is "
          f"{np.linalg.norm(points.mean(0) - platform.fulcrum_m) * 1e3:.1f} mm from F")


def test_the_estimator_starts_from_the_prior_it_is_given_and_knows_no_true_fulcrum(platform):
    arms = [EstimatorArm.from_setup(s) for s in platform.arms.values()]
    x0 = np.array([0.45, 0.05, -0.40])
    est = FulcrumEstimator(arms, EstimatorParams(prior_error_m=0.02), x0)
    np.testing.assert_array_equal(est.fusion.mean_m, x0)
    np.testing.assert_array_equal(est.pivots_m, [x0, x0])
    np.testing.assert_allclose(est.fusion.covariance, 0.02**2 * np.eye(3), atol=1e-18)
    off = FulcrumEstimator(arms, EstimatorParams(kalman=False), x0, [[0.4, 0.0, -0.4], x0])
    np.testing.assert_array_equal(off.pivots_m, [[0.4, 0.0, -0.4], x0])
    with pytest.raises(ValueError, match="prior_m"):
        FulcrumEstimator(arms, EstimatorParams(), [0.4, 0.0])
    with pytest.raises(ValueError, match="start_pivots_m"):
        FulcrumEstimator(arms, EstimatorParams(), x0, [x0])


def test_R_follows_the_noise_of_eq3_along_the_shaft_and_the_lateral_variance_across(platform):
    """σ_d² = (σ_M² + d²σ_F²)/f² = (0.002² + 0.2²·0.05²)/1² = 1.04e-4 m² along z."""
    est, _ = make(platform, R_scale=2.0, R_lateral_m2=4e-6, R_floor_m2=1e-8)
    R = est.measurement_covariance(Z, 0.2, 1.0)
    np.testing.assert_allclose(R, np.diag([4.01e-6, 4.01e-6, 2.0 * 1.04e-4 + 1e-8]), rtol=1e-12)
    # half the lateral force: four times the variance along the shaft
    assert est.measurement_covariance(Z, 0.2, 0.5)[2, 2] == pytest.approx(4 * 2.08e-4 + 1e-8)
    # the instrument's inertia (σ_F,dyn = 0.5 N) dominates a 0.05 N sensor noise
    assert est.measurement_covariance(Z, 0.2, 1.0, 0.5, 0.0)[2, 2] > 50 * R[2, 2]


def test_the_noise_correction_makes_the_weighted_average_of_eq3_unbiased():
    """f = 0.3 N, σ_F = 0.05 N, σ_M = 0.002 N·m, d = 0.2 m. The fusion weights each d by
    1/σ_d² ∝ f²: the least-squares Σ(z×F)·M/Σf², which the noise biases by the factor
    f²/(f² + 2σ_F²) = 0.09/0.095 (−10.5 mm). Weights f² − 2σ_F² on d' = d·f²/(f² − 2σ_F²)
    remove it."""
    rng = np.random.default_rng(7)
    sigma_F, sigma_M, d, f, n = 0.05, 0.002, 0.2, 0.3, 8000
    raw, raw_w, corr, corr_w = [], [], [], []
    for _ in range(n):
        a = rng.uniform(0, 2 * np.pi)
        w = force_at(d, [f * np.cos(a), f * np.sin(a), 0.2]) + np.concatenate(
            [rng.normal(0, sigma_F, 3), rng.normal(0, sigma_M, 3)])
        m = measure_fulcrum(w, np.eye(4), 0.0)
        raw.append(m.distance_m)
        raw_w.append(m.lateral_force_n**2)
        c = noise_corrected_distance(m.distance_m, m.lateral_force_n, sigma_F)
        if c is not None:
            corr.append(c[0])
            corr_w.append(c[1] ** 2)
    raw_mm = (np.average(raw, weights=raw_w) - d) * 1e3
    corr_mm = (np.average(corr, weights=corr_w) - d) * 1e3
    print(f"\nd = 200 mm, lateral 0.3 N, noise 0.05 N: weighted eq. (3) {raw_mm:+.1f} mm "
          f"(predicted {-d * 0.005 / 0.095 * 1e3:+.1f}), noise-corrected {corr_mm:+.1f} mm; "
          f"{n - len(corr)} of {n} samples mostly noise")
    assert -12.5 < raw_mm < -8.5
    assert abs(corr_mm) < 1.5
    assert noise_corrected_distance(0.2, 0.09, 0.05) is None  # f² < 4σ²: mostly noise


def test_fusing_two_shafts_triangulates_the_fulcrum(platform):
    """Arm 1's d is 30 mm wrong, arm 2's exact: the fused estimate stays within 2 mm of F,
    because arm 2's shaft line pins the point across it (R_lateral ≪ σ_d²)."""
    est, arms = make(platform, Q_m2=0.0)
    F = platform.fulcrum_m
    for k in range(100):
        out = est.step(k * PERIOD_NS, exact_samples(arms, F, d_error_m=(0.03, 0.0)))
    error_mm = np.linalg.norm(out.mean_m - F) * 1e3
    arm1_mm = np.linalg.norm(out.published[0] - F) * 1e3
    iso, _ = make(platform, Q_m2=0.0, R_lateral_m2=1.04e-4)  # isotropic: R_lateral = σ_d²
    for k in range(100):
        iso_out = iso.step(k * PERIOD_NS, exact_samples(arms, F, d_error_m=(0.03, 0.0)))
    iso_mm = np.linalg.norm(iso_out.mean_m - F) * 1e3
    print(f"\narm 1 measures {arm1_mm:.1f} mm off, arm 2 exact: fused error {error_mm:.2f} mm "
          f"(an isotropic R would give {iso_mm:.1f} mm)")
    assert out.case is FusionCase.FUSE_ALL and out.used == (True, True)
    assert error_mm < 2.0 and iso_mm > 10.0


def test_the_fused_point_is_moved_back_by_the_walls_deflection_of_eq2(platform):
    """F_m = K_a·r_m: 1 N on the instrument at K_a = 350 N/m means the shaft is 1/350 m =
    2.86 mm from the fulcrum, towards where the force points; arm 1 alone (arm 2 touching)."""
    est, arms = make(platform, Q_m2=0.0, abdomen_stiffness_n_m=350.0,
                     sensor_noise_force_n=0.0)  # noise-free input: d needs no correction
    for k in range(200):
        out = est.step(k * PERIOD_NS, exact_samples(arms, platform.fulcrum_m,
                                                     touching=(False, True)))
    R = arms[0].model.sensor_pose(arms[0].q_start)[:3, :3]
    shift = out.mean_m - out.published[0]
    print(f"\nfused point - raw point = {np.round(shift * 1e3, 3).tolist()} mm "
          f"(1 N / 350 N/m along the sensor x = {np.round(R[:, 0] / 350 * 1e3, 3).tolist()})")
    np.testing.assert_allclose(shift, R[:, 0] / 350.0, atol=2e-5)


def test_fig3_cases_fuse_then_other_arm_then_hold_exactly(platform):
    est, arms = make(platform)
    F = platform.fulcrum_m
    out = est.step(0, exact_samples(arms, F))
    assert (out.case, out.used) == (FusionCase.FUSE_ALL, (True, True))
    out = est.step(PERIOD_NS, exact_samples(arms, F, touching=(True, False)))
    assert (out.case, out.used) == (FusionCase.FUSE_FREE, (False, True))
    assert out.published[0] is None and out.published[1] is not None
    held = out
    for k in range(2, 6):
        out = est.step(k * PERIOD_NS, exact_samples(arms, F, touching=(True, True)))
        assert (out.case, out.used) == (FusionCase.HOLD, (False, False))
        assert out.published == (None, None)
        assert np.array_equal(out.mean_m, held.mean_m)  # bit for bit
        np.testing.assert_allclose(out.covariance_m2, held.covariance_m2 + (k - 1) * 1e-8 *
                                   np.eye(3), rtol=0, atol=1e-20)


def test_an_unknown_tissue_state_counts_as_touching(platform):
    est, arms = make(platform)
    samples = exact_samples(arms, platform.fulcrum_m)
    samples[1] = samples[1]._replace(touching=None)
    out = est.step(0, samples)
    assert out.touching == (False, True) and out.case is FusionCase.FUSE_FREE


def test_a_gap_of_five_cycles_adds_five_Q(platform):
    est, arms = make(platform)
    before = est.step(0, exact_samples(arms, platform.fulcrum_m))
    out = est.step(5 * PERIOD_NS, exact_samples(arms, platform.fulcrum_m, touching=(True, True)))
    assert out.gap_cycles == 5
    np.testing.assert_allclose(out.covariance_m2, before.covariance_m2 + 5e-8 * np.eye(3),
                               rtol=0, atol=1e-20)


def test_kalman_disabled_each_arm_pivots_about_its_own_latest_measurement(platform):
    est, arms = make(platform, kalman=False)
    F = platform.fulcrum_m
    samples = exact_samples(arms, F, force_n=1.0, d_error_m=(0.0, 0.01))
    samples[0] = samples[0]._replace(wrench=force_at(0.15, [0.2, 0.0, 0.0]))  # below 0.5 N
    out = est.step(0, samples)
    assert out.used == (False, True)
    np.testing.assert_allclose(out.pivots_m[0], est.start_pivots_m[0], atol=0)  # its prior
    np.testing.assert_allclose(out.pivots_m[1], out.published[1], atol=0)
    z2 = arms[1].model.sensor_pose(arms[1].q_start)[:3, 2]
    np.testing.assert_allclose(out.pivots_m[1], F + 0.01 * z2, atol=1e-6)
    np.testing.assert_allclose(out.mean_m, out.pivots_m.mean(axis=0), atol=0)
    np.testing.assert_allclose(out.covariance_m2, 0.035**2 * np.eye(3), atol=0)
    out = est.step(PERIOD_NS, exact_samples(arms, F, touching=(True, True)))
    np.testing.assert_allclose(out.pivots_m[1], F + 0.01 * z2, atol=1e-6)  # held


def test_non_finite_or_missing_input_is_no_measurement_and_the_output_stays_finite(platform):
    est, arms = make(platform)
    samples = exact_samples(arms, platform.fulcrum_m)
    bad = samples[0].wrench.copy()
    bad[4] = np.nan
    samples[0] = samples[0]._replace(wrench=bad)
    samples[1] = ArmSample(None, None, samples[1].wrench, False)
    out = est.step(0, samples)
    assert out.measurements == (None, None) and out.used == (False, False)
    assert out.case is FusionCase.FUSE_ALL  # nobody touches: the case is Fig. 3(a), no update
    assert np.all(np.isfinite(out.mean_m)) and np.all(np.isfinite(out.covariance_m2))
    with pytest.raises(ValueError, match="not after the previous sample"):
        est.step(0, samples)


def test_a_jerk_of_the_arm_inflates_R_along_the_shaft(platform):
    est, arms = make(platform)
    F = platform.fulcrum_m
    quiet = est.step(0, exact_samples(arms, F)).R_m2[0][2, 2]
    moved = exact_samples(arms, F)
    moved[0] = moved[0]._replace(qdot_rad_s=np.array([0.5, 0, 0, 0, 0, 0]))  # +0.5 rad/s in 15 ms
    jerk = est.step(PERIOD_NS, moved).R_m2[0]
    z = arms[0].model.sensor_pose(arms[0].q_start)[:3, 2]
    print(f"\nR along the shaft at rest {quiet:.3g} m², after a 33 rad/s² joint step "
          f"{z @ jerk @ z:.3g} m²")
    assert z @ jerk @ z > 100 * quiet


def test_lateral_dynamic_noise_adds_the_inertial_force_over_K_a_across_the_shaft(platform):
    """σ_F,dyn = 0.7 N, K_a = 350 N/m: (0.7/350)² = 4e-6 m² more across the shaft, nothing along
    it; off (the default) R is the paper's."""
    off, _ = make(platform, abdomen_stiffness_n_m=350.0)
    on, _ = make(platform, abdomen_stiffness_n_m=350.0, lateral_dynamic_noise=True)
    R_off = off.measurement_covariance(Z, 0.2, 1.0, 0.7, 0.0)
    R_on = on.measurement_covariance(Z, 0.2, 1.0, 0.7, 0.0)
    np.testing.assert_allclose(R_on - R_off, np.diag([4e-6, 4e-6, 0.0]), rtol=1e-9, atol=1e-18)
    assert np.array_equal(on.measurement_covariance(Z, 0.2, 1.0), off.measurement_covariance(
        Z, 0.2, 1.0))  # at rest (σ_F,dyn = 0) the same R bit for bit


def test_the_tip_force_cue_leaves_out_a_loaded_tip_the_detector_calls_free(platform):
    """Arm 1 at the true fulcrum (prior error 0): a 1 N wall force at F, plus on arm 2 a 0.5 N
    tip force at its tip. With tip_force_gate_n 0.3 N, armed from 0.3 s: before it arm 2 is
    fused, after it not (tip_gated counts it); arm 1 (no tip force) is fused throughout."""
    est, arms = make(platform, prior_error_m=0.0, R_floor_m2=1e-8, tip_force_gate_n=0.3,
                     tip_force_gate_after_s=0.3)
    F = platform.fulcrum_m

    def samples():
        out = exact_samples(arms, F)
        arm = arms[1]
        T = arm.model.sensor_pose(arm.q_start)
        r_tip = T[:3, :3].T @ (arm.model.tip_pose(arm.q_start)[:3, 3] - T[:3, 3])
        F_tip = np.array([0.0, 0.5, 0.0])
        w = out[1].wrench.copy()
        w[:3] += F_tip
        w[3:] += np.cross(r_tip, F_tip)
        out[1] = out[1]._replace(wrench=w)
        return out

    assert est.step(0, samples()).used == (True, True)  # not armed yet
    out = est.step(20 * PERIOD_NS, samples())  # 0.3 s: armed
    assert out.used == (True, False) and out.published[1] is None
    assert est.tip_gated == [0, 1]
    free = make(platform, prior_error_m=0.0, tip_force_gate_n=0.3, tip_force_gate_after_s=0.0)[0]
    assert free.step(0, exact_samples(arms, F)).used == (True, True)  # no tip force: fused


def test_parameters_are_validated_and_the_tuning_file_gives_the_defaults(tmp_path):
    with pytest.raises(ValueError, match="Q_m2 = -1.0 is outside the allowed range"):
        EstimatorParams(Q_m2=-1.0)
    with pytest.raises(ValueError, match="kalman: expected true or false"):
        EstimatorParams(kalman="yes")
    with pytest.raises(ValueError, match=r"unknown estimator parameter\(s\) \['Q'\]"):
        EstimatorParams.from_mapping({"Q": 1.0})
    path = tmp_path / "tuning.yaml"
    path.write_text("values: {Q_m2: 2.0e-9, R_scale: 3.0, R_lateral_m2: 1.0e-6, "
                    "min_lateral_force_n: 0.2}\n")
    p = EstimatorParams.tuned(path, kalman=False)
    assert (p.Q_m2, p.R_scale, p.R_lateral_m2, p.min_lateral_force_n, p.kalman) == (
        2e-9, 3.0, 1e-6, 0.2, False)
    path.write_text("values: {Q: 1.0}\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['Q'\]"):
        load_tuning(path)
    shipped = load_tuning()  # config/kalman_tuning.yaml, from spas-tune-kalman
    assert EstimatorParams.tuned().Q_m2 == shipped.get("Q_m2", EstimatorParams().Q_m2)


# ----------------------------------------------------------------------------- stamp matching


def test_a_sample_is_released_once_every_arm_has_every_input():
    """input_sync: channels (arm, kind); a repeat only once every input came again."""
    sync = input_sync(2, False, PERIOD_NS)
    assert sync.add((0, JOINT_STATE), 15, ("q0", "qd0")) == []
    assert sync.add((1, WRENCH), 15, "w1") == []
    assert sync.add((0, WRENCH), 15, "w0") == []
    (m,) = sync.add((1, JOINT_STATE), 15, ("q1", "qd1"))
    assert (m.stamp_ns, m.repeat, m.missing) == (15, False, ())
    assert arm_samples(m.values, 2, False) == [ArmSample("q0", "qd0", "w0", False),
                                               ArmSample("q1", "qd1", "w1", False)]
    # the bridge re-sends the sample: answered again, flagged as a repeat
    for ch in ((0, JOINT_STATE), (0, WRENCH), (1, JOINT_STATE)):
        assert sync.add(ch, 15, "x") == []
    (m,) = sync.add((1, WRENCH), 15, "x")
    assert m.repeat and m.stamp_ns == 15
    assert sync.add((0, JOINT_STATE), 0, "old") == []  # older than the last processed: ignored


def test_realtime_releases_a_sample_missing_an_arm_after_stale_cycles():
    sync = input_sync(2, True, PERIOD_NS, stale_cycles=3)
    for k in range(1, 4):  # arm 2 is silent
        for kind, value in ((JOINT_STATE, ("q", "qd")), (WRENCH, "w"), (TISSUE, False)):
            assert sync.add((0, kind), k * PERIOD_NS, value) == []
    out = sync.add((0, JOINT_STATE), 4 * PERIOD_NS, ("q", "qd"))
    assert [m.stamp_ns for m in out] == [PERIOD_NS]
    assert out[0].missing == ((1, JOINT_STATE), (1, WRENCH), (1, TISSUE))
    # arm 2's samples: no joint state, no wrench, an unknown tissue state (counts as touching)
    assert arm_samples(out[0].values, 2, True)[1] == ArmSample(None, None, None, None)


# ----------------------------------------------------------------------------- the tuning


def test_with_the_shipped_tuning_the_exp4_loop_finds_the_fulcrum_with_low_forces():
    """spas-tune-kalman's closed loop (scene, compensation, estimator, controller law,
    trapezoid references; no graph), exp4 with noise, seed 1: prior 35 mm along the shafts
    (x0 30 mm off), π/6 about Y in 1.5 s; Q and R from config/kalman_tuning.yaml."""
    from spas_control.tools.tune_kalman import RunSpec, simulate

    rec = simulate(RunSpec(seed=1), EstimatorParams.tuned())
    m = rec.metrics
    fused = m["fused"]["est_error_mm"]
    peak = [a["peak_force_n"]["true"] for a in m["arms"].values()]
    steady = [a["steady_force_n"]["true"] for a in m["arms"].values()]
    print(f"\nexp4 in-process, seed 1: fused error {fused['end']:.2f} mm at the end "
          f"(RMS {fused['rms_hold']:.2f} mm over the hold), true force peak "
          f"{max(peak):.2f} N, steady {max(steady):.2f} N")
    assert fused["end"] < 2.0 and max(peak) < 2.0 and max(steady) < 0.5


@pytest.mark.parametrize("argv, message", [
    (["--rounds", "0"], "invalid choice"),
    (["--train-seeds", "1-3", "--test-seeds", "3"], "[3] are also training seeds"),
    (["--train-seeds", "x"], "expected seeds"),
])
def test_the_tuning_command_refuses_bad_arguments_with_exit_code_2(argv, message, capsys):
    from spas_control.tools.tune_kalman import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err
