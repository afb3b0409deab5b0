"""QoS profiles of the graph, defined once (docs/ARCHITECTURE.md, "Time and the two modes").

| profile    | reliability | durability      | history        | used for                          |
|------------|-------------|-----------------|----------------|-----------------------------------|
| `SENSOR`   | best effort | volatile        | keep last 1    | sensor streams, realtime mode     |
| `COMMAND`  | reliable    | volatile        | keep last 100  | commands, goals, status, realtime |
| `LOCKSTEP` | reliable    | transient local | keep last 100  | every stream in lockstep mode     |
| `LATCHED`  | reliable    | transient local | keep last 1    | `/estop`, both modes              |

Realtime: a late sample is worth less than the next one, so sensor streams drop rather than
queue; commands keep 1.5 s of cycles. Lockstep: the bridge waits for every answer, so nothing
may be dropped, and transient local lets a late-matched reader (the recorder) get the first
samples. Publishers and subscribers must take their profile from `profile_for(role, mode)` with
the same mode: a reliable subscriber does not match a best-effort publisher (a best-effort one
matches either: what a tool that only watches can use). The profiles are shared objects: do not
modify them. Why each choice: docs/messages.md "QoS".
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
