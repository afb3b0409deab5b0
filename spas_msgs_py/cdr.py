"""The contract's per-cycle messages straight between CDR bytes and numpy (the hot path's codec).

`convert` builds rosidl message objects, which rclpy then serialises; a node with a raw
subscription (`create_subscription(..., raw=True)`: the callback gets `bytes`) and a publisher
given `bytes` (`publish(data)`: sent as they are) skips both steps. This module mirrors convert's
API one for one: `X_to_cdr(same arguments) -> bytes` for each `convert.X_to_msg`, and
`X_from_cdr(data) -> the NamedTuple convert.X_from_msg returns`, with the same validation and the
same ValueError messages (NaN/Inf, shapes, rotations, quaternion norm, JointState array lengths,
empty arrays read as zeros; see the convert docstring, which also gives the JointState encodings
of tissue/observation, tissue/state, /fulcrum/case and /sim/armN/tip_contact). Stamps are
accepted as convert accepts them and decoded as integer nanoseconds.

The wire is unchanged: standard types, standard CDR, the same bags. Layout (XCDR1, little-endian,
as rmw_fastrtps writes it): a 4-byte encapsulation header `00 01 00 00`, then the fields in
declaration order, each primitive aligned to its size (float64 to 8) relative to the byte after
the header; a string is a uint32 length (NUL included), its UTF-8 bytes and a NUL; a sequence a
uint32 count then its elements. A Header is int32 sec, uint32 nanosec, string frame_id. The
message is zero-padded to a multiple of 4 bytes (rmw_fastrtps pads too, with whatever was in its
buffer: padding is never read). Bytes that end early, a count that runs past the end, an unknown
encapsulation or a string without its NUL raise ValueError naming the type ("WrenchStamped:
truncated CDR, 40 bytes < 64"); bytes after the last field are ignored, as CDR readers do.
"""

from collections.abc import Sequence
from functools import lru_cache
from struct import Struct

import numpy as np

from spas_msgs_py import checks, stamps
from spas_msgs_py.enums import (
    CASE_ABBREVS,
    OBSERVATION_ABBREVS,
    STATE_ABBREVS,
    FusionCase,
    Observation,
    TissueState,
)
from spas_msgs_py.rotations import homogeneous, matrix_quaternion, rotation_to_quaternion
from spas_msgs_py.values import (
    FusionReport,
    JointArrays,
    PositionEstimate,
    StampedFlag,
    StampedPose,
    StampedVector,
    StampedWrench,
    TissueEstimate,
    TissueObservation,
)

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR (XCDR1) little-endian, no options
_STAMP = Struct("<iI")
_U32 = Struct("<I")
_HEAD = Struct("<4siII")  # encapsulation, stamp sec, nanosec, frame_id length
_D1, _D3, _D6, _D7 = (Struct(f"<{n}d") for n in (1, 3, 6, 7))
_COVARIANCE = Struct("<36d")
_IDENTITY = (0.0, 0.0, 0.0, 1.0)
_NS = stamps.NS_PER_S
_CASE_COUNT = len(CASE_ABBREVS)


# ----------------------------------------------------------------------------- writing


def _pad(offset: int, size: int) -> bytes:
    """Zero bytes that align payload `offset` (bytes after the encapsulation) to `size`."""
    return bytes(-offset % size)


@lru_cache(maxsize=256)
def _header_tail(frame_id: str, align: int) -> bytes:
    """frame_id as a CDR string after the stamp, padded so the next field is `align`-aligned."""
    text = frame_id.encode()
    end = 12 + len(text) + 1  # payload offset after the string (stamp 8, length 4)
    return _U32.pack(len(text) + 1) + text + b"\0" + _pad(end, align)


def _header(frame_id: str, stamp, field: str, align: int) -> bytes:
    """Encapsulation + Header of a stamped message whose body starts `align`-aligned."""
    return (ENCAPSULATION + _STAMP.pack(*stamps.stamp_parts(stamp))
            + _header_tail(checks.check_frame_id(frame_id, field), align))


@lru_cache(maxsize=256)
def _names_block(names: tuple[str, ...]) -> bytes:
    """sequence<string> starting 4-aligned (every string is 4-aligned: offset-independent)."""
    out = bytearray(_U32.pack(len(names)))
    for name in names:
        text = name.encode()
        out += _pad(len(out), 4) + _U32.pack(len(text) + 1) + text + b"\0"
    return bytes(out + _pad(len(out), 4))


def _joint_state(names: tuple[str, ...], arrays, stamp, frame_id: str, field: str) -> bytes:
    """JointState of already checked names and three equally long float sequences."""
    out = bytearray(_header(frame_id, stamp, field, 4))
    out += _names_block(names)
    n = len(names)
    doubles = Struct(f"<{n}d")
    for values in arrays:
        out += _U32.pack(n)
        if n:
            out += _pad(len(out) - 4, 8)
            out += doubles.pack(*values)
    return bytes(out + _pad(len(out) - 4, 4))


# ----------------------------------------------------------------------------- reading


def _truncated(what: str, have: int, need: int) -> ValueError:
    return ValueError(f"{what}: truncated CDR, {have} bytes < {need}")


def _read_header(data: bytes, what: str) -> tuple[int, int, str, int]:
    """(sec, nanosec, frame_id, offset after the frame_id) of a stamped message."""
    if len(data) < _HEAD.size:
        raise _truncated(what, len(data), _HEAD.size)
    encapsulation, sec, nanosec, n = _HEAD.unpack_from(data)
    _check_encapsulation(encapsulation, what)
    return (sec, nanosec, *_read_string(data, _HEAD.size, n, what, "header.frame_id"))


def _check_encapsulation(encapsulation: bytes, what: str) -> None:
    if encapsulation[:2] != ENCAPSULATION[:2]:  # bytes 2-3 are options, unused in XCDR1
        raise ValueError(f"{what}: expected little-endian CDR (encapsulation 00 01), got "
                         f"{encapsulation[:2].hex(' ')}")


def _read_string(data: bytes, start: int, n: int, what: str, field: str) -> tuple[str, int]:
    """The string of length `n` (NUL included) whose bytes begin at data offset `start`."""
    end = start + n
    if n == 0 or end > len(data):
        if n == 0:
            raise ValueError(f"{what}: malformed CDR, {field} has length 0 (no NUL)")
        raise _truncated(what, len(data), end)
    if data[end - 1] != 0:
        raise ValueError(f"{what}: malformed CDR, {field} is not NUL-terminated")
    try:
        return data[start:end - 1].decode(), end
    except UnicodeDecodeError:
        raise ValueError(f"{what}: malformed CDR, {field} is not UTF-8") from None


def _aligned(offset: int, size: int) -> int:
    """Data offset `offset` moved to the next payload offset aligned to `size`."""
    return offset + (-(offset - 4) % size)


def _fixed(data: bytes, layout: Struct, what: str) -> tuple:
    """(sec, nanosec, frame_id, body values) of Header + one float64 block."""
    sec, nanosec, frame_id, end = _read_header(data, what)
    start = _aligned(end, 8)
    if start + layout.size > len(data):
        raise _truncated(what, len(data), start + layout.size)
    return sec, nanosec, frame_id, layout.unpack_from(data, start), start + layout.size


def _stamp_ns(sec: int, nanosec: int, field: str) -> int:
    if not 0 <= nanosec < _NS:
        raise ValueError(f"{field}.nanosec: {nanosec} is not in [0, 1e9)")
    return sec * _NS + nanosec


def stamp_from_cdr(data: bytes, what: str = "header") -> int:
    """Integer nanoseconds of the header stamp of any stamped message (also /clock's stamp),
    without decoding the rest: how a node reads the stamp of an input whose content is bad."""
    if len(data) < 12:
        raise _truncated(what, len(data), 12)
    _check_encapsulation(data[:4], what)
    return _stamp_ns(*_STAMP.unpack_from(data, 4), f"{what}.header.stamp")


# ----------------------------------------------------------------------------- clock, scalars


def clock_to_cdr(stamp) -> bytes:
    """rosgraph_msgs/Clock (/clock) of the simulated time."""
    return ENCAPSULATION + _STAMP.pack(*stamps.stamp_parts(stamp))


def clock_from_cdr(data: bytes) -> int:
    if len(data) < 12:
        raise _truncated("Clock", len(data), 12)
    _check_encapsulation(data[:4], "Clock")
    return _stamp_ns(*_STAMP.unpack_from(data, 4), "clock")


def gripper_command_to_cdr(closure: float) -> bytes:
    """std_msgs/Float64 gripper command: 0 open ... 1 closed."""
    return ENCAPSULATION + _D1.pack(checks.check_closure(closure))


def gripper_command_from_cdr(data: bytes) -> float:
    if len(data) < 12:
        raise _truncated("Float64", len(data), 12)
    _check_encapsulation(data[:4], "Float64")
    return checks.check_closure(_D1.unpack_from(data, 4)[0])


def estop_to_cdr(active: bool) -> bytes:
    """std_msgs/Bool on /estop: True while the protective stop holds."""
    if not isinstance(active, (bool, np.bool_)):
        raise ValueError(f"estop.data: expected a bool, got {active!r}")
    return ENCAPSULATION + (b"\x01\0\0\0" if active else bytes(4))


def estop_from_cdr(data: bytes) -> bool:
    if len(data) < 5:
        raise _truncated("Bool", len(data), 5)
    _check_encapsulation(data[:4], "Bool")
    return data[4] != 0


# ----------------------------------------------------------------------------- stamped geometry


def wrench_to_cdr(wrench, frame_id: str, stamp) -> bytes:
    """geometry_msgs/WrenchStamped of [Fx, Fy, Fz, Mx, My, Mz] (N, N*m) in `frame_id`."""
    values = checks.finite_vector(wrench, 6, "wrench", checks.WRENCH_FIELDS)
    return _header(frame_id, stamp, "wrench", 8) + _D6.pack(*values)


def wrench_from_cdr(data: bytes) -> StampedWrench:
    sec, nanosec, frame_id, values, _ = _fixed(data, _D6, "WrenchStamped")
    checks.require_finite(values, "wrench", checks.WRENCH_FIELDS)
    return StampedWrench(np.array(values), frame_id,
                         _stamp_ns(sec, nanosec, "wrench.header.stamp"))


def point_to_cdr(point, frame_id: str, stamp) -> bytes:
    """geometry_msgs/PointStamped of a 3-vector, m (fulcrum measurement, true fulcrum)."""
    values = checks.finite_vector(point, 3, "point", checks.XYZ_FIELDS)
    return _header(frame_id, stamp, "point", 8) + _D3.pack(*values)


def point_from_cdr(data: bytes) -> StampedVector:
    return _stamped_vector(data, "PointStamped", "point")


def vector_to_cdr(vector, frame_id: str, stamp) -> bytes:
    """geometry_msgs/Vector3Stamped of a 3-vector (true abdominal and tip forces, N)."""
    return (_header(frame_id, stamp, "vector", 8)
            + _D3.pack(*checks.finite_vector(vector, 3, "vector", checks.XYZ_FIELDS)))


def vector_from_cdr(data: bytes) -> StampedVector:
    return _stamped_vector(data, "Vector3Stamped", "vector")


def _stamped_vector(data: bytes, what: str, field: str) -> StampedVector:
    sec, nanosec, frame_id, values, _ = _fixed(data, _D3, what)
    checks.require_finite(values, field, checks.XYZ_FIELDS)
    return StampedVector(np.array(values), frame_id,
                         _stamp_ns(sec, nanosec, f"{field}.header.stamp"))


def _pose_values(T, field: str) -> tuple[float, ...]:
    """(x, y, z, qx, qy, qz, qw) of a checked 4x4 transform (as convert's poses carry them)."""
    a = checks.check_transform(T, field)
    return (*a[:3, 3].tolist(), *matrix_quaternion(a[:3, :3]))


def pose_stamped_to_cdr(T, frame_id: str, stamp) -> bytes:
    """geometry_msgs/PoseStamped (e.g. `trajectory/reference`, frame `fulcrum`)."""
    head = _header(frame_id, stamp, "pose", 8)
    return head + _D7.pack(*_pose_values(T, "pose"))


def pose_stamped_from_cdr(data: bytes) -> StampedPose:
    sec, nanosec, frame_id, values, _ = _fixed(data, _D7, "PoseStamped")
    checks.require_finite(values, "pose", checks.POSE_FIELDS)
    return StampedPose(homogeneous(values, "pose.orientation"), frame_id,
                       _stamp_ns(sec, nanosec, "pose.header.stamp"))


def pose_with_covariance_to_cdr(mean, covariance, frame_id: str, stamp,
                                rotation=None) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped of a position mean (m) and its 3x3 covariance
    (m^2); layout as convert.pose_with_covariance_to_msg."""
    field = "pose_with_covariance"
    x, y, z = checks.finite_vector(mean, 3, field + ".pose.position", checks.XYZ_FIELDS)
    C = checks.check_covariance(checks.finite_array(covariance, (3, 3), field + ".covariance"),
                                field + ".covariance")
    head = _header(frame_id, stamp, field, 8)
    q = _IDENTITY if rotation is None else rotation_to_quaternion(rotation, field + ".rotation")
    full = np.zeros(36)
    full[checks.POSITION_BLOCK] = C.ravel()
    return head + _D7.pack(x, y, z, *q) + full.astype("<f8").tobytes()


def pose_with_covariance_from_cdr(data: bytes) -> PositionEstimate:
    field = "pose_with_covariance"
    sec, nanosec, frame_id, values, end = _fixed(data, _D7, "PoseWithCovarianceStamped")
    if end + _COVARIANCE.size > len(data):
        raise _truncated("PoseWithCovarianceStamped", len(data), end + _COVARIANCE.size)
    checks.require_finite(values, field + ".pose", checks.POSE_FIELDS)
    T = homogeneous(values, field + ".pose.orientation")
    full = np.frombuffer(data, "<f8", 36, end)
    if not np.isfinite(full).all():
        i = int(np.argwhere(~np.isfinite(full))[0, 0])
        raise ValueError(f"{field}.covariance[{i}] is {checks.nonfinite_name(float(full[i]))}")
    C = checks.check_covariance(full[checks.POSITION_BLOCK].astype(np.float64).reshape(3, 3),
                      field + ".covariance")
    return PositionEstimate(T[:3, 3].copy(), C, T[:3, :3].copy(), frame_id,
                            _stamp_ns(sec, nanosec, field + ".header.stamp"))


# ----------------------------------------------------------------------------- joint states


def joint_state_to_cdr(names, position=None, velocity=None, effort=None, stamp=0,
                       frame_id: str = "") -> bytes:
    """sensor_msgs/JointState with every array filled (None -> zeros), one entry per name."""
    names = tuple(checks.check_names(names, "joint_state"))
    n = len(names)
    arrays = [(0.0,) * n if values is None else
              checks.finite_vector(values, n, f"joint_state.{label}", names, bracket=True)
              for label, values in (("position", position), ("velocity", velocity),
                                    ("effort", effort))]
    return _joint_state(names, arrays, stamp, frame_id, "joint_state")


def _read_joint_state(data: bytes, what: str):
    """(names, [position, velocity, effort] as float64 arrays, sec, nanosec), unchecked."""
    sec, nanosec, _frame_id, offset = _read_header(data, what)
    size = len(data)

    def count(offset: int) -> tuple[int, int]:
        offset = _aligned(offset, 4)
        if offset + 4 > size:
            raise _truncated(what, size, offset + 4)
        return _U32.unpack_from(data, offset)[0], offset + 4

    n, offset = count(offset)
    if offset + 8 * n > size:  # each name takes 8 bytes at least: no huge loop on garbage
        raise _truncated(what, size, offset + 8 * n)
    names = []
    for i in range(n):
        length, offset = count(offset)
        name, offset = _read_string(data, offset, length, what, f"name[{i}]")
        names.append(name)
    arrays = []
    for _ in range(3):  # position, velocity, effort
        m, offset = count(offset)
        if m:
            offset = _aligned(offset, 8)
            if offset + 8 * m > size:
                raise _truncated(what, size, offset + 8 * m)
        arrays.append(np.frombuffer(data, "<f8", m, offset).astype(np.float64) if m
                      else np.zeros(0))
        offset += 8 * m
    return tuple(names), arrays, sec, nanosec


def joint_state_from_cdr(data: bytes, expected_names=None,
                         field: str = "joint_state") -> JointArrays:
    """convert.joint_state_from_msg of CDR bytes (same arguments, result and errors)."""
    return _joint_arrays(_read_joint_state(data, _what(field)), expected_names, field)


def joint_command_from_cdr(data: bytes, expected_names) -> JointArrays:
    """A `joint_command` (joint_state_from_cdr with field "joint_command"), whose velocity must
    be given: an empty velocity array is a malformed command, not zero velocity."""
    raw = _read_joint_state(data, _what("joint_command"))
    arrays = _joint_arrays(raw, expected_names, "joint_command")
    if len(raw[1][1]) != len(raw[0]):
        raise ValueError(f"joint_command.velocity: {len(raw[1][1])} values for "
                         f"{len(raw[0])} names")
    return arrays


def _what(field: str) -> str:
    return "JointState" if field == "joint_state" else f"JointState ({field})"


def _joint_arrays(raw, expected_names, field: str) -> JointArrays:
    names, values, sec, nanosec = raw
    n = len(names)
    arrays = []
    for label, a in zip(("position", "velocity", "effort"), values):
        if len(a) == 0:
            arrays.append(np.zeros(n))
            continue
        if len(a) != n:
            raise ValueError(f"{field}.{label}: {len(a)} values for {n} names")
        if not np.isfinite(a).all():
            i = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise ValueError(f"{field}.{label}[{names[i]}] is {checks.nonfinite_name(float(a[i]))}")
        arrays.append(a)
    if expected_names is not None and names != tuple(expected_names):
        order = checks.name_order(names, expected_names, field)
        names = tuple(expected_names)
        arrays = [a[order] for a in arrays]
    return JointArrays(names, *arrays, _stamp_ns(sec, nanosec, field + ".header.stamp"))


def _layout(data: bytes, names: tuple[str, ...], field: str) -> JointArrays:
    """position, velocity, effort of a fixed-layout JointState, checked (as convert reads them)."""
    raw = _read_joint_state(data, _what(field))
    if raw[0] != tuple(names):
        raise ValueError(f"{field}.name: expected {list(names)}, got {list(raw[0])}")
    return _joint_arrays(raw, None, field)


def _one_hot(index: int, n: int) -> list[float]:
    values = [0.0] * n
    values[index] = 1.0
    return values


def tissue_observation_to_cdr(observation, stamp) -> bytes:
    """`tissue/observation`: the Table II symbol, one-hot over the 11 abbreviations."""
    symbol = checks.check_enum(Observation, observation, "tissue_observation")
    n = len(OBSERVATION_ABBREVS)
    return _joint_state(OBSERVATION_ABBREVS, (_one_hot(symbol, n), (0.0,) * n, (0.0,) * n),
                        stamp, "", "header")


def tissue_observation_from_cdr(data: bytes) -> TissueObservation:
    arrays = _layout(data, OBSERVATION_ABBREVS, "tissue_observation")
    index = checks.one_hot_index(arrays.position, "tissue_observation.position")
    return TissueObservation(Observation(index), arrays.stamp_ns)


def tissue_state_to_cdr(state, posteriors, stamp, contact=None) -> bytes:
    """`tissue/state`: posteriors, decoded state one-hot, contact flag (Table I)."""
    decoded = checks.check_enum(TissueState, state, "tissue_state")
    n = len(STATE_ABBREVS)
    p = checks.finite_vector(posteriors, n, "tissue_state.position", STATE_ABBREVS, bracket=True)
    checks.check_posteriors(p, "tissue_state.position")
    touching = (decoded.touching if contact is None
                else checks.check_bool(contact, "tissue_state.contact"))
    effort = [1.0 if touching else 0.0] + [0.0] * (n - 1)
    return _joint_state(STATE_ABBREVS, (p, _one_hot(decoded, n), effort), stamp, "", "header")


def tissue_state_from_cdr(data: bytes) -> TissueEstimate:
    position, velocity, effort, stamp_ns = _layout(data, STATE_ABBREVS, "tissue_state")[1:]
    checks.check_posteriors(position.tolist(), "tissue_state.position")
    state = TissueState(checks.one_hot_index(velocity, "tissue_state.velocity"))
    contact = checks.check_flag(float(effort[0]), "tissue_state.effort[0] (contact)")
    if effort[1:].any():
        raise ValueError(f"tissue_state.effort: expected [contact, 0, 0, 0], got {effort.tolist()}")
    return TissueEstimate(state, position, contact, stamp_ns)


def contact_to_cdr(contact: bool, stamp) -> bytes:
    """`/sim/armN/tip_contact`: the true contact flag, stamped."""
    touching = checks.check_bool(contact, "contact")
    return _joint_state(("contact",), ((1.0 if touching else 0.0,), (0.0,), (0.0,)), stamp, "",
                        "header")


def contact_from_cdr(data: bytes) -> StampedFlag:
    arrays = _layout(data, ("contact",), "contact")
    return StampedFlag(checks.check_flag(float(arrays.position[0]), "contact.position[contact]"),
                       arrays.stamp_ns)


def fusion_case_to_cdr(case, arms_used, stamp) -> bytes:
    """`/fulcrum/case`: the Fig. 3 case one-hot, then a used flag per arm (arm1, arm2, ...)."""
    active = checks.check_enum(FusionCase, case, "fusion_case")
    if isinstance(arms_used, (str, bytes)) or not isinstance(arms_used, Sequence | np.ndarray):
        raise ValueError("fusion_case.arms_used: expected one bool per arm")
    if len(arms_used) == 0:
        raise ValueError("fusion_case.arms_used: expected one bool per arm, got none")
    names = _case_names(len(arms_used))
    position = _one_hot(active, len(names))
    for i, used in enumerate(arms_used):
        position[_CASE_COUNT + i] = (1.0 if checks.check_bool(used, f"fusion_case.arms_used[{i}]")
                                     else 0.0)
    zeros = (0.0,) * len(names)
    return _joint_state(names, (position, zeros, zeros), stamp, "", "header")


@lru_cache(maxsize=64)
def _case_names(n_arms: int) -> tuple[str, ...]:
    return (*CASE_ABBREVS, *(f"arm{i}" for i in range(1, n_arms + 1)))


def fusion_case_from_cdr(data: bytes) -> FusionReport:
    raw = _read_joint_state(data, _what("fusion_case"))
    n_arms = len(raw[0]) - _CASE_COUNT
    if n_arms < 1:
        raise ValueError(f"fusion_case.name: expected {list(CASE_ABBREVS)} + arm1..armN, "
                         f"got {list(raw[0])}")
    if raw[0] != _case_names(n_arms):
        raise ValueError(f"fusion_case.name: expected {list(_case_names(n_arms))}, "
                         f"got {list(raw[0])}")
    arrays = _joint_arrays(raw, None, "fusion_case")
    case = FusionCase(checks.one_hot_index(arrays.position[:_CASE_COUNT],
                                           "fusion_case.position[0:3]"))
    used = tuple(checks.check_flag(float(v), f"fusion_case.position[arm{i + 1}]")
                 for i, v in enumerate(arrays.position[_CASE_COUNT:]))
    return FusionReport(case, used, arrays.stamp_ns)
