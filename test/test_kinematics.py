"""spas_control.kinematics: pinocchio's model of each arm is the simulator's (PyBullet) model,
its IK reaches the paper's start poses, and its shaft-point Jacobian is the derivative of FK.

Run with -s to see the figures.
"""

import numpy as np
import pytest

from spas_control.kinematics import ArmModel, manipulability
from spas_description.platform import load_platform, paper_start_flange_poses

N_RANDOM = 1000


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def _rotation_angle(R) -> float:
    """Angle (rad) of a rotation matrix, accurate near 0 (arccos of the trace is not)."""
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(np.linalg.norm(w) / 2.0, (np.trace(R) - 1.0) / 2.0))


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _link_frame_from_com(state) -> np.ndarray:
    """Link frame (world) from a getLinkState tuple's double-precision COM and inertial frames."""
    T_com, T_in = np.eye(4), np.eye(4)
    T_com[:3, :3], T_com[:3, 3] = _quat_matrix(state[1]), state[0]
    T_in[:3, :3], T_in[:3, 3] = _quat_matrix(state[3]), state[2]
    return T_com @ np.linalg.inv(T_in)


def test_fk_agrees_with_pybullet_link_frames_on_random_configurations(platform):
    """1,000 random configurations per arm (gripper included), every URDF link frame:
    pinocchio's oMf against PyBullet's link frames, bases placed as config/platform.yaml says,
    to 1e-9 m / 1e-9 rad. PyBullet returns worldLinkFramePosition/Orientation (getLinkState [4],
    [5]) rounded to float32 (0.1 + 0.1 = 0.2 + 3e-9 there), but the link's COM frame ([0], [1])
    and its local inertial frame ([2], [3]) in double precision: the link frame is rebuilt as
    T_com · T_inertial⁻¹ (as spas_sim.scene does)."""
    import pybullet as p

    client = p.connect(p.DIRECT)
    try:
        tol_m, tol_rad = 1e-9, 1e-9
        for name, arm in platform.arms.items():
            body = p.loadURDF(str(arm.urdf_path), arm.base_position_m.tolist(),
                              arm.base_orientation_xyzw.tolist(), useFixedBase=True,
                              physicsClientId=client)
            n_joints = p.getNumJoints(body, physicsClientId=client)
            info = [p.getJointInfo(body, j, physicsClientId=client) for j in range(n_joints)]
            links = [i[12].decode() for i in info]
            movable = {i[1].decode(): i[0] for i in info if i[2] != p.JOINT_FIXED}
            order = [movable[n] for n in (*arm.model.joint_names, arm.model.gripper_joint_name)]
            lo = np.r_[arm.model.q_lower, 0.0]
            hi = np.r_[arm.model.q_upper, arm.instrument.gripper_closed_rad]
            rng = np.random.default_rng(7)
            err_m = err_rad = 0.0
            for _ in range(N_RANDOM):
                q = rng.uniform(lo, hi)
                for j, v in zip(order, q):
                    p.resetJointState(body, j, v, physicsClientId=client)
                states = p.getLinkStates(body, list(range(n_joints)), computeForwardKinematics=1,
                                         physicsClientId=client)
                for link, s in zip(links, states):
                    T = arm.model.fk(q, link)
                    T_pb = _link_frame_from_com(s)
                    err_m = max(err_m, float(np.max(np.abs(T[:3, 3] - T_pb[:3, 3]))))
                    err_rad = max(err_rad, _rotation_angle(T_pb[:3, :3].T @ T[:3, :3]))
            print(f"\n{name}: FK vs PyBullet over {N_RANDOM} configurations x {n_joints} links: "
                  f"max position error {err_m:.2e} m, max rotation error {err_rad:.2e} rad "
                  f"(bound {tol_m:g} m / {tol_rad:g} rad)")
            assert err_m < tol_m and err_rad < tol_rad
    finally:
        p.disconnect(client)


def test_ik_reaches_both_start_poses(platform):
    """From a seed 0.3 rad off the stored start configuration on every joint, IK puts each
    flange on the paper's start pose (H2 re-aimed at F) within 0.1 mm and 0.1 mrad."""
    starts = paper_start_flange_poses()
    for name, arm in platform.arms.items():
        seed = arm.q_start + 0.3 * np.array([1, -1, 1, -1, 1, -1])
        q = arm.model.ik(starts[name], "flange", seed)
        T = arm.model.flange_pose(q)
        err_mm = 1000 * np.linalg.norm(T[:3, 3] - starts[name][:3, 3])
        err_mrad = 1000 * _rotation_angle(starts[name][:3, :3].T @ T[:3, :3])
        print(f"\n{name}: IK to the start pose: {err_mm:.1e} mm, {err_mrad:.1e} mrad, "
              f"q = {np.round(q, 4).tolist()} rad")
        assert err_mm < 0.1 and err_mrad < 0.1
        assert np.all(q >= arm.model.q_lower) and np.all(q <= arm.model.q_upper)


def test_ik_refuses_an_unreachable_pose(platform):
    arm = platform.arms["arm1"]
    T = arm.model.flange_pose(arm.q_start)
    T[:3, 3] += [2.0, 0.0, 0.0]  # 2 m away: beyond the 0.75 m reach
    with pytest.raises(ValueError, match="did not converge"):
        arm.model.ik(T, "flange", arm.q_start)


def test_shaft_point_jacobian_is_the_derivative_of_fk(platform):
    """J(q, d) [q̇] = velocity of the point T_sensor·[0, 0, d, 1] and the angular velocity, in
    world axes: central differences of FK (h = 1e-6 rad) agree within 1e-7."""
    rng = np.random.default_rng(3)
    h = 1e-6
    for arm in platform.arms.values():
        m = arm.model
        for d in (0.0, 0.167, 0.3):
            q = arm.q_start + rng.uniform(-0.5, 0.5, 6)
            J = m.shaft_point_jacobian(q, d)
            J_fd = np.empty((6, 6))
            for i in range(6):
                dq = np.zeros(6)
                dq[i] = h
                Tp, Tm = m.sensor_pose(q + dq), m.sensor_pose(q - dq)
                J_fd[:3, i] = ((Tp[:3, 3] + d * Tp[:3, 2]) - (Tm[:3, 3] + d * Tm[:3, 2])) / (2 * h)
                W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ m.sensor_pose(q)[:3, :3].T
                J_fd[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
            assert J.shape == (6, 6)
            assert np.max(np.abs(J - J_fd)) < 1e-7


def test_shaft_point_jacobian_at_zero_is_the_sensor_frame_jacobian(platform):
    arm = platform.arms["arm2"]
    q = arm.q_start
    np.testing.assert_allclose(arm.model.shaft_point_jacobian(q, 0.0),
                               arm.model.frame_jacobian(q, "ft_sensor"), atol=1e-15)


def test_model_from_robot_description_string_equals_model_from_file(platform):
    """A node gets the URDF as the robot_description string: same model, same poses."""
    arm = platform.arms["arm1"]
    from_string = ArmModel(arm.urdf_path.read_text(), arm.T_world_base)
    assert from_string.joint_names == arm.model.joint_names == tuple(
        f"arm1_joint{i}" for i in range(1, 7))
    np.testing.assert_array_equal(from_string.qdot_max, arm.model.qdot_max)
    for frame in ("flange", "ft_sensor", "tip", "arm1_jaw"):
        np.testing.assert_allclose(from_string.fk(arm.q_start, frame),
                                   arm.model.fk(arm.q_start, frame), atol=1e-15)


def test_sensor_and_tip_sit_on_the_flange_z_axis(platform):
    """CONVENTIONS: the sensor has the flange's orientation, 33.3 mm along flange z; the tip is
    tip_distance_m further along the same axis."""
    for arm in platform.arms.values():
        q = arm.q_start
        H, S, P = (arm.model.flange_pose(q), arm.model.sensor_pose(q), arm.model.tip_pose(q))
        np.testing.assert_allclose(S[:3, :3], H[:3, :3], atol=1e-12)
        np.testing.assert_allclose(S[:3, 3], H[:3, 3] + 0.0333 * H[:3, 2], atol=1e-12)
        np.testing.assert_allclose(P[:3, 3], S[:3, 3] + arm.instrument.tip_distance_m * S[:3, 2],
                                   atol=1e-12)


def test_manipulability_vanishes_at_the_wrist_singularity(platform):
    """q5 = 0 lines up the two wrist roll axes (joint4, joint6): det J = 0."""
    m = platform.arms["arm1"].model
    q = np.array([0.2, 0.6, 1.2, 0.4, 0.0, -0.3])
    assert manipulability(m.frame_jacobian(q, "flange")) < 1e-12
    q[4] = 1.0
    assert manipulability(m.frame_jacobian(q, "flange")) > 1e-3


def test_base_transform_moves_every_frame_rigidly(platform):
    arm = platform.arms["arm2"]
    local = ArmModel(arm.urdf_path)
    q = arm.q_start
    np.testing.assert_allclose(arm.T_world_base @ local.tip_pose(q), arm.model.tip_pose(q),
                               atol=1e-14)
    np.testing.assert_allclose(arm.model.fk(q, "arm2_base_link"), arm.T_world_base, atol=1e-15)


@pytest.mark.parametrize("bad, field", [
    (np.full(6, np.nan), "q"), (np.zeros(5), "q"), (np.zeros((6, 1)), "q"),
    ([0, 0, 0, 0, 0, np.inf], "q")])
def test_bad_joint_vectors_are_refused(platform, bad, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        platform.arms["arm1"].model.flange_pose(bad)


def test_bad_inputs_name_their_field(platform):
    m = platform.arms["arm1"].model
    with pytest.raises(ValueError, match="^d_m:"):
        m.shaft_point_jacobian(np.zeros(6), float("nan"))
    with pytest.raises(ValueError, match="^frame:"):
        m.fk(np.zeros(6), "arm2_tip")
    with pytest.raises(ValueError, match="^T_world_base:"):
        m.T_world_base = np.eye(3)
    with pytest.raises(ValueError, match="^T_target_world:"):
        m.ik(np.full((4, 4), np.nan), "flange", np.zeros(6))
    with pytest.raises(ValueError, match="^J:"):
        manipulability(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="^urdf:"):
        ArmModel("/nonexistent/arm.urdf")
