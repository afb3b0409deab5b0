"""The simulator effects against their models (docs/SIMULATOR.md, eqs. (S1)-(S8)).

Numbers a reader can redo by hand:
- friction: F_c = 1 N, b = 5 N·s/m, band 1 mm/s: 10 mm/s gives −1.05 N, 0.5 mm/s −0.5025 N, rest 0;
- drift: a random walk of σ_w = 0.1 N/sqrt(s) has variance 0.01 N² after 1 s, 0.005 N² after 0.5 s;
  a ramp of 0.2 N/s reads 0.1 N after 0.5 s;
- delay: a step command handed over at cycle 2 acts from cycle 2 + k;
- backlash: a 0.01 rad dead band, motor at 1 rad/s, 1 ms steps: the link waits 5 steps from the
  centre, 10 steps after a reversal;
- wall: K_a·r_0·(e − 1) = 6.014 N at r = r_0 = 10 mm (K_a = 350 N/m); relaxation to
  (1 − β) + β·e^(−t/τ) = 0.8104 of K_a·r at t = τ for β = 0.3;
- geometry: a torque M about the port axis turns the body by M/K_r and each channel with it.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from spas_sim.effects import (
    PRESETS,
    Backlash,
    BiasDrift,
    CommandDelay,
    ShaftFriction,
    expand_preset,
    friction,
)
from spas_sim.port_body import PortBody, wall_force
from spas_sim.scene_config import SceneConfig
from spas_sim.scene_models import PortModel

DT = 0.001
K_A = 350.0


# ------------------------------------------------------------------------------- friction


def test_friction_is_coulomb_plus_viscous_with_a_stiction_band():
    F_c, b, band = 1.0, 5.0, 0.001
    assert friction(0.01, F_c, b, band) == pytest.approx(-1.05, abs=1e-12)
    assert friction(-0.01, F_c, b, band) == pytest.approx(1.05, abs=1e-12)
    assert friction(0.0005, F_c, b, band) == pytest.approx(-0.5025, abs=1e-12)  # in the band
    assert friction(0.0, F_c, b, band) == 0.0  # a shaft at rest reads no friction
    v = np.linspace(-0.05, 0.05, 101)
    f = friction(v, F_c, b, band)
    assert np.all(np.sign(f) == -np.sign(v))  # always against the motion
    outside = np.abs(v) > band
    np.testing.assert_allclose(f[outside], -(np.sign(v) * F_c + b * v)[outside], atol=1e-12)


def test_shaft_friction_acts_along_the_shaft_axially_and_about_it():
    fr = ShaftFriction(1.0, 5.0, 0.001, 0.005, 0.001, 0.01)
    axis = (0.0, 0.6, -0.8)
    force, torque = fr.force_torque(0.02, -1.0, axis)  # sliding in along +axis, turning −axis
    np.testing.assert_allclose(force, -1.1 * np.array(axis), atol=1e-12)  # −(1 + 5·0.02)
    np.testing.assert_allclose(torque, 0.006 * np.array(axis), atol=1e-12)  # +(0.005 + 0.001)
    assert fr.force_torque(0.0, 0.0, axis) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


# ---------------------------------------------------------------------------- bias drift


def test_drift_random_walk_variance_grows_linearly_in_time():
    sigma = 0.1  # N/sqrt(s)
    at_half, at_one = [], []
    for seed in range(400):
        d = BiasDrift(DT, [sigma] * 6, [0.0] * 6, np.random.default_rng(seed))
        at_half.append(d.at(500))
        at_one.append(d.at(1000))
    var_half, var_one = np.var(at_half), np.var(at_one)  # 2400 samples each
    print(f"Var W(0.5 s) = {var_half:.5f} N^2 (0.005), Var W(1 s) = {var_one:.5f} N^2 (0.01)")
    assert var_half == pytest.approx(sigma**2 * 0.5, rel=0.1)
    assert var_one == pytest.approx(sigma**2 * 1.0, rel=0.1)
    assert abs(np.mean(at_one)) < 4 * sigma / math.sqrt(2400)


def test_drift_ramp_slope_and_reading_pattern_do_not_matter():
    ramp = np.array([0.2, -0.1, 0.0, 0.01, 0.0, -0.02])
    d = BiasDrift(DT, [0.0] * 6, ramp, np.random.default_rng(0))
    np.testing.assert_allclose(d.at(500), 0.5 * ramp, atol=1e-15)
    np.testing.assert_allclose(d.at(3000), 3.0 * ramp, atol=1e-15)
    assert np.all(d.at(0) == 0.0)
    every = BiasDrift(DT, [0.05] * 6, ramp, np.random.default_rng(3))
    sparse = BiasDrift(DT, [0.05] * 6, ramp, np.random.default_rng(3))
    for k in range(1, 2500):
        w = every.at(k)
    assert np.array_equal(w, sparse.at(2499))  # crosses two blocks without reading them


# --------------------------------------------------------------------- delay and backlash


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_a_step_command_acts_exactly_k_cycles_later(k):
    delay = CommandDelay(k)
    out = [delay.push([1.0] * 6 if cycle >= 2 else [0.0] * 6)[0] for cycle in range(10)]
    assert out.index(1.0) == 2 + k
    assert all(x == 1.0 for x in out[2 + k:])


def test_backlash_is_a_dead_band_between_motor_and_link():
    b = Backlash(0.01, DT, 1)
    forward = [b.step([1.0])[0] for _ in range(20)]
    # from the centre of the play: h/2 = 5 mrad at 1 mrad per step, then the link follows
    assert forward[:5] == [0.0] * 5 and forward[5:] == pytest.approx([1.0] * 15, abs=1e-9)
    back = [b.step([-1.0])[0] for _ in range(20)]
    assert back[:10] == [0.0] * 10 and back[10:] == pytest.approx([-1.0] * 10, abs=1e-9)
    assert b.gap[0] == pytest.approx(-0.005)


# ----------------------------------------------------------------------------- the wall


def test_wall_force_stiffens_exponentially():
    r0 = 0.010
    assert wall_force(r0, K_A, r0) == pytest.approx(K_A * r0 * (math.e - 1.0))  # 6.014 N
    assert wall_force(1e-5, K_A, r0) == pytest.approx(K_A * 1e-5, rel=1e-3)  # K_a for small r
    assert wall_force(0.02, K_A, 0.0) == pytest.approx(7.0)  # r_0 = 0: eq. (2)
    r = np.linspace(0.0, 0.03, 31)
    assert np.all(np.diff(wall_force(r, K_A, r0), 2) > 0.0)  # stiffening: convex in r


def _one_channel_body(**kw):
    args = dict(offsets_m=[[0.0, 0.0, 0.0]], clearance_m=[0.0], K_a=K_A, c_a=5.0, K_r=0.1,
                k_c=1.0e5, k_f=0.0, stiffening_length_m=0.0, relaxation_fraction=0.0,
                relaxation_time_s=1.0, dt_s=DT)
    args.update(kw)
    return PortBody(**args)


SHAFT = dict(shaft_axis=[[0.0, 0.0, -1.0]], shaft_length_m=[0.3])


@pytest.mark.parametrize("r_mm", [1.0, 5.0, 10.0, 20.0])
def test_port_body_on_a_stiffening_wall_matches_the_curve(r_mm):
    """A vertical shaft r from the fulcrum: at rest the wall force wall_force(|u|) equals the
    channel's k_c·(r − |u|) (series springs), solved here by bracketing."""
    r, r0, k_c = r_mm / 1000.0, 0.010, 1.0e5
    body = _one_channel_body(stiffening_length_m=r0, k_c=k_c)
    for _ in range(300):
        f = body.step([0.0, 0.0, 0.0], [[r, 0.0, 0.2]], **SHAFT)[0]
    u = brentq(lambda x: float(wall_force(x, K_A, r0)) - k_c * (r - x), 0.0, r)
    print(f"r = {r_mm} mm: |F| = {np.linalg.norm(f):.5f} N, curve {wall_force(u, K_A, r0):.5f} N")
    assert np.linalg.norm(f) == pytest.approx(float(wall_force(u, K_A, r0)), rel=1e-6)
    assert f[0] < 0.0 and body.u[0] == pytest.approx(u, rel=1e-6)


def test_port_body_relaxes_with_its_time_constant():
    beta, tau, r = 0.3, 0.5, 0.005
    body = _one_channel_body(c_a=0.0, k_c=1.0e8, relaxation_fraction=beta, relaxation_time_s=tau)
    # forces[n - 1]: after n steps of the shaft held at r (the first step relaxes already)
    forces = [np.linalg.norm(body.step([0.0, 0.0, 0.0], [[r, 0.0, 0.2]], **SHAFT)[0])
              for _ in range(2000)]
    for t_s in (0.001, 0.25, 0.5, 1.0, 2.0):
        expected = (1.0 - beta) + beta * math.exp(-t_s / tau)  # 0.8104 at t = τ
        # series with k_c = 1e8 costs K_a/k_c = 3.5e-6
        assert forces[round(t_s / DT) - 1] / (K_A * r) == pytest.approx(expected, rel=1e-5)


def test_port_body_without_effects_is_todays_port():
    body = _one_channel_body(clearance_m=[0.0005])
    port = PortModel(K_A, 5.0, [0.0005], 1.0e5, DT)
    for k in range(100):
        s = [[0.002 * math.sin(0.05 * k), 0.001, 0.2]]
        f_body = body.step([0.0, 0.0, 0.0], s, **SHAFT)
        f_port = port.step([0.0, 0.0, 0.0], s, SHAFT["shaft_axis"], SHAFT["shaft_length_m"])
        np.testing.assert_allclose(f_body, f_port, atol=1e-9)


# ------------------------------------------------------------------------ channel geometry


def test_channels_turn_and_move_with_the_port_body():
    offsets = [[0.0, -0.010, 0.0], [0.0, 0.010, 0.0]]
    K_r, M_z, f_x = 0.1, 0.002, 0.35  # N·m/rad, N·m, N
    body = PortBody(offsets, [0.0005] * 2, K_A, 5.0, K_r, 1.0e5, 0.0, 0.0, 0.0, 1.0, DT)
    far = dict(shaft_origin_m=[[1.0, 0.0, 1.0]] * 2, shaft_axis=[[0.0, 0.0, 1.0]] * 2,
               shaft_length_m=[0.3] * 2)  # both shafts out of the port
    F = np.array([0.433, 0.0634, -0.4153])
    for _ in range(2000):  # 140 time constants c_a/K_a of the damping
        body.step(F, **far, load_force=[[f_x / 2, 0.0, 0.0]] * 2,
                  load_torque=[[0.0, 0.0, M_z / 2]] * 2)
    assert body.theta == pytest.approx([0.0, 0.0, M_z / K_r], abs=1e-12)  # 0.02 rad
    assert body.u == pytest.approx([f_x / K_A, 0.0, 0.0], abs=1e-12)  # 1 mm
    for o, c in zip(np.array(offsets), body.centres(F)):
        np.testing.assert_allclose(c, F + body.u + o + np.cross(body.theta, o), atol=1e-15)
    # arm 1's channel (−y) swings to +x by θ·10 mm, arm 2's to −x
    assert body.centres(F)[0][0] - F[0] == pytest.approx(f_x / K_A + 0.02 * 0.010, abs=1e-12)
    assert body.centres(F)[1][0] - F[0] == pytest.approx(f_x / K_A - 0.02 * 0.010, abs=1e-12)


def test_a_channel_in_foam_gives_way_by_force_over_foam_stiffness():
    k_c, k_f, r = 1.0e5, 2000.0, 0.004
    body = _one_channel_body(k_c=k_c, k_f=k_f)
    for _ in range(300):
        f = body.step([0.0, 0.0, 0.0], [[r, 0.0, 0.2]], **SHAFT)[0]
    k = k_c * k_f / (k_c + k_f)
    assert np.linalg.norm(f) == pytest.approx(K_A * k / (K_A + k) * r, rel=1e-6)
    assert body.pivot[0][0] == pytest.approx(body.u[0] + np.linalg.norm(f) / k_f, rel=1e-9)


# ------------------------------------------------------------------ keys and the preset


def test_preset_goes_under_the_scenarios_own_keys():
    data = {"scenario": {"preset": "realistic", "port": {"foam_stiffness": 500.0}},
            "sim.command_delay_cycles": 3}
    out = expand_preset(data)
    cfg = SceneConfig.from_dict(data)
    assert cfg.foam_stiffness == 500.0 and cfg.command_delay_cycles == 3  # explicit keys win
    assert cfg.friction_axial_coulomb_n == PRESETS["realistic"]["scenario.friction.axial_coulomb_n"]
    assert out["scenario"]["friction"]["axial_coulomb_n"] == cfg.friction_axial_coulomb_n
    assert data == {"scenario": {"preset": "realistic", "port": {"foam_stiffness": 500.0}},
                    "sim.command_delay_cycles": 3}  # the input is left alone
    assert expand_preset({"scenario": {"preset": "off"}}) == {"scenario": {"preset": "off"}}
    off = SceneConfig()
    assert not (off.has_port_body or off.has_friction or off.has_drift)
    assert off.command_delay_cycles == 0 and off.joint_backlash_rad == 0.0


@pytest.mark.parametrize("config, key", [
    ({"scenario": {"preset": "harsh"}}, "scenario.preset"),
    ({"scenario": {"port": {"channel_ofsets": [0.0, 0.0]}}}, "scenario.port.channel_ofsets"),
    ({"scenario.port.channel_offsets": [0.0, 0.01, 0.0]}, "scenario.port.channel_offsets"),
    ({"scenario.wall.relaxation_fraction": 1.0}, "scenario.wall.relaxation_fraction"),
    ({"scenario.friction.axial_coulomb_n": -1.0}, "scenario.friction.axial_coulomb_n"),
    ({"sensor.drift.random_walk_force_n": float("nan")}, "sensor.drift.random_walk_force_n"),
    ({"sim.command_delay_cycles": 4}, "sim.command_delay_cycles"),
    ({"sim.joint_backlash_rad": -0.001}, "sim.joint_backlash_rad"),
])
def test_bad_effect_keys_name_the_key(config, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        SceneConfig.from_dict(config)


# ------------------------------------------------------------------------------ the scene


def test_scene_with_the_preset_has_finite_truth_and_channel_pivots_where_geometry_says():
    from spas_sim.scene import SpasScene

    with SpasScene({"scenario": {"preset": "realistic"}}) as scene:
        cfg = scene.config
        F = scene.true_fulcrum()
        offsets = cfg.channel_offsets()
        for arm in (1, 2):  # each shaft starts through its own channel, unloaded
            np.testing.assert_allclose(scene.channel_pivot(arm), F + offsets[arm - 1],
                                       atol=1e-9)
            assert np.linalg.norm(scene.abdominal_force(arm)) < 1e-3
        for _cycle in range(20):  # 0.3 s of a slow joint 1 motion of arm 1
            scene.set_joint_velocity_command(1, [0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
            scene.set_joint_velocity_command(2, [0.0] * 6)
            scene.step(15)
        body, _ = scene.bodies[0]
        assert len(scene.bodies) == 1  # one body carries both channels
        for arm in (1, 2):
            truth = [scene.channel_pivot(arm), scene.friction_wrench(arm),
                     scene.sensor_bias(arm), scene.abdominal_force(arm), scene.wrench_raw(arm)]
            assert all(np.all(np.isfinite(x)) for x in truth)
            o = offsets[arm - 1]
            centre = F + body.u + o + np.cross(body.theta, o)  # (S5)
            f = scene.abdominal_force(arm)
            np.testing.assert_allclose(scene.channel_pivot(arm), centre - f / cfg.foam_stiffness,
                                       atol=1e-12)  # (S7)
            axis = np.array(scene.arms[arm - 1].shaft_axis)
            fr = scene.friction_wrench(arm)
            assert np.linalg.norm(np.cross(fr[:3], axis)) < 1e-12  # along the shaft
            # no noise in this scene: the raw reading minus the true bias is the filtered wrench
            np.testing.assert_allclose(scene.wrench_raw(arm) - scene.sensor_bias(arm),
                                       scene.arms[arm - 1].sensor.filtered, atol=1e-12)
        assert np.linalg.norm(scene.abdominal_force(1)) > 0.01  # arm 1 moved, the port pushes
        assert np.any(scene.sensor_bias(1) != 0.0)


def test_a_fixed_drift_ramp_is_exactly_rate_times_time_on_every_arms_fx():
    """sensor.drift.fixed_ramp_force_n_per_s = 0.1 N/min with the random drift off: the true
    bias of each arm after 2 s is (0.1/60·2, 0, 0, 0, 0, 0) N (the drift test's ramp)."""
    from spas_sim.scene import SpasScene

    rate = 0.1 / 60.0
    with SpasScene({"sensor.drift.fixed_ramp_force_n_per_s": rate, "tissue.enabled": False,
                    "sensor.bias": [0.0] * 6}) as scene:
        assert scene.config.has_drift
        scene.step(2000)
        for arm in (1, 2):
            np.testing.assert_allclose(scene.sensor_bias(arm), [rate * 2.0, 0, 0, 0, 0, 0],
                                       atol=1e-15)


def test_scene_command_acts_delay_cycles_later():
    from spas_sim.scene import SpasScene

    with SpasScene({"sim.command_delay_cycles": 2, "sim.joint_time_constant_s": 0.0,
                    "tissue.enabled": False}) as scene:
        seen = []
        for cycle in range(5):
            scene.set_joint_velocity_command(1, [0.01 if cycle >= 1 else 0.0] + [0.0] * 5)
            scene.step(15)
            seen.append(scene.joint_state(1)[2][0])
        # the command of cycle 1 acts in cycle 3 (PyBullet leaves 1e-14 rad/s at rest)
        assert np.abs(seen[:3]).max() < 1e-12 and seen[3] == pytest.approx(0.01, rel=1e-6)


# -------------------------------------------------------------------------- on the graph


@pytest.mark.graph
@pytest.mark.parametrize("effects_on", [True, False])
def test_bridge_publishes_the_effects_truth_only_while_they_are_on(ros_context, effects_on):
    """sim_bridge with the preset's keys as its parameters (as the launcher sets them) answers
    /sim/armN/{channel_pivot, friction, sensor_bias}; without them it offers none of them."""
    import time

    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from spas_msgs_py import convert, frames, topics
    from spas_msgs_py.qos import profile_for
    from spas_sim.bridge_node import SimBridge

    params = dict(PRESETS["realistic"]) if effects_on else {}
    params.update({"mode": "lockstep", "tissue.enabled": False})
    bridge = SimBridge(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    node = Node("effects_listener", context=ros_context)
    got = {}
    names = [(topics.sim_channel_pivot, PointStamped, convert.point_from_msg),
             (topics.sim_friction, WrenchStamped, convert.wrench_from_msg),
             (topics.sim_sensor_bias, WrenchStamped, convert.wrench_from_msg)]
    for arm in (1, 2):
        for name, cls, decode in names:
            topic = name(arm)
            node.create_subscription(
                cls, topic, lambda m, n=topic, d=decode: got.setdefault(n, []).append(d(m)),
                profile_for("sensor", "lockstep"))
        pub = node.create_publisher(JointState, topics.joint_command(arm),
                                    profile_for("command", "lockstep"))

        def answer(msg, pub=pub, arm=arm):
            out = JointState(name=list(frames.arm_joint_names(arm)), velocity=[0.0] * 6,
                             position=[0.0] * 6, effort=[0.0] * 6)
            out.header.stamp = msg.header.stamp
            pub.publish(out)

        node.create_subscription(JointState, topics.joint_states(arm), answer,
                                 profile_for("sensor", "lockstep"))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(bridge)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while bridge.cycles < 10 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert bridge.cycles >= 10
        for _ in range(20):
            ex.spin_once(timeout_sec=0.01)
        offered = {n for n, _types in bridge.get_topic_names_and_types()}
        for arm in (1, 2):
            for name, _cls, _decode in names:
                if not effects_on:
                    assert name(arm) not in got
                    assert bridge.count_publishers(name(arm)) == 0
                    continue
                values = got[name(arm)]
                assert name(arm) in offered and len(values) >= 5
                assert all(np.all(np.isfinite(v[0])) for v in values)
        if effects_on:
            pivot = got[topics.sim_channel_pivot(1)][0]
            np.testing.assert_allclose(pivot[0], np.array(SceneConfig.fulcrum_m) + [0, -0.01, 0],
                                       atol=1e-9)  # arms at rest: arm 1's channel, unloaded
            assert got[topics.sim_sensor_bias(2)][0][1] == frames.ft_sensor_frame(2)
    finally:
        ex.remove_node(bridge)
        ex.remove_node(node)
        bridge.destroy_node()
        node.destroy_node()
