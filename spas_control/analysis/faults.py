"""One row of the fault matrix (docs/SAFETY.md, "The fault matrix") from the bag of a run with an
injected fault, measured from what the graph published, as recorded.

In: the bag (`read_bag`). Out: the fault (the fault_injector's "injected ..." `/diagnostics`
entry), the reaction (the safety_monitor's "protective stop: ..." entry, the controllers' "zero
command" entries), per arm the sample from which `/sim/armN/applied_command` is zero to the end
(safe) and the detection before it, whether safe came within one cycle of the detection, the
non-finite commands in the bag, and whether the bag is readable and complete (every message that
reached the recorder is in it). The exact rules: docs/metrics.md "Fault matrix rows".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spas_msgs_py import topics


@dataclass
class FaultRow:
    fault: str = ""
    kind: str = ""
    fault_ns: int | None = None
    reaction: str = ""
    cause_kind: str = ""
    cause_where: str = ""
    stop_ns: int | None = None  # the protective stop's tripping sample
    stop_decided_ns: int | None = None  # when it decided (the tripping sample, or between two)
    detect_ns: int | None = None
    safe_ns: int | None = None
    period_ns: int = 15_000_000
    nonfinite_commands: int = 0
    commands: int = 0
    bag_readable: bool = False
    bag_complete: bool = False
    bag_detail: str = ""
    stop_before_fault: bool = False
    moving_at_fault_rad_s: float = 0.0  # largest applied joint speed in the 5 cycles before
    notes: list[str] = field(default_factory=list)
    arm_safe_ns: dict[int, int] = field(default_factory=dict)  # arm -> its safe sample
    # arm -> "t_ms:|qdot|max ..." of the applied command from 2 cycles before the detection to
    # 1 after safe, gaps marked "(gap)": what a red "applies zero ... after" row is judged on
    arm_timeline: dict[int, str] = field(default_factory=dict)
    arm_gap: dict[int, bool] = field(default_factory=dict)  # a sample missing in that window
    arm_detect_ns: dict[int, int] = field(default_factory=dict)  # arm -> its detection

    @property
    def arm_lag_ns(self) -> dict[int, int]:
        """Arm -> its safe sample − its detection."""
        return {a: self.arm_safe_ns[a] - d for a, d in self.arm_detect_ns.items()}

    @property
    def cycles_to_safe(self) -> float | None:
        if self.safe_ns is None or self.fault_ns is None:
            return None
        return max(0.0, (self.safe_ns - self.fault_ns) / self.period_ns)

    @property
    def stopped_within_one_cycle(self) -> bool:
        """Every arm applies zero within one cycle of its detection (`applies_within_one_cycle`:
        a detection between samples counts from the next sample)."""
        return (self.safe_ns is not None and bool(self.arm_detect_ns)
                and all(applies_within_one_cycle(d, self.arm_safe_ns[a], self.period_ns)
                        for a, d in self.arm_detect_ns.items()))


def _status(msg):
    for st in msg.status:
        yield st.name, st.message, {kv.key: kv.value for kv in st.values}


def analyse_fault_bag(path: str | Path) -> FaultRow:
    """The fault matrix row of one bag (module docstring)."""
    from rosbags.typesys import Stores, get_typestore

    from spas_control.analysis.bag import read_bag, read_raw_messages

    path = Path(path)
    row = FaultRow()
    try:
        bag = read_bag(path)
        row.bag_readable = True
    except Exception as exc:  # noqa: BLE001 - the row says what went wrong
        row.bag_detail = f"unreadable: {exc}"
        return row
    scenario = bag.scenario or {}
    period = (scenario.get("sim") or {}).get("control_period_s", 0.015)
    row.period_ns = int(round(float(period) * 1e9))
    arms = bag.arms or [1, 2]

    received = json.loads(bag.custom_data.get("spas.received", "{}"))
    store = get_typestore(Stores.ROS2_JAZZY)
    diag: list[tuple[int, str, str, dict]] = []
    in_bag: dict[str, int] = {}
    commands = {topics.joint_command(a) for a in arms}
    moving_cmds: dict[str, list[int]] = {}  # command topic -> stamps of non-zero commands
    raw_bag = read_raw_messages(path)  # a bag cut short: up to the cut (bag.truncated)
    for topic, _t, _raw in raw_bag.messages:
        in_bag[topic] = in_bag.get(topic, 0) + 1
    for topic, t, raw in raw_bag.messages:
        if topic in commands or topic == topics.DIAGNOSTICS:
            msg = store.deserialize_cdr(raw, raw_bag.connections[topic].msgtype)
            if topic == topics.DIAGNOSTICS:
                stamp = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
                diag.extend((stamp or t, *s) for s in _status(msg))
            else:
                row.commands += 1
                row.nonfinite_commands += int(not all(math.isfinite(v) for v in msg.velocity))
                if any(v != 0.0 for v in msg.velocity):
                    moving_cmds.setdefault(topic, []).append(
                        int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec))
    if not received:
        row.bag_detail = "no spas.received in the metadata (recorder did not close the bag)"
    else:
        lost = {k: (v, in_bag.get(k, 0)) for k, v in received.items() if in_bag.get(k, 0) != v}
        row.bag_complete = not lost
        row.bag_detail = ("every received message is in the bag "
                          f"({sum(received.values())})" if not lost else
                          "lost: " + ", ".join(f"{k} {r} received, {b} in bag"
                                               for k, (r, b) in sorted(lost.items())))

    injected = [(s, v) for s, name, m, v in diag if name == "fault_injector"
                and m.startswith("injected")]
    if injected:
        stamp, values = injected[0]
        row.kind = values.get("kind", "")
        row.fault_ns = int(values.get("start_ns", stamp))
        row.fault = next(m for s, name, m, v in diag if name == "fault_injector"
                         and m.startswith("injected"))[len("injected "):]
    stops = [(int(v.get("since_ns") or s), m, v) for s, name, m, v in diag
             if name == "safety_monitor" and m.startswith("protective stop:")]
    if stops:
        row.stop_ns, message, values = stops[0]
        row.stop_decided_ns = int(values.get("decided_ns") or row.stop_ns)
        row.cause_kind, row.cause_where = values.get("cause_kind", ""), values.get("cause_where",
                                                                                    "")
        row.reaction = message
        if injected and "wall_time" in values and "wall_time" in injected[0][1]:
            # by wall time: a stop stamped with the last sample a dead bridge sent is not early
            row.stop_before_fault = float(values["wall_time"]) < float(
                injected[0][1]["wall_time"])
        else:
            row.stop_before_fault = row.fault_ns is not None and row.stop_ns < row.fault_ns
    zeros = sorted((int(v.get("decided_ns") or s), name, m, i) for i, (s, name, m, v)
                   in enumerate(diag)
                   if "zero command" in m and (row.fault_ns is None or s >= row.fault_ns))
    # a controller's "recovered" entry ends its zero burst: the arm moved on from that zero
    recovered = [(i, s, name) for i, (s, name, m, v) in enumerate(diag) if m == "recovered"]
    if zeros:
        row.notes.append(f"first zero command: {zeros[0][1]} '{zeros[0][2]}' at "
                         f"{zeros[0][0] / 1e9:.3f} s")
    if not row.reaction and zeros:
        row.reaction = f"{zeros[0][1]}: {zeros[0][2]}"
    row.moving_at_fault_rad_s = _speed_before(bag, arms, row.fault_ns, row.period_ns)
    bridge_killed = row.kind == "kill" and "sim_bridge" in row.fault
    stop = row.stop_decided_ns if row.stop_ns is not None and (
        row.fault_ns is None or row.stop_ns >= row.fault_ns) else None
    safe, detect = [], []
    for a in arms:
        s_arm = _safe_from(bag, a, row.fault_ns, bridge_killed)
        if s_arm is None:
            row.safe_ns = row.detect_ns = None
            return row
        d_arm = arm_detection(f"{topics.arm_name(a)}/", s_arm, stop, zeros, recovered,
                              moving_cmds.get(topics.joint_command(a), []))
        safe.append(s_arm)
        detect.append(d_arm)
        row.arm_safe_ns[a], row.arm_detect_ns[a] = s_arm, d_arm
        row.arm_timeline[a], row.arm_gap[a] = _timeline(bag, a, d_arm - 2 * row.period_ns,
                                                        s_arm + row.period_ns, row.period_ns)
    row.safe_ns, row.detect_ns = max(safe), min(detect)
    if bridge_killed:
        row.notes.append("physics stopped with the bridge: safe at its last sample")
    return row


def arm_detection(prefix: str, safe_ns: int, stop_ns: int | None, zeros, recovered,
                  moving_ns=()) -> int:
    """The detection that made one arm safe at `safe_ns`: the latest of the protective stop
    (`stop_ns`) and the arm's controller's zero-command bursts (`zeros`: (decided_ns, name,
    message, index in the bag's /diagnostics order), names starting with `prefix`) at or before
    the safe sample, leaving out a burst the controller moved on from before the safe sample —
    it reported "recovered" (`recovered`: (index, stamp_ns, name)) or published a non-zero
    command stamped after the burst's decision (`moving_ns`: stamps of the arm's non-zero
    `joint_command`s): a one-off zero the arm moved on from did not make it safe. None of
    them: `safe_ns` itself — the bridge's watchdog decides and acts in the same cycle, and a
    stopping controller whose decision is stamped after the arm already applied zero (its
    decided_ns is estimated from the wall clock) was not late."""
    def moved_on(decided: int, name: str, i: int) -> bool:
        return (any(j > i and r_s <= safe_ns and r_name == name for j, r_s, r_name in recovered)
                or any(decided < m <= safe_ns for m in moving_ns))

    mine = [z for z, name, _, i in zeros if name.startswith(prefix) and not moved_on(z, name, i)]
    decided = [t for t in [stop_ns, *mine] if t is not None and t <= safe_ns]
    return max(decided) if decided else safe_ns


def applies_within_one_cycle(detect_ns: int, safe_ns: int, period_ns: int) -> bool:
    """The physics changes what it applies only at samples (stamps k·period): a detection
    between two samples (a stopping controller's decision, stamped from the wall clock) counts
    from the next sample, its first chance to act; the arm must apply zero no later than one
    cycle after that. A detection on a sample (a tripping sample's stamp) keeps its stamp."""
    first_chance = -(-detect_ns // period_ns) * period_ns
    return safe_ns - first_chance <= period_ns


def _speed_before(bag, arms, fault_ns, period_ns) -> float:
    """Largest applied joint speed (rad/s) of any arm in the 5 cycles before the fault (not
    just the last: a loaded machine's one-off watchdog zero must not hide a moving arm): a
    fault that hits arms at rest proves nothing about stopping them."""
    if fault_ns is None:
        return 0.0
    out = 0.0
    for a in arms:
        data = bag.get(topics.sim_applied_command(a))
        if data is None:
            continue
        m = (data.stamp_ns < fault_ns) & (data.stamp_ns >= fault_ns - 5 * period_ns)
        if m.any():
            out = max(out, float(np.abs(data.values["velocity"][m]).max()))
    return out


def _timeline(bag, arm: int, start_ns: int, end_ns: int, period_ns: int) -> tuple[str, bool]:
    """The arm's applied command between two stamps as "t_ms:|qdot|max" entries (a missing
    cycle shown as "(gap)"), and whether a cycle is missing: a recorder that lost the samples
    in which an arm stopped would otherwise read as a late stop."""
    data = bag.get(topics.sim_applied_command(arm))
    if data is None:
        return "", False
    m = (data.stamp_ns >= start_ns) & (data.stamp_ns <= end_ns)
    stamps = data.stamp_ns[m]
    speed = np.abs(data.values["velocity"][m]).max(axis=1) if m.any() else np.zeros(0)
    parts, gap, prev = [], False, None
    for t, v in zip(stamps, speed):
        if prev is not None and t - prev > 1.5 * period_ns:
            parts.append("(gap)")
            gap = True
        parts.append(f"{t / 1e6:.0f}:{v:.2f}")
        prev = t
    return " ".join(parts), gap


def _safe_from(bag, arm: int, fault_ns, physics_ended: bool = False) -> int | None:
    """First stamp >= fault_ns from which the arm's applied command is zero to the end of the
    bag (None: still moving at the end); physics_ended (the bridge died): its last sample."""
    if fault_ns is None:
        return None
    data = bag.get(topics.sim_applied_command(arm))
    if data is None:
        return None
    stamps, v = data.stamp_ns, data.values["velocity"]
    if physics_ended:
        return max(int(stamps[-1]), int(fault_ns))
    moving = np.flatnonzero(np.any(v != 0.0, axis=1) & (stamps >= fault_ns))
    if moving.size == 0:
        after = stamps[stamps >= fault_ns]
        return int(after[0]) if after.size else None
    last = moving[-1]
    return None if last + 1 >= len(stamps) else int(stamps[last + 1])


__all__ = ["FaultRow", "analyse_fault_bag", "arm_detection", "applies_within_one_cycle"]
