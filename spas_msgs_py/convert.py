"""Conversions between the contract's ROS messages and numpy (docs/ARCHITECTURE.md "The graph").

Numbers are SI and float64: poses are 4x4 homogeneous transforms, wrenches 6-vectors
[Fx, Fy, Fz, Mx, My, Mz] (N, N*m), points and forces 3-vectors (m, N), covariances m^2. Stamps are
integer nanoseconds (`builtin_interfaces/Time` carries sec + nanosec, so integers are exact where
float seconds are not); every `*_to_msg` that takes a `stamp` accepts integer nanoseconds, a
`builtin_interfaces/Time` (copied, so an output can carry its input sample's stamp) or an object
with an integer `nanoseconds` attribute (`rclpy.time.Time`). The `*_from_msg` of a stamped
message returns a NamedTuple whose last field is `stamp_ns`.

Validation, both ways: a to-message conversion of NaN/Inf, a wrong shape, a rotation that is not
orthonormal (max |R R^T - I| > 1e-9, or det R < 0) or a value out of its range raises ValueError
naming the field ("wrench.force.x is NaN", "pose: expected 4x4, got (3, 4)"); a from-message
conversion of non-finite or malformed content raises the same way, so a node can reject an input
by catching ValueError. Quaternions read from messages may be off unit norm by up to 1e-3 (values
typed by hand) and are normalised; further off raises.

Cost (they run every cycle): one conversion is ~1-15 us on this machine (a 2-point goal ~30 us),
mostly the message constructors; no per-call imports, few temporaries.

Encodings
---------
Standard messages used as their definitions intend: WrenchStamped (`armN_ft_sensor`), JointState,
PoseStamped, PointStamped, Vector3Stamped, PoseWithCovarianceStamped, MultiDOFJointTrajectory,
Clock, Float64 (gripper), Bool (/estop), DiagnosticArray.

- JointState: every array is filled, one entry per name (an empty `effort` breaks bag round trips
  and consumers that index it); a joint command sets `velocity` (rad/s) and zeros position and
  effort. Reading, an empty array is taken as zeros; any other length than the names' raises.
- PoseWithCovarianceStamped (`/fulcrum/estimate`): pose.position = the mean (m, `world`),
  pose.orientation = identity unless given (the `fulcrum` frame is parallel to `world` by
  definition). `covariance` is the 6x6 row-major matrix over (x, y, z, rot x, rot y, rot z): its
  upper-left 3x3 block [indices 0-2, 6-8, 12-14] is the position covariance (m^2); the rotation
  rows and columns are zero, because the orientation is defined, not estimated.
- MultiDOFJointTrajectory (`trajectory/goal`): one joint, named after the tip frame (`armN_tip`);
  each point has one transform (the target tip pose in `header.frame_id`, `fulcrum`) and its
  `time_from_start` (1 ns resolution, strictly increasing); `velocities` and `accelerations` are
  left empty (unspecified: the trajectory generator plans its own trapezoids). A zero
  `header.stamp` means "start on receipt", as in trajectory_msgs.

Values with no standard stamped type travel as sensor_msgs/JointState, chosen because it is the
one standard message with a header and named numeric arrays: `ros2 topic echo` prints each value
beside its name, bag tools and plotters (PlotJuggler) show one trace per name, and the header
carries the sample's stamp. Names are fixed per topic, so every message of a topic has the same
layout:

    /armN/tissue/observation   (Table II)
      name:     [V, Vf+, Vf-, H, Hf+, Hf-, Q, Qf+, Qf-, O, C]
      position: one-hot: 1.0 at the observed symbol, 0.0 elsewhere
      velocity, effort: zeros

    /armN/tissue/state   (Table I)
      name:     [NT, NTT, TT, NNTT]
      position: posterior probability of each state (sums to 1)
      velocity: one-hot of the decoded (Viterbi, eq. 5) state
      effort:   [contact flag (1.0 touching, 0.0 not), 0.0, 0.0, 0.0]

    /fulcrum/case   (Fig. 3)
      name:     [fuse_all, fuse_free, hold, arm1, ..., armN]
      position: one-hot of the case, then 1.0 for each arm whose measurement entered the update
      velocity, effort: zeros

    /sim/armN/tip_contact   (ground truth)
      name: [contact]   position: [1.0 touching, 0.0 not]   velocity, effort: [0.0]

The header's frame_id is empty in these four (they are not geometric). Their stamp is the stamp
of the sensor sample they were computed from.
"""

import array
from collections.abc import Mapping, Sequence
from math import isfinite, isnan, sqrt
from numbers import Integral
from typing import NamedTuple

import numpy as np
from builtin_interfaces.msg import Duration, Time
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
from std_msgs.msg import Bool, Float64, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from spas_msgs_py.enums import (
    CASE_ABBREVS,
    OBSERVATION_ABBREVS,
    STATE_ABBREVS,
    DiagnosticLevel,
    FusionCase,
    Observation,
    TissueState,
)

NS_PER_S = 1_000_000_000
_MAX_SEC = 2**31 - 1  # builtin_interfaces/Time.sec is int32
ORTHONORMAL_TOLERANCE = 1e-9  # max |R R^T - I| accepted on the way out
QUATERNION_NORM_TOLERANCE = 1e-3  # max | |q| - 1 | accepted on the way in
SYMMETRY_TOLERANCE = 1e-9  # max |C - C^T| relative to the largest |C_ij|
POSTERIOR_SUM_TOLERANCE = 1e-6

_XYZ = (".x", ".y", ".z")
_WRENCH_FIELDS = (".force.x", ".force.y", ".force.z", ".torque.x", ".torque.y", ".torque.z")
_POSE_FIELDS = (".position.x", ".position.y", ".position.z",
                ".orientation.x", ".orientation.y", ".orientation.z", ".orientation.w")
_TRANSFORM_FIELDS = (".translation.x", ".translation.y", ".translation.z",
                     ".rotation.x", ".rotation.y", ".rotation.z", ".rotation.w")
_POSITION_BLOCK = np.array([0, 1, 2, 6, 7, 8, 12, 13, 14])  # 3x3 position block, 6x6 row-major
_CASE_COUNT = len(CASE_ABBREVS)


# ----------------------------------------------------------------------------- results


class StampedWrench(NamedTuple):
    wrench: np.ndarray  # (6,) [Fx, Fy, Fz, Mx, My, Mz], N and N*m
    frame_id: str
    stamp_ns: int


class StampedPose(NamedTuple):
    pose: np.ndarray  # (4, 4) homogeneous transform, m
    frame_id: str
    stamp_ns: int


class StampedVector(NamedTuple):
    vector: np.ndarray  # (3,) point (m) or force (N)
    frame_id: str
    stamp_ns: int


class JointArrays(NamedTuple):
    names: tuple[str, ...]
    position: np.ndarray  # rad (gripper jaw: rad)
    velocity: np.ndarray  # rad/s
    effort: np.ndarray  # N*m
    stamp_ns: int


class PositionEstimate(NamedTuple):
    mean: np.ndarray  # (3,) m
    covariance: np.ndarray  # (3, 3) m^2
    rotation: np.ndarray  # (3, 3) orientation of the pose (identity for the fulcrum)
    frame_id: str
    stamp_ns: int


class Trajectory(NamedTuple):
    points: list[tuple[np.ndarray, float]]  # (4x4 target pose, time_from_start s)
    joint_name: str
    frame_id: str
    stamp_ns: int


class TissueObservation(NamedTuple):
    observation: Observation
    stamp_ns: int


class TissueEstimate(NamedTuple):
    state: TissueState  # decoded (Viterbi) state
    posteriors: np.ndarray  # (4,) P(S_i | observations)
    contact: bool
    stamp_ns: int


class StampedFlag(NamedTuple):
    value: bool
    stamp_ns: int


class FusionReport(NamedTuple):
    case: FusionCase
    arms_used: tuple[bool, ...]  # index i: arm i + 1
    stamp_ns: int


class DiagnosticEntry(NamedTuple):
    name: str
    level: DiagnosticLevel
    message: str
    values: dict[str, str]
    hardware_id: str = ""


class Diagnostics(NamedTuple):
    entries: list[DiagnosticEntry]
    stamp_ns: int


# ----------------------------------------------------------------------------- validation


def _kind(value: float) -> str:
    return "NaN" if isnan(value) else ("Inf" if value > 0 else "-Inf")


def _require_finite(values: Sequence[float], field: str, parts: Sequence[str],
                    bracket: bool = False) -> None:
    """Raise "<field><part> is NaN" (or "<field>[<part>]") for the first non-finite value."""
    if all(map(isfinite, values)):
        return
    for value, part in zip(values, parts):
        if not isfinite(value):
            where = f"[{part}]" if bracket else part
            raise ValueError(f"{field}{where} is {_kind(value)}")


def _shape_text(shape: tuple[int, ...]) -> str:
    if len(shape) == 1:
        return f"a {shape[0]}-vector"
    return "x".join(map(str, shape))


def _array(value, shape: tuple[int, ...], field: str) -> np.ndarray:
    """`value` as a float64 array of `shape`, finite, or ValueError naming the field."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected numbers, got {type(value).__name__}") from None
    if a.shape != shape:
        raise ValueError(f"{field}: expected {_shape_text(shape)}, got {a.shape}")
    if not np.isfinite(a).all():
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        where = f"[{index[0]}]" if len(index) == 1 else f"[{index[0]}, {index[1]}]"
        raise ValueError(f"{field}{where} is {_kind(float(a[index]))}")
    return a


def _vector(value, n: int, field: str, parts: Sequence[str], bracket: bool = False) -> list[float]:
    """A finite n-vector as Python floats; non-finite entries named by `parts`."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected numbers, got {type(value).__name__}") from None
    if a.shape != (n,):
        raise ValueError(f"{field}: expected {_shape_text((n,))}, got {a.shape}")
    values = a.tolist()
    _require_finite(values, field, parts, bracket)
    return values


def _rotation(R: np.ndarray, field: str) -> None:
    """Raise unless R (3x3, finite) is a proper rotation: rows orthonormal, det R = +1."""
    a, b, c = R.tolist()  # plain floats: ~5x cheaper than numpy on a 3x3
    error = max(abs(_dot(a, a) - 1.0), abs(_dot(b, b) - 1.0), abs(_dot(c, c) - 1.0),
                abs(_dot(a, b)), abs(_dot(a, c)), abs(_dot(b, c)))
    if error > ORTHONORMAL_TOLERANCE:
        raise ValueError(f"{field}: rotation not orthonormal (max |R R^T - I| = {error:.3g})")
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    if det < 0:
        raise ValueError(f"{field}: rotation is a reflection (det R = {det:.3g})")


def _dot(u: list[float], v: list[float]) -> float:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _transform(T, field: str) -> np.ndarray:
    """A finite 4x4 homogeneous transform with a proper rotation."""
    a = _array(T, (4, 4), field)
    if a[3].tolist() != [0.0, 0.0, 0.0, 1.0]:
        raise ValueError(f"{field}: last row must be [0, 0, 0, 1], got {a[3].tolist()}")
    _rotation(a[:3, :3], field)
    return a


def _frame_id(frame_id, field: str) -> str:
    if not isinstance(frame_id, str):
        raise ValueError(f"{field}.header.frame_id: expected str, got {type(frame_id).__name__}")
    if frame_id.startswith("/"):
        raise ValueError(f"{field}.header.frame_id: no leading slash (REP-105), got {frame_id!r}")
    return frame_id


def _names(names, field: str) -> list[str]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ValueError(f"{field}.name: expected a sequence of str, got {type(names).__name__}")
    names = list(names)
    if not all(isinstance(name, str) for name in names):
        raise ValueError(f"{field}.name: every name must be a str")
    if len(set(names)) != len(names):
        raise ValueError(f"{field}.name: duplicate names in {names}")
    return names


# ----------------------------------------------------------------------------- time


def stamp_to_msg(stamp) -> Time:
    """builtin_interfaces/Time from integer nanoseconds >= 0, a Time, or `rclpy.time.Time`."""
    sec, nanosec = _stamp_parts(stamp)
    return Time(sec=sec, nanosec=nanosec)


def _stamp_parts(stamp) -> tuple[int, int]:
    if isinstance(stamp, Time):
        return stamp.sec, stamp.nanosec
    ns = getattr(stamp, "nanoseconds", stamp)
    if isinstance(ns, bool) or not isinstance(ns, Integral):
        raise ValueError(
            f"stamp: expected integer nanoseconds or builtin_interfaces/Time, "
            f"got {type(stamp).__name__}")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    if not 0 <= sec <= _MAX_SEC:
        raise ValueError(f"stamp: {int(ns)} ns is outside [0, {_MAX_SEC}] s")
    return sec, nanosec


def stamp_from_msg(stamp: Time, field: str = "stamp") -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    if not 0 <= stamp.nanosec < NS_PER_S:
        raise ValueError(f"{field}.nanosec: {stamp.nanosec} is not in [0, 1e9)")
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_to_seconds(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time (for plots; compare stamps as integers)."""
    return stamp_from_msg(stamp) / NS_PER_S


def duration_to_msg(seconds: float, field: str = "duration") -> Duration:
    """builtin_interfaces/Duration of `seconds` >= 0, rounded to the nanosecond."""
    try:
        seconds = float(seconds)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected seconds, got {type(seconds).__name__}") from None
    if not isfinite(seconds):
        raise ValueError(f"{field} is {_kind(seconds)}")
    if seconds < 0:
        raise ValueError(f"{field}: {seconds} s is negative")
    sec, nanosec = divmod(round(seconds * NS_PER_S), NS_PER_S)
    if sec > _MAX_SEC:
        raise ValueError(f"{field}: {seconds} s is beyond {_MAX_SEC} s")
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_seconds(duration: Duration, field: str = "duration") -> float:
    """Seconds of a builtin_interfaces/Duration (exact to the nanosecond, then rounded once)."""
    if not 0 <= duration.nanosec < NS_PER_S:
        raise ValueError(f"{field}.nanosec: {duration.nanosec} is not in [0, 1e9)")
    return (duration.sec * NS_PER_S + duration.nanosec) / NS_PER_S


def _fill_header(header: Header, frame_id: str, stamp, field: str) -> None:
    """Set a message's header in place (cheaper than building a new Header)."""
    header.stamp.sec, header.stamp.nanosec = _stamp_parts(stamp)
    header.frame_id = _frame_id(frame_id, field)


def clock_to_msg(stamp) -> Clock:
    """rosgraph_msgs/Clock (/clock) of the simulated time."""
    return Clock(clock=stamp_to_msg(stamp))


def clock_from_msg(msg: Clock) -> int:
    """Simulated time of a /clock message, integer nanoseconds."""
    return stamp_from_msg(msg.clock, "clock")


# ----------------------------------------------------------------------------- rotations
# Hand-written (Shepperd's method and the standard quaternion product form, ~20 lines): they
# run on every message, and importing scipy or pinocchio into every node for them would cost
# more than it saves. test_contract.py checks them against scipy.spatial.transform.Rotation.


def rotation_to_quaternion(R, field: str = "rotation") -> tuple[float, float, float, float]:
    """(x, y, z, w) of a 3x3 rotation matrix, unit norm, w >= 0 (ROS order)."""
    a = _array(R, (3, 3), field)
    _rotation(a, field)
    return _quaternion(a)


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """rotation_to_quaternion of an already checked rotation."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        s = 2.0 * sqrt(1.0 + trace)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    norm = sqrt(x * x + y * y + z * z + w * w)
    if w < 0:
        norm = -norm
    return x / norm, y / norm, z / norm, w / norm


def quaternion_to_rotation(x: float, y: float, z: float, w: float,
                           field: str = "quaternion") -> np.ndarray:
    """3x3 rotation of a quaternion (x, y, z, w) of unit norm within 1e-3 (normalised)."""
    n2 = x * x + y * y + z * z + w * w
    if not isfinite(n2):
        raise ValueError(f"{field}: quaternion ({x}, {y}, {z}, {w}) is not finite")
    if abs(sqrt(n2) - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"{field}: quaternion norm {sqrt(n2):.6g}, expected 1")
    s = 2.0 / n2
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return np.array([
        [1.0 - yy - zz, xy - wz, xz + wy],
        [xy + wz, 1.0 - xx - zz, yz - wx],
        [xz - wy, yz + wx, 1.0 - xx - yy],
    ])


# ----------------------------------------------------------------------------- poses


def pose_to_msg(T, field: str = "pose") -> Pose:
    """geometry_msgs/Pose of a 4x4 homogeneous transform (m)."""
    msg = Pose()
    _fill_pose(msg.position, msg.orientation, T, field)
    return msg


def _fill_pose(position, orientation, T, field: str) -> None:
    """Set a Point/Vector3 and a Quaternion in place from a checked 4x4 transform."""
    a = _transform(T, field)
    position.x, position.y, position.z = a[:3, 3].tolist()
    orientation.x, orientation.y, orientation.z, orientation.w = _quaternion(a[:3, :3])


def pose_from_msg(msg: Pose, field: str = "pose") -> np.ndarray:
    """4x4 homogeneous transform of a geometry_msgs/Pose."""
    p, q = msg.position, msg.orientation
    values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    _require_finite(values, field, _POSE_FIELDS)
    return _homogeneous(values, field + ".orientation")


def _homogeneous(values: Sequence[float], field: str) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*values[3:], field=field)
    T[:3, 3] = values[:3]
    return T


def transform_to_msg(T, field: str = "transform") -> Transform:
    """geometry_msgs/Transform of a 4x4 homogeneous transform (m)."""
    msg = Transform()
    _fill_pose(msg.translation, msg.rotation, T, field)
    return msg


def transform_from_msg(msg: Transform, field: str = "transform") -> np.ndarray:
    """4x4 homogeneous transform of a geometry_msgs/Transform."""
    t, q = msg.translation, msg.rotation
    values = (t.x, t.y, t.z, q.x, q.y, q.z, q.w)
    _require_finite(values, field, _TRANSFORM_FIELDS)
    return _homogeneous(values, field + ".rotation")


def pose_stamped_to_msg(T, frame_id: str, stamp) -> PoseStamped:
    """geometry_msgs/PoseStamped (e.g. `trajectory/reference`, frame `fulcrum`)."""
    msg = PoseStamped()
    _fill_header(msg.header, frame_id, stamp, "pose")
    _fill_pose(msg.pose.position, msg.pose.orientation, T, "pose")
    return msg


def pose_stamped_from_msg(msg: PoseStamped) -> StampedPose:
    return StampedPose(pose_from_msg(msg.pose), msg.header.frame_id,
                       stamp_from_msg(msg.header.stamp, "pose.header.stamp"))


# ----------------------------------------------------------------------------- wrenches, vectors


def wrench_to_msg(wrench, frame_id: str, stamp) -> WrenchStamped:
    """geometry_msgs/WrenchStamped of [Fx, Fy, Fz, Mx, My, Mz] (N, N*m) in `frame_id`."""
    fx, fy, fz, mx, my, mz = _vector(wrench, 6, "wrench", _WRENCH_FIELDS)
    msg = WrenchStamped()
    _fill_header(msg.header, frame_id, stamp, "wrench")
    force, torque = msg.wrench.force, msg.wrench.torque
    force.x, force.y, force.z = fx, fy, fz
    torque.x, torque.y, torque.z = mx, my, mz
    return msg


def wrench_from_msg(msg: WrenchStamped) -> StampedWrench:
    f, m = msg.wrench.force, msg.wrench.torque
    values = (f.x, f.y, f.z, m.x, m.y, m.z)
    _require_finite(values, "wrench", _WRENCH_FIELDS)
    return StampedWrench(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "wrench.header.stamp"))


def point_to_msg(point, frame_id: str, stamp) -> PointStamped:
    """geometry_msgs/PointStamped of a 3-vector, m (fulcrum measurement, true fulcrum)."""
    msg = PointStamped()
    _fill_header(msg.header, frame_id, stamp, "point")
    msg.point.x, msg.point.y, msg.point.z = _vector(point, 3, "point", _XYZ)
    return msg


def point_from_msg(msg: PointStamped) -> StampedVector:
    p = msg.point
    values = (p.x, p.y, p.z)
    _require_finite(values, "point", _XYZ)
    return StampedVector(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "point.header.stamp"))


def vector_to_msg(vector, frame_id: str, stamp) -> Vector3Stamped:
    """geometry_msgs/Vector3Stamped of a 3-vector (true abdominal and tip forces, N)."""
    msg = Vector3Stamped()
    _fill_header(msg.header, frame_id, stamp, "vector")
    msg.vector.x, msg.vector.y, msg.vector.z = _vector(vector, 3, "vector", _XYZ)
    return msg


def vector_from_msg(msg: Vector3Stamped) -> StampedVector:
    v = msg.vector
    values = (v.x, v.y, v.z)
    _require_finite(values, "vector", _XYZ)
    return StampedVector(np.array(values), msg.header.frame_id,
                         stamp_from_msg(msg.header.stamp, "vector.header.stamp"))


# ----------------------------------------------------------------------------- joint states


def joint_state_to_msg(names: Sequence[str], position=None, velocity=None, effort=None,
                       stamp=0, frame_id: str = "") -> JointState:
    """sensor_msgs/JointState with every array filled (None -> zeros), one entry per name.

    Units: position rad, velocity rad/s, effort N*m. A joint command passes `velocity` only.
    """
    names = _names(names, "joint_state")
    n = len(names)
    arrays = []
    for label, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        if values is None:
            arrays.append(array.array("d", bytes(8 * n)))
        else:
            arrays.append(array.array("d", _vector(values, n, f"joint_state.{label}", names,
                                                   bracket=True)))
    msg = JointState(name=names, position=arrays[0], velocity=arrays[1], effort=arrays[2])
    _fill_header(msg.header, frame_id, stamp, "joint_state")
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
            raise ValueError(f"{field}.{label}[{names[i]}] is {_kind(float(a[i]))}")
        arrays.append(a)
    if expected_names is not None and names != tuple(expected_names):
        order = _order(names, expected_names, field)
        names = tuple(expected_names)
        arrays = [a[order] for a in arrays]
    return JointArrays(names, *arrays, stamp_from_msg(msg.header.stamp, field + ".header.stamp"))


def _order(names: tuple[str, ...], expected: Sequence[str], field: str) -> list[int]:
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise ValueError(f"{field}.name: {name!r} appears twice")
        index[name] = i
    known = set(expected)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"{field}.name: unexpected {unknown} (expected {list(expected)})")
    missing = [name for name in expected if name not in index]
    if missing:
        raise ValueError(f"{field}.name: missing {missing}")
    return [index[name] for name in expected]


# ----------------------------------------------------------------------------- fulcrum estimate


def pose_with_covariance_to_msg(mean, covariance, frame_id: str, stamp,
                                rotation=None) -> PoseWithCovarianceStamped:
    """geometry_msgs/PoseWithCovarianceStamped of a position mean (m) and its 3x3 covariance (m^2).

    The orientation is `rotation` (3x3; identity if None); see the module docstring for the 6x6
    covariance layout.
    """
    x, y, z = _vector(mean, 3, "pose_with_covariance.pose.position", _XYZ)
    C = _covariance(_array(covariance, (3, 3), "pose_with_covariance.covariance"),
                    "pose_with_covariance.covariance")
    msg = PoseWithCovarianceStamped()
    _fill_header(msg.header, frame_id, stamp, "pose_with_covariance")
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    if rotation is not None:
        q = pose.orientation
        q.x, q.y, q.z, q.w = rotation_to_quaternion(rotation, "pose_with_covariance.rotation")
    msg.pose.covariance[_POSITION_BLOCK] = C.ravel()  # the rest stays zero
    return msg


def pose_with_covariance_from_msg(msg: PoseWithCovarianceStamped) -> PositionEstimate:
    field = "pose_with_covariance"
    T = pose_from_msg(msg.pose.pose, field + ".pose")
    full = np.asarray(msg.pose.covariance, dtype=np.float64)
    if full.shape != (36,):
        raise ValueError(f"{field}.covariance: expected 36 values, got {full.shape}")
    if not np.isfinite(full).all():
        i = int(np.argwhere(~np.isfinite(full))[0, 0])
        raise ValueError(f"{field}.covariance[{i}] is {_kind(float(full[i]))}")
    C = _covariance(full[_POSITION_BLOCK].reshape(3, 3), field + ".covariance")
    return PositionEstimate(T[:3, 3].copy(), C, T[:3, :3].copy(), msg.header.frame_id,
                            stamp_from_msg(msg.header.stamp, field + ".header.stamp"))


def _covariance(C: np.ndarray, field: str) -> np.ndarray:
    """C (3x3, finite) if symmetric (within 1e-9 of its largest entry) with a diagonal >= 0."""
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = C.tolist()
    scale = max(abs(c00), abs(c11), abs(c22), abs(c01), abs(c02), abs(c12))
    if max(abs(c01 - c10), abs(c02 - c20), abs(c12 - c21)) > SYMMETRY_TOLERANCE * scale:
        raise ValueError(f"{field}: position block is not symmetric")
    if c00 < 0 or c11 < 0 or c22 < 0:
        raise ValueError(f"{field}: negative variance on the diagonal {[c00, c11, c22]}")
    return C.copy()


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
    _fill_header(msg.header, frame_id, stamp, "trajectory")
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
    _fill_header(msg.header, "", stamp, "header")
    return msg


def _layout(msg: JointState, names: Sequence[str], field: str) -> JointArrays:
    """position, velocity, effort of a fixed-layout JointState, checked."""
    if tuple(msg.name) != tuple(names):
        raise ValueError(f"{field}.name: expected {list(names)}, got {list(msg.name)}")
    return joint_state_from_msg(msg, field=field)


def _hot_index(values: np.ndarray, field: str) -> int:
    hot = np.flatnonzero(values)
    if len(hot) != 1 or values[hot[0]] != 1.0:
        raise ValueError(f"{field}: expected one-hot (a single 1.0), got {values.tolist()}")
    return int(hot[0])


def _flag(value: float, field: str) -> bool:
    if value not in (0.0, 1.0):
        raise ValueError(f"{field}: expected 0.0 or 1.0, got {value}")
    return value == 1.0


def _enum(enum_type, value, field: str):
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{field}: expected a {enum_type.__name__}, got {value!r}")
    try:
        return enum_type(int(value))
    except ValueError:
        raise ValueError(f"{field}: {int(value)} is not a valid {enum_type.__name__} "
                         f"(0..{len(enum_type) - 1})") from None


def _bool(value, field: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{field}: expected a bool, got {value!r}")
    return bool(value)


def tissue_observation_to_msg(observation: "Observation | int", stamp) -> JointState:
    """`tissue/observation`: the Table II symbol, one-hot over the 11 abbreviations."""
    symbol = _enum(Observation, observation, "tissue_observation")
    return _labelled(OBSERVATION_ABBREVS, stamp, _one_hot(symbol, len(OBSERVATION_ABBREVS)))


def tissue_observation_from_msg(msg: JointState) -> TissueObservation:
    arrays = _layout(msg, OBSERVATION_ABBREVS, "tissue_observation")
    index = _hot_index(arrays.position, "tissue_observation.position")
    return TissueObservation(Observation(index), arrays.stamp_ns)


def tissue_state_to_msg(state: "TissueState | int", posteriors, stamp,
                        contact: "bool | None" = None) -> JointState:
    """`tissue/state`: posteriors, decoded (Viterbi, eq. 5) state one-hot, contact flag (Table I).

    `posteriors` (4,) are P(S_i | O) in [0, 1] summing to 1 within 1e-6; `contact` defaults to
    T_i of the decoded state (touching only in S3).
    """
    decoded = _enum(TissueState, state, "tissue_state")
    n = len(STATE_ABBREVS)
    p = _vector(posteriors, n, "tissue_state.position", STATE_ABBREVS, bracket=True)
    _posteriors(p, "tissue_state.position")
    touching = decoded.touching if contact is None else _bool(contact, "tissue_state.contact")
    effort = _zeros(n)
    effort[0] = 1.0 if touching else 0.0
    return _labelled(STATE_ABBREVS, stamp, array.array("d", p), _one_hot(decoded, n), effort)


def tissue_state_from_msg(msg: JointState) -> TissueEstimate:
    position, velocity, effort, stamp_ns = _layout(msg, STATE_ABBREVS, "tissue_state")[1:]
    _posteriors(position.tolist(), "tissue_state.position")
    state = TissueState(_hot_index(velocity, "tissue_state.velocity"))
    contact = _flag(float(effort[0]), "tissue_state.effort[0] (contact)")
    if effort[1:].any():
        raise ValueError(f"tissue_state.effort: expected [contact, 0, 0, 0], got {effort.tolist()}")
    return TissueEstimate(state, position, contact, stamp_ns)


def _posteriors(p: list[float], field: str) -> None:
    if min(p) < 0.0 or max(p) > 1.0:
        raise ValueError(f"{field}: posteriors must lie in [0, 1], got {p}")
    if abs(sum(p) - 1.0) > POSTERIOR_SUM_TOLERANCE:
        raise ValueError(f"{field}: posteriors must sum to 1, got {sum(p):.9g}")


def contact_to_msg(contact: bool, stamp) -> JointState:
    """`/sim/armN/tip_contact`: the true contact flag, stamped."""
    touching = _bool(contact, "contact")
    return _labelled(("contact",), stamp, array.array("d", [1.0 if touching else 0.0]))


def contact_from_msg(msg: JointState) -> StampedFlag:
    arrays = _layout(msg, ("contact",), "contact")
    return StampedFlag(_flag(float(arrays.position[0]), "contact.position[contact]"),
                       arrays.stamp_ns)


def fusion_case_to_msg(case: "FusionCase | int", arms_used: Sequence[bool], stamp) -> JointState:
    """`/fulcrum/case`: the Fig. 3 case one-hot, then a used flag per arm (arm1, arm2, ...)."""
    active = _enum(FusionCase, case, "fusion_case")
    if isinstance(arms_used, (str, bytes)) or not isinstance(arms_used, Sequence | np.ndarray):
        raise ValueError("fusion_case.arms_used: expected one bool per arm")
    if len(arms_used) == 0:
        raise ValueError("fusion_case.arms_used: expected one bool per arm, got none")
    names = [*CASE_ABBREVS, *(f"arm{i}" for i in range(1, len(arms_used) + 1))]
    position = _one_hot(active, len(names))
    for i, used in enumerate(arms_used):
        position[_CASE_COUNT + i] = 1.0 if _bool(used, f"fusion_case.arms_used[{i}]") else 0.0
    return _labelled(names, stamp, position)


def fusion_case_from_msg(msg: JointState) -> FusionReport:
    n_arms = len(msg.name) - _CASE_COUNT
    if n_arms < 1:
        raise ValueError(f"fusion_case.name: expected {list(CASE_ABBREVS)} + arm1..armN, "
                         f"got {list(msg.name)}")
    names = [*CASE_ABBREVS, *(f"arm{i}" for i in range(1, n_arms + 1))]
    arrays = _layout(msg, names, "fusion_case")
    case = FusionCase(_hot_index(arrays.position[:_CASE_COUNT], "fusion_case.position[0:3]"))
    used = tuple(_flag(float(v), f"fusion_case.position[arm{i + 1}]")
                 for i, v in enumerate(arrays.position[_CASE_COUNT:]))
    return FusionReport(case, used, arrays.stamp_ns)


# ----------------------------------------------------------------------------- scalars, status


def gripper_command_to_msg(closure: float) -> Float64:
    """std_msgs/Float64 gripper command: 0 open ... 1 closed."""
    return Float64(data=_closure(closure))


def gripper_command_from_msg(msg: Float64) -> float:
    return _closure(msg.data)


def _closure(value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"gripper_command.data: expected a number, got {value!r}") from None
    if not isfinite(value):
        raise ValueError(f"gripper_command.data is {_kind(value)}")
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"gripper_command.data: {value} is outside [0, 1] (0 open, 1 closed)")
    return value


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
    _fill_header(msg.header, "", stamp, "diagnostics")
    for i, entry in enumerate(entries):
        name, level, message, values, hardware_id = DiagnosticEntry(*entry)
        level = _enum(DiagnosticLevel, level, f"diagnostics.status[{i}].level")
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
            status.name, _enum(DiagnosticLevel, level, f"diagnostics.status[{i}].level"),
            status.message, {kv.key: kv.value for kv in status.values}, status.hardware_id))
    return Diagnostics(entries, stamp_from_msg(msg.header.stamp, "diagnostics.header.stamp"))
