"""Tissue inside the abdomen: a compliant surface with damping and friction
that the tip can push, and grasping.

Claims, with numbers to redo by hand (k_t = 300 N/m unless said otherwise):
- pushing the tip 5 mm into the tissue gives k_t·5 mm = 1.5 N normal force (within 5 %; at rest
  it is exact), and the F/T sensor sees it with the moment L·(z × F) of a load at the tip;
- the true contact flag switches on the step the tip crosses the surface, and off again;
- a gripper closed in contact grasps: lifting the tip above the surface pulls (tension), and
  opening releases.
"""

import math

import numpy as np
import pytest

from spas_description.platform import load_platform
from spas_sim.scene import SpasScene
from spas_sim.scene_config import SceneConfig
from spas_sim.scene_models import TissueContact

K_T = 300.0


# ------------------------------------------------------------------ the contact model alone


def test_normal_force_is_k_t_times_penetration_and_never_pulls():
    t = TissueContact(0.0, K_T, 2.0, 0.3, 300.0)
    f = t.update(np.array([0.0, 0.0, -0.005]), np.zeros(3), False)
    np.testing.assert_allclose(f, [0.0, 0.0, K_T * 0.005], atol=1e-15)  # 1.5 N
    assert t.contact
    # pushing in at 10 mm/s adds c_t·v = 0.02 N; pulling out fast never makes it negative
    assert t.update(np.array([0.0, 0.0, -0.005]), np.array([0, 0, -0.01]), False)[2] == \
        pytest.approx(1.5 + 0.02)
    assert t.update(np.array([0.0, 0.0, -0.005]), np.array([0, 0, 1.0]), False)[2] == 0.0
    f = t.update(np.array([0.0, 0.0, 0.001]), np.zeros(3), False)
    assert np.all(f == 0.0) and not t.contact


def test_friction_is_regularised_coulomb():
    """Sliding at 0.1 m/s: |F_t| = μ·N·v/sqrt(v² + v_ε²) = 0.3·1.5·0.99995 opposite to v."""
    t = TissueContact(0.0, K_T, 0.0, 0.3, 300.0, slip_velocity_m_s=1e-3)
    f = t.update(np.array([0.0, 0.0, -0.005]), np.array([0.1, 0.0, 0.0]), False)
    assert f[0] == pytest.approx(-0.3 * 1.5 * 0.1 / math.sqrt(0.1**2 + 1e-6), rel=1e-12)
    assert f[1] == 0.0 and f[2] == pytest.approx(1.5)


def test_grasp_needs_a_closing_gripper_in_contact_and_pulls_when_lifted():
    t = TissueContact(0.0, K_T, 0.0, 0.3, 400.0)
    x_in = np.array([0.0, 0.0, -0.004])
    # a gripper already closed before the contact does not grasp
    t.update(np.array([0.0, 0.0, 0.01]), np.zeros(3), True)
    t.update(x_in, np.zeros(3), True)
    assert not t.grasped
    t.update(x_in, np.zeros(3), False)
    f_push = t.update(x_in, np.zeros(3), True).copy()  # closes in contact: grasps
    assert t.grasped and f_push[2] == pytest.approx(K_T * 0.004)  # continuous at the grasp
    # lifted 10 mm from the grasp position: the spring to the grasp point (at −4 mm +
    # 1.2 N/400 N/m = −1 mm) pulls down with 400·(0.006 − (−0.001)) = 2.8 N
    f = t.update(np.array([0.0, 0.0, 0.006]), np.zeros(3), True)
    assert t.contact and not t.penetrating
    assert f[2] == pytest.approx(-400.0 * (0.006 + 0.001), rel=1e-12)
    f = t.update(np.array([0.0, 0.0, 0.006]), np.zeros(3), False)  # opens: released
    assert not t.grasped and not t.contact and np.all(f == 0.0)


# ------------------------------------------------------------------ the tissue in the scene


@pytest.fixture(scope="module")
def arm1():
    setup = load_platform().arms["arm1"]
    return setup


def one_arm_scene(arm1, surface_below_tip_m, **kw):
    """Arm 1 at its start pose, tissue surface `surface_below_tip_m` below its tip (negative:
    the tip is that far inside), noise off, no sensor filter."""
    tip = arm1.model.tip_pose(arm1.q_start)[:3, 3]
    F = load_platform().fulcrum_m
    depth = F[2] - (tip[2] - surface_below_tip_m)
    cfg = SceneConfig(arm_count=1, base_poses=[arm1.T_world_base], start_q_rad=[arm1.q_start],
                      tissue_enabled=True, tissue_stiffness=K_T, tissue_depth_m=depth,
                      sensor_time_constant_s=0.0, **kw)
    return SpasScene(cfg)


def test_tip_5mm_in_tissue_gives_k_t_times_5mm_seen_by_the_sensor(arm1):
    with one_arm_scene(arm1, -0.005) as scene:
        scene.step(5)
        F = scene.tip_force(1)
        print(f"tip 5 mm in: tip force {F.round(6).tolist()} N (k_t·5 mm = {K_T * 0.005} N)")
        assert scene.tip_contact(1)
        assert F[2] == pytest.approx(K_T * 0.005, rel=0.05)
        assert F[2] == pytest.approx(K_T * 0.005, rel=1e-6)  # at rest: exact
        # the sensor reads weight + the tip load: F_s = Rᵀ·F, M = L·(z × F_s) with L = 0.3 m
        m, c = scene.instrument_inertial(1)
        T = scene.frame_pose(1, "ft_sensor")
        R = T[:3, :3]
        g_s = R.T @ np.array([0.0, 0.0, -9.81])
        w = scene.wrench_raw(1) - np.r_[m * g_s, np.cross(c, m * g_s)]
        F_s = R.T @ F
        L = float(T[:3, 2] @ (scene.frame_pose(1, "tip")[:3, 3] - T[:3, 3]))
        print(f"compensated sensor wrench {w.round(5).tolist()}, expected "
              f"{np.r_[F_s, L * np.cross([0, 0, 1.0], F_s)].round(5).tolist()} (L = {L:.4f} m)")
        np.testing.assert_allclose(w[:3], F_s, atol=1e-4)
        np.testing.assert_allclose(w[3:], L * np.cross([0.0, 0.0, 1.0], F_s), atol=1e-4)


def _insert(scene, arm1, speed_m_s, steps, log, until=None):
    """Move the tip along the shaft at speed_m_s (+: into the body) by inverse Jacobian,
    recomputed every 15 steps as a 15 ms controller would, for `steps` or until `until()`;
    log per step."""
    model = arm1.model
    d_tip = arm1.instrument.tip_distance_m
    for k in range(steps):
        if until is not None and until():
            break
        if k % 15 == 0:
            q = scene.joint_state(1)[1][:6]
            z = model.sensor_pose(q)[:3, 2]
            J = model.shaft_point_jacobian(q, d_tip)
            scene.set_joint_velocity_command(1, np.linalg.solve(J, np.r_[speed_m_s * z, 0, 0, 0]))
        scene.step(1)
        log.append((scene.frame_pose(1, "tip")[2, 3], scene.tip_contact(1),
                    scene.tip_force(1).copy()))
    scene.set_joint_velocity_command(1, np.zeros(6))


def test_push_grasp_lift_release(arm1):
    """Tip 3 mm above the tissue; insert at 20 mm/s (along a shaft inclined 57° from the
    vertical) until the tip is 5 mm in, close, withdraw 20 mm, open."""
    with one_arm_scene(arm1, 0.003) as scene:
        surface = scene.tissue_surface_z_m

        def five_mm_in():
            return surface - scene.frame_pose(1, "tip")[2, 3] >= 0.005

        log = []
        _insert(scene, arm1, 0.02, 2000, log, until=five_mm_in)
        scene.step(100)  # the servo stops (τ = 10 ms) a little deeper
        z = np.array([e[0] for e in log])
        contact = np.array([e[1] for e in log])
        onset = int(np.argmax(contact))
        print(f"contact from step {onset + 1}: tip z − surface = "
              f"{(z[onset - 1] - surface) * 1000:.4f} mm before, "
              f"{(z[onset] - surface) * 1000:.4f} mm at the switch")
        # the flag is the state now: on exactly when the tip is below the surface
        np.testing.assert_array_equal(contact, z < surface)
        assert 0 < onset < len(log) - 1 and z[onset - 1] >= surface > z[onset]
        assert all(np.all(e[2] == 0.0) for e in log[:onset])
        depth = surface - scene.frame_pose(1, "tip")[2, 3]
        F = scene.tip_force(1)
        print(f"pushed {depth * 1000:.3f} mm in: normal force {F[2]:.5f} N "
              f"(k_t·depth = {K_T * depth:.5f} N)")
        assert F[2] == pytest.approx(K_T * depth, rel=0.01)
        assert F[2] == pytest.approx(K_T * 0.005, rel=0.05)  # the configured force of 5 mm

        scene.set_gripper_command(1, 1.0)
        scene.step(100)  # grasped from the first closed step; the jaw turns at its 2 rad/s limit
        assert scene.joint_state(1)[1][6] == pytest.approx(2.0 * 0.1, rel=1e-9)
        scene.step(300)
        assert scene.joint_state(1)[1][6] == pytest.approx(0.6, abs=0.01)  # closed
        log = []
        _insert(scene, arm1, -0.02, 1000, log)
        scene.step(50)
        z_tip = scene.frame_pose(1, "tip")[2, 3]
        F = scene.tip_force(1)
        print(f"lifted to {(z_tip - surface) * 1000:.2f} mm above the surface, grasped: tip "
              f"force {F.round(4).tolist()} N")
        assert z_tip > surface + 0.005
        assert all(e[1] for e in log) and scene.tip_contact(1)  # held throughout
        assert F[2] < -1.0  # tension: the tissue pulls the instrument down
        w_before = scene.wrench_raw(1)

        scene.set_gripper_command(1, 0.0)
        scene.step(1)
        assert not scene.tip_contact(1) and np.all(scene.tip_force(1) == 0.0)
        scene.step(1)
        dw = scene.wrench_raw(1) - w_before  # the tension left the sensor
        R = scene.frame_pose(1, "ft_sensor")[:3, :3]
        np.testing.assert_allclose(dw[:3], -(R.T @ F), atol=0.01)


def test_tissue_disabled_never_touches(arm1):
    with one_arm_scene(arm1, -0.005) as on:
        on.step(2)
        assert on.tip_contact(1)
    tip = arm1.model.tip_pose(arm1.q_start)[:3, 3]
    cfg = SceneConfig(arm_count=1, base_poses=[arm1.T_world_base], start_q_rad=[arm1.q_start],
                      tissue_enabled=False,
                      tissue_depth_m=load_platform().fulcrum_m[2] - tip[2] - 0.005)
    with SpasScene(cfg) as off:
        off.step(2)
        assert not off.tip_contact(1) and np.all(off.tip_force(1) == 0.0)
