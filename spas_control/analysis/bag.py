"""Read a rosbag2 bag (the recorder's MCAP, or any rosbag2 bag of the contract's topics) into
per-topic numpy arrays, decoded with rosbags' ROS2_JAZZY type store (no rclpy needed).

`read_bag(path)` returns a `Bag`: `bag.topics[name]` is a `TopicData` with
- `stamp_ns` (int64, n): the sample stamp of each message (header stamp; `/clock` its value;
  types without a header, or a goal's zero header stamp ("start on receipt",
  `topics.RECEIPT_STAMP_TYPES`): the bag timestamp, which the recorder sets to the simulated
  time of receipt),
- `log_ns` (int64, n): the bag timestamps,
- `values`: the decoded fields as arrays, by type (SI units, `world` unless the topic says
  otherwise; the per-type layout is `FIELDS` below),
- `messages`: the decoded rosbags objects, kept only for event types (diagnostics, goals).

Per-sample streams are sorted by stamp and keep the FIRST message of each stamp: in lockstep the
bridge re-sends an unanswered sample with the same stamp (docs/CONVENTIONS.md, cycle protocol),
and a node may answer it again; counting those twice would bias every mean. Event topics
(/diagnostics, goals, gripper commands, /estop) keep every message, in bag order.

The run's scenario (the launcher's scenario YAML) is found, in order: `scenario=` given by the
caller; the bag metadata's custom_data `spas.scenario` (written by the recorder); the file
`scenario.yaml` in the bag directory; `scenario.yaml` in its parent (the launcher's run dir).

Values with no standard stamped type are JointStates with fixed names (spas_msgs_py.convert):
tissue state (position = posteriors, velocity = decoded one-hot, effort[0] = contact), tissue
observation (position one-hot over Table II), fusion case, true tip contact (position[0]).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spas_msgs_py import topics

RECORDER_NAMESPACE = "/recorder"
LATENCY_NAME = "latency"


def command_latency_topic(arm: int | str) -> str:
    """`/recorder/armN/command_latency`: the recorder's own channel, in the bag only (never on the
    graph): per first command of each sample, the sample -> command latency (see the recorder).
    sensor_msgs/JointState stamped t_k, name [latency], position [s], velocity and effort [0]."""
    return f"{RECORDER_NAMESPACE}/{topics.arm_name(arm)}/command_latency"


SCENARIO_FILE_NAME = "scenario.yaml"
NS_PER_S = 1_000_000_000

#: Types whose messages are events, not one per sample: every message is kept.
EVENT_TYPES = {
    topics.DIAGNOSTICS_TYPE,
    topics.TRAJECTORY_TYPE,
    topics.FLOAT64_TYPE,
    topics.BOOL_TYPE,
}

#: `TopicData.values` keys per type (shapes for n messages).
FIELDS = {
    topics.WRENCH_TYPE: {"wrench": "(n, 6) [Fx, Fy, Fz, Mx, My, Mz], N and N*m"},
    topics.VECTOR_TYPE: {"vector": "(n, 3)"},
    topics.POINT_TYPE: {"point": "(n, 3) m"},
    topics.POSE_TYPE: {"position": "(n, 3) m", "quaternion": "(n, 4) x, y, z, w"},
    topics.POSE_COVARIANCE_TYPE: {"position": "(n, 3) m",
                                  "covariance": "(n, 3, 3) m^2, position block"},
    topics.JOINT_STATE_TYPE: {"position": "(n, k)", "velocity": "(n, k)", "effort": "(n, k)"},
    topics.FLOAT64_TYPE: {"data": "(n,)"},
    topics.BOOL_TYPE: {"data": "(n,) bool"},
    topics.TRAJECTORY_TYPE: {"start_ns": "(n,) goal start (stamp, or receipt if 0)",
                             "end_ns": "(n,) start + last point's time_from_start"},
    topics.CLOCK_TYPE: {},
    topics.DIAGNOSTICS_TYPE: {},
}


@dataclass
class TopicData:
    """One topic of a bag as arrays (module docstring)."""

    name: str
    type: str
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    values: dict[str, np.ndarray] = field(default_factory=dict)
    names: tuple[str, ...] = ()  # JointState: the joint (or label) names of every message
    messages: list | None = None
    problem: str | None = None  # why `values` is empty (e.g. a JointState whose names vary)

    def __len__(self) -> int:
        return len(self.stamp_ns)

    @property
    def t_s(self) -> np.ndarray:
        """Stamps in seconds (float, for plots; compare stamps as the integer `stamp_ns`)."""
        return self.stamp_ns / NS_PER_S


@dataclass
class Bag:
    """A bag read into arrays."""

    path: Path
    topics: dict[str, TopicData]
    custom_data: dict[str, str]
    scenario: dict | None
    scenario_source: str | None
    truncated: str | None = None  # "bag truncated: read N messages up to T s; ..." or None

    def get(self, name: str) -> TopicData | None:
        """The topic's data, or None if the bag has no (decodable) message on it."""
        data = self.topics.get(name)
        return data if data is not None and len(data) and data.problem is None else None

    @property
    def problems(self) -> list[str]:
        """"topic: reason" for each topic that could not be read into arrays."""
        return [f"{d.name}: {d.problem}" for d in self.topics.values() if d.problem]

    @property
    def arms(self) -> list[int]:
        """Arm indices with any topic in the bag (from /armN/... and /sim/armN/... names)."""
        found = set()
        for name in self.topics:
            spec = topics.find_topic(name)
            if spec is not None and ("/arm" in name):
                found.add(topics.arm_index(name.split("/")[2 if name.startswith("/sim/") else 1]))
        return sorted(found)

    @property
    def mode(self) -> str | None:
        """"lockstep" | "realtime": the recorder's, else the scenario's, else None."""
        if "spas.mode" in self.custom_data:
            return self.custom_data["spas.mode"]
        section = (self.scenario or {}).get("scenario") or {}
        return section.get("mode")

    @property
    def scenario_name(self) -> str | None:
        section = (self.scenario or {}).get("scenario") or {}
        name = section.get("name")
        return str(name) if name is not None else None


# ----------------------------------------------------------------------------- decoding


def _stamp(header_stamp) -> int:
    return int(header_stamp.sec) * NS_PER_S + int(header_stamp.nanosec)


def _xyz(v) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


def _decode_rows(type_name: str, msgs: list) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """The `values` arrays of one topic's decoded messages (FIELDS)."""
    n = len(msgs)
    if type_name == topics.WRENCH_TYPE:
        rows = [(*_xyz(m.wrench.force), *_xyz(m.wrench.torque)) for m in msgs]
        return {"wrench": np.array(rows, dtype=float).reshape(n, 6)}, ()
    if type_name == topics.VECTOR_TYPE:
        return {"vector": np.array([_xyz(m.vector) for m in msgs], float).reshape(n, 3)}, ()
    if type_name == topics.POINT_TYPE:
        return {"point": np.array([_xyz(m.point) for m in msgs], float).reshape(n, 3)}, ()
    if type_name == topics.POSE_TYPE:
        p = np.array([_xyz(m.pose.position) for m in msgs], float).reshape(n, 3)
        q = np.array([(*_xyz(m.pose.orientation), m.pose.orientation.w) for m in msgs],
                     float).reshape(n, 4)
        return {"position": p, "quaternion": q}, ()
    if type_name == topics.POSE_COVARIANCE_TYPE:
        p = np.array([_xyz(m.pose.pose.position) for m in msgs], float).reshape(n, 3)
        full = np.array([m.pose.covariance for m in msgs], float).reshape(n, 6, 6)
        return {"position": p, "covariance": full[:, :3, :3].copy()}, ()
    if type_name == topics.JOINT_STATE_TYPE:
        return _joint_rows(msgs)
    if type_name in (topics.FLOAT64_TYPE, topics.BOOL_TYPE):
        dtype = float if type_name == topics.FLOAT64_TYPE else bool
        return {"data": np.array([m.data for m in msgs], dtype=dtype)}, ()
    if type_name == topics.TRAJECTORY_TYPE:
        return {}, ()  # filled by the caller, which knows the receipt times
    return {}, ()


def _joint_rows(msgs: list) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    if not msgs:
        return {"position": np.zeros((0, 0)), "velocity": np.zeros((0, 0)),
                "effort": np.zeros((0, 0))}, ()
    names = tuple(msgs[0].name)
    k = len(names)
    out = {}
    for key in ("position", "velocity", "effort"):
        rows = np.zeros((len(msgs), k))
        for i, m in enumerate(msgs):
            values = getattr(m, key)
            if len(values) == k:
                rows[i] = values
            elif len(values) != 0:  # an empty array reads as zeros (convert's rule)
                raise ValueError(f"{key}: message {i} has {len(values)} values for {k} names")
        out[key] = rows
    for i, m in enumerate(msgs):
        if tuple(m.name) != names:
            raise ValueError(f"name: message {i} names {list(m.name)}, the first {list(names)}")
    return out, names


def _topic_data(name: str, type_name: str, log_ns: list[int], msgs: list) -> TopicData:
    has_header = bool(msgs) and hasattr(msgs[0], "header")
    log = np.asarray(log_ns, dtype=np.int64)
    if type_name == topics.CLOCK_TYPE:
        stamps = np.array([_stamp(m.clock) for m in msgs], dtype=np.int64)
    elif has_header:
        stamps = np.array([_stamp(m.header.stamp) for m in msgs], dtype=np.int64)
        if type_name in topics.RECEIPT_STAMP_TYPES:
            stamps = np.where(stamps == 0, log, stamps)  # a goal's zero stamp: on receipt
    else:
        stamps = log.copy()
    event = type_name in EVENT_TYPES
    if not event and len(stamps):
        order = np.argsort(stamps, kind="stable")
        stamps, first = np.unique(stamps[order], return_index=True)
        keep = order[first]
        log = log[keep]
        msgs = [msgs[i] for i in keep]
    problem = None
    try:
        values, names = _decode_rows(type_name, msgs)
    except ValueError as exc:  # not the contract's fixed layout: keep the messages only
        values, names, problem = {}, (), str(exc)
    if type_name == topics.TRAJECTORY_TYPE:
        ends = [s + (_duration_ns(m.points[-1].time_from_start) if m.points else 0)
                for s, m in zip(stamps.tolist(), msgs)]
        values = {"start_ns": stamps.copy(), "end_ns": np.array(ends, dtype=np.int64)}
    keep = event or type_name not in FIELDS or problem is not None
    return TopicData(name, type_name, stamps, log, values, names, msgs if keep else None, problem)


def _duration_ns(d) -> int:
    return int(d.sec) * NS_PER_S + int(d.nanosec)


# ----------------------------------------------------------------------------- bags


def _custom_data(path: Path) -> dict[str, str]:
    import yaml

    meta = path / "metadata.yaml"
    if not meta.is_file():
        return {}
    try:
        data = yaml.safe_load(meta.read_text())
    except (yaml.YAMLError, UnicodeDecodeError):
        return {}  # unreadable metadata: the messages still are (read_raw_messages)
    info = (data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None) or {}
    custom = info.get("custom_data") if isinstance(info, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


def load_scenario(path: str | Path) -> dict:
    """A scenario YAML file as a dict (ValueError naming the file if it is not a mapping)."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except IsADirectoryError:
        raise ValueError(f"scenario {path}: is a directory, not a YAML file") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ValueError(f"scenario {path}: not YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise ValueError(f"scenario {path}: expected a YAML mapping, got {type(data).__name__}")
    return data


def _find_scenario(path: Path, custom: dict[str, str], scenario) -> tuple[dict | None, str | None]:
    import yaml

    if isinstance(scenario, dict):
        return scenario, "given"
    if scenario is not None:
        return load_scenario(scenario), str(scenario)
    text = custom.get("spas.scenario")
    if text:
        data = yaml.safe_load(text)
        if isinstance(data, dict):
            return data, f"{path}/metadata.yaml (custom_data spas.scenario)"
    for candidate in (path / SCENARIO_FILE_NAME, path.parent / SCENARIO_FILE_NAME):
        if candidate.is_file():
            return load_scenario(candidate), str(candidate)
    return None, None


# ----------------------------------------------------------------------------- raw reading

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_FOOTER, _OP_CHUNK, _OP_DATA_END = 0x02, 0x06, 0x0F
_RECORD_HEAD = 9  # opcode u8 + length u64


@dataclass
class RawConnection:
    """A topic of a bag: its type ("pkg/msg/Type") and message definition (ros2msg text)."""

    topic: str
    msgtype: str
    msgdef: str


@dataclass
class RawBag:
    """A bag's messages undecoded: `messages` [(topic, bag timestamp ns, CDR bytes)] in file
    order; `truncated` the warning for an MCAP whose end is missing (None when complete)."""

    connections: dict[str, RawConnection]
    messages: list[tuple[str, int, bytes]]
    truncated: str | None = None


def _mcap_files(path: Path) -> list[Path]:
    if path.is_dir():
        return sorted(path.glob("*.mcap"))
    return [path] if path.suffix == ".mcap" else []


def _complete_records(buf: bytes, start: int, stop_at_data_end: bool) -> tuple[int, bool, int]:
    """(end of the last complete MCAP record from `start`, whether the data section's end
    (DataEnd/Footer) was reached, offset of a cut record or -1)."""
    pos = start
    while pos + _RECORD_HEAD <= len(buf):
        opcode = buf[pos]
        end = pos + _RECORD_HEAD + int.from_bytes(buf[pos + 1:pos + _RECORD_HEAD], "little")
        if end > len(buf):
            return pos, False, pos
        if stop_at_data_end and opcode in (_OP_DATA_END, _OP_FOOTER):
            return pos, True, -1
        pos = end
    return pos, False, (pos if pos < len(buf) else -1)


def _parse_records(buf: bytes) -> list:
    """The MCAP records of `buf` (complete records, no magic), chunks broken up."""
    import io

    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader

    out = []
    try:
        for record in StreamReader(io.BytesIO(buf), skip_magic=True,
                                   validate_crcs=True).records:
            out.append(record)
    except EndOfFile:  # no footer: the records end with the buffer
        pass
    return out


def _partial_chunk_records(buf: bytes, pos: int) -> list:
    """The complete records at the start of a chunk cut short at `pos` (uncompressed chunks
    only: a compressed one cannot be read in part)."""
    head = pos + _RECORD_HEAD + 8 + 8 + 8 + 4  # start, end times, uncompressed size and crc
    if head + 4 > len(buf):
        return []
    n = int.from_bytes(buf[head:head + 4], "little")
    compression = buf[head + 4:head + 4 + n]
    records_at = head + 4 + n + 8
    if compression != b"" or records_at > len(buf):
        return []
    inner = buf[records_at:]
    end, _done, _cut = _complete_records(inner, 0, stop_at_data_end=False)
    return _parse_records(inner[:end])


def read_mcap_tolerant(path: str | Path) -> tuple[list, bool]:
    """(MCAP records of the file's data section, complete) read front to back without the
    summary, so a file cut short (a recorder killed mid-run) gives every record written in
    full, including those at the start of a cut uncompressed chunk. ValueError when the file
    is not MCAP at all."""
    path = Path(path)
    buf = path.read_bytes()
    if not buf.startswith(MCAP_MAGIC):
        what = ("an empty file, not a bag" if not buf
                else "not an MCAP file (no MCAP magic at its start)")
        raise ValueError(f"{path}: {what}")
    end, complete, cut = _complete_records(buf, len(MCAP_MAGIC), stop_at_data_end=True)
    records = _parse_records(buf[len(MCAP_MAGIC):end])
    if cut >= 0 and buf[cut] == _OP_CHUNK:
        records += _partial_chunk_records(buf, cut)
    return records, complete


def _read_mcap_without_summary(path: Path, files: list[Path], wanted) -> RawBag:
    from mcap.records import Channel, Message, Schema

    connections: dict[str, RawConnection] = {}
    messages: list[tuple[str, int, bytes]] = []
    truncated_files = []
    for f in files:
        records, complete = read_mcap_tolerant(f)
        if not complete:
            truncated_files.append(f.name)
        schemas, channels = {}, {}
        for r in records:
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message) and r.channel_id in channels:
                ch = channels[r.channel_id]
                if wanted is not None and ch.topic not in wanted:
                    continue
                if ch.topic not in connections:
                    schema = schemas.get(ch.schema_id)
                    if schema is None:
                        continue
                    connections[ch.topic] = RawConnection(
                        ch.topic, schema.name, schema.data.decode("utf-8", "replace"))
                messages.append((ch.topic, int(r.log_time), bytes(r.data)))
    if not messages:
        cut = f" ({', '.join(truncated_files)} cut short)" if truncated_files else ""
        raise ValueError(f"{path}: no complete message in it{cut}: nothing is readable")
    note = None
    if truncated_files:
        last_s = max(t for _topic, t, _raw in messages) / NS_PER_S
        note = (f"bag truncated: read {len(messages)} messages up to {last_s:.2f} s; the rest "
                f"is lost ({', '.join(truncated_files)} has no summary/footer: the recorder "
                f"did not close it)")
    return RawBag(connections, messages, note)


def read_raw_messages(path: str | Path, topic_names=None) -> RawBag:
    """Every message of a bag directory (or one .mcap file) as CDR bytes; `topic_names` limits
    the topics. rosbags reads a complete bag; an MCAP that rosbags refuses (its end missing:
    no summary, no footer, often no metadata.yaml) is read front to back with the `mcap`
    package up to the cut (`RawBag.truncated` says how far). ValueError with one line when
    nothing is readable."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag: {path} does not exist")
    wanted = None if topic_names is None else set(topic_names)
    try:
        with Reader(path) as reader:
            connections = {c.topic: RawConnection(c.topic, c.msgtype, c.msgdef.data)
                           for c in reader.connections if wanted is None or c.topic in wanted}
            conns = [c for c in reader.connections if c.topic in connections]
            # rosbags reads every connection when given none: none wanted, none read
            messages = [(conn.topic, int(timestamp), bytes(raw))
                        for conn, timestamp, raw in reader.messages(connections=conns)
                        ] if conns else []
        return RawBag(connections, messages)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types for a bad bag
        files = _mcap_files(path)
        if not files:
            if path.is_dir() and not (path / "metadata.yaml").exists():
                reason = "a directory with neither metadata.yaml nor a .mcap file"
            elif path.is_file() and path.stat().st_size == 0:
                reason = "an empty file"
            else:
                reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ValueError(f"{path}: not a readable bag: {reason}") from None
        return _read_mcap_without_summary(path, files, wanted)


def read_bag(path: str | Path, topic_names=None, scenario=None) -> Bag:
    """Read a bag directory (or one .mcap file) into arrays; `topic_names` limits the topics.

    `scenario` (a path or a dict) overrides the scenario found with the bag. A bag cut short
    is read up to the cut (`Bag.truncated` says so; read_raw_messages).
    """
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    raw = read_raw_messages(path, topic_names)
    store = get_typestore(Stores.ROS2_JAZZY)
    per_topic: dict[str, tuple[str, list[int], list]] = {}
    for c in raw.connections.values():
        if c.msgtype not in store.fielddefs:
            # a type rosbags' Jazzy store lacks: take the bag's own definition
            from rosbags.typesys import get_types_from_msg

            store.register(get_types_from_msg(c.msgdef, c.msgtype))
        per_topic.setdefault(c.topic, (c.msgtype, [], []))
    deserialize = store.deserialize_cdr
    for topic, timestamp, data in raw.messages:
        type_name, log, msgs = per_topic[topic]
        log.append(timestamp)
        msgs.append(deserialize(data, type_name))
    data = {name: _topic_data(name, type_name, log, msgs)
            for name, (type_name, log, msgs) in sorted(per_topic.items())}
    bag_dir = path if path.is_dir() else path.parent
    custom = _custom_data(bag_dir)
    found, source = _find_scenario(bag_dir, custom, scenario)
    return Bag(bag_dir, data, custom, found, source, raw.truncated)


def _plain(value):
    """A decoded message (rosbags dataclass or mcap_ros2 object) as nested plain values."""
    import dataclasses

    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    # fields only: ROS field names are lower case, constants (DiagnosticStatus.OK) upper case
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("_") and not f.name.isupper()}
    return {name: _plain(getattr(value, name)) for name in type(value).__slots__
            if not name.startswith("_") and not name.isupper()}


def verify_with_mcap(path: str | Path) -> tuple[int, int, list[str]]:
    """Decode every message of a bag with rosbags and with the MCAP project's own ROS 2 decoder
    (`mcap_ros2`, which reads the schemas stored in the file) and compare the field values.

    Returns (messages compared, topics, differences as "topic #i: ..."); an empty list means
    both readers see the same values and timestamps.
    """
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    if not files:
        raise ValueError(f"bag {path}: no .mcap file")
    store = get_typestore(Stores.ROS2_JAZZY)
    ours: dict[str, list] = {}
    with Reader(path) as reader:
        for conn, timestamp, raw in reader.messages():
            ours.setdefault(conn.topic, []).append(
                (timestamp, _plain(store.deserialize_cdr(raw, conn.msgtype))))
    theirs: dict[str, list] = {}
    for f in files:
        for m in read_ros2_messages(str(f)):
            theirs.setdefault(m.channel.topic, []).append((m.log_time_ns, _plain(m.ros_msg)))
    problems = []
    for topic in sorted(set(ours) | set(theirs)):
        a = sorted(ours.get(topic, []), key=lambda x: x[0])
        b = sorted(theirs.get(topic, []), key=lambda x: x[0])
        if len(a) != len(b):
            problems.append(f"{topic}: {len(a)} messages in rosbags, {len(b)} in mcap_ros2")
            continue
        # same stamp, same values: compare as multisets per stamp (ties have no order)
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y and sorted(map(repr, (v for v in a if v[0] == x[0]))) != sorted(
                    map(repr, (v for v in b if v[0] == x[0]))):
                problems.append(f"{topic} #{i}: rosbags {x!r:.200} != mcap_ros2 {y!r:.200}")
                break
    return sum(len(v) for v in ours.values()), len(set(ours) | set(theirs)), problems


def read_bags(paths, scenario=None, progress: bool | None = None) -> list[Bag]:
    """Read several bags, with a progress bar on stderr when there is more than one (tqdm if it
    is installed, else a one-line bar); `progress` forces it on or off."""
    paths = [Path(p) for p in paths]
    show = progress if progress is not None else len(paths) > 1
    bar = progress_bar(len(paths), "reading bags", "bag") if show else None
    bags = []
    for i, p in enumerate(paths):
        try:
            bags.append(read_bag(p, scenario=scenario))
        except (OSError, ValueError) as exc:
            text = str(exc)
            raise ValueError(text if text.startswith((str(p), "bag")) else f"bag {p}: {text}"
                             ) from exc
        except Exception as exc:  # rosbags' ReaderError and friends
            raise ValueError(f"bag {p}: cannot read it: {' '.join(str(exc).split())}") from exc
        if bar is not None:
            bar(i + 1, p.name)
    if bar is not None:
        bar(None, "")
    return bags


def progress_bar(total: int, desc: str, unit: str):
    """update(done, label) drawing a bar of `total` steps on stderr (tqdm if installed, else
    one line rewritten in place); update(None, "") ends it."""
    try:
        from tqdm import tqdm  # not in the venv today; used when present
    except ImportError:
        tqdm = None
    if tqdm is not None:
        t = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr)

        def update(done, label):
            if done is None:
                t.close()
            else:
                t.set_postfix_str(label)
                t.update(1)

        return update

    def update(done, label):
        if done is None:
            sys.stderr.write("\n")
        else:
            width = 30
            filled = round(width * done / total)
            sys.stderr.write(f"\r{desc} [{'#' * filled}{'.' * (width - filled)}] "
                             f"{done}/{total} {label[:40]:<40}")
        sys.stderr.flush()

    return update


__all__ = ["Bag", "TopicData", "RawBag", "RawConnection", "read_bag", "read_bags",
           "read_raw_messages", "read_mcap_tolerant", "load_scenario", "verify_with_mcap",
           "command_latency_topic", "progress_bar", "FIELDS", "EVENT_TYPES"]
