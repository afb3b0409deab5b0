"""The parallel force-position law (section IV, Fig. 5, Fig. 6) in closed loop on a "floating
instrument": six virtual joints that are the twist of the shaft point J is taken at (J = I),
integrated exactly over each 15 ms cycle, inside a spring abdomen (eq. 2: K_a = 350 N/m about a
true fulcrum, 0.5 mm channel clearance). The figures are printed (run with -s)."""

import math
import time

import numpy as np
import pytest

from spas_control.force_position import (
    PARAMETER_SPEC,
    ControllerParams,
    ForcePositionController,
    fuzzy_gain,
    rotation_log,
)
from spas_control.geometry import rotation_about_axis

DT = 0.015                                     # s, the paper's cycle
K_A = 350.0                                    # N/m, eq. (2)
CLEARANCE = 0.0005                             # m, radial channel clearance
P_TRUE = np.array([0.433, 0.0634, -0.4153])    # m, the paper's F
R0 = np.diag([1.0, -1.0, -1.0])                # shaft pointing down, z = (0, 0, -1)
D_TRUE = 0.25                                  # m, sensor origin to the true fulcrum
L_TIP = 0.40                                   # m, sensor origin to the tip
QDOT_MAX = np.full(6, 2.0)                     # rad/s (virtual joints: m/s and rad/s)


def exp_so3(omega_rad):
    """Rodrigues: the rotation by |ω| about ω/|ω| (rad)."""
    angle = float(np.linalg.norm(omega_rad))
    if angle == 0.0:
        return np.eye(3)
    x, y, z = np.asarray(omega_rad) / angle
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def trapezoid(t, total, duration, t_acc):
    """Angle (rad) and rate (rad/s) of a trapezoidal profile to `total` in `duration`."""
    if t <= 0.0 or t >= duration:
        return (0.0, 0.0) if t <= 0.0 else (total, 0.0)
    v = total / (duration - t_acc)
    a = v / t_acc
    if t < t_acc:
        return 0.5 * a * t * t, a * t
    if t < duration - t_acc:
        return 0.5 * a * t_acc**2 + v * (t - t_acc), v
    return total - 0.5 * a * (duration - t) ** 2, a * (duration - t)


class FloatingInstrument:
    """Rigid shaft whose sensor frame is T = (R, p_H); the command is the twist of the shaft
    point at d_HF (J = I). The abdomen pulls the shaft towards P_TRUE beyond the clearance."""

    def __init__(self, R=R0, d_true=D_TRUE, lateral_offset=(0.0, 0.0, 0.0), K_a=K_A):
        self.R = np.array(R, dtype=float)
        self.p_H = P_TRUE - d_true * self.R[:, 2] + np.asarray(lateral_offset)
        self.K_a = K_a

    @property
    def T(self):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.p_H
        return T

    def abdominal_force(self):
        """Force of the abdominal wall on the instrument (world, N): K_a·(r − clearance)."""
        z = self.R[:, 2]
        foot = self.p_H + float((P_TRUE - self.p_H) @ z) * z
        r = P_TRUE - foot
        n = float(np.linalg.norm(r))
        return (self.K_a * (n - CLEARANCE) / n) * r if n > CLEARANCE else np.zeros(3), foot

    def wrench(self, noise_n=0.0, rng=None):
        """Compensated sensor wrench: external force and its moment about the sensor origin."""
        F, foot = self.abdominal_force()
        w = np.concatenate([self.R.T @ F, self.R.T @ np.cross(foot - self.p_H, F)])
        if noise_n:
            w = w + noise_n * rng.standard_normal(6)
        return w

    def apply(self, qdot, d_HF, dt=DT):
        """Screw the instrument about its point at d_HF: rotate by ω·dt, translate by v·dt."""
        q = self.p_H + d_HF * self.R[:, 2]
        self.R = exp_so3(qdot[3:] * dt) @ self.R
        self.p_H = q + qdot[:3] * dt - d_HF * self.R[:, 2]


def run_rotation(params, estimate_error_m=0.035, touching=lambda t: False, t_end=4.5,
                 noise_n=0.0, seed=0):
    """Table III's motion: π/6 about the world Y axis through the estimated fulcrum in 1.5 s
    (trapezoid), then hold; the estimate lies `estimate_error_m` beyond the true fulcrum along
    the starting shaft, as a wrong eq. (3) distance would put it."""
    rng = np.random.default_rng(seed)
    plant = FloatingInstrument()
    ctl = ForcePositionController(params, QDOT_MAX)
    p_hat = P_TRUE + estimate_error_m * R0[:, 2]
    delta_ref = L_TIP - D_TRUE - estimate_error_m          # keep the starting insertion
    log = {"t": [], "force": [], "dP": [], "gain": [], "qdot": []}
    for k in range(int(round(t_end / DT))):
        t = k * DT
        alpha, alpha_dot = trapezoid(t, math.pi / 6, 1.5, 0.3)
        d = float((p_hat - plant.p_H) @ plant.R[:, 2])
        out = ctl.step(plant.T, np.eye(6), d, p_hat, rotation_about_axis([0, 1, 0], alpha) @ R0,
                       delta_ref, L_TIP, plant.wrench(noise_n, rng), touching(t), DT,
                       omega_ref_rad_s=[0.0, alpha_dot, 0.0])
        assert out.valid
        log["t"].append(t)
        log["force"].append(float(np.linalg.norm(plant.abdominal_force()[0])))
        log["dP"].append(out.delta_P_F_m)
        log["gain"].append(out.gain_m_per_n_s)
        log["qdot"].append(out.qdot_rad_s)
        plant.apply(out.qdot_rad_s, d)
    return {key: np.array(v) for key, v in log.items()}


def steady(log, last_s=0.5):
    return float(log["force"][log["t"] > log["t"][-1] - last_s].mean())


# --------------------------------------------------------------------------- position loop


def test_orientation_error_decays_with_time_constant_1_over_K_J():
    params = ControllerParams()                        # K_J = 10 1/s → 1/K_J = 100 ms
    plant = FloatingInstrument(R=rotation_about_axis([1, 0, 0], 0.1) @ R0)
    ctl = ForcePositionController(params, QDOT_MAX)    # 0.93 rad/s peak: within the limits
    errors, times = [], []
    for k in range(40):
        out = ctl.step(plant.T, np.eye(6), D_TRUE, P_TRUE, R0, L_TIP - D_TRUE, L_TIP,
                       plant.wrench(), False, DT)
        errors.append(float(np.linalg.norm(out.e_omega_rad)))
        times.append(k * DT)
        plant.apply(out.qdot_rad_s, D_TRUE)
    errors = np.array(errors) / errors[0]
    k = int(np.argmax(errors <= math.exp(-1.0)))       # first sample past the 63 % point
    # log-linear interpolation between the two samples around 1/e
    t63 = times[k - 1] + DT * (math.log(errors[k - 1] * math.e)
                               / math.log(errors[k - 1] / errors[k]))
    print(f"\n  orientation step 0.1 rad: 63 % reached at t = {t63 * 1000:.1f} ms "
          f"(1/K_J = {1000 / params.K_J:.1f} ms); |e_ω| at {times[k] * 1000:.0f} ms = "
          f"{errors[k] * 100:.1f} % of initial (exp(-{times[k] * params.K_J:.2f}) = "
          f"{math.exp(-times[k] * params.K_J) * 100:.1f} %)")
    assert t63 == pytest.approx(1.0 / params.K_J, abs=1e-3)
    assert errors[k] == pytest.approx(math.exp(-times[k] * params.K_J), rel=1e-6)


def test_insertion_error_decays_with_the_same_time_constant():
    params = ControllerParams()
    plant = FloatingInstrument()
    ctl = ForcePositionController(params, QDOT_MAX)
    delta_ref = L_TIP - D_TRUE + 0.010                 # 10 mm deeper
    e = []
    for _ in range(10):
        d = float((P_TRUE - plant.p_H) @ plant.R[:, 2])
        out = ctl.step(plant.T, np.eye(6), d, P_TRUE, R0, delta_ref, L_TIP, plant.wrench(),
                       False, DT)
        e.append(out.insertion_error_m)
        plant.apply(out.qdot_rad_s, d)
    ratio = e[7] / e[0]
    print(f"\n  insertion step 10 mm: error after 7 cycles (105 ms) = {e[7] * 1000:.2f} mm, "
          f"{ratio * 100:.1f} % (exp(-1.05) = {math.exp(-1.05) * 100:.1f} %)")
    assert ratio == pytest.approx(math.exp(-7 * DT * params.K_J), rel=1e-6)


def test_feed_forward_removes_the_tracking_lag_of_a_constant_rate_rotation():
    omega = 0.3                                        # rad/s about world Y
    lags = {}
    for ff in (False, True):
        params = ControllerParams(feed_forward=ff)
        plant = FloatingInstrument()
        ctl = ForcePositionController(params, QDOT_MAX)
        for k in range(60):
            R_ref = rotation_about_axis([0, 1, 0], omega * k * DT) @ R0
            out = ctl.step(plant.T, np.eye(6), D_TRUE, P_TRUE, R_ref, L_TIP - D_TRUE, L_TIP,
                           plant.wrench(), False, DT, omega_ref_rad_s=[0.0, omega, 0.0])
            plant.apply(out.qdot_rad_s, D_TRUE)
        lags[ff] = float(np.linalg.norm(out.e_omega_rad))
    K_d = (1 - math.exp(-ControllerParams().K_J * DT)) / DT
    print(f"\n  0.3 rad/s ramp: lag without feed-forward {lags[False] * 1000:.2f} mrad "
          f"(ω/K_d = {omega / K_d * 1000:.2f} mrad, ω/K_J = {omega / 10 * 1000:.2f} mrad), "
          f"with feed-forward {lags[True] * 1000:.2e} mrad")
    assert lags[False] == pytest.approx(omega / K_d, rel=0.01)
    assert lags[True] < 1e-6


def test_twist_is_carried_to_the_jacobian_point():
    """J evaluated 20 mm beyond {F''}: the linear rows get ω × ((d_HF − s)·z), so {F''} stays."""
    plant = FloatingInstrument(R=rotation_about_axis([1, 0, 0], 0.1) @ R0)
    ctl = ForcePositionController(ControllerParams(), QDOT_MAX)
    z = plant.R[:, 2]
    s = float((P_TRUE - plant.p_H) @ z)
    out = ctl.step(plant.T, np.eye(6), s + 0.020, P_TRUE, R0, L_TIP - s, L_TIP, plant.wrench(),
                   False, DT)
    omega = out.twist[3:]
    np.testing.assert_allclose(out.twist[:3], np.cross(omega, 0.020 * z), atol=1e-15)
    foot_before = plant.p_H + s * z
    plant.apply(out.qdot_rad_s, s + 0.020)
    foot_after = plant.p_H + s * plant.R[:, 2]
    moved = float(np.linalg.norm(foot_after - foot_before))
    print(f"\n  J at d_HF = s + 20 mm, 0.1 rad error: the pivot point moved {moved * 1e6:.1f} µm "
          f"in one cycle (second order: |ω|·dt·0.02·|ω|·dt/2 = "
          f"{0.02 * (np.linalg.norm(omega) * DT) ** 2 / 2 * 1e6:.1f} µm)")
    assert moved < 0.02 * (np.linalg.norm(omega) * DT) ** 2


# --------------------------------------------------------------------------- force loop


def test_force_feedback_brings_the_steady_lateral_force_below_half_a_newton():
    on = run_rotation(ControllerParams())
    off = run_rotation(ControllerParams(force_feedback=False))
    expected_off = K_A * (0.035 * math.sin(math.pi / 6) - CLEARANCE)
    print(f"\n  35 mm wrong estimate, π/6 in 1.5 s, K_a = 350 N/m, 0.5 mm clearance:"
          f"\n    force feedback off: peak {off['force'].max():.2f} N, steady "
          f"{steady(off):.2f} N (K_a·(35 mm·sin 30° − 0.5 mm) = {expected_off:.2f} N)"
          f"\n    force feedback on:  peak {on['force'].max():.2f} N, steady {steady(on):.3f} N, "
          f"|ΔP_F| = {np.linalg.norm(on['dP'][-1]) * 1000:.2f} mm "
          f"(35 mm·sin 30° − 0.5 mm − F_end/K_a = "
          f"{(0.0175 - CLEARANCE - on['force'][-1] / K_A) * 1000:.2f} mm)")
    assert steady(on) < 0.5
    assert steady(off) == pytest.approx(expected_off, rel=0.01)
    assert np.all(off["dP"] == 0.0) and np.all(off["gain"] == 0.0)
    assert on["force"].max() < 0.5 * off["force"].max()
    # the pivot moved towards the true fulcrum by the lateral error, less the clearance and
    # the deflection that the remaining force still holds
    assert np.linalg.norm(on["dP"][-1]) == pytest.approx(
        0.035 * math.sin(math.pi / 6) - CLEARANCE - on["force"][-1] / K_A, abs=2e-4)


def test_steady_force_stays_low_with_sensor_noise():
    log = run_rotation(ControllerParams(), noise_n=0.05, seed=3)
    print(f"\n  same run, 0.05 N sensor noise: peak {log['force'].max():.2f} N, "
          f"steady {steady(log):.3f} N")
    assert steady(log) < 0.5


def test_touching_freezes_delta_P_F():
    touching = lambda t: 1.0 <= t < 2.0                  # noqa: E731 - during the rotation
    log = run_rotation(ControllerParams(), touching=touching)
    inside = (log["t"] >= 1.0) & (log["t"] < 2.0)
    first = int(np.argmax(inside))
    frozen = log["dP"][inside]
    after = log["dP"][first + int(inside.sum()) + 10]
    print(f"\n  touching 1.0–2.0 s: ΔP_F held at {np.round(frozen[0] * 1000, 3)} mm for "
          f"{len(frozen)} cycles while the force rose to {log['force'][inside].max():.2f} N; "
          f"10 cycles after release ΔP_F = {np.round(after * 1000, 3)} mm")
    assert np.all(frozen == log["dP"][first - 1])
    assert np.all(log["gain"][inside] == 0.0)
    assert np.linalg.norm(after - frozen[0]) > 1e-4


def test_no_chattering_inside_the_clearance_band():
    """Shaft 0.3 mm off the true fulcrum (inside the 0.5 mm clearance: no true force), 0.03 N
    sensor noise, the position loop finishing a 50 mrad orientation step. A constant-gain
    integrator feeds the noise into ΔP_F and the command; the fuzzy tuner's Small set (g = 0)
    does not, so its command only decays."""
    R_start = rotation_about_axis([1, 0, 0], 0.05) @ R0
    counts, wander = {}, {}
    constant = ControllerParams(g_small_m_per_n_s=0.01, g_moderate_m_per_n_s=0.01,
                                g_high_m_per_n_s=0.01)
    for name, params in (("fuzzy", ControllerParams()), ("constant", constant)):
        rng = np.random.default_rng(7)
        # true fulcrum 0.3 mm beside the shaft, estimate on the shaft (as eq. (4) gives it)
        plant = FloatingInstrument(R=R_start, lateral_offset=(0.0003, 0.0, 0.0))
        ctl = ForcePositionController(params, QDOT_MAX)
        qdots = []
        for _ in range(200):
            p_hat = plant.p_H + D_TRUE * plant.R[:, 2]
            out = ctl.step(plant.T, np.eye(6), D_TRUE, p_hat, R0, L_TIP - D_TRUE, L_TIP,
                           plant.wrench(0.03, rng), False, DT)
            qdots.append(out.qdot_rad_s)
            plant.apply(out.qdot_rad_s, D_TRUE)
        q = np.array(qdots)
        q[np.abs(q) < 1e-6] = 0.0          # below 1 µm/s or 1 µrad/s nothing moves
        counts[name] = int(np.sum(q[1:] * q[:-1] < 0.0))
        wander[name] = float(np.linalg.norm(ctl.delta_P_F_m))
        assert float(np.linalg.norm(plant.abdominal_force()[0])) == 0.0
    print(f"\n  inside the clearance band, 3 s, 0.03 N noise: sign changes of the 6 joint "
          f"velocities (|θ̇_i| ≥ 1e-6): fuzzy {counts['fuzzy']} (|ΔP_F| = "
          f"{wander['fuzzy'] * 1e6:.1f} µm), constant gain 10 mm/(N·s) {counts['constant']} "
          f"(|ΔP_F| = {wander['constant'] * 1e6:.1f} µm)")
    assert counts["fuzzy"] == 0 and wander["fuzzy"] == 0.0
    assert counts["constant"] > 0 and wander["constant"] > 0.0


def test_settling_at_the_band_edge_with_noise_chatters_far_less_than_a_constant_gain():
    """The 35 mm run with 0.05 N sensor noise: during the hold (2–6 s) the force sits near the
    Small set's edge, where the fuzzy gain fades to 0; a constant gain keeps integrating noise."""
    constant = ControllerParams(g_small_m_per_n_s=0.01, g_moderate_m_per_n_s=0.01,
                                g_high_m_per_n_s=0.01)
    counts, forces = {}, {}
    for name, params in (("fuzzy", ControllerParams()), ("constant", constant)):
        log = run_rotation(params, noise_n=0.05, seed=3, t_end=6.0)
        q = log["qdot"][log["t"] > 2.0].copy()
        q[np.abs(q) < 1e-6] = 0.0
        counts[name] = int(np.sum(q[1:] * q[:-1] < 0.0))
        forces[name] = steady(log)
    print(f"\n  hold 2–6 s after the 35 mm run, 0.05 N noise: sign changes of θ̇: fuzzy "
          f"{counts['fuzzy']} (steady {forces['fuzzy']:.3f} N), constant gain 10 mm/(N·s) "
          f"{counts['constant']} (steady {forces['constant']:.3f} N)")
    assert counts["fuzzy"] * 5 <= counts["constant"]
    assert forces["fuzzy"] < 0.5


def test_delta_P_F_is_bounded_and_reset():
    params = ControllerParams(delta_P_max_m=0.005)
    ctl = ForcePositionController(params, QDOT_MAX)
    T = np.eye(4)
    T[:3, :3] = R0
    push = np.array([0.0, -5.0, 0.0, 0.0, 0.0, 0.0])   # 5 N along sensor −y = world +y
    for _ in range(300):
        out = ctl.step(T, np.eye(6), D_TRUE, R0[:, 2] * D_TRUE, R0, 0.1, L_TIP, push, False,
                       DT)
    print(f"\n  5 N held for 4.5 s with |ΔP_F| ≤ 5 mm: ΔP_F = {np.round(out.delta_P_F_m * 1000, 6)}"
          " mm")
    np.testing.assert_allclose(out.delta_P_F_m, [0.0, 0.005, 0.0], atol=1e-15)
    ctl.reset()
    assert np.all(ctl.delta_P_F_m == 0.0)


def test_fuzzy_rule_base_at_hand_checkable_points():
    # the rule base at round breakpoints (the defaults' F_small, F_medium are 0.1, 0.5 N)
    p = ControllerParams(F_small_n=0.2, F_medium_n=1.0)  # 0.2 / 1 / 3 N, 2 N/s, g = 0 / 4 / 10
    mm = 1000.0
    cases = [  # (|F_lat| N, trend N/s, expected g mm/(N·s), why)
        (0.1, 5.0, 0.0, "Small, any trend"),
        (0.6, 0.0, 2.0, "half Small, half Medium, steady: 0.5·4"),
        (1.0, 0.0, 4.0, "Medium, steady"),
        (1.0, 5.0, 10.0, "Medium, increasing"),
        (1.0, 1.0, 7.0, "Medium, half steady half increasing: 0.5·4 + 0.5·10"),
        (2.0, 0.0, 7.0, "half Medium, half Large, steady: 0.5·4 + 0.5·10"),
        (5.0, 5.0, 10.0, "Large, increasing"),
        (5.0, -5.0, 4.0, "Large, decreasing"),
    ]
    print()
    for F, trend, expected, why in cases:
        g = fuzzy_gain(F, trend, p) * mm
        print(f"  |F_lat| = {F} N, d|F|/dt = {trend:+} N/s → g = {g:.2f} mm/(N·s)  ({why})")
        assert g == pytest.approx(expected, abs=1e-12)


# --------------------------------------------------------------------------- inverse Jacobian


def test_velocity_limits_scale_uniformly_and_keep_the_direction():
    rng = np.random.default_rng(1)
    J = np.eye(6) + 0.3 * rng.standard_normal((6, 6))
    limits = np.array([0.3, 0.3, 0.5, 0.5, 0.8, 0.8])
    args = (np.eye(4), J, 0.0, [0.05, -0.02, 0.1], rotation_about_axis([1, 1, 0], 0.8), 0.2,
            0.1, np.zeros(6), False, DT)
    free = ForcePositionController(ControllerParams(), np.full(6, 1e6)).step(*args)
    limited = ForcePositionController(ControllerParams(), limits).step(*args)
    cosine = float(free.qdot_rad_s @ limited.qdot_rad_s
                   / np.linalg.norm(free.qdot_rad_s) / np.linalg.norm(limited.qdot_rad_s))
    usage = np.abs(limited.qdot_rad_s) / limits
    print(f"\n  unlimited |θ̇|max = {np.abs(free.qdot_rad_s).max():.3f} rad/s → scaled by "
          f"{limited.velocity_scale:.4f}; max |θ̇_i|/θ̇max_i = {usage.max():.12f}, "
          f"cos(angle to unlimited) = {cosine:.12f}")
    assert limited.velocity_limited and not free.velocity_limited
    assert np.all(usage <= 1.0 + 1e-12) and usage.max() == pytest.approx(1.0, abs=1e-12)
    assert cosine == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(limited.qdot_rad_s, free.qdot_rad_s * limited.velocity_scale,
                               rtol=1e-12)


def test_damped_least_squares_schedule_near_a_singularity():
    p = ControllerParams()                              # ε = 0.02, λ_max = 0.02
    ctl = ForcePositionController(p, np.full(6, 1e6))
    args = dict(T_world_sensor=np.eye(4), d_HF_m=0.0, p_F_hat=[0.01, 0.01, 0.0], R_ref=np.eye(3),
                delta_ref_m=0.1, L_tip_m=0.1, wrench_sensor=np.zeros(6), touching=False, dt_s=DT)
    exact = ctl.step(J=np.eye(6), **args)
    np.testing.assert_allclose(exact.qdot_rad_s, exact.twist, atol=1e-15)   # J = I: θ̇ = ṙ
    print()
    for sigma_min, lam_expected in ((0.05, 0.0), (0.01, math.sqrt(0.75) * 0.02), (0.0, 0.02)):
        J = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, sigma_min])[[5, 1, 2, 3, 4, 0]]  # weak: linear x
        out = ctl.step(J=J, **args)
        bound = np.linalg.norm(out.twist) / (2 * p.dls_lambda_max)
        print(f"  σ_min = {sigma_min}: λ = {out.damping_lambda:.5f} (expected "
              f"{lam_expected:.5f}: 0 for σ_min ≥ ε, else λ_max·sqrt(1 − (σ_min/ε)²)), |θ̇| = "
              f"{np.linalg.norm(out.qdot_rad_s):.3f} rad/s (damped bound |ṙ|/(2λ_max) = "
              f"{bound:.3f})")
        assert out.damping_lambda == pytest.approx(lam_expected, abs=1e-12)
        assert np.all(np.isfinite(out.qdot_rad_s))
        if lam_expected > 0.0:
            assert np.linalg.norm(out.qdot_rad_s) <= bound + 1e-12


# --------------------------------------------------------------------------- invalid input


def _nominal_args():
    plant = FloatingInstrument(R=rotation_about_axis([1, 0, 0], 0.1) @ R0)
    return dict(T_world_sensor=plant.T, J=np.eye(6), d_HF_m=D_TRUE, p_F_hat=P_TRUE.copy(),
                R_ref=R0.copy(), delta_ref_m=0.15, L_tip_m=L_TIP,
                wrench_sensor=np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0]), touching=False,
                dt_s=DT, omega_ref_rad_s=np.zeros(3), delta_dot_ref_m_s=0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_a_zero_command_and_names_it(bad):
    ctl = ForcePositionController(ControllerParams(), QDOT_MAX)
    ctl.step(**_nominal_args())
    dP_before = ctl.delta_P_F_m
    for name, value in _nominal_args().items():
        if name == "touching":
            continue
        args = _nominal_args()
        if isinstance(value, np.ndarray):
            value = value.copy()
            value.flat[-1] = bad
        else:
            value = bad
        args[name] = value
        out = ctl.step(**args)
        assert not out.valid and out.invalid_input == name, name
        assert np.all(out.qdot_rad_s == 0.0)
        for field in ("e_p_m", "e_omega_rad", "twist", "delta_P_F_m"):
            assert np.all(np.isfinite(getattr(out, field)))
        np.testing.assert_array_equal(ctl.delta_P_F_m, dP_before)
    args = _nominal_args()
    args["dt_s"] = 0.0
    out = ctl.step(**args)
    assert not out.valid and out.invalid_input == "dt_s"
    assert ctl.step(**_nominal_args()).valid


def test_wrong_shapes_raise_naming_the_argument():
    ctl = ForcePositionController(ControllerParams(), QDOT_MAX)
    for name, value in (("T_world_sensor", np.eye(3)), ("J", np.eye(6)[:, :5]),
                        ("p_F_hat", np.zeros(4)), ("R_ref", np.eye(4)),
                        ("wrench_sensor", np.zeros(3)), ("omega_ref_rad_s", np.zeros(2)),
                        ("d_HF_m", "far")):
        args = _nominal_args()
        args[name] = value
        with pytest.raises(ValueError, match=name):
            ctl.step(**args)
    with pytest.raises(ValueError, match="qdot_max_rad_s"):
        ForcePositionController(ControllerParams(), [1.0, 1.0, 1.0, 1.0, 1.0, 0.0])


# --------------------------------------------------------------------------- parameters


def test_parameters_are_validated_with_name_and_range():
    with pytest.raises(ValueError, match=r"K_J = 0.0 is outside the allowed range \[0.1, 60.0\]"):
        ControllerParams(K_J=0.0)
    with pytest.raises(ValueError, match="delta_P_max_m"):
        ControllerParams(delta_P_max_m=math.nan)
    with pytest.raises(ValueError, match="force_feedback"):
        ControllerParams(force_feedback=1)
    with pytest.raises(ValueError, match="dls_lambda_max"):
        ControllerParams(dls_lambda_max=True)
    with pytest.raises(ValueError, match="F_small_n < F_medium_n < F_large_n"):
        ControllerParams(F_small_n=1.5)
    with pytest.raises(ValueError, match="g_moderate_m_per_n_s"):
        ControllerParams(g_moderate_m_per_n_s=0.02)
    with pytest.raises(ValueError, match="Kj"):
        ControllerParams.from_mapping({"Kj": 3.0})
    assert ControllerParams.from_mapping({"K_J": 4}).K_J == 4.0
    names = [s.name for s in PARAMETER_SPEC]
    assert names == list(ControllerParams.__dataclass_fields__)
    for spec in PARAMETER_SPEC:
        assert spec.description
        if isinstance(spec.default, bool):
            assert spec.min is None and spec.max is None
        else:
            assert spec.min <= spec.default <= spec.max and spec.unit, spec.name


# --------------------------------------------------------------------------- helpers, cost


def test_rotation_log_matches_scipy_including_near_pi():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    axes = rng.standard_normal((20, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for axis in axes:
        for angle in (0.0, 1e-7, 1e-3, 0.5, 2.0, math.pi - 1e-4, math.pi - 1e-9):
            R = Rotation.from_rotvec(axis * angle).as_matrix()
            got = rotation_log(R)
            want = Rotation.from_matrix(R).as_rotvec()
            if angle > math.pi - 1e-3:                 # ±axis·π are the same rotation
                want = want if got @ want > 0 else -want
            np.testing.assert_allclose(got, want, atol=1e-8)


def test_step_cost_is_printed():
    """Printed only (no timed assertion): the cost of one cycle on this machine."""
    ctl = ForcePositionController(ControllerParams(), QDOT_MAX)
    args = _nominal_args()
    ctl.step(**args)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(2000):
            ctl.step(**args)
        best = min(best, (time.perf_counter() - t0) / 2000)
    print(f"\n  one step: {best * 1e6:.1f} µs (best of 5 × 2000)")


def test_pivot_along_shaft_moves_only_along_the_shaft():
    """Eq. (4) puts F'' on the shaft: an estimate 10 mm across and 30 mm along the shaft from
    the anchor moves the pivot 30 mm along the shaft and not at all across it."""
    from spas_control.force_position import pivot_along_shaft

    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z = world y
    T[:3, 3] = [0.1, 0.2, 0.3]
    anchor = np.array([0.1, 0.35, 0.3])  # on the shaft, 150 mm from the sensor
    estimate = anchor + np.array([0.010, 0.030, 0.0])
    pivot = pivot_along_shaft(anchor, estimate, T)
    assert np.allclose(pivot, [0.1, 0.38, 0.3], atol=1e-15)
    first = pivot_along_shaft(T[:3, 3], estimate, T)  # start: the projection on the shaft
    assert np.allclose(first, [0.1, 0.38, 0.3], atol=1e-15)


def test_pivot_follows_a_new_estimate_at_most_at_the_rate_limit():
    """An estimate 30 mm deeper along the shaft, followed at 0.03 m/s with dt = 15 ms: the pivot
    moves 0.45 mm per cycle, 29.7 mm after 66 cycles, and lands on the estimate at the 67th
    (1.0 s), never beyond it;
    an estimate 0.2 mm away (within one step) is reached in one cycle; a negative limit is
    refused."""
    from spas_control.force_position import pivot_along_shaft

    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z = world y
    anchor = np.array([0.0, 0.15, 0.0])
    estimate = anchor + [0.0, 0.030, 0.0]
    step = ControllerParams().pivot_rate_max_m_s * DT
    assert step == pytest.approx(0.00045, abs=1e-15)
    pivot = pivot_along_shaft(anchor, estimate, T, step)
    np.testing.assert_allclose(pivot, [0.0, 0.15045, 0.0], atol=1e-15)
    for _ in range(65):
        pivot = pivot_along_shaft(pivot, estimate, T, step)
    assert pivot[1] == pytest.approx(0.15 + 66 * 0.00045, abs=1e-12)  # 29.7 mm: 0.3 mm to go
    pivot = pivot_along_shaft(pivot, estimate, T, step)  # the 67th cycle: on the estimate
    np.testing.assert_allclose(pivot, estimate, atol=1e-12)
    near = pivot_along_shaft(anchor, anchor + [0.0, -0.0002, 0.0], T, step)
    np.testing.assert_allclose(near, [0.0, 0.1498, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="max_step_m"):
        pivot_along_shaft(anchor, estimate, T, -0.001)
