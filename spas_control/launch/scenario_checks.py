"""The rules of a scenario that span sections, checked before any process starts: the motion and
actions by the experiment's plan parser, every goal within the trajectory limits, the motion
ends in the run, the cycle a whole number of physics steps, the `faults:` list; and `cut`, what
a run shortened by `--set`/`--duration` drops (with a warning).
"""

from __future__ import annotations

from typing import Any

from spas_control.launch.node_table import NODE_KINDS, node_specs
from spas_control.launch.schema import ScenarioError


def cut(data: dict, duration: float, warnings: list[str]) -> None:
    """Drop what a shortened run (--duration) never reaches: actions at or after the end, and
    scenario.motion when it starts at or after the end."""
    motion = data["scenario"].get("motion")
    if isinstance(motion, dict) and isinstance(motion.get("start", 0.0), (int, float)) and (
            motion.get("start", 0.0) >= duration):
        data["scenario"]["motion"] = None
        warnings.append(f"scenario.motion starts at {motion.get('start', 0.0):g} s, at or after "
                        f"scenario.duration = {duration:g} s: not run")
    actions = data.get("actions")
    if isinstance(actions, list):
        kept = [a for a in actions if not (isinstance(a, dict) and isinstance(
            a.get("time"), (int, float)) and a["time"] >= duration)]
        if len(kept) < len(actions):
            warnings.append(f"{len(actions) - len(kept)} action(s) at or after scenario.duration"
                            f" = {duration:g} s: not run")
            data["actions"] = kept


def check_motion_end(motion: Any, duration: float, where: str, shortened: bool,
                      warnings: list[str]) -> None:
    """scenario.motion must end within the run (a run shortened by --set/--duration warns)."""
    if not isinstance(motion, dict):
        return
    end = float(motion.get("start", 0.0)) + float(motion["duration"])
    if end > duration + 1e-9:
        text = f"ends at {end:g} s, after scenario.duration = {duration:g} s"
        if not shortened:
            raise ScenarioError(text, "scenario.motion", where)
        warnings.append(f"scenario.motion {text}: the run stops before it completes")


def check_cycle(bridge: dict, scene, source_of) -> None:
    """The control cycle must be a whole number of physics steps (the bridge's rule, checked
    here so that it fails before any process starts)."""
    period = bridge.get("control_period_s")
    if period is None:
        return
    steps = period / scene.physics_dt_s
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ScenarioError(f"{period} s is not a whole number of physics steps of "
                            f"sim.physics_dt_s = {scene.physics_dt_s} s", "sim.control_period_s",
                            source_of("sim.control_period_s"))


def check_plan(data: dict, arm_count: int, source_of):
    """`scenario.motion` and `actions` by the experiment's own parser
    (spas_control.experiment_plan.plan_from_scenario: goal content, arms, timing)."""
    from spas_control.experiment_plan import plan_from_scenario

    try:
        return plan_from_scenario(data, range(1, arm_count + 1))
    except ValueError as exc:
        key, _, text = str(exc).partition(": ")
        section = "scenario.motion" if key.startswith("scenario.motion") else key.split("[")[0]
        raise ScenarioError(text or str(exc), key, source_of(section.split(".")[0]
                                                             if section != "scenario.motion"
                                                             else section)) from None


LIMIT_PARAMETERS = ("angular_velocity_rad_s", "angular_acceleration_rad_s2",
                    "insertion_velocity_m_s", "insertion_acceleration_m_s2")
"""trajectory_generator parameters that bound a goal's duration (trajectory.MotionLimits)."""


def check_feasible(plan, trajectory_values: dict, source_of) -> None:
    """Every goal point reachable in its time within the trajectory generator's limits (the
    generator would refuse it at run time and the arm would hold): the rotation angle and an
    insertion change (insertion_delta) each need trajectory.min_duration <= the point's time."""
    from spas_control.trajectory import min_duration

    specs = node_specs("trajectory_generator")
    w, dw, v, a = (trajectory_values.get(n, specs[n].default) for n in LIMIT_PARAMETERS)
    for action in plan.actions:
        t_prev = 0.0
        for i, point in enumerate(action.points):
            T = point.time_s - t_prev
            t_prev = point.time_s
            need = [(abs(point.angle_rad), min_duration(point.angle_rad, w, dw),
                     f"a rotation of {abs(point.angle_rad):g} rad within {w:g} rad/s, "
                     f"{dw:g} rad/s^2")]
            if point.insertion_m is None:
                d = point.insertion_delta_m
                need.append((abs(d), min_duration(d, v, a), f"an insertion change of {abs(d):g} "
                             f"m within {v:g} m/s, {a:g} m/s^2"))
            for size, t_min, what in need:
                if size > 0.0 and T < t_min * (1.0 - 1e-9):
                    where = action.source + (f".points[{i}]" if len(action.points) > 1 else "")
                    raise ScenarioError(
                        f"{T:g} s is too short for {what} (at least {t_min:.4g} s; "
                        "trajectory.* sets the limits)", where, source_of(
                            "scenario.motion" if where.startswith("scenario.motion")
                            else "actions"))


def check_faults(items, arm_count: int, duration: float, running, source_of) -> None:
    """The `faults:` list (spas_control.faults): kinds, fields, times before the end, topics of
    the contract, nodes of the run."""
    if items is None:
        return
    from spas_control.faults import parse_faults
    from spas_msgs_py import topics

    names = {t.name for t in topics.topic_table(arm_count)}
    nodes = {k.name if not k.per_arm else f"arm{a}/{k.name}" for k in NODE_KINDS
             if k.name in running and k.name not in ("recorder", "fault_injector")
             for a in (range(1, arm_count + 1) if k.per_arm else [0])}
    try:
        parse_faults(items, arm_count=arm_count, duration_s=duration, topics=names, nodes=nodes)
    except ValueError as exc:
        key, _, text = str(exc).partition(": ")
        raise ScenarioError(text, key, source_of("faults")) from None
