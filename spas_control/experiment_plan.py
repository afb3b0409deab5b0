"""Experiment plan: a scenario's timed actions as trajectory goals and gripper commands, and the
logic that sequences them on simulated time (docs/CONVENTIONS.md "Scenario files"). Pure: no
rclpy; the `experiment` node feeds it stamps and references and publishes what it returns.

In: the scenario mapping (the launcher's validated YAML): `scenario.duration` (s),
`scenario.motion` ({axis, angle, duration, start}: one goal of EVERY arm, the paper's π/6 about
the fulcrum's Y axis in 1.5 s, section V.C), `actions` ({time, arm, goal: {...}} or {time, arm,
gripper: 0..1}) and `sim.arm_count`. A goal is relative to the arm's reference when it is sent
(rotation R_ref, insertion δ_ref, trajectory.fulcrum_tip_pose); each point, relative to the
previous one:

    R_i = Rot(axis, angle)·R_{i-1}       (rad; a rotation about an axis through the fulcrum)
    δ_i = insertion  or  δ_{i-1} + insertion_delta       (m, tip beyond the fulcrum)

at `duration` / `time` (s). Times are kept as integer ns, like the stamps they are compared
with. Out (`PlanRunner`, keyed by the sample stamps t_k): the goal messages (fired on the arm's
first reference t_k ≥ the action's time and the end of its previous goal, stamped t_k), the
gripper commands (first /clock ≥ their time), each goal `reached` or `not reached`, and the
end of the run (first /clock ≥ scenario.duration). The key table and the sequencing rules:
docs/ARCHITECTURE.md "Experiment plans".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from spas_control.force_position import rotation_log
from spas_control.geometry import rotation_about_axis
from spas_control.trajectory import fulcrum_tip_pose, insertion_depth

NS_PER_S = 1_000_000_000

_GOAL_POINT_KEYS = ("axis", "angle", "insertion", "insertion_delta")
_MOTION_KEYS = ("axis", "angle", "duration", "start")
_ACTION_KEYS = ("time", "arm", "goal", "gripper", "label")


def seconds_to_ns(seconds: float) -> int:
    """Integer nanoseconds of a time in s (rounded to the nearest ns)."""
    return int(round(float(seconds) * NS_PER_S))


# ----------------------------------------------------------------------------- validation


def _number(value, where: str, *, lo: float | None = None, lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{where}: must be finite, got {x}")
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise ValueError(f"{where}: must be {'>' if lo_open else '>='} {lo}, got {x}")
    return x


def _axis(value, where: str) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ValueError(f"{where}: expected [x, y, z], got {value!r}")
    if len(value) != 3:
        raise ValueError(f"{where}: expected 3 numbers [x, y, z], got {len(value)}")
    a = np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(value)])
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise ValueError(f"{where}: a rotation axis must not be zero")
    return a / n


def _mapping(value, where: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {value!r}")
    return value


def _known(mapping: Mapping, keys: Iterable[str], where: str) -> None:
    unknown = sorted(str(k) for k in mapping if k not in keys)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(keys)}")


# ----------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class GoalPoint:
    """One point of a goal, relative to the previous pose (module docstring)."""

    time_s: float
    """time_from_start of the point, s (> 0, increasing along the goal)."""
    axis: np.ndarray | None = None
    """Unit rotation axis, world axes (None: no rotation)."""
    angle_rad: float = 0.0
    insertion_m: float | None = None
    """Absolute insertion depth, m (None: relative, by insertion_delta_m)."""
    insertion_delta_m: float = 0.0


@dataclass(frozen=True)
class Action:
    """One timed action for one arm: a goal (`points`) or a gripper command (`closure`)."""

    time_ns: int
    arm: int
    source: str
    """Its key in the scenario: "actions[3]" or "scenario.motion"."""
    points: tuple[GoalPoint, ...] = ()
    closure: float | None = None
    """Gripper command 0 (open) ... 1 (closed); None for a goal."""
    label: str = ""
    """The action's optional `label`, for logs."""

    @property
    def name(self) -> str:
        """"actions[3] (grasp)" or "scenario.motion": how logs name it."""
        return f"{self.source} ({self.label})" if self.label else self.source

    @property
    def is_goal(self) -> bool:
        return self.closure is None

    @property
    def time_s(self) -> float:
        return self.time_ns / NS_PER_S

    @property
    def duration_ns(self) -> int:
        """A goal's last time_from_start, ns (0 for a gripper command)."""
        return seconds_to_ns(self.points[-1].time_s) if self.points else 0

    def goal_poses(self, T_ref) -> list[tuple[np.ndarray, float]]:
        """[(4x4 target tip pose in the `fulcrum` frame, time_from_start s), ...] of this goal
        from the arm's reference T_ref (same frame): R_i = Rot(axis_i, angle_i)·R_{i-1},
        δ_i = insertion_i or δ_{i-1} + insertion_delta_i (module docstring)."""
        if not self.is_goal:
            raise ValueError(f"{self.name}: a gripper action has no goal poses")
        T = np.asarray(T_ref, dtype=float)
        R = T[:3, :3].copy()
        depth = insertion_depth(T, "T_ref")
        out = []
        for point in self.points:
            if point.axis is not None and point.angle_rad != 0.0:
                R = rotation_about_axis(point.axis, point.angle_rad) @ R
            depth = (point.insertion_m if point.insertion_m is not None
                     else depth + point.insertion_delta_m)
            out.append((fulcrum_tip_pose(R, depth), point.time_s))
        return out


@dataclass(frozen=True)
class Plan:
    """The sequenced actions of a run and its duration (integer ns)."""

    duration_ns: int
    arms: tuple[int, ...]
    actions: tuple[Action, ...]
    """Sorted by time; actions of equal time keep the scenario's order (motion first)."""

    @property
    def duration_s(self) -> float:
        return self.duration_ns / NS_PER_S

    def with_duration(self, duration_s: float) -> Plan:
        """The same plan ending after `duration_s` (e.g. the launcher's `--duration`); actions
        at or after the new end are dropped (`dropped_by` counts them)."""
        end = seconds_to_ns(_number(duration_s, "duration_s", lo=0.0, lo_open=True))
        return Plan(end, self.arms, tuple(a for a in self.actions if a.time_ns < end))

    def dropped_by(self, shorter: Plan) -> int:
        return len(self.actions) - len(shorter.actions)

    def summary(self) -> str:
        goals = sum(a.is_goal for a in self.actions)
        return (f"{self.duration_s:g} s, arms {list(self.arms)}: {goals} goal(s), "
                f"{len(self.actions) - goals} gripper command(s)")


def _goal_points(goal, where: str) -> tuple[GoalPoint, ...]:
    goal = _mapping(goal, where)
    if "points" in goal:
        _known(goal, ("points",), where)
        raw = goal["points"]
        if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, Sequence) or not raw:
            raise ValueError(f"{where}.points: expected a non-empty list of points")
        items = [(_mapping(p, f"{where}.points[{i}]"), f"{where}.points[{i}]", "time")
                 for i, p in enumerate(raw)]
    else:
        items = [(goal, where, "duration")]
    points, t_prev = [], 0.0
    for p, at, time_key in items:
        _known(p, (*_GOAL_POINT_KEYS, time_key), at)
        if time_key not in p:
            raise ValueError(f"{at}.{time_key}: required (time_from_start, s > 0)")
        t = _number(p[time_key], f"{at}.{time_key}", lo=0.0, lo_open=True)
        if t <= t_prev:
            raise ValueError(f"{at}.{time_key}: {t} s is not after the previous point's "
                             f"{t_prev} s")
        angle = _number(p.get("angle", 0.0), f"{at}.angle")
        axis = _axis(p["axis"], f"{at}.axis") if "axis" in p else None
        if angle != 0.0 and axis is None:
            raise ValueError(f"{at}.axis: required with a non-zero angle")
        if "insertion" in p and "insertion_delta" in p:
            raise ValueError(f"{at}: give insertion (absolute) or insertion_delta, not both")
        insertion = (_number(p["insertion"], f"{at}.insertion", lo=0.0, lo_open=True)
                     if "insertion" in p else None)
        delta = _number(p.get("insertion_delta", 0.0), f"{at}.insertion_delta")
        points.append(GoalPoint(t, axis, angle, insertion, delta))
        t_prev = t
    return tuple(points)


def _arms_of(value, arms: tuple[int, ...], where: str) -> tuple[int, ...]:
    if value == "all":
        return arms
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{where}: expected an arm number {list(arms)} or 'all', got {value!r}")
    if int(value) not in arms:
        raise ValueError(f"{where}: arm {value} is not in this run's arms {list(arms)}")
    return (int(value),)


def _before_end(t_ns: int, duration_ns: int, where: str) -> None:
    if t_ns >= duration_ns:
        raise ValueError(f"{where}: {t_ns / NS_PER_S:g} s is not before the end of the run "
                         f"(scenario.duration = {duration_ns / NS_PER_S:g} s)")


def plan_from_scenario(scenario: Mapping[str, Any], arms: Sequence[int] | None = None) -> Plan:
    """The plan of a scenario mapping (module docstring) for the run's `arms` (1-based; None:
    1 … `sim.arm_count`, default 2).

    Raises ValueError naming the key: a missing or non-positive `scenario.duration`, an unknown
    key in a goal/action/motion, a wrong type, an unknown arm, an action at or after the end.
    Other sections and keys are not this module's and are ignored.
    """
    scenario = _mapping(scenario, "scenario file")
    if arms is None:
        count = _mapping(scenario.get("sim") or {}, "sim").get("arm_count", 2)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"sim.arm_count: expected an integer >= 1, got {count!r}")
        arms = range(1, count + 1)
    arms = tuple(int(a) for a in arms)
    if not arms or any(a < 1 for a in arms) or len(set(arms)) != len(arms):
        raise ValueError(f"arms: expected distinct 1-based arm numbers, got {list(arms)}")
    head = _mapping(scenario.get("scenario", {}), "scenario")
    if "duration" not in head:
        raise ValueError("scenario.duration: required (s of simulated time, > 0)")
    duration_ns = seconds_to_ns(_number(head["duration"], "scenario.duration", lo=0.0,
                                        lo_open=True))
    actions: list[Action] = []
    motion = head.get("motion")
    if motion is not None:
        motion = _mapping(motion, "scenario.motion")
        _known(motion, _MOTION_KEYS, "scenario.motion")
        for key in ("axis", "angle", "duration"):
            if key not in motion:
                raise ValueError(f"scenario.motion.{key}: required")
        start = _number(motion.get("start", 0.0), "scenario.motion.start", lo=0.0)
        _before_end(seconds_to_ns(start), duration_ns, "scenario.motion.start")
        points = _goal_points({k: motion[k] for k in ("axis", "angle", "duration")},
                              "scenario.motion")
        actions += [Action(seconds_to_ns(start), arm, "scenario.motion", points=points)
                    for arm in arms]
    raw = scenario.get("actions") or []
    if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, Sequence):
        raise ValueError(f"actions: expected a list of actions, got {raw!r}")
    for i, item in enumerate(raw):
        where = f"actions[{i}]"
        item = _mapping(item, where)
        _known(item, _ACTION_KEYS, where)
        if "time" not in item:
            raise ValueError(f"{where}.time: required (s from the start of the run)")
        if ("goal" in item) == ("gripper" in item):
            raise ValueError(f"{where}: expected exactly one of goal or gripper")
        t_ns = seconds_to_ns(_number(item["time"], f"{where}.time", lo=0.0))
        _before_end(t_ns, duration_ns, f"{where}.time")
        targets = _arms_of(item.get("arm", "all"), arms, f"{where}.arm")
        label = str(item.get("label", ""))
        if "goal" in item:
            points = _goal_points(item["goal"], f"{where}.goal")
            actions += [Action(t_ns, arm, where, points=points, label=label) for arm in targets]
        else:
            closure = _number(item["gripper"], f"{where}.gripper", lo=0.0)
            if closure > 1.0:
                raise ValueError(f"{where}.gripper: {closure} is outside [0, 1] "
                                 "(0 open ... 1 closed)")
            actions += [Action(t_ns, arm, where, closure=closure, label=label)
                        for arm in targets]
    actions.sort(key=lambda a: a.time_ns)  # stable: equal times keep the file's order
    busy_until: dict[int, tuple[int, str]] = {}
    for a in actions:
        if not a.is_goal:
            continue
        end, source = busy_until.get(a.arm, (-1, ""))
        if a.time_ns < end:
            raise ValueError(f"{a.source}.time: arm {a.arm}'s goal at {a.time_s:g} s starts "
                             f"before its goal of {source} ends at {end / NS_PER_S:g} s (the "
                             "trajectory generator takes one goal at a time)")
        busy_until[a.arm] = (a.time_ns + a.duration_ns, a.source)
    return Plan(duration_ns, arms, tuple(actions))


def load_plan(path, arms: Sequence[int] | None = None) -> Plan:
    """`plan_from_scenario` of a scenario YAML file; ValueError naming the file on failure."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"plan file {path}: cannot read ({exc})") from None
    try:
        return plan_from_scenario(data or {}, arms)
    except ValueError as exc:
        raise ValueError(f"plan file {path}: {exc}") from None


# ----------------------------------------------------------------------------- sequencing


class GoalCommand(NamedTuple):
    """Publish on `/armN/trajectory/goal`: convert.trajectory_to_msg(points, ..., stamp)."""

    action: Action
    arm: int
    points: list[tuple[np.ndarray, float]]
    stamp_ns: int


class GripperCommand(NamedTuple):
    """Publish on `/armN/gripper/command`: convert.gripper_command_to_msg(closure)."""

    action: Action
    arm: int
    closure: float


class GoalReport(NamedTuple):
    action: Action
    arm: int
    outcome: str
    """"reached" or "not reached"."""
    stamp_ns: int
    rotation_error_rad: float
    position_error_m: float


@dataclass
class _Tracked:
    action: Action
    end_ns: int
    goal: np.ndarray


@dataclass
class PlanRunner:
    """Fires a plan's actions on the stamps it is given (module docstring, "Sequencing").

    tolerance_rad / tolerance_m: how close a reference must be to a goal's final pose to count
    as reached; grace_s: how long after a goal's end to wait before reporting it not reached.
    lead_s / period_s: send an idle arm's goal up to lead_s before it is due, stamped with the
    first sample (a multiple of period_s) at or after its time, so the trajectory generator
    starts it on that sample whatever the message delay: in lockstep nothing waits for the
    experiment, so a goal sent on its own sample can reach the generator one sample late, and a
    run would then depend on the machine's load. lead_s = 0: sent on the sample it is due.
    """

    plan: Plan
    tolerance_rad: float = 1e-6
    tolerance_m: float = 1e-6
    grace_s: float = 0.5
    lead_s: float = 0.0
    period_s: float = 0.0
    _next: dict = field(init=False)
    _tracked: dict = field(init=False)
    reports: list = field(init=False)

    def __post_init__(self):
        # Per arm and kind (goal True / gripper False): its actions in order, and the next one.
        self._queue = {(arm, kind): [a for a in self.plan.actions
                                     if a.arm == arm and a.is_goal == kind]
                       for arm in self.plan.arms for kind in (True, False)}
        self._next = dict.fromkeys(self._queue, 0)
        self._tracked = {}
        self._busy_until = dict.fromkeys(self.plan.arms, -1)  # end of the arm's last goal, ns
        self.reports = []
        self.goals_sent = 0
        self.gripper_sent = 0
        self._grace_ns = seconds_to_ns(self.grace_s)
        self._lead_ns = seconds_to_ns(self.lead_s)
        self._period_ns = seconds_to_ns(self.period_s)

    def on_reference(self, arm: int, stamp_ns: int, T_ref) -> tuple[list[GoalCommand],
                                                                     list[GoalReport]]:
        """The arm's reference stamped `stamp_ns`: the goals to send now (poses from T_ref,
        stamped `stamp_ns`) and the reports on goals sent before."""
        reports = self._check(arm, stamp_ns, T_ref)
        goals = []
        if stamp_ns < self._busy_until[arm]:
            return goals, reports
        for action in self._due(arm, stamp_ns + self._lead_ns, goal=True):
            points = action.goal_poses(T_ref)
            start_ns = max(stamp_ns, self._first_sample_at(action.time_ns))
            end_ns = start_ns + action.duration_ns
            self._busy_until[arm] = end_ns
            self._tracked[arm] = _Tracked(action, end_ns, points[-1][0])
            goals.append(GoalCommand(action, arm, points, start_ns))
            self.goals_sent += 1
        self.reports += reports
        return goals, reports

    def _first_sample_at(self, t_ns: int) -> int:
        """The first sample stamp at or after t_ns (t_ns itself without a period)."""
        if self._period_ns <= 0:
            return t_ns
        return -(-t_ns // self._period_ns) * self._period_ns

    def on_clock(self, stamp_ns: int) -> list[GripperCommand]:
        """Simulated time `stamp_ns`: the gripper commands due."""
        out = []
        for arm in self.plan.arms:
            out += [GripperCommand(a, arm, a.closure) for a in self._due(arm, stamp_ns, False)]
        self.gripper_sent += len(out)
        return out

    def finished(self, stamp_ns: int) -> bool:
        """True once simulated time has reached the plan's duration."""
        return stamp_ns >= self.plan.duration_ns

    def pending(self) -> list[Action]:
        """Actions not fired yet."""
        return sorted((a for key, queue in self._queue.items() for a in queue[self._next[key]:]),
                      key=lambda a: a.time_ns)

    def open_goals(self) -> list[Action]:
        """Goals sent and neither reached nor given up yet."""
        return [t.action for t in self._tracked.values()]

    def _due(self, arm: int, stamp_ns: int, goal: bool) -> list[Action]:
        """The arm's due actions of one kind, in order (goals: at most one). Goals and gripper
        commands are queued apart: each kind fires on its own stamp stream."""
        key = (arm, goal)
        actions, i = self._queue[key], self._next[key]
        start = i
        while (i < len(actions) and actions[i].time_ns <= stamp_ns
               and (not goal or i == start)):
            i += 1
        self._next[key] = i
        return actions[start:i]

    def _check(self, arm: int, stamp_ns: int, T_ref) -> list[GoalReport]:
        tracked = self._tracked.get(arm)
        if tracked is None or stamp_ns < tracked.end_ns:
            return []
        T = np.asarray(T_ref, dtype=float)
        e_rot = float(np.linalg.norm(rotation_log(tracked.goal[:3, :3] @ T[:3, :3].T)))
        e_pos = float(np.linalg.norm(tracked.goal[:3, 3] - T[:3, 3]))
        if e_rot <= self.tolerance_rad and e_pos <= self.tolerance_m:
            outcome = "reached"
        elif stamp_ns >= tracked.end_ns + self._grace_ns:
            outcome = "not reached"
        else:
            return []
        del self._tracked[arm]
        return [GoalReport(tracked.action, arm, outcome, stamp_ns, e_rot, e_pos)]
