"""The rules of a scenario that span sections, checked before any process starts: the motion and
actions by the experiment's plan parser, every goal within the trajectory limits, the motion
ends in the run, the cycle a whole number of physics steps, the `faults:` list, the `teleop:`
section (its arms, their master scripts, no goal for a teleoperated arm); and `cut`, what a run
shortened by `--set`/`--duration` drops (with a warning).
"""

from __future__ import annotations

from pathlib import Path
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


def script_keys(scripts) -> dict[int, str]:
    """{arm: script file as written} of `teleop.scripts` (keys 2 or "2", as --set writes)."""
    out = {}
    for key, value in (scripts or {}).items():
        text = str(key)
        if isinstance(key, bool) or not text.isdigit():
            raise ScenarioError(f"expected arm numbers as keys, got {key!r}", "teleop.scripts")
        out[int(text)] = value
    return out


def resolve_script(name: str) -> Path:
    """A master script's file: as given (absolute, or relative to the working directory) when
    it exists, else under config/ (`teleop/palpate_master.yaml`)."""
    from spas_msgs_py.paths import config_path

    path = Path(name).expanduser()
    return path.resolve() if path.is_absolute() or path.exists() else config_path(name)


def check_teleop(data: dict, plan, arm_count: int, mode: str, source_of) -> None:
    """`teleop.arms` distinct arms of the run; each `teleop.scripts` entry an arm of them whose
    script parses (spas-teleop's own parser) and drives master N = its arm; in lockstep a
    script for every teleoperated arm (the node waits for its master's sample of each cycle);
    no goal (an action, scenario.motion) for a teleoperated arm: its master moves it."""
    section = data.get("teleop") or {}
    arms = section.get("arms") or []
    where = source_of("teleop.arms")
    if len(set(arms)) != len(arms) or any(not 1 <= a <= arm_count for a in arms):
        raise ScenarioError(f"expected distinct arms of 1..{arm_count}, got {arms}",
                            "teleop.arms", where)
    scripts = script_keys(section.get("scripts"))
    for arm, name in sorted(scripts.items()):
        key = f"teleop.scripts.{arm}"
        if arm not in arms:
            raise ScenarioError(f"arm {arm} is not teleoperated (teleop.arms = {arms})", key,
                                source_of(key))
        from spas_control.tools.teleop import ScriptError, load_script

        path = resolve_script(name)
        if not path.is_file():
            raise ScenarioError(f"no such script {name!r} (nor {path})", key,
                                source_of(key))
        try:
            script = load_script(path)
        except ScriptError as exc:
            raise ScenarioError(str(exc), key, source_of(key)) from None
        if script.master != arm:
            raise ScenarioError(f"{name} drives master {script.master}; arm {arm} is driven by "
                                f"master {arm} (set `master: {arm}` in the script)", key,
                                source_of(key))
    if mode == "lockstep":
        missing = [a for a in arms if a not in scripts]
        if missing:
            raise ScenarioError(
                f"arm(s) {missing} have no script: in lockstep the teleoperation node waits "
                "for its master's sample of every cycle (give a script, or run --realtime "
                "and drive the master with spas-teleop --keyboard)", "teleop.scripts",
                source_of("teleop.scripts"))
    for action in plan.actions:
        if action.is_goal and action.arm in arms:
            raise ScenarioError(f"a goal for arm {action.arm}, which is teleoperated (its "
                                "master moves it; teleop.arms)", action.source,
                                source_of("scenario.motion" if action.source ==
                                          "scenario.motion" else "actions"))


def check_faults(items, arm_count: int, duration: float, running, source_of,
                 teleop: dict | None = None) -> None:
    """The `faults:` list (spas_control.faults): kinds, fields, times before the end, topics of
    the contract, nodes of the run (`teleop`: the scenario's section, which arms run which)."""
    if items is None:
        return
    from spas_control.faults import parse_faults
    from spas_control.launch.node_table import kind_arms
    from spas_msgs_py import topics

    names = {t.name for t in topics.topic_table(arm_count)}
    arms = tuple((teleop or {}).get("arms") or ())
    scripted = tuple(script_keys((teleop or {}).get("scripts")))
    nodes = {k.name if not k.per_arm else f"{k.namespace}{a}/{k.name}" for k in NODE_KINDS
             if k.name in running and k.name not in ("recorder", "fault_injector")
             for a in kind_arms(k.name, arm_count, arms, scripted)}
    try:
        parse_faults(items, arm_count=arm_count, duration_s=duration, topics=names, nodes=nodes)
    except ValueError as exc:
        key, _, text = str(exc).partition(": ")
        raise ScenarioError(text, key, source_of("faults")) from None
