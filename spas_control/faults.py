"""Fault injection plans, pure of rclpy: what a scenario's `faults:` list may say, its
validation (`parse_faults`), and which topics the fault_injector node must relay to corrupt
them (`relayed_topics`, `relay_input`).

In: the scenario's list, each fault at a simulated time (s), e.g.
`{time: 1.0, kind: nan_wrench, arm: 1, duration: 0.15}` or
`{time: 1.0, kind: kill, node: arm1/force_position_controller}`. Out: validated `Fault`s
(a bad entry is refused naming its field). Kinds: `nan_wrench`, `inf_wrench`, `spike_wrench`,
`inf_joint_state`, `drop`, `delay`, `freeze_clock`, `malformed_command`, `kill`, `signal`,
`fulcrum_shift`; a `duration` of 0 means "until the end of the run".

Relayed topics: the launcher remaps the producer's output to `RELAY_PREFIX + topic` and the
fault_injector republishes it on the real topic, unchanged outside the fault window, so the bag
and the stack see exactly what was injected. `kill` and `signal` need the launcher's separate
processes (not `--composed`). Each kind's fields and effect: docs/ARCHITECTURE.md "Fault
plans" (and docs/SAFETY.md).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

RELAY_PREFIX = "/_faults"  # hidden namespace (ros2 topic list hides names starting with _)
SIGNALS = ("SIGINT", "SIGTERM")
WRENCH_KINDS = ("nan_wrench", "inf_wrench", "spike_wrench")
KINDS = (*WRENCH_KINDS, "inf_joint_state", "drop", "delay", "freeze_clock", "malformed_command",
         "kill", "signal", "fulcrum_shift")
PROCESS_KINDS = ("kill", "signal")
_FIELDS = {
    "nan_wrench": ("arm", "duration"), "inf_wrench": ("arm", "duration"),
    "spike_wrench": ("arm", "duration", "force_n"), "inf_joint_state": ("arm", "duration"),
    "drop": ("topic", "duration"), "delay": ("topic", "duration", "delay_s"),
    "freeze_clock": ("duration",), "malformed_command": ("arm", "duration"),
    "kill": ("node",), "signal": ("signal",), "fulcrum_shift": ("offset",),
}
_NODE = re.compile(r"^(arm[1-9][0-9]*/)?[a-z_]+$")


@dataclass(frozen=True)
class Fault:
    """One validated fault (module docstring). time_s and duration_s in simulated seconds."""

    kind: str
    time_s: float
    duration_s: float = 0.0
    arm: int | None = None
    topic: str | None = None
    node: str | None = None
    signal: str | None = None
    force_n: float = 100.0
    delay_s: float = 0.0
    offset_m: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))

    def active(self, t_s: float) -> bool:
        """Is the fault window open at simulated time t_s?"""
        return t_s >= self.time_s and (self.duration_s == 0.0
                                       or t_s < self.time_s + self.duration_s)

    @property
    def relayed_topic(self) -> str | None:
        """The topic this fault corrupts in flight (None for kill/signal/fulcrum_shift)."""
        if self.kind in WRENCH_KINDS:
            return f"/arm{self.arm}/ft_sensor/wrench_raw"
        if self.kind == "inf_joint_state":
            return f"/arm{self.arm}/joint_states"
        if self.kind == "malformed_command":
            return f"/arm{self.arm}/joint_command"
        if self.kind == "freeze_clock":
            return "/clock"
        return self.topic

    def describe(self) -> str:
        what = {"kill": f" {self.node}", "signal": f" {self.signal}",
                "fulcrum_shift": f" by {[round(1e3 * v, 1) for v in self.offset_m]} mm"}
        target = what.get(self.kind, f" {self.relayed_topic}")
        span = f" for {self.duration_s:g} s" if self.duration_s else ""
        return f"{self.kind}{target} at {self.time_s:g} s{span}"


def _number(value, where: str, minimum: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    if value < minimum:
        raise ValueError(f"{where}: expected >= {minimum:g}, got {value!r}")
    return float(value)


def parse_faults(items, *, arm_count: int, duration_s: float | None = None,
                 topics: set[str] | None = None, nodes: set[str] | None = None
                 ) -> list[Fault]:
    """Validate a scenario's `faults:` list; ValueError naming `faults[i].key` on a bad entry.
    topics / nodes: the names a `drop`/`delay` topic and a `kill` node must be one of."""
    if items is None:
        return []
    if not isinstance(items, list):
        raise ValueError(f"faults: expected a list of faults, got {type(items).__name__}")
    out = []
    for i, item in enumerate(items):
        where = f"faults[{i}]"
        if not isinstance(item, dict):
            raise ValueError(f"{where}: expected a mapping like {{time: 1.0, kind: nan_wrench, "
                             f"arm: 1, duration: 0.15}}, got {item!r}")
        kind = item.get("kind")
        if kind not in KINDS:
            raise ValueError(f"{where}.kind: expected one of {', '.join(KINDS)}, got {kind!r}")
        allowed = ("time", "kind", *_FIELDS[kind])
        unknown = sorted(set(item) - set(allowed))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown} for kind {kind} (allowed: "
                             f"{', '.join(allowed)})")
        if "time" not in item:
            raise ValueError(f"{where}.time: missing (simulated s)")
        t = _number(item["time"], f"{where}.time")
        if duration_s is not None and t >= duration_s:
            raise ValueError(f"{where}.time: {t:g} s is not before the end of the run "
                             f"({duration_s:g} s)")
        kw: dict = {}
        if "duration" in _FIELDS[kind]:
            kw["duration_s"] = _number(item.get("duration", 0.0), f"{where}.duration")
        if "arm" in _FIELDS[kind]:
            arm = item.get("arm")
            if isinstance(arm, bool) or not isinstance(arm, int) or not 1 <= arm <= arm_count:
                raise ValueError(f"{where}.arm: expected an arm 1..{arm_count}, got {arm!r}")
            kw["arm"] = arm
        if "topic" in _FIELDS[kind]:
            topic = item.get("topic")
            if not isinstance(topic, str) or (topics is not None and topic not in topics):
                raise ValueError(f"{where}.topic: expected a topic of the graph"
                                 + (f" ({', '.join(sorted(topics))})" if topics else "")
                                 + f", got {topic!r}")
            kw["topic"] = topic
        if kind == "delay":
            kw["delay_s"] = _number(item.get("delay_s"), f"{where}.delay_s", 1e-6)
        if kind == "spike_wrench":
            kw["force_n"] = _number(item.get("force_n", 100.0), f"{where}.force_n")
        if kind == "kill":
            node = item.get("node")
            if not isinstance(node, str) or not _NODE.match(node) or (
                    nodes is not None and node not in nodes):
                raise ValueError(f"{where}.node: expected a node of the run"
                                 + (f" ({', '.join(sorted(nodes))})" if nodes else "")
                                 + f", got {node!r}")
            kw["node"] = node
        if kind == "signal":
            sig = item.get("signal")
            if sig not in SIGNALS:
                raise ValueError(f"{where}.signal: expected one of {SIGNALS}, got {sig!r}")
            kw["signal"] = sig
        if kind == "fulcrum_shift":
            off = item.get("offset")
            if not isinstance(off, list) or len(off) != 3:
                raise ValueError(f"{where}.offset: expected [x, y, z] in m, got {off!r}")
            kw["offset_m"] = tuple(_number(v, f"{where}.offset", -math.inf) for v in off)
        out.append(Fault(kind, t, **kw))
    return out


def relayed_topics(faults: list[Fault]) -> list[str]:
    """The topics the fault_injector relays, sorted, each once."""
    return sorted({f.relayed_topic for f in faults if f.relayed_topic is not None})


def relay_input(topic: str) -> str:
    """Where the producer publishes a relayed topic (the injector's input)."""
    return RELAY_PREFIX + topic


def corrupt_wrench(fault: Fault, values: list[float]) -> list[float]:
    """[Fx, Fy, Fz, Mx, My, Mz] as `fault` makes the sensor read them."""
    out = list(values)
    if fault.kind == "nan_wrench":
        out[0:3] = [math.nan] * 3
    elif fault.kind == "inf_wrench":
        out[0:3] = [math.inf] * 3
    elif fault.kind == "spike_wrench":
        out[0] = fault.force_n
    return out


__all__ = ["Fault", "KINDS", "PROCESS_KINDS", "RELAY_PREFIX", "parse_faults", "relayed_topics",
           "relay_input", "corrupt_wrench"]
