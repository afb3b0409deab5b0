"""The launcher's node table: every node kind of the README's node table (`NODE_KINDS`), its
module, ParamSpecs (`node_specs`), section, start-up stage (`start_stages`) and the topics it may
subscribe, with their producers (readiness; `producer` of a topic).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from spas_control.launch.schema import ScenarioError


@dataclass(frozen=True)
class NodeKind:
    """One row of the README's node table as the launcher runs it.

    name: node name = console-script name; module: Python module with `main()` and the Node
    class; params: attributes of the module holding its `ParamSpec`s (a callable is called);
    per_arm: one per arm in `/armN`; section: the scenario section whose keys are its
    parameters; stages: start-up stage (lockstep, realtime), see `start_stages`;
    inputs(arm, arm_count): (topic,
    producer kind) of what it may subscribe (readiness: each one it does subscribe is matched
    to a publisher when the producer is part of the run); when: "always", "detector"
    (detector.enabled), "visualizer" (visualizer.enabled), "bag" (--bag), "faults" (the
    scenario has a `faults:` list).
    arms (per-arm kinds): "all", "driven" (the arms not teleoperated: their goals come from the
    experiment), "teleop" (the arms of `teleop.arms`), "scripted" (those of `teleop.scripts`);
    namespace: the prefix of a per-arm node's namespace, "arm" (/armN) or "master" (/masterN).
    """

    name: str
    module: str
    params: tuple[str, ...]
    per_arm: bool
    section: str | None
    stages: tuple[int, int]
    inputs: Callable[[int | None, int], tuple[tuple[str, str], ...]]
    when: str = "always"
    arms: str = "all"
    namespace: str = "arm"


def _t():
    from spas_msgs_py import topics

    return topics


def _per_arm(n: int, *pairs) -> tuple[tuple[str, str], ...]:
    """(topic of every arm, producer) for each (topic function, producer kind)."""
    return tuple((fn(i), producer) for i in range(1, n + 1) for fn, producer in pairs)


NODE_KINDS: tuple[NodeKind, ...] = (
    NodeKind("recorder", "spas_control.nodes.recorder", ("PARAMS",), False, None, (0, 0),
             lambda a, n: ((_t().CLOCK, "sim_bridge"),), when="bag"),
    NodeKind("wrench_compensator", "spas_control.nodes.wrench_compensator", ("PARAMS",), True,
             "compensator", (1, 0), lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                                    (_t().wrench_raw(a), "sim_bridge"))),
    NodeKind("trajectory_generator", "spas_control.nodes.trajectory_generator", ("PARAMS",),
             True, "trajectory", (1, 0), lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                                                  (_t().trajectory_goal(a), "experiment")),
             arms="driven"),
    NodeKind("teleoperation", "spas_control.nodes.teleoperation", ("PARAMS",), True, "teleop",
             (1, 0), lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                                   (_t().wrench(a), "wrench_compensator"),
                                   (_t().FULCRUM_ESTIMATE, "fulcrum_estimator"),
                                   (_t().master_pose(a), "virtual_master"),
                                   (_t().master_buttons(a), "virtual_master"),
                                   (_t().master_clutch(a), "virtual_master")),
             arms="teleop"),
    NodeKind("virtual_master", "spas_control.tools.teleop", ("PARAMS",), True, None, (1, 0),
             lambda a, n: ((_t().CLOCK, "sim_bridge"),
                           (_t().master_force_command(a), "teleoperation")),
             arms="scripted", namespace="master"),
    NodeKind("tissue_detector", "spas_control.nodes.tissue_detector", ("PARAMS",), True,
             "detector", (1, 0), lambda a, n: ((_t().wrench(a), "wrench_compensator"),
                                          (_t().joint_states(a), "sim_bridge")),
             when="detector"),
    NodeKind("fulcrum_estimator", "spas_control.nodes.fulcrum_estimator", ("_param_specs",),
             False,
             "estimator", (1, 0), lambda a, n: _per_arm(n, (_t().wrench, "wrench_compensator"),
                                                   (_t().joint_states, "sim_bridge"),
                                                   (_t().tissue_state, "tissue_detector"))),
    NodeKind("force_position_controller", "spas_control.nodes.force_position_controller",
             ("PARAMS",), True, "controller", (2, 0),
             lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                           (_t().wrench(a), "wrench_compensator"),
                           (_t().trajectory_reference(a), "trajectory_generator"),
                           (_t().trajectory_reference(a), "teleoperation"),
                           (_t().FULCRUM_ESTIMATE, "fulcrum_estimator"),
                           (_t().fulcrum_measurement(a), "fulcrum_estimator"),
                           (_t().tissue_state(a), "tissue_detector"))),
    NodeKind("safety_monitor", "spas_control.nodes.safety_monitor", ("PARAMS",), False,
             "safety", (1, 0),
             lambda a, n: ((_t().CLOCK, "sim_bridge"),)
             + _per_arm(n, (_t().wrench_raw, "sim_bridge"), (_t().joint_states, "sim_bridge"),
                        (_t().wrench, "wrench_compensator"),
                        (_t().joint_command, "force_position_controller"),
                        (_t().tissue_state, "tissue_detector"))
             + ((_t().FULCRUM_ESTIMATE, "fulcrum_estimator"),)),
    NodeKind("fault_injector", "spas_control.nodes.fault_injector", ("PARAMS",), False, None,
             (0, 0), lambda a, n: ((_t().CLOCK, "sim_bridge"),), when="faults"),
    # a consumer only: its inputs are listed for readiness, no node waits for its output
    NodeKind("visualizer", "spas_control.nodes.visualizer", ("PARAMS",), False, "visualizer",
             (1, 0), lambda a, n: _per_arm(n, (_t().joint_states, "sim_bridge"),
                                           (_t().wrench, "wrench_compensator"))
             + ((_t().FULCRUM_ESTIMATE, "fulcrum_estimator"),), when="visualizer"),
    NodeKind("experiment", "spas_control.nodes.experiment", ("PARAMS",), False, None, (1, 0),
             lambda a, n: _per_arm(n, (_t().trajectory_reference, "trajectory_generator"),
                                   (_t().trajectory_reference, "teleoperation"))),
    NodeKind("sim_bridge", "spas_sim.bridge_node", ("BRIDGE_PARAMETERS", "scene_specs"), False,
             "sim", (0, 1),
             lambda a, n: _per_arm(n, (_t().joint_command, "force_position_controller"),
                                   (_t().gripper_command, "experiment"))),
)
KIND = {k.name: k for k in NODE_KINDS}
SECTION_NODE = {k.section: k.name for k in NODE_KINDS if k.section}


def kind_arms(kind: str, arm_count: int, teleop_arms=(), scripted_arms=()) -> list[int | None]:
    """The arms a node kind runs for ([None]: one global node), by its `arms` rule."""
    k = KIND[kind]
    if not k.per_arm:
        return [None]
    every = range(1, arm_count + 1)
    return {"all": list(every), "driven": [a for a in every if a not in teleop_arms],
            "teleop": [a for a in every if a in teleop_arms],
            "scripted": [a for a in every if a in scripted_arms]}[k.arms]


def start_stages(mode: str) -> dict[str, int]:
    """{node kind: start-up stage} in a mode; a stage starts once the one before is up and
    matched, and the LAST stage is the one that sets the loop going, so it starts after a
    settle time for DDS endpoint matching (the graph can list an endpoint a second before a
    given subscriber has matched it).

    lockstep: (0) the bridge and the recorder, so the recorder has the stack's start-up to
    match the bridge; (1) compensators, trajectory generators, detectors, estimator,
    experiment; (2) the controllers, whose answers advance the loop. The bridge sends sample 0
    at the launcher's /sim/start, after the last stage: nothing that nobody waits for (the
    experiment's goals, the recorder) can fall behind the first samples.
    realtime: (0) everything but the bridge, (1) the bridge: simulated time starts with the
    clock, so everything is there first.
    Starting the stack as one stage, not one kind at a time, matters on two cores: exp4's ten
    processes took 17.7 s to come up one kind per stage, 6.8 s in one."""
    column = 0 if mode == "lockstep" else 1
    return {k.name: k.stages[column] for k in NODE_KINDS}


_SPEC_CACHE: dict[str, Any] = {}


def node_specs(kind: str) -> dict[str, Any]:
    """{parameter name: ParamSpec} of a node, from its module (imported on first use)."""
    if kind in _SPEC_CACHE:
        return _SPEC_CACHE[kind]
    k = KIND[kind]
    module = importlib.import_module(k.module)
    found = []
    for attr in k.params:
        value = getattr(module, attr, None)
        if value is None:
            raise ScenarioError(f"launcher table: {k.module} has no {attr!r} (its ParamSpec "
                                "list); fix NODE_KINDS in spas_control/launch/node_table.py")
        found.extend(value() if callable(value) else value)
    specs = _SPEC_CACHE[kind] = {s.name: s for s in found}
    return specs


def producer(topic: str, arm_count: int, teleop_arms=()) -> tuple[str, int | None] | None:
    """(node kind, arm) that publishes a topic, from the node table's inputs (a teleoperated
    arm's reference: its teleoperation node, else its trajectory generator)."""
    for k in NODE_KINDS:
        for a in (range(1, arm_count + 1) if k.per_arm else [None]):
            for t, who in k.inputs(a, arm_count):
                if t == topic:
                    arm = None
                    if KIND[who].per_arm:
                        arm = int("".join(c for c in topic.split("/")[1] if c.isdigit()))
                    if arm is not None and arm not in kind_arms(who, arm_count, teleop_arms,
                                                                teleop_arms):
                        continue
                    return who, arm
    return None
