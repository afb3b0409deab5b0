"""Conversions between the contract's ROS messages and numpy (docs/ARCHITECTURE.md "The graph").

Numbers are SI and float64: poses are 4x4 homogeneous transforms, wrenches 6-vectors
[Fx, Fy, Fz, Mx, My, Mz] (N, N*m), points and forces 3-vectors (m, N), covariances m^2; stamps
integer nanoseconds (`stamps`). Every `*_to_msg` that takes a `stamp` accepts what
`stamps.stamp_to_msg` does; the `*_from_msg` of a stamped message returns a NamedTuple of
`values` whose last field is `stamp_ns`.

Validation, both ways (`checks`): NaN/Inf, a wrong shape, a rotation that is not proper or a
value out of its range raises ValueError naming the field, so a node can reject an input by
catching ValueError. Cost: one conversion is ~1-15 us (a 2-point goal ~30 us), mostly the
message constructors.

The encodings (standard messages as their definitions intend; the values with no standard
stamped type — tissue observation and state, fusion case, tip contact — as JointState with fixed
names per topic) are in docs/messages.md. The per-cycle types also have a raw-CDR codec, `cdr`.
"""

import array
from collections.abc import Mapping, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    PointStamped,
    Pose,
    PoseStamped,
    PoseWithCovarianceStamped,
    Transform,
    Vector3Stamped,
    WrenchStamped,
)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from spas_msgs_py.checks import (
    POSE_FIELDS,
    POSITION_BLOCK,
    TRANSFORM_FIELDS,
    WRENCH_FIELDS,
    XYZ_FIELDS,
    check_bool,
    check_closure,
    check_covariance,
    check_enum,
    check_flag,
    check_names,
    check_posteriors,
    check_transform,
    finite_array,
    finite_vector,
    name_order,
    nonfinite_name,
    one_hot_index,
    require_finite,
)
from spas_msgs_py.enums import (
    CASE_ABBREVS,
    OBSERVATION_ABBREVS,
    STATE_ABBREVS,
    DiagnosticLevel,
    FusionCase,
    Observation,
    TissueState,
)
from spas_msgs_py.rotations import homogeneous, matrix_quaternion, rotation_to_quaternion
from spas_msgs_py.stamps import (
    NS_PER_S,
    duration_to_msg,
    duration_to_seconds,
    fill_header,
    stamp_from_msg,
    stamp_to_msg,
)
from spas_msgs_py.values import (
    DiagnosticEntry,
    Diagnostics,
    FusionReport,
    JointArrays,
    PositionEstimate,
    StampedFlag,
    StampedPose,
    StampedVector,
    StampedWrench,
    TissueEstimate,
    TissueObservation,
    Trajectory,
)

_CASE_COUNT = len(CASE_ABBREVS)






def clock_to_msg(stamp) -> Clock:
    """rosgraph_msgs/Clock (/clock) of the simulated time."""
    return Clock(clock=stamp_to_msg(stamp))


def clock_from_msg(msg: Clock) -> int:
    """Simulated time of a /clock message, integer nanoseconds."""
    return stamp_from_msg(msg.clock, "clock")



# ----------------------------------------------------------------------------- poses


def pose_to_msg(T, field: str = "pose") -> Pose:
    """geometry_msgs/Pose of a 4x4 homogeneous transform (m)."""
    msg = Pose()
    _fill_pose(msg.position, msg.orientation, T, field)
    return msg


def _fill_pose(position, orientation, T, field: str) -> None:
    """Set a Point/Vector3 and a Quaternion in place from a checked 4x4 transform."""
    a = check_transform(T, field)
    position.x, position.y, position.z = a[:3, 3].tolist()
    orientation.x, orientation.y, orientation.z, orientation.w = matrix_quaternion(a[:3, :3])


def pose_from_msg(msg: Pose, field: str = "pose") -> np.ndarray:
    """4x4 homogeneous transform of a geometry_msgs/Pose."""
    p, q = msg.position, msg.orientation
    values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    require_finite(values, field, POSE_FIELDS)
    return homogeneous(values, field + ".orientation")



def transform_to_msg(T, field: str = "transform") -> Transform:
    """geometry_msgs/Transform of a 4x4 homogeneous transform (m)."""
    msg = Transform()
    _fill_pose(msg.translation, msg.rotation, T, field)
    return msg


def transform_from_msg(msg: Transform, field: str = "transform") -> np.ndarray:
    """4x4 homogeneous transform of a geometry_msgs/Transform."""
    t, q = msg.translation, msg.rotation
    values = (t.x, t.y, t.z, q.x, q.y, q.z, q.w)
    require_finite(values, field, TRANSFORM_FIELDS)
    return homogeneous(values, field + ".rotation")


def pose_stamped_to_msg(T, frame_id: str, stamp) -> PoseStamped:
    """geometry_msgs/PoseStamped (e.g. `trajectory/reference`, frame `fulcrum`)."""
    msg = PoseStamped()
    fill_header(msg.header, frame_id, stamp, "pose")
    _fill_pose(msg.pose.position, msg.pose.orientation, T, "pose")
    return msg


def pose_stamped_from_msg(msg: PoseStamped) -> StampedPose:
    return StampedPose(pose_from_msg(msg.pose), msg.header.frame_id,
                       stamp_from_msg(msg.header.stamp, "pose.header.stamp"))


# ----------------------------------------------------------------------------- wrenches, vectors


def wrench_to_msg(wrench, frame_id: str, stamp) -> WrenchStamped:
    """geometry_msgs/WrenchStamped of [Fx, Fy, Fz, Mx, My, Mz] (N, N*m) in `frame_id`."""
    fx, fy, fz, mx, my, mz = finite_vector(wrench, 6, "wrench", WRENCH_FIELDS)
    msg = WrenchStamped()
    fill_header(msg.header, frame_id, stamp, "wrench")
    force, torque = msg.wrench.force, msg.wrench.torque
    force.x, force.y, force.z = fx, fy, fz
    torque.x, torque.y, torque.z = mx, my, mz
    return msg


def wrench_from_msg(msg: WrenchStamped) -> StampedWrench:
    f, m = msg.wrench.force, msg.wrench.torque
    values = (f.x, f.y, f.z, m.x, m.y, m.z)
    require_finite(values, "wrench", WRENCH_FIELDS)
    return StampedWrench(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "wrench.header.stamp"))


def point_to_msg(point, frame_id: str, stamp) -> PointStamped:
    """geometry_msgs/PointStamped of a 3-vector, m (fulcrum measurement, true fulcrum)."""
    msg = PointStamped()
    fill_header(msg.header, frame_id, stamp, "point")
    msg.point.x, msg.point.y, msg.point.z = finite_vector(point, 3, "point", XYZ_FIELDS)
    return msg


def point_from_msg(msg: PointStamped) -> StampedVector:
    p = msg.point
    values = (p.x, p.y, p.z)
    require_finite(values, "point", XYZ_FIELDS)
    return StampedVector(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "point.header.stamp"))


def vector_to_msg(vector, frame_id: str, stamp) -> Vector3Stamped:
    """geometry_msgs/Vector3Stamped of a 3-vector (true abdominal and tip forces, N)."""
    msg = Vector3Stamped()
    fill_header(msg.header, frame_id, stamp, "vector")
    msg.vector.x, msg.vector.y, msg.vector.z = finite_vector(vector, 3, "vector", XYZ_FIELDS)
    return msg


def vector_from_msg(msg: Vector3Stamped) -> StampedVector:
    v = msg.vector
    values = (v.x, v.y, v.z)
    require_finite(values, "vector", XYZ_FIELDS)
    return StampedVector(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "vector.header.stamp"))


# ----------------------------------------------------------------------------- joint states


def joint_state_to_msg(names: Sequence[str], position=None, velocity=None, effort=None,
                       stamp=0, frame_id: str = "") -> JointState:
    """sensor_msgs/JointState with every array filled (None -> zeros), one entry per name.

    Units: position rad, velocity rad/s, effort N*m. A joint command passes `velocity` only.
    """
    names = check_names(names, "joint_state")
    n = len(names)
    arrays = []
    for label, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        if values is None:
            arrays.append(array.array("d", bytes(8 * n)))
        else:
            arrays.append(array.array("d", finite_vector(values, n, f"joint_state.{label}", names,
                                                   bracket=True)))
    msg = JointState(name=names, position=arrays[0], velocity=arrays[1], effort=arrays[2])
    fill_header(msg.header, frame_id, stamp, "joint_state")
    return msg


def joint_state_from_msg(msg: JointState, expected_names: "Sequence[str] | None" = None,
                         field: str = "joint_state") -> JointArrays:
    """Names and position/velocity/effort arrays (an empty array reads as zeros).

    With `expected_names`, the arrays come in that order and a missing, unknown or repeated
    name raises (a command for other joints is rejected, not half-applied).
    """
    names = tuple(msg.name)
    n = len(names)
    arrays = []
    for label in ("position", "velocity", "effort"):
        values = getattr(msg, label)
        if len(values) == 0:
            arrays.append(np.zeros(n))
            continue
        if len(values) != n:
            raise ValueError(f"{field}.{label}: {len(values)} values for {n} names")
        a = np.array(values, dtype=np.float64)
        if not np.isfinite(a).all():
            i = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise ValueError(f"{field}.{label}[{names[i]}] is {nonfinite_name(float(a[i]))}")
        arrays.append(a)
    if expected_names is not None and names != tuple(expected_names):
        order = name_order(names, expected_names, field)
        names = tuple(expected_names)
        arrays = [a[order] for a in arrays]
    return JointArrays(names, *arrays, stamp_from_msg(msg.header.stamp, field + ".header.stamp"))



# ----------------------------------------------------------------------------- fulcrum estimate


def pose_with_covariance_to_msg(mean, covariance, frame_id: str, stamp,
                                rotation=None) -> PoseWithCovarianceStamped:
    """geometry_msgs/PoseWithCovarianceStamped of a position mean (m) and its 3x3 covariance (m^2).

    The orientation is `rotation` (3x3; identity if None); see the module docstring for the 6x6
    covariance layout.
    """
    x, y, z = finite_vector(mean, 3, "pose_with_covariance.pose.position", XYZ_FIELDS)
    C = check_covariance(finite_array(covariance, (3, 3), "pose_with_covariance.covariance"),
                    "pose_with_covariance.covariance")
    msg = PoseWithCovarianceStamped()
    fill_header(msg.header, frame_id, stamp, "pose_with_covariance")
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    if rotation is not None:
        q = pose.orientation
        q.x, q.y, q.z, q.w = rotation_to_quaternion(rotation, "pose_with_covariance.rotation")
    msg.pose.covariance[POSITION_BLOCK] = C.ravel()  # the rest stays zero
    return msg


def pose_with_covariance_from_msg(msg: PoseWithCovarianceStamped) -> PositionEstimate:
    field = "pose_with_covariance"
    T = pose_from_msg(msg.pose.pose, field + ".pose")
    full = np.asarray(msg.pose.covariance, dtype=np.float64)
    if full.shape != (36,):
        raise ValueError(f"{field}.covariance: expected 36 values, got {full.shape}")
    if not np.isfinite(full).all():
        i = int(np.argwhere(~np.isfinite(full))[0, 0])
        raise ValueError(f"{field}.covariance[{i}] is {nonfinite_name(float(full[i]))}")
    C = check_covariance(full[POSITION_BLOCK].reshape(3, 3), field + ".covariance")
    return PositionEstimate(T[:3, 3].copy(), C, T[:3, :3].copy(), msg.header.frame_id,
                            stamp_from_msg(msg.header.stamp, field + ".header.stamp"))



# ----------------------------------------------------------------------------- trajectories


def trajectory_to_msg(points: Sequence[tuple], joint_name: str, frame_id: str = "fulcrum",
                      stamp=0) -> MultiDOFJointTrajectory:
    """trajectory_msgs/MultiDOFJointTrajectory of [(4x4 target pose, time_from_start s), ...].

    Times must be >= 0 and strictly increasing; they are carried to the nanosecond.
    """
    if not isinstance(joint_name, str) or not joint_name:
        raise ValueError("trajectory.joint_names: expected one non-empty joint name")
    if isinstance(points, np.ndarray) or len(points) == 0:
        raise ValueError("trajectory.points: expected a non-empty list of (pose, time) pairs")
    msg = MultiDOFJointTrajectory(joint_names=[joint_name])
    fill_header(msg.header, frame_id, stamp, "trajectory")
    previous_ns = -1
    for i, point in enumerate(points):
        field = f"trajectory.points[{i}]"
        if len(point) != 2:
            raise ValueError(f"{field}: expected a (pose, time_from_start) pair")
        T, t = point
        duration = duration_to_msg(t, field + ".time_from_start")
        ns = duration.sec * NS_PER_S + duration.nanosec
        if ns <= previous_ns:
            raise ValueError(f"{field}.time_from_start: {t} s is not after the previous point")
        previous_ns = ns
        msg.points.append(MultiDOFJointTrajectoryPoint(
            transforms=[transform_to_msg(T, field + ".transforms[0]")], time_from_start=duration))
    return msg


def trajectory_from_msg(msg: MultiDOFJointTrajectory) -> Trajectory:
    if len(msg.joint_names) != 1:
        raise ValueError(f"trajectory.joint_names: expected one joint, got {list(msg.joint_names)}")
    if len(msg.points) == 0:
        raise ValueError("trajectory.points: empty")
    points = []
    previous_ns = -1
    for i, point in enumerate(msg.points):
        field = f"trajectory.points[{i}]"
        if len(point.transforms) != 1:
            raise ValueError(f"{field}.transforms: expected 1, got {len(point.transforms)}")
        d = point.time_from_start
        seconds = duration_to_seconds(d, field + ".time_from_start")
        ns = d.sec * NS_PER_S + d.nanosec
        if ns <= previous_ns or ns < 0:
            raise ValueError(f"{field}.time_from_start: {seconds} s is not after the previous "
                             "point (times must be >= 0 and increasing)")
        previous_ns = ns
        points.append((transform_from_msg(point.transforms[0], field + ".transforms[0]"),
                       seconds))
    return Trajectory(points, msg.joint_names[0], msg.header.frame_id,
                      stamp_from_msg(msg.header.stamp, "trajectory.header.stamp"))


# ----------------------------------------------------------------------------- stamped values
# carried as JointState (layouts in the module docstring)


def _zeros(n: int) -> array.array:
    return array.array("d", bytes(8 * n))


def _one_hot(index: int, n: int) -> array.array:
    values = _zeros(n)
    values[index] = 1.0
    return values


def _labelled(names: Sequence[str], stamp, position: array.array,
              velocity: "array.array | None" = None,
              effort: "array.array | None" = None) -> JointState:
    """A fixed-layout JointState: every array has one entry per name (zeros if not given)."""
    n = len(names)
    msg = JointState(name=list(names), position=position,
                     velocity=_zeros(n) if velocity is None else velocity,
                     effort=_zeros(n) if effort is None else effort)
    fill_header(msg.header, "", stamp, "header")
    return msg


def _layout(msg: JointState, names: Sequence[str], field: str) -> JointArrays:
    """position, velocity, effort of a fixed-layout JointState, checked."""
    if tuple(msg.name) != tuple(names):
        raise ValueError(f"{field}.name: expected {list(names)}, got {list(msg.name)}")
    return joint_state_from_msg(msg, field=field)



def tissue_observation_to_msg(observation: "Observation | int", stamp) -> JointState:
    """`tissue/observation`: the Table II symbol, one-hot over the 11 abbreviations."""
    symbol = check_enum(Observation, observation, "tissue_observation")
    return _labelled(OBSERVATION_ABBREVS, stamp, _one_hot(symbol, len(OBSERVATION_ABBREVS)))


def tissue_observation_from_msg(msg: JointState) -> TissueObservation:
    arrays = _layout(msg, OBSERVATION_ABBREVS, "tissue_observation")
    index = one_hot_index(arrays.position, "tissue_observation.position")
    return TissueObservation(Observation(index), arrays.stamp_ns)


def tissue_state_to_msg(state: "TissueState | int", posteriors, stamp,
                        contact: "bool | None" = None) -> JointState:
    """`tissue/state`: posteriors, decoded (Viterbi, eq. 5) state one-hot, contact flag (Table I).

    `posteriors` (4,) are P(S_i | O) in [0, 1] summing to 1 within 1e-6; `contact` defaults to
    T_i of the decoded state (touching only in S3).
    """
    decoded = check_enum(TissueState, state, "tissue_state")
    n = len(STATE_ABBREVS)
    p = finite_vector(posteriors, n, "tissue_state.position", STATE_ABBREVS, bracket=True)
    check_posteriors(p, "tissue_state.position")
    touching = decoded.touching if contact is None else check_bool(contact, "tissue_state.contact")
    effort = _zeros(n)
    effort[0] = 1.0 if touching else 0.0
    return _labelled(STATE_ABBREVS, stamp, array.array("d", p), _one_hot(decoded, n), effort)


def tissue_state_from_msg(msg: JointState) -> TissueEstimate:
    position, velocity, effort, stamp_ns = _layout(msg, STATE_ABBREVS, "tissue_state")[1:]
    check_posteriors(position.tolist(), "tissue_state.position")
    state = TissueState(one_hot_index(velocity, "tissue_state.velocity"))
    contact = check_flag(float(effort[0]), "tissue_state.effort[0] (contact)")
    if effort[1:].any():
        raise ValueError(f"tissue_state.effort: expected [contact, 0, 0, 0], got {effort.tolist()}")
    return TissueEstimate(state, position, contact, stamp_ns)



def contact_to_msg(contact: bool, stamp) -> JointState:
    """`/sim/armN/tip_contact`: the true contact flag, stamped."""
    touching = check_bool(contact, "contact")
    return _labelled(("contact",), stamp, array.array("d", [1.0 if touching else 0.0]))


def contact_from_msg(msg: JointState) -> StampedFlag:
    arrays = _layout(msg, ("contact",), "contact")
    return StampedFlag(check_flag(float(arrays.position[0]), "contact.position[contact]"),
                       arrays.stamp_ns)


def fusion_case_to_msg(case: "FusionCase | int", arms_used: Sequence[bool], stamp) -> JointState:
    """`/fulcrum/case`: the Fig. 3 case one-hot, then a used flag per arm (arm1, arm2, ...)."""
    active = check_enum(FusionCase, case, "fusion_case")
    if isinstance(arms_used, (str, bytes)) or not isinstance(arms_used, Sequence | np.ndarray):
        raise ValueError("fusion_case.arms_used: expected one bool per arm")
    if len(arms_used) == 0:
        raise ValueError("fusion_case.arms_used: expected one bool per arm, got none")
    names = [*CASE_ABBREVS, *(f"arm{i}" for i in range(1, len(arms_used) + 1))]
    position = _one_hot(active, len(names))
    for i, used in enumerate(arms_used):
        position[_CASE_COUNT + i] = 1.0 if check_bool(used, f"fusion_case.arms_used[{i}]") else 0.0
    return _labelled(names, stamp, position)


def fusion_case_from_msg(msg: JointState) -> FusionReport:
    n_arms = len(msg.name) - _CASE_COUNT
    if n_arms < 1:
        raise ValueError(f"fusion_case.name: expected {list(CASE_ABBREVS)} + arm1..armN, "
                         f"got {list(msg.name)}")
    names = [*CASE_ABBREVS, *(f"arm{i}" for i in range(1, n_arms + 1))]
    arrays = _layout(msg, names, "fusion_case")
    case = FusionCase(one_hot_index(arrays.position[:_CASE_COUNT], "fusion_case.position[0:3]"))
    used = tuple(check_flag(float(v), f"fusion_case.position[arm{i + 1}]")
                 for i, v in enumerate(arrays.position[_CASE_COUNT:]))
    return FusionReport(case, used, arrays.stamp_ns)


# ----------------------------------------------------------------------------- scalars, status


def gripper_command_to_msg(closure: float) -> Float64:
    """std_msgs/Float64 gripper command: 0 open ... 1 closed."""
    return Float64(data=check_closure(closure))


def gripper_command_from_msg(msg: Float64) -> float:
    return check_closure(msg.data)


def estop_to_msg(active: bool) -> Bool:
    """std_msgs/Bool on /estop: True while the protective stop holds."""
    if not isinstance(active, (bool, np.bool_)):
        raise ValueError(f"estop.data: expected a bool, got {active!r}")
    return Bool(data=bool(active))


def estop_from_msg(msg: Bool) -> bool:
    return bool(msg.data)


def diagnostics_to_msg(entries: Sequence[DiagnosticEntry], stamp) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray on /diagnostics; `values` become KeyValue pairs."""
    msg = DiagnosticArray()
    fill_header(msg.header, "", stamp, "diagnostics")
    for i, entry in enumerate(entries):
        name, level, message, values, hardware_id = DiagnosticEntry(*entry)
        level = check_enum(DiagnosticLevel, level, f"diagnostics.status[{i}].level")
        if not isinstance(values, Mapping):
            raise ValueError(f"diagnostics.status[{i}].values: expected a mapping str -> str")
        msg.status.append(DiagnosticStatus(
            level=bytes((level,)), name=str(name), message=str(message),
            hardware_id=str(hardware_id),
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
    return msg


def diagnostics_from_msg(msg: DiagnosticArray) -> Diagnostics:
    entries = []
    for i, status in enumerate(msg.status):
        level = status.level[0] if isinstance(status.level, (bytes, bytearray)) else status.level
        entries.append(DiagnosticEntry(
            status.name, check_enum(DiagnosticLevel, level, f"diagnostics.status[{i}].level"),
            status.message, {kv.key: kv.value for kv in status.values}, status.hardware_id))
    return Diagnostics(entries, stamp_from_msg(msg.header.stamp, "diagnostics.header.stamp"))
