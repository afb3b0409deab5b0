"""spas_msgs_py.cdr writes the bytes rclpy serialises and reads what convert reads, for every
per-cycle type of the contract (random values, fixed seeds), and refuses bad bytes with a
ValueError naming the type.

rmw_fastrtps leaves CDR alignment padding uninitialised (seen: b"osi", b"c.so" between fields),
so the byte comparison is against rclpy's bytes with their padding zeroed by rosbags (an
independent CDR implementation, the one the bags are written with): every byte a field occupies
must be rclpy's, every padding byte zero."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.time import Time as RclpyTime
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from spas_msgs_py import cdr, convert, rotations
from spas_msgs_py.msg_types import type_name

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
SEEDS = range(8)
FRAMES = ["", "a", "ab", "abc", "world", "arm1_ft_sensor", "arm12_ft_sensor", "fulcrum_x"]
CDR_TYPE = {  # the name an error about malformed bytes of each decoder starts with
    "wrench": "WrenchStamped", "point": "PointStamped", "vector": "Vector3Stamped",
    "pose_stamped": "PoseStamped", "pose_with_covariance": "PoseWithCovarianceStamped",
    "joint_state": "JointState", "tissue_observation": "JointState",
    "tissue_state": "JointState", "contact": "JointState", "fusion_case": "JointState",
    "clock": "Clock", "gripper_command": "Float64", "estop": "Bool",
}


def rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return rotations.quaternion_to_rotation(*(q / np.linalg.norm(q)))


def pose(rng) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation(rng), rng.normal(scale=0.3, size=3)
    return T


def stamp(rng) -> int:
    return int(rng.integers(0, 2**31 - 1)) * 10**9 + int(rng.integers(0, 10**9))


def cases(seed: int) -> list[tuple[str, tuple]]:
    """(conversion name, arguments) of every per-cycle type, random values."""
    rng = np.random.default_rng(seed)
    frame = FRAMES[seed % len(FRAMES)]
    A = rng.normal(size=(3, 3))
    out = [
        ("wrench", (rng.normal(size=6) * 10, frame, stamp(rng))),
        ("point", (rng.normal(size=3), frame, stamp(rng))),
        ("vector", (rng.normal(size=3), frame, stamp(rng))),
        ("pose_stamped", (pose(rng), frame, stamp(rng))),
        ("pose_with_covariance", (rng.normal(size=3), A @ A.T * 1e-6, frame, stamp(rng))),
        ("pose_with_covariance", (rng.normal(size=3), A @ A.T, frame, stamp(rng),
                                  rotation(rng))),
        ("tissue_observation", (int(rng.integers(0, 11)), stamp(rng))),
        ("tissue_state", (int(rng.integers(0, 4)), rng.dirichlet(np.ones(4)), stamp(rng))),
        ("tissue_state", (1, [0.25] * 4, stamp(rng), bool(rng.integers(0, 2)))),
        ("contact", (bool(rng.integers(0, 2)), stamp(rng))),
        ("fusion_case", (int(rng.integers(0, 3)),
                         [bool(b) for b in rng.integers(0, 2, size=1 + seed % 4)], stamp(rng))),
        ("clock", (stamp(rng),)),
        ("gripper_command", (float(rng.uniform()),)),
        ("estop", (bool(rng.integers(0, 2)),)),
    ]
    for n in (6, 7, 11):
        names = [f"arm{seed + 1}_joint{i}" * (1 + i % 3) for i in range(n)]
        out.append(("joint_state", (names, rng.normal(size=n), rng.normal(size=n),
                                    rng.normal(size=n), stamp(rng), frame)))
        out.append(("joint_state", (names[:6], None, rng.normal(size=6), None, stamp(rng))))
    return out


def to_msg(name: str, args):
    return getattr(convert, f"{name}_to_msg")(*args)


def to_cdr(name: str, args) -> bytes:
    return getattr(cdr, f"{name}_to_cdr")(*args)


def from_msg(name: str, msg):
    return getattr(convert, f"{name}_from_msg")(msg)


def from_cdr(name: str, data: bytes):
    return getattr(cdr, f"{name}_from_cdr")(data)


def zero_padded(data: bytes, cls) -> bytes:
    """`data` with its alignment padding zeroed (rosbags reads it and writes it again)."""
    name = type_name(cls)
    out = bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, name), name))
    return out + bytes(-len(out) % 4)  # rmw_fastrtps pads the message to 4 bytes, rosbags not


def assert_identical(a, b) -> None:
    """Two decoded results equal field by field, arrays bit for bit."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    elif isinstance(a, tuple) and not isinstance(a, str):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            assert_identical(x, y)
    else:
        assert type(a) is type(b) and a == b


def all_cases():
    return [(seed, i) for seed in SEEDS for i in range(len(cases(seed)))]


@pytest.mark.parametrize("seed, index", all_cases())
def test_the_codec_writes_the_bytes_rclpy_serialises(seed, index):
    name, args = cases(seed)[index]
    msg = to_msg(name, args)
    ours, theirs = to_cdr(name, args), serialize_message(msg)
    assert len(ours) == len(theirs)
    assert ours == zero_padded(theirs, type(msg))
    assert ours[:4] == b"\x00\x01\x00\x00"
    assert deserialize_message(ours, type(msg)) == msg


@pytest.mark.parametrize("seed, index", all_cases())
def test_decoding_gives_what_convert_reads(seed, index):
    name, args = cases(seed)[index]
    msg = to_msg(name, args)
    expected = from_msg(name, msg)
    assert_identical(from_cdr(name, serialize_message(msg)), expected)  # padding not zero
    ours = to_cdr(name, args)
    assert_identical(from_cdr(name, ours), expected)
    assert_identical(from_msg(name, deserialize_message(ours, type(msg))), expected)


def test_joint_state_reorders_to_the_expected_names_like_convert():
    names = [f"arm1_joint{i}" for i in range(1, 7)]
    msg = convert.joint_state_to_msg(names[::-1], velocity=np.arange(6.0), stamp=15_000_000)
    for expected in (names, names[::-1]):
        assert_identical(cdr.joint_state_from_cdr(serialize_message(msg), expected,
                                                  "joint_command"),
                         convert.joint_state_from_msg(msg, expected, "joint_command"))
    with pytest.raises(ValueError, match=r"joint_command.name: missing \['arm1_joint6'\]"):
        cdr.joint_state_from_cdr(serialize_message(convert.joint_state_to_msg(names[:5])),
                                 names, "joint_command")


def test_a_joint_command_must_give_its_velocities():
    names = [f"arm1_joint{i}" for i in range(1, 7)]
    cmd = cdr.joint_command_from_cdr(cdr.joint_state_to_cdr(names, velocity=np.ones(6)), names)
    assert cmd.velocity.tolist() == [1.0] * 6
    empty = JointState(name=names, position=[0.0] * 6)
    with pytest.raises(ValueError, match="joint_command.velocity: 0 values for 6 names"):
        cdr.joint_command_from_cdr(serialize_message(empty), names)


def test_stamps_are_taken_as_convert_takes_them():
    ns = 12 * 10**9 + 345_678_901
    for given in (ns, Time(sec=12, nanosec=345_678_901), RclpyTime(nanoseconds=ns)):
        data = cdr.wrench_to_cdr(np.zeros(6), "arm1_ft_sensor", given)
        msg = convert.wrench_to_msg(np.zeros(6), "arm1_ft_sensor", given)
        assert data == zero_padded(serialize_message(msg), type(msg))
        assert cdr.wrench_from_cdr(data).stamp_ns == ns
        assert cdr.stamp_from_cdr(data) == ns
    for bad in (1.5, True, -1, "0"):
        with pytest.raises(ValueError) as ours:
            cdr.clock_to_cdr(bad)
        with pytest.raises(ValueError) as theirs:
            convert.clock_to_msg(bad)
        assert str(ours.value) == str(theirs.value)


def same_error(encode_ours, encode_theirs) -> str:
    with pytest.raises(ValueError) as theirs:
        encode_theirs()
    with pytest.raises(ValueError) as ours:
        encode_ours()
    assert str(ours.value) == str(theirs.value)
    return str(ours.value)


@pytest.mark.parametrize("name, args, message", [
    ("wrench", ([1, 2, np.nan, 0, 0, 0], "f", 0), "wrench.force.z is NaN"),
    ("wrench", ([1, 2, 3], "f", 0), "wrench: expected a 6-vector, got (3,)"),
    ("wrench", (np.zeros(6), "/f", 0), "no leading slash"),
    ("point", ([0, np.inf, 0], "world", 0), "point.y is Inf"),
    ("vector", ([0, 0, -np.inf], "world", 0), "vector.z is -Inf"),
    ("pose_stamped", (np.diag([1.0, 1.0, 1.001, 1.0]), "fulcrum", 0), "not orthonormal"),
    ("pose_stamped", (np.diag([1.0, 1.0, -1.0, 1.0]), "fulcrum", 0), "reflection"),
    ("pose_stamped", (np.eye(4)[:3], "fulcrum", 0), "expected 4x4, got (3, 4)"),
    ("pose_with_covariance", ([0, 0, 0], [[1, 2, 0], [0, 1, 0], [0, 0, 1]], "world", 0),
     "not symmetric"),
    ("pose_with_covariance", ([0, 0, 0], np.diag([1, -1, 1]), "world", 0), "negative variance"),
    ("joint_state", (["a", "b"], [0.0, np.nan]), "joint_state.position[b] is NaN"),
    ("joint_state", (["a", "a"],), "duplicate names"),
    ("joint_state", (["a"], [0.0, 1.0]), "expected a 1-vector, got (2,)"),
    ("tissue_state", (0, [0.5, 0.5, 0.5, 0.5], 0), "must sum to 1"),
    ("tissue_observation", (11, 0), "not a valid Observation"),
    ("fusion_case", (0, [], 0), "got none"),
    ("gripper_command", (1.5,), "outside [0, 1]"),
    ("estop", (1,), "expected a bool"),
])
def test_encoding_refuses_what_convert_refuses_with_the_same_message(name, args, message):
    text = same_error(lambda: to_cdr(name, args), lambda: to_msg(name, args))
    assert message in text


def bad_messages():
    """(decoder name, a message convert.X_from_msg refuses): NaN, norms, lengths, layouts."""
    out = []
    w = convert.wrench_to_msg(np.zeros(6), "arm1_ft_sensor", 0)
    w.wrench.torque.y = float("nan")
    out.append(("wrench", w))
    p = convert.pose_stamped_to_msg(np.eye(4), "fulcrum", 0)
    p.pose.orientation.w = 1.01  # norm off by more than 1e-3
    out.append(("pose_stamped", p))
    p = convert.pose_stamped_to_msg(np.eye(4), "fulcrum", 0)
    p.pose.position.x = float("inf")
    out.append(("pose_stamped", p))
    e = convert.pose_with_covariance_to_msg(np.zeros(3), np.eye(3), "world", 0)
    e.pose.covariance[20] = float("nan")
    out.append(("pose_with_covariance", e))
    e = convert.pose_with_covariance_to_msg(np.zeros(3), np.eye(3), "world", 0)
    e.pose.covariance[1] = 0.5
    out.append(("pose_with_covariance", e))
    j = convert.joint_state_to_msg(["a", "b", "c"], [0, 1, 2])
    j.velocity = [0.0, 1.0]
    out.append(("joint_state", j))
    j = convert.joint_state_to_msg(["a", "b", "c"], [0, 1, 2])
    j.effort[2] = float("-inf")
    out.append(("joint_state", j))
    j = convert.joint_state_to_msg(["a", "b"])
    j.header.stamp.nanosec = 10**9
    out.append(("joint_state", j))
    s = convert.tissue_state_to_msg(0, [1, 0, 0, 0], 0)
    s.velocity[1] = 1.0  # two states decoded
    out.append(("tissue_state", s))
    s = convert.tissue_state_to_msg(0, [1, 0, 0, 0], 0)
    s.name[0] = "XX"
    out.append(("tissue_state", s))
    s = convert.tissue_observation_to_msg(3, 0)
    s.position[3] = 0.5
    out.append(("tissue_observation", s))
    f = convert.fusion_case_to_msg(0, [True, True], 0)
    f.position[3] = 0.5
    out.append(("fusion_case", f))
    out.append(("fusion_case", convert.joint_state_to_msg(["fuse_all", "fuse_free"])))
    out.append(("contact", convert.joint_state_to_msg(["contact", "x"])))
    g = convert.gripper_command_to_msg(0.0)
    g.data = float("nan")
    out.append(("gripper_command", g))
    k = convert.clock_to_msg(0)
    k.clock.nanosec = 2 * 10**9
    out.append(("clock", k))
    return out


@pytest.mark.parametrize("name, msg", bad_messages())
def test_decoding_refuses_what_convert_refuses_with_the_same_message(name, msg):
    same_error(lambda: from_cdr(name, serialize_message(msg)), lambda: from_msg(name, msg))


def test_empty_joint_state_arrays_read_as_zeros():
    msg = JointState(name=["a", "b"], position=[1.0, 2.0])
    msg.header.stamp.sec = 3
    js = cdr.joint_state_from_cdr(serialize_message(msg))
    assert_identical(js, convert.joint_state_from_msg(msg))
    assert js.velocity.tolist() == [0.0, 0.0] and js.stamp_ns == 3 * 10**9


@pytest.mark.parametrize("seed, index", all_cases())
def test_truncated_bytes_raise_a_value_error_naming_the_type(seed, index):
    name, args = cases(seed)[index]
    data = to_cdr(name, args)
    end = 5 if name == "estop" else len(data)  # a Bool's last 3 bytes are padding
    for n in range(end):
        with pytest.raises(ValueError, match=f"^{CDR_TYPE[name]}.*truncated CDR, {n} bytes < "):
            from_cdr(name, data[:n])


def test_garbled_bytes_raise_value_errors_and_nothing_else():
    rng = np.random.default_rng(0)
    for seed in range(2):
        for name, args in cases(seed):
            data = to_cdr(name, args)
            for _ in range(200):
                garbled = bytearray(data)
                for i in rng.integers(0, len(data), size=rng.integers(1, 4)):
                    garbled[i] = int(rng.integers(0, 256))
                try:
                    from_cdr(name, bytes(garbled))
                except ValueError:
                    pass  # anything else (struct.error, IndexError, MemoryError) fails here


def test_malformed_bytes_are_named():
    data = cdr.wrench_to_cdr(np.zeros(6), "arm1_ft_sensor", 0)
    with pytest.raises(ValueError, match="WrenchStamped: expected little-endian CDR"):
        cdr.wrench_from_cdr(b"\x00\x00" + data[2:])
    nul = data.index(b"arm1_ft_sensor") + len("arm1_ft_sensor")
    with pytest.raises(ValueError, match="WrenchStamped: malformed CDR, header.frame_id is not "
                                         "NUL-terminated"):
        cdr.wrench_from_cdr(data[:nul] + b"x" + data[nul + 1:])
    js = bytearray(cdr.joint_state_to_cdr(["a", "b"], stamp=1))
    js[20:24] = (10**9).to_bytes(4, "little")  # the name count
    with pytest.raises(ValueError, match="JointState: truncated CDR"):
        cdr.joint_state_from_cdr(bytes(js))
    with pytest.raises(ValueError, match=r"JointState \(tissue_state\): truncated CDR, 12 "):
        cdr.tissue_state_from_cdr(cdr.clock_to_cdr(0))  # a Clock on the wrong topic
    with pytest.raises(ValueError, match="frame_id has length 0"):
        cdr.tissue_state_from_cdr(cdr.clock_to_cdr(0) + bytes(4))


def test_bytes_after_the_last_field_are_ignored():
    data = cdr.point_to_cdr([1.0, 2.0, 3.0], "world", 5)
    assert_identical(cdr.point_from_cdr(data + b"\x01\x02\x03\x04"), cdr.point_from_cdr(data))
