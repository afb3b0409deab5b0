"""Acceptance of the F/T compensation on the simulated platform ("Sensing" and
"Calibration"): the scene's raw sensor readings, compensated with spas_control.wrench and the
pinocchio FK of the measured joints, against the simulator's ground truth.

Numbers to check by hand: K_a = 350 N/m and a 0.5 mm channel clearance, so with one instrument
in the port (the other withdrawn), displacing its shaft at the port by r gives
|F| ≈ 350·(r − 0.0005) N: 0 at 0.3 mm, 0.53 N at 2 mm, 1.23 N at 4 mm, 2.63 N at 8 mm.
"""

import io
from contextlib import redirect_stdout

import numpy as np
import pytest

from spas_control.fulcrum import measure_fulcrum
from spas_control.tools import calibrate_ft
from spas_control.wrench import CompensationParams, compensate
from spas_description.platform import load_platform
from spas_sim.scene import SpasScene

CYCLE = 15  # physics steps per control cycle
NOISE = {"sensor.noise_force_n": 0.05, "sensor.noise_torque_nm": 0.002}


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def nominal(setup):
    return CompensationParams.nominal(setup.instrument.mass_kg, setup.instrument.com_m)


def compensated(scene, setup, n, params, cycles):
    """(cycles, 6) compensated wrenches, one per control cycle, and the last sensor pose."""
    out = []
    for _ in range(cycles):
        scene.step(CYCLE)
        q = scene.joint_state(n)[1][:6]
        T = setup.model.sensor_pose(q)
        out.append(compensate(scene.wrench_raw(n), T[:3, :3], params))
    return np.array(out), T


def test_at_rest_the_compensated_wrench_is_below_0_05_n(platform):
    # noise off: every sample of 1 s; noise on (0.05 N, 0.002 N·m per axis): the 1 s mean
    for cfg, label in (({"tissue.enabled": False}, "noise off, every sample"),
                       ({"tissue.enabled": False, **NOISE}, "noise on, mean of 67 samples")):
        scene = SpasScene(cfg)
        scene.step(300)
        for n, name in ((1, "arm1"), (2, "arm2")):
            setup = platform.arms[name]
            W, _ = compensated(scene, setup, n, nominal(setup), 67)
            if "every" in label:
                F, M = (np.linalg.norm(W[:, i:i + 3], axis=1).max() for i in (0, 3))
            else:
                F, M = (np.linalg.norm(W[:, i:i + 3].mean(axis=0)) for i in (0, 3))
            print(f"\n{name} at rest, {label}: |F| {F:.2e} N, |M| {M:.2e} N·m")
            assert F < 0.05
        scene.close()


@pytest.mark.parametrize("name, n", [("arm1", 1), ("arm2", 2)])
def test_a_lateral_load_at_the_port_is_the_true_abdominal_force_and_eq3_finds_the_port(
        platform, name, n):
    setup = platform.arms[name]
    other = platform.arms[f"arm{3 - n}"]
    q_out = calibrate_ft.retraction_path(other.model, other.q_start, 0.25)[-1]
    assert calibrate_ft.trocar_depth_m(other.model, q_out, platform.fulcrum_m) > 0.3
    T_s0 = setup.model.sensor_pose(setup.q_start)
    T_f0 = setup.model.flange_pose(setup.q_start)
    for r_mm, axis in ((0.3, 0), (2, 0), (4, 0), (4, 1), (8, 1)):
        T = T_f0.copy()
        T[:3, 3] += r_mm * 1e-3 * T_s0[:3, axis]  # across the shaft, along sensor x or y
        q = setup.model.ik(T, "flange", setup.q_start)
        scene = SpasScene({"tissue.enabled": False})  # noise off
        scene.reset_arm(3 - n, q_out)  # the other instrument withdrawn from the port
        scene.reset_arm(n, q)
        scene.step(300)  # the port settles
        W, T_ws = compensated(scene, setup, n, nominal(setup), 5)
        F_true = scene.abdominal_force(n)
        F_sensor = T_ws[:3, :3] @ W[-1, :3]  # external force on the instrument, world
        d_true = float((scene.port_position(n) - T_ws[:3, 3]) @ T_ws[:3, 2])
        meas = measure_fulcrum(W[-1], T_ws, min_lateral_force_n=1.0)
        d_err = f"{abs(meas.distance_m - d_true) * 1e3:.4f} mm" if meas.valid else "-"
        print(f"\n{name} shaft moved {r_mm} mm: |F_true| {np.linalg.norm(F_true):.4f} N, "
              f"|F_sensor - F_true| {np.linalg.norm(F_sensor - F_true):.2e} N, "
              f"|H D_F| true {d_true * 1e3:.2f} mm, eq. (3) error {d_err}")
        # r: distance of F from the shaft axis (H1's axis already passes 0.09 mm from F)
        r = np.linalg.norm(np.cross(platform.fulcrum_m - T_ws[:3, 3], T_ws[:3, 2]))
        assert np.linalg.norm(F_true) == pytest.approx(350.0 * max(r - 0.0005, 0.0),
                                                       rel=0.02, abs=1e-9)
        assert np.linalg.norm(F_sensor - F_true) < 0.1
        if np.linalg.norm(F_true) > 1.0:
            assert meas.valid and abs(meas.distance_m - d_true) < 1e-3
        scene.close()


def test_calibration_recovers_a_random_bias_and_a_20_percent_wrong_mass_and_com(
        platform, tmp_path):
    # noise on (0.05 N / 0.002 N·m per axis, per sample), 60 samples averaged per pose
    for n, name in ((1, "arm1"), (2, "arm2")):
        argv = ["--arm", str(n), "--sim-bias-seed", "11", "--nominal-error", "0.2",
                "-o", str(tmp_path / f"{name}.yaml")]
        with redirect_stdout(io.StringIO()) as out:
            assert calibrate_ft.main(argv) == 0
        print("\n" + out.getvalue().strip())
        fitted = CompensationParams.load(tmp_path / f"{name}.yaml")
        setup = platform.arms[name]
        wrong = CompensationParams.nominal(1.2 * setup.instrument.mass_kg,
                                           1.2 * setup.instrument.com_m)
        args = calibrate_ft.build_parser().parse_args(argv + ["--seed", "5"])  # fresh noise
        scene = SpasScene(calibrate_ft.scene_config(args, arm_count=2))
        scene.step(300)
        for params, label in ((wrong, "nominal x1.2, no bias"), (fitted, "calibrated")):
            W, _ = compensated(scene, setup, n, params, 60)
            F = np.linalg.norm(W[:, :3].mean(axis=0))
            print(f"{name} resting compensated force, {label}: {F:.4f} N (mean of 60 samples)")
        assert F < 0.05
        assert fitted.mass_kg == pytest.approx(setup.instrument.mass_kg, rel=0.02)
        np.testing.assert_allclose(fitted.bias, calibrate_ft.sim_bias(11, 2, 1.0, 0.05)[n - 1],
                                   atol=0.03)
        scene.close()


def test_recorded_samples_are_fitted_like_the_simulated_ones_and_bad_sets_exit_2(
        platform, tmp_path, capsys):
    # what a real robot provides: static joint angles and averaged raw wrenches
    from spas_control.wrench import gravity_wrench

    setup = platform.arms["arm1"]
    true = CompensationParams(bias=[0.2, -0.1, 0.3, 0.01, 0.0, -0.02], mass_kg=0.3,
                              com_sensor_m=[0.0, 0.0, 0.07])
    qs = calibrate_ft.calibration_poses(setup.model, setup.q_start, 0.4)
    samples = []
    for q in qs:
        R = setup.model.sensor_pose(q)[:3, :3]
        w = true.bias + gravity_wrench(R, true.mass_kg, true.com_sensor_m)
        samples.append({"q_rad": q.tolist(), "wrench": w.tolist()})
    calibrate_ft.save_samples(tmp_path / "rec.yaml", 1, samples)
    out = tmp_path / "arm1.yaml"
    assert calibrate_ft.main(["--from-samples", str(tmp_path / "rec.yaml"), "-o", str(out)]) == 0
    fitted = CompensationParams.load(out)
    np.testing.assert_allclose(fitted.bias, true.bias, atol=1e-9)
    assert fitted.mass_kg == pytest.approx(0.3, abs=1e-9)

    calibrate_ft.save_samples(tmp_path / "same.yaml", 1, [samples[0]] * 5)
    assert calibrate_ft.main(["--from-samples", str(tmp_path / "same.yaml")]) == 2
    assert "do not determine bias, mass and COM" in capsys.readouterr().err
    assert calibrate_ft.main(["--arm", "2", "--from-samples", str(tmp_path / "rec.yaml")]) == 2
    assert "samples are of arm 1" in capsys.readouterr().err
