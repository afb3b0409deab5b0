"""Port and abdomen (eq. 2), and the scene's basics the port physics rests on:
configuration, the integer clock and the PowerCube-like joint speed control.

Claims checked with numbers a reader can redo by hand:
- displacing an instrument laterally at the port by r gives |F_m| = K_a·(r − δ) (within 2 %,
  the channel wall's compliance costs K_a/(K_a + k_c) = 0.35 %), and nothing while r ≤ δ;
- the force acts on the shaft point nearest the port centre and points back to the fulcrum;
- the massless port is stable at dt = 1 ms even with a 100x stiffer channel;
- the joint velocity follows the command as 1 − exp(−t/τ), saturates, and stops at a limit.
"""

import math

import numpy as np
import pytest

from spas_description.platform import load_platform
from spas_sim.scene import SpasScene
from spas_sim.scene_config import SceneConfig
from spas_sim.scene_models import JointSpeedServo, PortModel

K_A = 350.0
CLEARANCE = 0.0005
K_C = 1.0e5
DT = 0.001


def settle_port(port, F, s, a, length, steps=200):
    for _ in range(steps):
        f = port.step(F, s, a, length)
    return f.copy()


# ------------------------------------------------------------------ the port model alone


@pytest.mark.parametrize("r_mm", [0.3, 0.5, 1.0, 2.0, 5.0, 10.0, 35.0])
def test_lateral_displacement_gives_K_a_times_r_minus_clearance(r_mm):
    """A vertical shaft r from the fulcrum (x axis): |F| = K_a·(r − δ), 0 inside δ."""
    r = r_mm / 1000.0
    port = PortModel(K_A, 5.0, [CLEARANCE], K_C, DT)
    F = np.zeros(3)
    s = np.array([[r, 0.0, 0.2]])  # shaft origin 0.2 m above the fulcrum, pointing down
    a = np.array([[0.0, 0.0, -1.0]])
    f = settle_port(port, F, s, a, [0.3])[0]
    expected = K_A * max(r - CLEARANCE, 0.0)
    print(f"r = {r_mm} mm: |F| = {np.linalg.norm(f):.6f} N, K_a(r - d) = {expected:.6f} N")
    if r <= CLEARANCE:
        assert np.all(f == 0.0)
    else:
        assert np.linalg.norm(f) == pytest.approx(expected, rel=0.02)
        # series springs, exactly: K_a·k_c/(K_a + k_c)·(r − δ)
        assert np.linalg.norm(f) == pytest.approx(K_A * K_C / (K_A + K_C) * (r - CLEARANCE),
                                                  rel=1e-9)
        assert f[0] < 0 and abs(f[1]) < 1e-12 and abs(f[2]) < 1e-12  # back towards F
        # the port moved towards the shaft by |F|/K_a; the force acts at the shaft point at
        # the port's height (nearest the port centre)
        assert port.u[0] == pytest.approx(np.linalg.norm(f) / K_A, rel=1e-9)
        np.testing.assert_allclose(port.contact_point[0], [r, 0.0, port.u[2]], atol=1e-12)


def test_instrument_not_through_the_port_feels_nothing():
    """The port centre beyond the tip (shaft retracted above the port): no force."""
    port = PortModel(K_A, 5.0, [CLEARANCE], K_C, DT)
    f = settle_port(port, np.zeros(3), [[0.01, 0.0, 0.5]], [[0.0, 0.0, -1.0]], [0.3])
    assert np.all(f == 0.0) and not port.in_port[0]


def test_two_instruments_share_the_wall_force():
    """Both shafts pushed the same way by 2 mm: the port balances K_a·u = f1 + f2."""
    port = PortModel(K_A, 5.0, [CLEARANCE, CLEARANCE], K_C, DT)
    r = 0.002
    c = 1 / math.sqrt(2)
    s = np.array([[r - 0.2 * c, 0.0, 0.2 * c], [r + 0.2 * c, 0.0, 0.2 * c]])
    a = np.array([[c, 0.0, -c], [-c, 0.0, -c]])  # V-shape crossing 2 mm off F along x
    f = settle_port(port, np.zeros(3), s, a, [0.3, 0.3])
    total = f.sum(axis=0)
    np.testing.assert_allclose(-total, K_A * port.u, atol=1e-9)
    # each shaft r·cos45° off the port horizontally, minus the clearance along its normal
    print(f"two shafts 2 mm off: F1 = {f[0].round(4)}, F2 = {f[1].round(4)} N, "
          f"port moved {port.u.round(6)} m")
    assert total[0] < 0 and abs(total[1]) < 1e-12


@pytest.mark.parametrize("k_c, c_a", [(1.0e5, 5.0), (1.0e7, 5.0), (1.0e7, 0.0)])
def test_port_is_stable_at_1ms_even_with_a_stiff_channel(k_c, c_a):
    """Backward Euler on the massless port: a shaft jumping 5 mm sideways in one step gives
    the damper's peak c_a·Δu/dt, then the force decays to K_a·k_c/(K_a + k_c)·(r − δ)
    without ringing or growing, whatever the channel stiffness (explicit Euler would need
    dt < 2·c_a/k_c = 1 µs at k_c = 1e7). Without damping it is static from the first step."""
    port = PortModel(K_A, c_a, [CLEARANCE], k_c, DT)
    s, a = np.array([[0.005, 0.0, 0.2]]), np.array([[0.0, 0.0, -1.0]])
    history = np.array([np.linalg.norm(port.step(np.zeros(3), s, a, [0.3])[0])
                        for _ in range(100)])
    final = K_A * k_c / (K_A + k_c) * (0.005 - CLEARANCE)
    print(f"k_c = {k_c:g}, c_a = {c_a}: first {history[0]:.4f} N, then "
          f"{history[1:4].round(4).tolist()} ... {history[-1]:.6f} N (static {final:.6f} N)")
    assert history[-1] == pytest.approx(final, rel=1e-9)
    assert np.all(history >= final * (1 - 1e-9))  # never undershoots: no ringing
    assert np.all(np.diff(history) <= 1e-12)  # monotonic decay
    if c_a == 0.0:
        assert history[0] == pytest.approx(final, rel=1e-9)


def test_port_relaxes_to_the_fulcrum_with_c_a_over_K_a():
    """Released from a 2 mm deflection, the port returns as exp(−t·K_a/c_a) (τ = 14.3 ms)."""
    c_a = 5.0
    port = PortModel(K_A, c_a, [CLEARANCE], K_C, DT)
    port.u = [0.002, 0.0, 0.0]
    far = (np.array([[1.0, 1.0, 1.0]]), np.array([[0.0, 0.0, 1.0]]), [0.3])  # not in the port
    for _ in range(14):
        port.step(np.zeros(3), *far)
    # backward Euler: u_n = u_0·(1 + dt·K_a/c_a)^−n
    assert port.u[0] == pytest.approx(0.002 * (1 + DT * K_A / c_a) ** -14, rel=1e-12)
    # ... which lags the continuous exp(−t/τ) by 3.3 % after one τ (dt/τ = 0.07)
    assert port.u[0] == pytest.approx(0.002 * math.exp(-14 * DT * K_A / c_a), rel=0.035)


# ------------------------------------------------------------------ the port in the scene


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def scene_with_fulcrum_off_shaft(platform, r_m, arm=1, **kw):
    """One arm at its start configuration, with the true fulcrum moved r_m off its shaft,
    perpendicular to it (the start configuration aims the shaft at the paper's F)."""
    setup = platform.arms[f"arm{arm}"]
    T = setup.model.sensor_pose(setup.q_start)
    o, z = T[:3, 3], T[:3, 2]
    F0 = platform.fulcrum_m
    foot = o + z * float(z @ (F0 - o))  # shaft point nearest F
    e = np.cross(z, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e)
    cfg = SceneConfig(arm_count=1, fulcrum_m=foot + r_m * e, base_poses=[setup.T_world_base],
                      start_q_rad=[setup.q_start], tissue_enabled=False,
                      sensor_time_constant_s=0.0, **kw)
    return SpasScene(cfg), e, foot


@pytest.mark.parametrize("r_mm", [0.3, 2.0, 10.0])
def test_scene_abdominal_force_is_K_a_times_r_minus_clearance(platform, r_mm):
    scene, e, foot = scene_with_fulcrum_off_shaft(platform, r_mm / 1000.0)
    with scene:
        scene.step(100)
        F = scene.abdominal_force(1)
        expected = K_A * max(r_mm / 1000.0 - CLEARANCE, 0.0)
        print(f"scene, arm1, r = {r_mm} mm: |F_m| = {np.linalg.norm(F):.5f} N, "
              f"K_a(r - d) = {expected:.5f} N")
        if r_mm / 1000.0 <= CLEARANCE:
            assert np.all(F == 0.0)
        else:
            assert np.linalg.norm(F) == pytest.approx(expected, rel=0.02)
            assert float(F @ e) / np.linalg.norm(F) > 1 - 1e-9  # towards the fulcrum
            # the arm did not yield: the shaft is still where it started (to 1 µm)
            T = scene.frame_pose(1, "ft_sensor")
            z = T[:3, 2]
            assert np.linalg.norm(np.cross(z, foot - T[:3, 3])) < 1e-6


@pytest.mark.parametrize("shared", [False, True])
def test_each_instrument_has_its_own_channel_unless_the_port_is_shared(platform, shared):
    """Arm 1's base joint turned by 5 mrad moves its shaft r off F at the port, arm 2 stays.
    Default: arm 1 feels K_a·(r − δ), arm 2 nothing (eq. 2 per instrument). Shared rigid port:
    the port is pushed onto arm 2's shaft, which now holds it, and the channel stiffness k_c
    takes over: arm 1 feels far more than K_a·(r − δ) and arm 2 the reaction."""
    with SpasScene({"tissue": {"enabled": False}, "scenario": {"shared_port": shared}}) as scene:
        q = scene.joint_state(1)[1][:6]
        q[0] += 0.005
        scene.reset_arm(1, q)
        scene.step(50)
        T = scene.frame_pose(1, "ft_sensor")
        r = np.linalg.norm(np.cross(T[:3, 2], scene.true_fulcrum() - T[:3, 3]))
        F1, F2 = (np.linalg.norm(scene.abdominal_force(n)) for n in (1, 2))
        print(f"shared_port={shared}: r1 = {r * 1000:.3f} mm, |F1| = {F1:.3f} N, |F2| = "
              f"{F2:.3f} N (K_a(r1 - d) = {K_A * (r - CLEARANCE):.3f} N)")
        if not shared:
            assert F1 == pytest.approx(K_A * (r - CLEARANCE), rel=0.02) and F2 == 0.0
        else:
            assert F1 > 10 * K_A * (r - CLEARANCE) and F2 > 0.9 * F1


def test_breathing_moves_the_true_fulcrum_along_the_port_axis(platform):
    """scenario.breathing {amplitude 5 mm, 0.25 Hz}: F(t) = F + 5 mm·sin(2π·0.25·t)·z."""
    cfg = SceneConfig.from_dict({"scenario": {"breathing": {"amplitude": 0.005,
                                                            "frequency": 0.25}},
                                 "tissue": {"enabled": False}})
    with SpasScene(cfg) as scene:
        F0 = scene.true_fulcrum()
        scene.step(1000)  # a quarter period
        np.testing.assert_allclose(scene.true_fulcrum() - F0, [0.0, 0.0, 0.005], atol=1e-15)


# ------------------------------------------------------------------ configuration and clock


def test_config_from_nested_and_dotted_keys():
    cfg = SceneConfig.from_dict({
        "scenario": {"fulcrum": [0.4, 0.06, -0.4], "abdomen_stiffness": 500, "seed": 3,
                     "motion": {"axis": [0, 1, 0]}},  # other scenario keys are not ours
        "tissue.stiffness": 800.0, "tissue": {"depth": 0.1},
        "controller": {"force_feedback": True},
    })
    assert cfg.fulcrum_m == (0.4, 0.06, -0.4) and cfg.K_a == 500.0 and cfg.seed == 3
    assert cfg.tissue_stiffness == 800.0 and cfg.tissue_depth_m == 0.1
    assert cfg.channel_clearance_m == (0.0005, 0.0005)
    assert SceneConfig().K_a == 350.0


@pytest.mark.parametrize("config, key", [
    ({"scenario": {"abdomen_stiffness": -1.0}}, "scenario.abdomen_stiffness"),
    ({"scenario": {"abdomen_stiffness": "stiff"}}, "scenario.abdomen_stiffness"),
    ({"scenario": {"fulcrum": [0.4, float("nan"), -0.4]}}, "scenario.fulcrum"),
    ({"scenario": {"fulcrum": [0.4, -0.4]}}, "scenario.fulcrum"),
    ({"scenario": {"channel_clearance": [0.001]}}, "scenario.channel_clearance"),
    ({"scenario": {"seed": 1.5}}, "scenario.seed"),
    ({"scenario": {"breathing": {"amplitude": float("inf")}}}, "scenario.breathing.amplitude"),
    ({"tissue": {"enabled": "yes"}}, "tissue.enabled"),
    ({"tissue": {"stiffness": 0}}, "tissue.stiffness"),
    ({"tissue": {"stifness": 100}}, "tissue.stifness"),
    ({"sensor": {"bias": [[0.0] * 6]}}, "sensor.bias"),
    ({"sensor": {"bias": [0.0] * 5}}, "sensor.bias"),
    ({"sensor": {"noise_force_n": -0.1}}, "sensor.noise_force_n"),
    ({"sim": {"physics_dt_s": 0.0}}, "sim.physics_dt_s"),
    ({"sim": {"arm_count": 0}}, "sim.arm_count"),
])
def test_bad_config_names_the_key(config, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        SceneConfig.from_dict(config)


def test_clock_is_an_integer_step_count():
    with SpasScene({"tissue": {"enabled": False}}) as scene:
        scene.step(15)
        assert scene.sim_time_ns == 15_000_000 and scene.step_count == 15
        assert scene.sim_time_s == 15 * 0.001
        with pytest.raises(ValueError, match="arm"):
            scene.joint_state(3)
        with pytest.raises(ValueError, match="qdot_rad_s"):
            scene.set_joint_velocity_command(1, [0.0] * 5)
        with pytest.raises(ValueError, match="qdot_rad_s"):
            scene.set_joint_velocity_command(1, [0.0] * 5 + [float("nan")])
        with pytest.raises(ValueError, match="closed_0_to_1"):
            scene.set_gripper_command(1, 1.5)


# ------------------------------------------------------------------ joint speed control


def test_servo_follows_first_order_saturates_and_stops_at_limits():
    servo = JointSpeedServo(DT, 0.01, [1.0, 1.0], [-1.0, -1.0], [1.0, 1.0])
    servo.command = [0.5, 5.0]
    q = np.zeros(2)
    for _ in range(10):
        v = servo.step(q)
    assert v[0] == pytest.approx(0.5 * (1 - math.exp(-10 * DT / 0.01)), rel=1e-12)
    for _ in range(200):
        v = servo.step(q)
    assert v[1] == 1.0  # clamped to the velocity limit
    q = np.array([0.9995, -0.9995])  # 0.5 mrad from the limits, moving at 1 rad/s towards them
    servo.command = [1.0, -1.0]
    servo.qdot = [1.0, -1.0]
    v = servo.step(q)
    np.testing.assert_allclose(q + v * DT, [1.0, -1.0], atol=1e-15)  # lands on the limit
    assert np.all(servo.step(np.array([1.0, -1.0])) == 0.0)  # and stays there


def test_scene_joint_speed_follows_the_command(platform):
    """Arm 1 joint 1 commanded 0.2 rad/s, joint 2 10 rad/s (limit 1.2): after 20 ms the
    velocities are 0.2·(1 − e^−2) and the saturated 1.2 rad/s; q integrates them."""
    with SpasScene({"tissue": {"enabled": False}}) as scene:
        names, q0, _, _ = scene.joint_state(1)
        assert names == [f"arm1_joint{i}" for i in range(1, 7)] + ["arm1_gripper_joint"]
        cmd = np.array([0.2, 10.0, 0.0, 0.0, 0.0, 0.0])
        scene.set_joint_velocity_command(1, cmd)
        integral = np.zeros(7)
        for _ in range(20):
            scene.step(1)
            integral += scene.joint_state(1)[2] * DT
        _, q, qdot, effort = scene.joint_state(1)
        print(f"after 20 ms: qdot = {qdot[:2].round(6).tolist()} rad/s")
        assert qdot[0] == pytest.approx(0.2 * (1 - math.exp(-2.0)), abs=1e-9)
        assert qdot[1] == pytest.approx(1.2, abs=1e-9)
        np.testing.assert_allclose(q - q0, integral, atol=1e-9)
        assert np.all(np.isfinite(effort)) and abs(effort[1]) > 1.0  # holding the arm up
        # arm 2 was not commanded and did not move
        np.testing.assert_allclose(scene.joint_state(2)[1][:6], platform.arms["arm2"].q_start,
                                   atol=1e-9)


def test_scene_joint_stops_at_its_position_limit():
    with SpasScene({"tissue": {"enabled": False}}) as scene:
        q = scene.joint_state(1)[1][:6]
        upper = 2.96706  # arm1_joint1, 170°
        q[0] = upper - 0.002
        scene.reset_arm(1, q)
        scene.set_joint_velocity_command(1, [1.0, 0, 0, 0, 0, 0])
        scene.step(50)
        _, q, qdot, _ = scene.joint_state(1)
        assert q[0] == pytest.approx(upper, abs=1e-7) and abs(qdot[0]) < 1e-12
