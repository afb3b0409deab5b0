"""Every node of a run with its typed parameters (`node_parameters` → `NodeInstance`s): the
values of `ROUTES` (scenario keys and derived values) plus its section's keys, each coerced to
the parameter's declared type, and the remaps of a topic the fault injector relays.
docs/launcher.md lists the derived values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spas_control.launch.coerce import coerce
from spas_control.launch.node_table import (
    KIND,
    NODE_KINDS,
    kind_arms,
    node_specs,
    producer,
    start_stages,
)
from spas_control.launch.prior import channel_offsets, prior_points, start_pivots
from spas_control.launch.routes import ROUTES
from spas_control.launch.schema import ScenarioError

if TYPE_CHECKING:
    from spas_control.launch.scenario import Scenario


@dataclass
class NodeInstance:
    """One node of a run: kind, namespace ("" or "/armN"), arm (None for global nodes),
    parameters (typed as declared), the module and the readiness inputs."""

    kind: str
    namespace: str
    arm: int | None
    parameters: dict[str, Any]
    remaps: list[tuple[str, str]] = field(default_factory=list)

    @property
    def fqn(self) -> str:
        return f"{self.namespace}/{self.kind}"

    @property
    def label(self) -> str:
        return self.fqn.lstrip("/")

    @property
    def module(self) -> str:
        return KIND[self.kind].module

    def stage(self, mode: str) -> int:
        return start_stages(mode)[self.kind]

    def inputs(self, arm_count: int) -> tuple[tuple[str, str], ...]:
        """(topic, producer kind) of what this node may subscribe (readiness)."""
        return tuple(KIND[self.kind].inputs(self.arm, arm_count))


def selected_kinds(scenario: Scenario, *, bag: bool, nodes: Sequence[str] | None = None
                   ) -> list[str]:
    """The node kinds of this run, in start-up order."""
    kinds = []
    stages = start_stages(scenario.mode)
    for k in sorted(NODE_KINDS, key=lambda k: stages[k.name]):
        if nodes is not None and k.name not in nodes:
            continue
        if k.when == "detector" and not scenario.detector_enabled:
            continue
        if k.when == "visualizer" and not scenario.visualizer_enabled:
            continue
        if k.when == "bag" and not bag:
            continue
        if k.when == "faults" and not scenario.data.get("faults"):
            continue
        kinds.append(k.name)
    return kinds


def node_parameters(scenario: Scenario, *, run_dir: Path, bag_dir: Path | None = None,
                    gui: bool = False, nodes: Sequence[str] | None = None) -> list[NodeInstance]:
    """Every node of the run with its typed parameters (module docstring), in start-up order.
    The bridge waits for the launcher's start (`@wait_for_start`: /sim/start from the process
    launcher, `SimBridge.request_start()` from the composed one)."""
    kinds = selected_kinds(scenario, bag=bag_dir is not None, nodes=nodes)
    derived_cache: dict[str, Any] = {}

    def derived(name: str, arm: int | None) -> Any:
        if name == "@arm":
            return arm
        if name == "@arm_count":
            return scenario.arm_count
        if name == "@plan_file":
            return str(Path(run_dir) / "scenario.yaml")
        if name == "@stop_after_s":
            lockstep = scenario.mode == "lockstep"
            return 0.0 if "experiment" in kinds and not lockstep else scenario.duration_s
        if name == "@shutdown_at_end":
            return scenario.mode != "lockstep"
        if name == "@gui":
            return bool(gui)
        if name == "@platform_file":  # $SPAS_PLATFORM or the package's: named in every params file
            from spas_description.platform import platform_file

            return str(platform_file())
        if name == "@wait_for_start":
            return True
        if name == "@bag_dir":
            return str(bag_dir) if bag_dir is not None else None
        if name == "@recorder_topics":  # the contract's, plus the teleoperated arms' topics
            if not scenario.teleop_arms and "visualizer" not in kinds:  # but the unstamped
                return None  # clutch (Bool), the stamped buttons carry it: a bag's records
            from spas_msgs_py import topics  # are all stamped by sample; and the markers

            return ["all", *(t.name for t in topics.teleop_topic_table(scenario.teleop_arms)
                             if t.type != topics.BOOL_TYPE),
                    *(t.name for t in topics.VISUALIZER_TOPICS if "visualizer" in kinds)]
        if name == "@script_file":
            return scenario.teleop_scripts[arm]
        if name in ("@fulcrum_prior_m", "@start_pivots_m") and "points" not in derived_cache:
            derived_cache["points"] = prior_points(scenario)
            derived_cache["pivots"] = start_pivots(scenario, derived_cache["points"])
        if name == "@fulcrum_prior_m":  # a node of one arm: its start pivot; of all: x0
            from spas_control.estimator import prior_mean

            point = (prior_mean(derived_cache["points"], channel_offsets(scenario))
                     if arm is None else derived_cache["pivots"][arm - 1])
            return [float(v) for v in point]
        if name in ("@channel_offsets_m", "@channel_offset_m"):  # estimator.model: channels
            offsets = channel_offsets(scenario)
            if offsets is None:  # paper: the nodes' defaults (no offsets)
                return None
            flat = [float(v) for o in offsets for v in o]
            return flat if arm is None else flat[3 * (arm - 1):3 * arm]
        if name == "@start_pivots_m":  # each arm's prior point, flat [x1, y1, z1, x2, ...]
            return [float(v) for point in derived_cache["points"] for v in point]
        raise KeyError(name)

    out = []
    for kind in kinds:
        k = KIND[kind]
        specs = node_specs(kind)
        arms = kind_arms(kind, scenario.arm_count, scenario.teleop_arms,
                         tuple(scenario.teleop_scripts))
        for arm in arms:
            params: dict[str, Any] = {}
            for r in ROUTES:
                if r.node not in ("*", kind):
                    continue
                spec = specs.get(r.parameter)
                if spec is None:
                    if r.node == "*":
                        continue
                    raise ScenarioError(
                        f"launcher table: {kind} declares no parameter {r.parameter!r} (its "
                        f"parameters: {', '.join(sorted(specs))}); fix ROUTES in "
                        "spas_control/launch/routes.py", source="launcher")
                if r.source == "@arm" and arm is None:
                    continue
                value = (derived(r.source, arm) if r.source.startswith("@")
                         else scenario.owner_value(r.source))
                if value is None:
                    continue
                params[r.parameter] = coerce(spec, value, r.source, scenario.source)
            params.update(scenario.node_values.get(kind, {}))
            inst = NodeInstance(kind, f"/{k.namespace}{arm}" if arm else "", arm, params)
            inst.remaps = relay_remaps(scenario, inst)
            out.append(inst)
    return out


def relay_remaps(scenario: Scenario, node: NodeInstance) -> list[tuple[str, str]]:
    """Remap rules (from, to) for a node whose output the fault_injector relays: the producer
    of each relayed topic publishes it under spas_control.faults.relay_input(topic)."""
    from spas_control.faults import relay_input, relayed_topics

    out = []
    for topic in relayed_topics(scenario.faults):
        if producer(topic, scenario.arm_count, scenario.teleop_arms) == (node.kind, node.arm):
            out.append((topic, relay_input(topic)))
    return out
