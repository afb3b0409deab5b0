"""QoS profiles of the graph, defined once (docs/ARCHITECTURE.md, "Time and the two modes").

| profile    | reliability | durability      | history        | used for                          |
|------------|-------------|-----------------|----------------|-----------------------------------|
| `SENSOR`   | best effort | volatile        | keep last 1    | sensor streams, realtime mode     |
| `COMMAND`  | reliable    | volatile        | keep last 100  | commands, goals, status, realtime |
| `LOCKSTEP` | reliable    | transient local | keep last 100  | every stream in lockstep mode     |
| `LATCHED`  | reliable    | transient local | keep last 1    | `/estop`, both modes              |

In realtime mode a late sample is worth less than the next one, so sensor streams drop rather than
queue. `COMMAND` keeps 100 samples (1.5 s of 15 ms cycles): a reliable writer holds each sample
until every reader acknowledged it, and a full history is room publish() has to make.
(The 312-333 ms publishes once blamed on a depth of 10 were not the history: they came with
depth 100 as well, on best-effort /clock too, whenever a participant such as `spas-topic`
started or exited. Fast DDS's shared-memory transport opens a new peer's port with a health
check that sleeps a third of its 1 s timeout, 333 ms, while the participant's sends wait. The
launcher's Fast DDS profile, `config/fastdds.xml`, leaves the run's processes on loopback UDP.)

In lockstep mode the bridge waits for every answer, so nothing may be dropped: everything is
reliable, and the depth leaves room for a subscriber (the recorder) that falls behind. It is
also transient local, because a reliable volatile writer never sends what it published before
it matched a reader: under load, a controller's writer matched the recorder's reader only after
its first 7–13 commands of a run with one process per node (2 runs in 6, a bag missing them),
though the launcher's graph showed both endpoints before the start. A transient-local writer
sends a late-matched transient-local reader its last (up to 100) samples; volatile readers get
none. Nothing in lockstep is published before the start, so a node of the run has no older
history to replay; a tool that adapts its QoS to the publishers' (`spas-topic echo`,
`ros2 topic echo`) asks for transient local too, so mid-run it first prints up to the last 100
messages (`--qos-durability volatile`: only new ones).

Publishers and subscribers must take their profile from `profile_for(role, mode)` with the same
mode: a reliable subscriber does not match a best-effort publisher. (A best-effort subscriber
matches either, which is what a tool that only watches can use.) The profiles are shared objects:
do not modify them.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from spas_msgs_py.topics import ROLE_COMMAND, ROLE_LATCHED, ROLE_SENSOR, ROLE_STATUS, ROLES

LOCKSTEP_MODE = "lockstep"
REALTIME_MODE = "realtime"
MODES = (LOCKSTEP_MODE, REALTIME_MODE)

SENSOR = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
COMMAND = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)
LOCKSTEP = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)
LATCHED = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)

_PROFILES = {
    (LOCKSTEP_MODE, ROLE_SENSOR): LOCKSTEP,
    (LOCKSTEP_MODE, ROLE_COMMAND): LOCKSTEP,
    (LOCKSTEP_MODE, ROLE_STATUS): LOCKSTEP,
    (LOCKSTEP_MODE, ROLE_LATCHED): LATCHED,
    (REALTIME_MODE, ROLE_SENSOR): SENSOR,
    (REALTIME_MODE, ROLE_COMMAND): COMMAND,
    (REALTIME_MODE, ROLE_STATUS): COMMAND,
    (REALTIME_MODE, ROLE_LATCHED): LATCHED,
}


def profile_for(role: str, mode: str) -> QoSProfile:
    """The profile of a topic role (`spas_msgs_py.topics.ROLES`) in "lockstep" or "realtime"."""
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    if role not in ROLES:
        raise ValueError(f"role: expected one of {ROLES}, got {role!r}")
    return _PROFILES[(mode, role)]


__all__ = [
    "SENSOR",
    "COMMAND",
    "LOCKSTEP",
    "LATCHED",
    "LOCKSTEP_MODE",
    "REALTIME_MODE",
    "MODES",
    "profile_for",
]
