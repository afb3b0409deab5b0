"""F/T sensors: PyBullet's joint reaction turned into the convention of
docs/CONVENTIONS.md (instrument ON sensor, in `armN_ft_sensor`, moment about the sensor origin),
then the sensor's own low-pass, bias and noise; plus determinism and the cost of a step.

Claims, with numbers a reader can check:
- PyBullet reports the wrench the parent exerts on the child, in the child's COM (inertial)
  frame, moment about the child's COM (shown on a small model with a rotated inertial frame);
- at rest the reading is the instrument's weight m·g_s with moment c × (m·g_s);
- a force F at d along the shaft adds exactly [F; d·(z × F)], the input of eq. (3), and the
  abdominal force does the same at the port: |M|/|F| recovers the sensor-to-port distance;
- the reading contains inertia: turning the base at ω adds the centripetal m·ω²·ρ;
- low-pass, bias and noise are the configured ones; two runs are bit-identical.
"""

import math
import time

import numpy as np
import pybullet as p
import pytest

from spas_description.platform import load_platform
from spas_sim.scene import SpasScene, _quat_to_matrix
from spas_sim.scene_config import SceneConfig
from spas_sim.scene_models import FTSensorModel, ft_wrench_map

G = np.array([0.0, 0.0, -9.81])


def gravity_wrench(scene, arm):
    """[m·g_s; c × m·g_s] of the instrument (truth) in the sensor frame now."""
    m, c = scene.instrument_inertial(arm)
    g_s = scene.frame_pose(arm, "ft_sensor")[:3, :3].T @ G
    return np.r_[m * g_s, np.cross(c, m * g_s)]


# ------------------------------------------------------------------ PyBullet's convention

TEST_URDF = """<?xml version="1.0"?>
<robot name="probe">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="mount" type="fixed"><parent link="base"/><child link="sensor"/>
    <origin xyz="0.1 0 0.5" rpy="0.5 0.6 0.7"/></joint>
  <link name="sensor"><inertial><origin xyz="0.01 0 0.01" rpy="0.1 0.2 0.3"/><mass value="0.2"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="ft" type="fixed"><parent link="sensor"/><child link="inst"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/></joint>
  <link name="inst"><inertial><origin xyz="0.003 -0.002 0.2" rpy="0.7 -0.3 1.1"/>
    <mass value="0.3"/>
    <inertia ixx="0.004" iyy="0.004" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tipj" type="fixed"><parent link="inst"/><child link="tip"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/></joint>
  <link name="tip"><inertial><origin xyz="0 0 0.005" rpy="0 0 0"/><mass value="0.05"/>
    <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
"""


def test_pybullet_reports_parent_on_child_in_the_child_com_frame(tmp_path):
    """A tilted probe: sensor link, fixed joint `ft`, child `inst` (inertial frame rotated and
    offset) carrying `tip`. At rest, the reaction equals the support of the child subtree
    (+0.35 kg·9.81 up) in the child's COM frame with the moment of the tip's weight about the
    child's COM, sign reversed; ft_wrench_map turns it into weight and c × weight in S."""
    path = tmp_path / "probe.urdf"
    path.write_text(TEST_URDF)
    c = p.connect(p.DIRECT)
    try:
        p.setGravity(*G, physicsClientId=c)
        p.setTimeStep(0.001, physicsClientId=c)
        body = p.loadURDF(str(path), baseOrientation=p.getQuaternionFromEuler([0.3, -0.2, 0.4]),
                          useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=c)
        sensor, ft, tip = 0, 1, 2
        p.enableJointForceTorqueSensor(body, ft, True, physicsClientId=c)
        for _ in range(3):
            p.stepSimulation(physicsClientId=c)
        r = np.array(p.getJointState(body, ft, physicsClientId=c)[2])
        ls_i = p.getLinkState(body, ft, computeForwardKinematics=1, physicsClientId=c)
        ls_t = p.getLinkState(body, tip, computeForwardKinematics=1, physicsClientId=c)
        ls_s = p.getLinkState(body, sensor, computeForwardKinematics=1, physicsClientId=c)
        R_wc, c_i, c_t = _quat_to_matrix(ls_i[1]), np.array(ls_i[0]), np.array(ls_t[0])
        m_i, m_t = 0.3, 0.05
        support = -(m_i + m_t) * G  # parent on child, world
        moment = -np.cross(c_t - c_i, m_t * G)  # about the child's COM, world
        print(f"raw reaction {r.round(6).tolist()}")
        np.testing.assert_allclose(r[:3], R_wc.T @ support, atol=1e-6)
        np.testing.assert_allclose(r[3:], R_wc.T @ moment, atol=1e-6)
        # ... and in the convention: the sensor frame S from its COM state and inertial offset
        info = p.getDynamicsInfo(body, sensor, physicsClientId=c)
        R_wsc = _quat_to_matrix(ls_s[1])
        R_sc_in = _quat_to_matrix(info[4])
        R_ws = R_wsc @ R_sc_in.T
        o_s = np.array(ls_s[0]) - R_ws @ np.array(info[3])
        A = ft_wrench_map(R_ws.T @ R_wc, R_ws.T @ (c_i - o_s))
        w = A @ r
        com = R_ws.T @ ((m_i * c_i + m_t * c_t) / (m_i + m_t) - o_s)
        weight = R_ws.T @ ((m_i + m_t) * G)
        np.testing.assert_allclose(w[:3], weight, atol=1e-6)
        np.testing.assert_allclose(w[3:], np.cross(com, weight), atol=1e-6)
    finally:
        p.disconnect(physicsClientId=c)


def test_wrench_map_by_hand():
    """R = Rz(90°), C at (0, 0, 0.1) in S: r = [1, 0, 0, 0, 0, 0] (1 N along C's x on the
    child) gives −1 N along S's y, and moment p × F = (0, 0, 0.1) × (0, −1, 0) = (0.1, 0, 0)."""
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    w = ft_wrench_map(R, [0.0, 0.0, 0.1]) @ np.array([1.0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(w, [0.0, -1.0, 0.0, 0.1, 0.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="p_sensor_com_m"):
        ft_wrench_map(R, [0.0, float("nan"), 0.1])


# ------------------------------------------------------------------ the scene's sensors


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def quiet_config(**kw):
    """No tissue, no sensor filter, no noise, no bias."""
    base = dict(tissue_enabled=False, sensor_time_constant_s=0.0)
    base.update(kw)
    return SceneConfig(**base)


def test_at_rest_the_reading_is_the_instrument_weight():
    with SpasScene(quiet_config()) as scene:
        scene.step(20)
        for arm in (1, 2):
            m, c = scene.instrument_inertial(arm)
            w, expected = scene.wrench_raw(arm), gravity_wrench(scene, arm)
            err = w - expected
            print(f"arm{arm}: m = {m:.4f} kg, COM {c.round(6).tolist()} m; rest reading − "
                  f"weight: |dF| = {np.linalg.norm(err[:3]):.2e} N, "
                  f"|dM| = {np.linalg.norm(err[3:]):.2e} N·m")
            np.testing.assert_allclose(w[:3], expected[:3], atol=1e-4)
            np.testing.assert_allclose(w[3:], expected[3:], atol=1e-5)
            assert np.all(scene.abdominal_force(arm) == 0.0)  # shafts inside the clearance


@pytest.mark.parametrize("d_m", [0.0, 0.17, 0.3])
def test_a_force_at_d_along_the_shaft_adds_F_and_d_z_cross_F(d_m):
    F_world = np.array([0.8, -0.5, 0.3])
    with SpasScene(quiet_config()) as scene:
        scene.step(5)
        rest = scene.wrench_raw(1)
        T = scene.frame_pose(1, "ft_sensor")
        scene.set_external_force(1, F_world, T[:3, 3] + d_m * T[:3, 2])
        scene.step(5)
        dw = scene.wrench_raw(1) - rest
        F_s = T[:3, :3].T @ F_world
        expected = np.r_[F_s, d_m * np.cross([0.0, 0.0, 1.0], F_s)]
        err = np.abs(dw - expected).max()
        print(f"d = {d_m} m: added {dw.round(6).tolist()}, expected "
              f"{expected.round(6).tolist()}, max error {err:.1e}")
        # PyBullet's dynamics carry a ~10 ppm error (the rest reading shows it too)
        np.testing.assert_allclose(dw, expected, atol=2e-5)


def test_abdominal_force_reaches_the_sensor_and_eq3_finds_the_port(platform):
    """Fulcrum 5 mm off arm 1's shaft: the compensated reading is the abdominal force in S,
    and |M|/|F| = d, the sensor-to-port distance along the shaft (eq. 3 with F_P = 0)."""
    setup = platform.arms["arm1"]
    T = setup.model.sensor_pose(setup.q_start)
    o, z = T[:3, 3], T[:3, 2]
    d_true = float(z @ (platform.fulcrum_m - o))
    foot = o + d_true * z
    e = np.cross(z, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e)
    cfg = quiet_config(arm_count=1, fulcrum_m=foot + 0.005 * e, base_poses=[setup.T_world_base],
                       start_q_rad=[setup.q_start])
    with SpasScene(cfg) as scene:
        scene.step(20)
        w = scene.wrench_raw(1) - gravity_wrench(scene, 1)
        R = scene.frame_pose(1, "ft_sensor")[:3, :3]
        F_s = R.T @ scene.abdominal_force(1)
        d = np.linalg.norm(w[3:]) / np.linalg.norm(w[:3])
        print(f"|F_m| = {np.linalg.norm(F_s):.4f} N, sensor |F| = {np.linalg.norm(w[:3]):.4f} N,"
              f" eq. (3) d = {d * 1000:.3f} mm (true {d_true * 1000:.3f} mm)")
        np.testing.assert_allclose(w[:3], F_s, atol=1e-4)
        assert abs(d - d_true) < 1e-4
        np.testing.assert_allclose(w[3:], d_true * np.cross([0.0, 0.0, 1.0], F_s), atol=1e-4)


def test_the_reading_contains_inertia(platform):
    """Base joint turning at a steady ω = 1 rad/s: the instrument's COM, ρ from the joint-1
    axis, needs the centripetal m·ω²·ρ, so the reading (in world) is weight + m·ω²·ρ outwards.
    The port is moved away (no abdominal force). The residual (~1 % of m·ω²·ρ, growing as ω²,
    including a small vertical part) is PyBullet's own dynamics, not the sensor model."""
    setups = [platform.arms["arm1"], platform.arms["arm2"]]
    cfg = quiet_config(fulcrum_m=(2.0, 2.0, 2.0), base_poses=[s.T_world_base for s in setups],
                       start_q_rad=[s.q_start for s in setups])
    with SpasScene(cfg) as scene:
        scene.set_joint_velocity_command(1, [1.0, 0, 0, 0, 0, 0])
        scene.step(150)  # 15 time constants: steady
        omega = scene.joint_state(1)[2][0]
        m, c = scene.instrument_inertial(1)
        T = scene.frame_pose(1, "ft_sensor")
        com = T[:3, :3] @ c + T[:3, 3]
        base = scene.frame_pose(1, "base_link")
        rho = com - base[:3, 3]
        rho[2] = 0.0  # joint 1 is the base's vertical axis
        F_world = T[:3, :3] @ scene.wrench_raw(1)[:3]
        inertial = F_world - m * G
        expected = m * omega**2 * rho
        print(f"omega = {omega:.6f} rad/s, rho = {np.linalg.norm(rho):.4f} m: inertial part "
              f"{inertial.round(6).tolist()} N, m·ω²·ρ = {expected.round(6).tolist()} N")
        assert np.all(scene.abdominal_force(1) == 0.0)
        assert np.linalg.norm(inertial - expected) < 0.02 * np.linalg.norm(expected)


def test_low_pass_bias_and_noise_are_the_configured_ones():
    bias = [[0.5, -0.2, 1.0, 0.01, 0.02, -0.03], [0.0] * 6]
    cfg = quiet_config(sensor_bias=bias, sensor_time_constant_s=0.005)
    with SpasScene(cfg) as scene:
        scene.step(50)
        np.testing.assert_allclose(scene.wrench_raw(1) - scene.wrench_physical(1), bias[0],
                                   atol=1e-12)
        rest = scene.wrench_physical(1)
        T = scene.frame_pose(1, "ft_sensor")
        scene.set_external_force(1, [0.0, 0.0, -2.0], T[:3, 3])
        scene.step(5)  # one time constant of the internal filter
        step_in = (T[:3, :3].T @ [0.0, 0.0, -2.0])
        seen = scene.wrench_raw(1)[:3] - np.asarray(bias[0][:3]) - rest[:3]
        np.testing.assert_allclose(seen, step_in * (1 - math.exp(-1.0)), atol=2e-5)

    noisy = quiet_config(sensor_noise_force_n=0.05, sensor_noise_torque_nm=0.002, seed=7)
    with SpasScene(noisy) as scene:
        samples = []
        for _ in range(3000):
            scene.step(1)
            samples.append(scene.wrench_raw(2) - scene.wrench_physical(2))
        std = np.std(samples, axis=0)
        print(f"noise std over 3000 samples: force {std[:3].round(4).tolist()} N, "
              f"torque {std[3:].round(5).tolist()} N·m (configured 0.05, 0.002)")
        np.testing.assert_allclose(std, [0.05] * 3 + [0.002] * 3, rtol=0.05)


def test_noise_does_not_depend_on_how_often_the_sensor_is_read():
    cfg = quiet_config(sensor_noise_force_n=0.05, sensor_noise_torque_nm=0.002, seed=3)
    with SpasScene(cfg) as every, SpasScene(cfg) as sparse:
        for k in range(1, 61):
            every.step(1)
            a = every.wrench_raw(1)
            sparse.step(1)
            if k % 15 == 0:
                np.testing.assert_array_equal(sparse.wrench_raw(1), a)


def test_random_bias_comes_from_the_seed():
    def bias(seed):
        model = FTSensorModel  # noqa: F841 - the model adds it; read it back at rest
        cfg = quiet_config(sensor_bias_random_force_n=1.0, sensor_bias_random_torque_nm=0.05,
                           seed=seed)
        with SpasScene(cfg) as scene:
            return scene.wrench_raw(1) - scene.wrench_physical(1)

    b1, b1_again, b2 = bias(1), bias(1), bias(2)
    np.testing.assert_array_equal(b1, b1_again)
    assert not np.allclose(b1, b2) and np.all(np.abs(b1) > 0)


def _run(cfg, steps):
    out = []
    with SpasScene(cfg) as scene:
        for k in range(steps):
            if k == 0:
                scene.set_joint_velocity_command(1, [0.05, -0.04, 0.03, 0.0, 0.02, 0.0])
                scene.set_joint_velocity_command(2, [-0.03, 0.02, 0.0, 0.05, 0.0, 0.01])
            if k == 150:
                scene.set_gripper_command(2, 1.0)
            scene.step(1)
            row = [scene.sim_time_ns]
            for arm in (1, 2):
                _, q, qd, eff = scene.joint_state(arm)
                row.extend([q, qd, eff, scene.wrench_raw(arm), scene.abdominal_force(arm),
                            scene.tip_force(arm)])
            out.append(row)
    return out


def test_two_runs_with_the_same_seed_are_bit_identical():
    cfg = SceneConfig.from_dict({
        "scenario": {"seed": 11, "breathing": {"amplitude": 0.003, "frequency": 0.3}},
        "sensor": {"noise_force_n": 0.02, "noise_torque_nm": 0.001,
                   "bias_random": {"force_n": 0.5, "torque_nm": 0.02}},
    })
    a, b = _run(cfg, 300), _run(cfg, 300)
    assert any(np.any(row[5] != 0.0) for row in a)  # the port was loaded
    for ra, rb in zip(a, b):
        assert ra[0] == rb[0]
        for xa, xb in zip(ra[1:], rb[1:]):
            assert np.array_equal(xa, xb)


def test_cost_of_a_physics_step():
    """Two arms, port loaded, tissue on: the measured cost per 1 ms step (printed, not
    asserted: the machine is shared)."""
    with SpasScene() as scene:
        scene.set_joint_velocity_command(1, [0.05, -0.04, 0.03, 0.0, 0.02, 0.0])
        scene.set_joint_velocity_command(2, [-0.03, 0.02, 0.0, 0.05, 0.0, 0.01])
        scene.step(100)
        n = 2000
        t0 = time.perf_counter()
        scene.step(n)
        cost_us = (time.perf_counter() - t0) / n * 1e6
        print(f"physics step (2 arms, port loaded: |F_m| = "
              f"{np.linalg.norm(scene.abdominal_force(1)):.2f} N / "
              f"{np.linalg.norm(scene.abdominal_force(2)):.2f} N, tissue on): {cost_us:.0f} µs")
