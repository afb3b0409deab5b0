"""The graph contract (spas_msgs_py): names are valid ROS names, every conversion round-trips,
and bad input is refused with a ValueError that names the field."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseWithCovarianceStamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_topic_name import validate_topic_name
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from spas_msgs_py import convert, frames, msg_types, qos, rotations, stamps, topics, values
from spas_msgs_py.enums import (
    OBSERVATION_ABBREVS,
    STATE_ABBREVS,
    DiagnosticLevel,
    FusionCase,
    Observation,
    TissueState,
)

RNG_SEED = 20120514  # any fixed seed: the same random values on every run
N_RANDOM = 200  # random samples per round trip
ARM1_JOINTS = frames.joint_names(1)


@pytest.fixture
def rng():
    return np.random.default_rng(RNG_SEED)


def random_rotation(rng):
    """Uniform random rotation (from a normalised Gaussian quaternion), via scipy as referee."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(rng.normal(size=4)).as_matrix()


def random_pose(rng):
    T = np.eye(4)
    T[:3, :3] = random_rotation(rng)
    T[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    return T


def random_stamp_ns(rng):
    return int(rng.integers(0, 2**31 - 1)) * stamps.NS_PER_S + int(rng.integers(0, 10**9))


# ----------------------------------------------------------------------------- names


def test_every_topic_name_is_a_valid_ros_name():
    for n_arms in (1, 2, 4):
        for spec in topics.topic_table(n_arms, teleop_arms=range(1, n_arms + 1)):
            assert validate_full_topic_name(spec.name)
            assert spec.role in topics.ROLES, spec
    for name, _type, _text in topics.SERVICES:
        assert validate_full_topic_name(name, is_service=True)


def test_relative_names_resolve_to_the_absolute_ones_in_the_arm_namespace():
    pairs = [
        (topics.JOINT_STATES, topics.joint_states),
        (topics.JOINT_COMMAND, topics.joint_command),
        (topics.GRIPPER_COMMAND, topics.gripper_command),
        (topics.WRENCH_RAW, topics.wrench_raw),
        (topics.WRENCH, topics.wrench),
        (topics.TISSUE_OBSERVATION, topics.tissue_observation),
        (topics.TISSUE_STATE, topics.tissue_state),
        (topics.FULCRUM_MEASUREMENT, topics.fulcrum_measurement),
        (topics.TRAJECTORY_GOAL, topics.trajectory_goal),
        (topics.TRAJECTORY_REFERENCE, topics.trajectory_reference),
    ]
    for relative, absolute in pairs:
        assert validate_topic_name(relative)
        assert not relative.startswith("/")
        for arm in (1, 2, 3):
            assert validate_namespace(topics.arm_namespace(arm))
            assert absolute(arm) == f"{topics.arm_namespace(arm)}/{relative}"
    assert topics.sim_tip_contact(2) == f"{topics.sim_arm_namespace(2)}/{topics.SIM_TIP_CONTACT}"


def test_design_md_names():
    assert topics.wrench(1) == "/arm1/ft_sensor/wrench"
    assert topics.wrench_raw("arm2") == "/arm2/ft_sensor/wrench_raw"
    assert topics.gripper_command("/arm1") == "/arm1/gripper/command"
    assert topics.tissue_state(2) == "/arm2/tissue/state"
    assert topics.fulcrum_measurement(1) == "/arm1/fulcrum/measurement"
    assert topics.FULCRUM_ESTIMATE == "/fulcrum/estimate"
    assert topics.CLOCK == "/clock"
    assert topics.DIAGNOSTICS == "/diagnostics"
    assert topics.ESTOP == "/estop"
    assert topics.SIM_FULCRUM == "/sim/fulcrum"
    assert topics.sim_abdominal_force(1) == "/sim/arm1/abdominal_force"
    assert topics.sim_applied_command(2) == "/sim/arm2/applied_command"
    assert topics.SIM_FAULT_FULCRUM_OFFSET == "/sim/fault/fulcrum_offset"
    assert topics.SIM_START == "/sim/start"
    assert topics.sim_channel_pivot(1) == "/sim/arm1/channel_pivot"
    assert len(topics.TOPICS) == 8 + 2 * 17


def test_arm_is_named_by_index_name_or_namespace():
    assert topics.arm_index(2) == topics.arm_index("arm2") == topics.arm_index("/arm2") == 2
    assert topics.arm_index(np.int64(3)) == 3
    for bad in (0, -1, "arm0", "arm", "arm1/", "left", 1.0, True, None):
        with pytest.raises(ValueError, match="arm"):
            topics.arm_index(bad)


def test_frames_and_joint_names():
    assert frames.WORLD == "world" and frames.FULCRUM == "fulcrum"
    assert frames.base_frame(1) == "arm1_base"
    assert frames.flange_frame(2) == "arm2_flange"
    assert frames.ft_sensor_frame("arm1") == "arm1_ft_sensor"
    assert frames.tip_frame(2) == "arm2_tip"
    assert frames.arm_joint_names(1) == tuple(f"arm1_joint{j}" for j in range(1, 7))
    assert frames.joint_names(2)[-1] == frames.gripper_joint_name(2) == "arm2_gripper_joint"
    assert len(frames.joint_names(1)) == frames.N_ARM_JOINTS + 1


def test_topic_table_lookup_and_types():
    for spec in topics.topic_table(3):
        assert topics.find_topic(spec.name) == spec
        cls = msg_types.message_class(spec.type)
        assert msg_types.type_name(cls) == spec.type
        assert msg_types.topic_class(spec.name) is cls
    assert topics.find_topic("/arm12/ft_sensor/wrench").name == "/arm12/ft_sensor/wrench"
    assert topics.find_topic("/arm1/unknown") is None
    assert topics.find_topic("/sim/arm1/joint_states") is None
    with pytest.raises(ValueError, match="not a spas topic"):
        msg_types.topic_class("/chatter")


def test_teleoperated_arms_add_their_topics_to_the_table_and_the_others_none():
    plain = topics.topic_table(2)
    both = topics.topic_table(2, teleop_arms=[2])
    assert both[:len(plain)] == plain  # a graph without teleoperation keeps its contract
    assert [s.name for s in both[len(plain):]] == [
        "/arm2/tip/wrench_estimate", "/master2/pose", "/master2/clutch", "/master2/buttons",
        "/master2/force_command"]
    for spec in topics.topic_table(2, teleop_arms=[1, 2]):
        assert topics.find_topic(spec.name) == spec
        assert msg_types.topic_class(spec.name) is msg_types.message_class(spec.type)
    assert topics.find_topic("/master7/pose").type == topics.POSE_TYPE
    assert topics.find_topic("/master1/unknown") is None
    assert msg_types.type_name(msg_types.message_class(topics.JOY_TYPE)) == topics.JOY_TYPE
    with pytest.raises(ValueError, match=r"teleop_arms: \[3\] not among the arms 1..2"):
        topics.topic_table(2, teleop_arms=[3])
    with pytest.raises(ValueError, match="not a spas topic"):
        msg_types.topic_class("/chatter")


def test_qos_profiles_follow_design_md():
    realtime_sensor = qos.profile_for(topics.ROLE_SENSOR, "realtime")
    assert realtime_sensor.reliability == ReliabilityPolicy.BEST_EFFORT
    assert realtime_sensor.durability == DurabilityPolicy.VOLATILE
    assert realtime_sensor.depth == 1
    assert qos.profile_for(topics.ROLE_COMMAND, "realtime").reliability == (
        ReliabilityPolicy.RELIABLE)
    for role in topics.ROLES:  # in lockstep everything is reliable
        assert qos.profile_for(role, "lockstep").reliability == ReliabilityPolicy.RELIABLE
    for mode in qos.MODES:  # /estop is latched in both modes
        latched = qos.profile_for(topics.ROLE_LATCHED, mode)
        assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert latched.reliability == ReliabilityPolicy.RELIABLE
    with pytest.raises(ValueError, match="mode"):
        qos.profile_for(topics.ROLE_SENSOR, "fast")
    with pytest.raises(ValueError, match="role"):
        qos.profile_for("video", "realtime")


# ----------------------------------------------------------------------------- enums


def test_table_i_states_and_table_ii_observations():
    assert [s.abbrev for s in TissueState] == ["NT", "NTT", "TT", "NNTT"]
    assert [s.symbol for s in TissueState] == ["S1", "S2", "S3", "S4"]
    assert [s for s in TissueState if s.touching] == [TissueState.TT]  # T_i = 1 only in S3
    assert TissueState.NNTT.description == "Near to not touch tissue"
    assert list(OBSERVATION_ABBREVS) == [
        "V", "Vf+", "Vf-", "H", "Hf+", "Hf-", "Q", "Qf+", "Qf-", "O", "C"]
    assert Observation.QF_PLUS.symbol == "e8" and Observation.C.symbol == "e11"
    assert Observation.from_abbrev("Hf-") is Observation.HF_MINUS
    assert "F_min < F_v < F_max" in Observation.VF_MINUS.description
    assert TissueState.from_abbrev("TT") is TissueState.TT


def test_fig3_cases_from_tissue_contact():
    assert FusionCase.from_touching([False, False]) is FusionCase.FUSE_ALL  # Fig. 3(a)
    assert FusionCase.from_touching([True, False]) is FusionCase.FUSE_FREE  # Fig. 3(b)
    assert FusionCase.from_touching([False, True]) is FusionCase.FUSE_FREE
    assert FusionCase.from_touching([True, True]) is FusionCase.HOLD  # Fig. 3(c)
    assert [c.figure for c in FusionCase] == ["Fig. 3(a)", "Fig. 3(b)", "Fig. 3(c)"]


# ----------------------------------------------------------------------------- round trips


def test_stamps_and_durations_round_trip_exactly(rng):
    for ns in [0, 1, 10**9 - 1, 10**9, (2**31 - 1) * 10**9 + 10**9 - 1] + [
            random_stamp_ns(rng) for _ in range(N_RANDOM)]:
        msg = stamps.stamp_to_msg(ns)
        assert stamps.stamp_from_msg(msg) == ns
        assert stamps.stamp_to_msg(msg) == msg and stamps.stamp_to_msg(msg) is not msg
        assert convert.clock_from_msg(convert.clock_to_msg(ns)) == ns
    assert stamps.stamp_to_msg(1_500_000_001) == Time(sec=1, nanosec=500_000_001)
    for ns in rng.integers(0, 10**12, N_RANDOM):  # 1 ns resolution: seconds -> ns -> seconds
        seconds = int(ns) / 1e9
        assert stamps.duration_to_seconds(stamps.duration_to_msg(seconds)) == seconds
    assert stamps.duration_to_msg(1.5) == Duration(sec=1, nanosec=500_000_000)


def test_rotation_quaternion_agrees_with_scipy(rng):
    from scipy.spatial.transform import Rotation

    half_turns = [np.diag(d) for d in ([1, -1, -1], [-1, 1, -1], [-1, -1, 1])]  # trace = -1
    for R in [np.eye(3), *half_turns] + [random_rotation(rng) for _ in range(N_RANDOM)]:
        q = np.array(rotations.rotation_to_quaternion(R))
        reference = Rotation.from_matrix(R).as_quat()  # scipy order is x, y, z, w too
        assert min(np.abs(q - reference).max(), np.abs(q + reference).max()) < 1e-12
        assert q[3] >= 0 and abs(np.linalg.norm(q) - 1.0) < 1e-15
        assert np.abs(rotations.quaternion_to_rotation(*q) - R).max() < 1e-12


def test_poses_and_transforms_round_trip(rng):
    for _ in range(N_RANDOM):
        T = random_pose(rng)
        assert np.abs(convert.pose_from_msg(convert.pose_to_msg(T)) - T).max() < 1e-12
        assert np.abs(convert.transform_from_msg(convert.transform_to_msg(T)) - T).max() < 1e-12
        stamp = random_stamp_ns(rng)
        back = convert.pose_stamped_from_msg(convert.pose_stamped_to_msg(T, "fulcrum", stamp))
        assert np.abs(back.pose - T).max() < 1e-12
        assert (back.frame_id, back.stamp_ns) == ("fulcrum", stamp)


def test_wrench_point_vector_round_trip_exactly(rng):
    for _ in range(N_RANDOM):
        w = rng.normal(scale=5.0, size=6)
        stamp = random_stamp_ns(rng)
        back = convert.wrench_from_msg(convert.wrench_to_msg(w, "arm1_ft_sensor", stamp))
        assert np.array_equal(back.wrench, w)
        assert (back.frame_id, back.stamp_ns) == ("arm1_ft_sensor", stamp)
        p = rng.normal(size=3)
        assert np.array_equal(convert.point_from_msg(convert.point_to_msg(p, "world", 7)).vector,
                              p)
        assert np.array_equal(
            convert.vector_from_msg(convert.vector_to_msg(p, "world", 7)).vector, p)
    msg = convert.wrench_to_msg([1, 2, 3, 4, 5, 6], "arm1_ft_sensor", 0)
    assert (msg.wrench.force.z, msg.wrench.torque.x) == (3.0, 4.0)  # [Fx, Fy, Fz, Mx, My, Mz]


def test_joint_states_round_trip_with_every_array_filled(rng):
    for _ in range(N_RANDOM):
        q, dq, tau = rng.normal(size=(3, 7))
        back = convert.joint_state_from_msg(
            convert.joint_state_to_msg(ARM1_JOINTS, q, dq, tau, stamp=123))
        assert back.names == ARM1_JOINTS and back.stamp_ns == 123
        assert all(np.array_equal(a, b) for a, b in
                   ((back.position, q), (back.velocity, dq), (back.effort, tau)))
    command = convert.joint_state_to_msg(frames.arm_joint_names(2), velocity=[0.1] * 6, stamp=5)
    assert list(command.position) == [0.0] * 6 and list(command.effort) == [0.0] * 6
    assert list(command.velocity) == [0.1] * 6


def test_joint_states_are_reordered_to_the_expected_names():
    names = ("a", "b", "c")
    msg = convert.joint_state_to_msg(["c", "a", "b"], [3.0, 1.0, 2.0], stamp=0)
    back = convert.joint_state_from_msg(msg, expected_names=names)
    assert back.names == names and back.position.tolist() == [1.0, 2.0, 3.0]
    msg.velocity, msg.effort = [], []  # empty arrays (other publishers) read as zeros
    assert convert.joint_state_from_msg(msg).effort.tolist() == [0.0, 0.0, 0.0]


def test_fulcrum_estimate_round_trips_with_the_documented_covariance_layout(rng):
    for _ in range(N_RANDOM):
        mean = rng.normal(size=3)
        A = rng.normal(scale=1e-3, size=(3, 3))
        C = A @ A.T
        R = random_rotation(rng)
        back = convert.pose_with_covariance_from_msg(
            convert.pose_with_covariance_to_msg(mean, C, "world", 9, rotation=R))
        assert np.array_equal(back.mean, mean) and np.array_equal(back.covariance, C)
        assert np.abs(back.rotation - R).max() < 1e-12
    msg = convert.pose_with_covariance_to_msg(
        [0.433, 0.0634, -0.4153], [[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]], "world", 0)
    cov = list(msg.pose.covariance)
    assert (cov[0], cov[7], cov[14]) == (1.0, 2.0, 3.0)  # x, y, z variances
    assert (cov[1], cov[6], cov[2], cov[13]) == (0.1, 0.1, 0.2, 0.3)
    assert sum(abs(v) for i, v in enumerate(cov) if i not in (0, 1, 2, 6, 7, 8, 12, 13, 14)) == 0
    assert msg.pose.pose.orientation.w == 1.0  # the fulcrum frame is parallel to world


def test_trajectory_goal_round_trips(rng):
    for _ in range(20):
        n = int(rng.integers(1, 6))
        times = np.cumsum(rng.integers(1, 3 * 10**9, n)) / 1e9  # whole nanoseconds
        points = [(random_pose(rng), float(t)) for t in times]
        msg = convert.trajectory_to_msg(points, frames.tip_frame(1))
        back = convert.trajectory_from_msg(msg)
        assert (back.joint_name, back.frame_id, back.stamp_ns) == ("arm1_tip", "fulcrum", 0)
        assert [t for _T, t in back.points] == [t for _T, t in points]
        assert max(np.abs(a - b).max() for (a, _), (b, _) in zip(back.points, points)) < 1e-12


def test_tissue_observation_and_state_round_trip(rng):
    for symbol in Observation:
        msg = convert.tissue_observation_to_msg(symbol, 42)
        assert list(msg.position).index(1.0) == symbol and sum(msg.position) == 1.0
        assert convert.tissue_observation_from_msg(msg) == (symbol, 42)
    for _ in range(N_RANDOM):
        posteriors = rng.dirichlet(np.ones(4))
        state = TissueState(int(rng.integers(0, 4)))
        back = convert.tissue_state_from_msg(convert.tissue_state_to_msg(state, posteriors, 7))
        assert back.state is state and back.contact == (state is TissueState.TT)
        assert np.array_equal(back.posteriors, posteriors) and back.stamp_ns == 7
    msg = convert.tissue_state_to_msg(TissueState.TT, [0.05, 0.15, 0.7, 0.1], 0)
    assert list(msg.name) == list(STATE_ABBREVS)
    assert list(msg.velocity) == [0.0, 0.0, 1.0, 0.0]  # decoded S3
    assert list(msg.effort) == [1.0, 0.0, 0.0, 0.0]  # contact flag
    override = convert.tissue_state_to_msg(TissueState.NNTT, [0, 0, 0.5, 0.5], 0, contact=True)
    assert convert.tissue_state_from_msg(override).contact is True


def test_fusion_case_contact_and_scalars_round_trip():
    for case in FusionCase:
        for used in ((True, True), (False, True), (True, False), (False, False), (True,)):
            back = convert.fusion_case_from_msg(convert.fusion_case_to_msg(case, used, 11))
            assert back == (case, used, 11)
    msg = convert.fusion_case_to_msg(FusionCase.FUSE_FREE, [False, True], 0)
    assert list(msg.name) == ["fuse_all", "fuse_free", "hold", "arm1", "arm2"]
    assert list(msg.position) == [0.0, 1.0, 0.0, 0.0, 1.0]
    for flag in (True, False):
        assert convert.contact_from_msg(convert.contact_to_msg(flag, 3)) == (flag, 3)
        assert convert.estop_from_msg(convert.estop_to_msg(flag)) is flag
    for closure in (0.0, 0.25, 1.0):
        assert convert.gripper_command_from_msg(convert.gripper_command_to_msg(closure)) == closure


def test_diagnostics_round_trip():
    entries = [values.DiagnosticEntry("sim_bridge: command", DiagnosticLevel.WARN,
                                       "rejected 3 commands", {"rejected": "3"}, "arm1"),
               values.DiagnosticEntry("estimator", DiagnosticLevel.OK, "ok", {})]
    back = convert.diagnostics_from_msg(convert.diagnostics_to_msg(entries, 5))
    assert back.entries == entries and back.stamp_ns == 5


# ----------------------------------------------------------------------------- bad input

NAN, INF = math.nan, math.inf
R_SCALED = np.diag([1.01, 1.0, 1.0, 1.0])
R_MIRROR = np.diag([1.0, 1.0, -1.0, 1.0])
POSE_NAN = np.eye(4)
POSE_NAN[1, 3] = NAN
GOOD_POSE = np.eye(4)

TO_MESSAGE = [
    (lambda: convert.wrench_to_msg([1, 2, NAN, 4, 5, 6], "f", 0), "wrench.force.z is NaN"),
    (lambda: convert.wrench_to_msg([1, 2, 3, 4, INF, 6], "f", 0), "wrench.torque.y is Inf"),
    (lambda: convert.wrench_to_msg([1, 2, 3, 4, 5], "f", 0),
     "wrench: expected a 6-vector, got (5,)"),
    (lambda: convert.wrench_to_msg(["a"] * 6, "f", 0), "wrench: expected numbers"),
    (lambda: convert.wrench_to_msg(np.zeros(6), "/world", 0), "no leading slash"),
    (lambda: convert.pose_to_msg(np.eye(4)[:3]), "pose: expected 4x4, got (3, 4)"),
    (lambda: convert.pose_to_msg(POSE_NAN), "pose[1, 3] is NaN"),
    (lambda: convert.pose_to_msg(R_SCALED), "pose: rotation not orthonormal"),
    (lambda: convert.pose_to_msg(R_MIRROR), "pose: rotation is a reflection"),
    (lambda: convert.pose_to_msg(np.ones((4, 4))), "pose: last row must be [0, 0, 0, 1]"),
    (lambda: convert.pose_stamped_to_msg(GOOD_POSE, "fulcrum", 1.5),
     "stamp: expected integer nanoseconds"),
    (lambda: convert.pose_stamped_to_msg(GOOD_POSE, "fulcrum", -1), "stamp: -1 ns is outside"),
    (lambda: convert.point_to_msg([0, INF, 0], "world", 0), "point.y is Inf"),
    (lambda: convert.vector_to_msg([0, 0], "world", 0), "vector: expected a 3-vector, got (2,)"),
    (lambda: convert.joint_state_to_msg(ARM1_JOINTS, velocity=[0, 0, NAN, 0, 0, 0, 0]),
     "joint_state.velocity[arm1_joint3] is NaN"),
    (lambda: convert.joint_state_to_msg(ARM1_JOINTS, position=np.zeros(6)),
     "joint_state.position: expected a 7-vector, got (6,)"),
    (lambda: convert.joint_state_to_msg(["a", "a"]), "joint_state.name: duplicate"),
    (lambda: convert.pose_with_covariance_to_msg([0, 0, NAN], np.eye(3), "world", 0),
     "pose_with_covariance.pose.position.z is NaN"),
    (lambda: convert.pose_with_covariance_to_msg(np.zeros(3), np.full((3, 3), INF), "world", 0),
     "pose_with_covariance.covariance[0, 0] is Inf"),
    (lambda: convert.pose_with_covariance_to_msg(np.zeros(3), np.eye(6), "world", 0),
     "pose_with_covariance.covariance: expected 3x3, got (6, 6)"),
    (lambda: convert.pose_with_covariance_to_msg(np.zeros(3), np.triu(np.ones((3, 3))), "w", 0),
     "not symmetric"),
    (lambda: convert.pose_with_covariance_to_msg(np.zeros(3), -np.eye(3), "world", 0),
     "negative variance"),
    (lambda: convert.trajectory_to_msg([], "arm1_tip"), "trajectory.points: expected a non-empty"),
    (lambda: convert.trajectory_to_msg([(GOOD_POSE, 1.0), (GOOD_POSE, 0.5)], "arm1_tip"),
     "trajectory.points[1].time_from_start: 0.5 s is not after"),
    (lambda: convert.trajectory_to_msg([(GOOD_POSE, NAN)], "arm1_tip"),
     "trajectory.points[0].time_from_start is NaN"),
    (lambda: convert.trajectory_to_msg([(GOOD_POSE, -1.0)], "arm1_tip"), "is negative"),
    (lambda: convert.trajectory_to_msg([(GOOD_POSE, 1.0), (R_SCALED, 2.0)], "arm1_tip"),
     "trajectory.points[1].transforms[0]: rotation not orthonormal"),
    (lambda: convert.tissue_state_to_msg(TissueState.NT, [0.5, 0.3, 0.1, 0.0], 0),
     "tissue_state.position: posteriors must sum to 1"),
    (lambda: convert.tissue_state_to_msg(TissueState.NT, [1.5, -0.5, 0, 0], 0), "in [0, 1]"),
    (lambda: convert.tissue_state_to_msg(TissueState.NT, [NAN, 0, 0, 1], 0),
     "tissue_state.position[NT] is NaN"),
    (lambda: convert.tissue_state_to_msg(4, [1, 0, 0, 0], 0), "4 is not a valid TissueState"),
    (lambda: convert.tissue_observation_to_msg(11, 0), "11 is not a valid Observation"),
    (lambda: convert.fusion_case_to_msg(FusionCase.HOLD, [], 0), "fusion_case.arms_used"),
    (lambda: convert.gripper_command_to_msg(1.5), "gripper_command.data: 1.5 is outside"),
    (lambda: convert.gripper_command_to_msg(NAN), "gripper_command.data is NaN"),
    (lambda: stamps.duration_to_msg(INF, "time_from_start"), "time_from_start is Inf"),
    (lambda: rotations.rotation_to_quaternion(2 * np.eye(3)), "rotation: rotation not orthonormal"),
    (lambda: rotations.quaternion_to_rotation(NAN, 0, 0, 1), "quaternion: quaternion (nan"),
]


@pytest.mark.parametrize("call, message", TO_MESSAGE, ids=[m for _c, m in TO_MESSAGE])
def test_to_message_rejects_bad_input_naming_the_field(call, message):
    with pytest.raises(ValueError) as error:
        call()
    assert message in str(error.value)


def _wrench_with_nan():
    msg = WrenchStamped()
    msg.wrench.force.x = NAN
    return msg


def _pose_with_quaternion(x, y, z, w):
    msg = Pose()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
    return msg


def _joint_state(**arrays):
    return JointState(name=list(ARM1_JOINTS), **arrays)


def _covariance_with_nan():
    msg = PoseWithCovarianceStamped()
    msg.pose.covariance[7] = NAN
    return msg


def _tissue_state_not_one_hot():
    msg = convert.tissue_state_to_msg(TissueState.NT, [1, 0, 0, 0], 0)
    msg.velocity[1] = 1.0
    return msg


def _trajectory_bad_nanosec():
    point = MultiDOFJointTrajectoryPoint(
        transforms=[convert.transform_to_msg(GOOD_POSE)],
        time_from_start=Duration(sec=0, nanosec=2 * 10**9))
    return MultiDOFJointTrajectory(joint_names=["arm1_tip"], points=[point])


FROM_MESSAGE = [
    (lambda: convert.wrench_from_msg(_wrench_with_nan()), "wrench.force.x is NaN"),
    (lambda: convert.pose_from_msg(_pose_with_quaternion(0, 0, 0, 0.5)),
     "pose.orientation: quaternion norm 0.5, expected 1"),
    (lambda: convert.pose_from_msg(_pose_with_quaternion(0, INF, 0, 1)),
     "pose.orientation.y is Inf"),
    (lambda: convert.joint_state_from_msg(_joint_state(effort=[0, INF, 0, 0, 0, 0, 0])),
     "joint_state.effort[arm1_joint2] is Inf"),
    (lambda: convert.joint_state_from_msg(_joint_state(position=[0.0] * 6)),
     "joint_state.position: 6 values for 7 names"),
    (lambda: convert.joint_state_from_msg(_joint_state(), expected_names=frames.joint_names(2)),
     "joint_state.name: unexpected"),
    (lambda: convert.joint_state_from_msg(_joint_state(), expected_names=(*ARM1_JOINTS, "x")),
     "joint_state.name: missing ['x']"),
    (lambda: convert.pose_with_covariance_from_msg(_covariance_with_nan()),
     "pose_with_covariance.covariance[7] is NaN"),
    (lambda: convert.tissue_state_from_msg(_tissue_state_not_one_hot()),
     "tissue_state.velocity: expected one-hot"),
    (lambda: convert.tissue_state_from_msg(_joint_state()), "tissue_state.name: expected"),
    (lambda: convert.tissue_observation_from_msg(
        JointState(name=list(OBSERVATION_ABBREVS), position=[0.0] * 11)),
     "tissue_observation.position: expected one-hot"),
    (lambda: convert.trajectory_from_msg(_trajectory_bad_nanosec()),
     "trajectory.points[0].time_from_start.nanosec"),
    (lambda: convert.trajectory_from_msg(MultiDOFJointTrajectory(joint_names=["a", "b"])),
     "trajectory.joint_names: expected one joint"),
    (lambda: stamps.stamp_from_msg(Time(sec=1, nanosec=10**9)), "stamp.nanosec"),
    (lambda: convert.gripper_command_from_msg(Float64(data=-0.1)), "outside [0, 1]"),
]


@pytest.mark.parametrize("call, message", FROM_MESSAGE, ids=[m for _c, m in FROM_MESSAGE])
def test_from_message_rejects_non_finite_or_malformed_content(call, message):
    with pytest.raises(ValueError) as error:
        call()
    assert message in str(error.value)
