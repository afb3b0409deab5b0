"""A validated scenario (`Scenario`) and `load_scenario`: read a scenario (a name, a path or a
dict), apply `--set` overrides, and validate EVERYTHING before any process starts.

Each key is checked by its owner (docs/launcher.md "Who validates what"): scene keys by
`spas_sim.scene_config.SceneConfig`, node keys by the receiving node's ParamSpecs (`coerce`),
the controller's cross-field rules by `ControllerParams`, the launcher's keys by `schema`, the
rules across sections by `scenario_checks`. A key that fails raises `ScenarioError` naming it and
where it came from (the file or `--set`); `spas-launch` exits 2.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from spas_control.launch.coerce import coerce
from spas_control.launch.node_table import KIND, node_specs
from spas_control.launch.prior import start_configuration
from spas_control.launch.routes import known_keys, owner_spec, scene_config_class, section_target
from spas_control.launch.scenario_checks import (
    check_cycle,
    check_faults,
    check_feasible,
    check_motion_end,
    check_plan,
    check_teleop,
    cut,
    resolve_script,
    script_keys,
)
from spas_control.launch.scenario_file import (
    flatten,
    parse_set,
    read_yaml,
    resolve_scenario_path,
    set_key,
    yaml_inline,
)
from spas_control.launch.schema import (
    LAUNCHER_KEYS,
    NOT_BRIDGE_PARAMETERS,
    SECTIONS,
    ScenarioError,
    check_launcher_key,
)


@dataclass
class Scenario:
    """A validated scenario. data: the effective nested scenario (overrides applied, launcher
    defaults filled; written to `<run_dir>/scenario.yaml`); values: {dotted key: value} of
    every key given; source: the file (or "<dict>"); overrides: the --set pairs applied."""

    data: dict
    values: dict[str, Any]
    source: str
    overrides: list[tuple[str, Any]] = field(default_factory=list)
    scene: Any = None  # spas_sim.scene_config.SceneConfig
    node_values: dict[str, dict[str, Any]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.data["scenario"]["name"]

    @property
    def mode(self) -> str:
        return self.data["scenario"]["mode"]

    @property
    def duration_s(self) -> float:
        return float(self.data["scenario"]["duration"])

    @property
    def arm_count(self) -> int:
        return int(self.scene.arm_count)

    @property
    def detector_enabled(self) -> bool:
        return bool(self.data.get("detector", {}).get("enabled", False))

    @property
    def visualizer_enabled(self) -> bool:
        return bool((self.data.get("visualizer") or {}).get("enabled", False))

    @property
    def teleop_arms(self) -> tuple[int, ...]:
        """The arms driven by a master (`teleop.arms`), () without teleoperation."""
        return tuple((self.data.get("teleop") or {}).get("arms") or ())

    @property
    def teleop_scripts(self) -> dict[int, str]:
        """{arm: its virtual master's script file} (`teleop.scripts`, resolved)."""
        scripts = script_keys((self.data.get("teleop") or {}).get("scripts"))
        return {arm: str(resolve_script(name)) for arm, name in scripts.items()}

    @property
    def control_period_s(self) -> float:
        return float(self.owner_value("sim.control_period_s"))

    @property
    def faults(self) -> list:
        """The validated fault plan (spas_control.faults.Fault), [] when none."""
        from spas_control.faults import parse_faults

        return parse_faults(self.data.get("faults"), arm_count=self.arm_count)

    def source_of(self, key: str) -> str:
        """Where a key's value came from: "--set" or the file."""
        return "--set" if any(k == key or key.startswith(k + ".")
                              for k, _ in self.overrides) else self.source

    def owner_value(self, key: str) -> Any:
        """A scenario key's value, or its owner's default when unset (None if unknown)."""
        if key in self.values:
            return self.values[key]
        if key in LAUNCHER_KEYS:
            return self.data["scenario"].get(key.split(".", 1)[1]) if key.startswith(
                "scenario.") else LAUNCHER_KEYS[key].default
        spec = owner_spec(key)
        return None if spec is None else spec.default

    def to_yaml(self) -> str:
        head = (f"# Effective scenario {self.name!r} from {self.source}"
                + "".join(f"\n#   --set {k}={yaml_inline(v)}" for k, v in self.overrides)
                + "\n")
        return head + yaml.safe_dump(self.data, sort_keys=False, default_flow_style=None)


def load_scenario(scenario: str | Path | Mapping, overrides: Iterable = (), *,
                  nodes: Sequence[str] | None = None) -> Scenario:
    """Read (a name, a path or a dict), override and validate a scenario (module docstring).

    overrides: `"key=value"` strings or (key, value) pairs, applied in order. nodes: the node
    kinds that will run (default: all of the README's node table; a fault may name only these).
    """
    if isinstance(scenario, Mapping):
        data, source, stem = copy.deepcopy(dict(scenario)), "<dict>", "scenario"
    else:
        path = resolve_scenario_path(scenario)
        data, source, stem = read_yaml(path), str(path), path.stem
    if not isinstance(data, dict):
        raise ScenarioError(f"expected a mapping of sections {SECTIONS}, got {type(data).__name__}",
                            source=source)
    pairs = [parse_set(o) if isinstance(o, str) else tuple(o) for o in overrides]
    from_set: set[str] = set()
    for key, value in pairs:
        if key.split(".", 1)[0] not in SECTIONS:
            raise ScenarioError(f"unknown section {key.split('.', 1)[0]!r} (sections: "
                                f"{', '.join(SECTIONS)})", key, "--set")
        set_key(data, key, value)
        from_set.add(key)

    def source_of(key: str) -> str:
        for k in from_set:
            if key == k:
                return "--set"
            if key.startswith(k + ".") or k.startswith(key + "."):
                return f"--set {k}"
        return source

    from spas_sim.effects import expand_preset  # its keys under the scenario's own

    try:
        data = expand_preset(data)
    except ValueError as exc:
        raise ScenarioError(str(exc).partition(": ")[2], "scenario.preset",
                            source_of("scenario.preset")) from None
    for section in data:
        if section not in SECTIONS:
            raise ScenarioError(f"unknown section (sections: {', '.join(SECTIONS)})", section,
                                source_of(section))
    flat = flatten(data, source_of)
    running = tuple(nodes) if nodes is not None else tuple(KIND)
    for n in running:
        if n not in KIND:
            raise ScenarioError(f"unknown node {n!r} (nodes: {', '.join(KIND)})", source="--nodes")
    return _validate(data, flat, source, source_of, stem, running, pairs)


def _validate(data: dict, flat: dict, source: str, source_of, stem: str,
              running: tuple[str, ...], pairs: list) -> Scenario:
    SceneConfig = scene_config_class()

    scene_keys = set(SceneConfig.KEYS.values())
    bridge = node_specs("sim_bridge")
    node_values: dict[str, dict[str, Any]] = {k: {} for k in KIND}
    warnings: list[str] = []

    # 1. the scene as a whole, by its own validation (ranges, shapes, per-arm lengths)
    scene_dict = {k: v for k, v in flat.items() if k in scene_keys}
    try:
        scene = SceneConfig.from_dict(scene_dict)
    except ValueError as exc:
        key, _, text = str(exc).partition(": ")
        raise ScenarioError(text or str(exc), key, source_of(key)) from None

    # 2. every key has an owner, and its value the owner's type and range
    for key, value in flat.items():
        where = source_of(key)
        section = key.split(".", 1)[0]
        if key in ("actions", "faults") or key == "scenario.motion":
            continue
        if key in LAUNCHER_KEYS:
            check_launcher_key(key, value, where)
            continue
        if key in NOT_BRIDGE_PARAMETERS:
            raise ScenarioError("not supported by the launcher: sim_bridge has no parameter for "
                                "it (the platform's bases and start joints are used, moved "
                                "with scenario.fulcrum)", key, where)
        if key in scene_keys:
            if value is None and key == "sensor.bias":
                continue  # the scene's "no bias"
            spec = bridge.get(key)
            node_values["sim_bridge"][key] = coerce(spec, value, key, where)
            continue
        target = section_target(key) if section != "scenario" else None
        if target is None:
            raise ScenarioError(f"unknown key (known: {', '.join(known_keys(section))})", key,
                                where)
        kind, name = target
        spec = node_specs(kind).get(name)
        if spec is None:
            raise ScenarioError(f"unknown key (known: {', '.join(known_keys(section))})", key,
                                where)
        node_values[kind][name] = coerce(spec, value, key, where)

    # 3. cross-field rules of the controller (ControllerParams)
    ctrl = node_values["force_position_controller"]
    if ctrl:
        from spas_control.force_position import ControllerParams

        fields = {f.name for f in ControllerParams.__dataclass_fields__.values()}
        try:
            ControllerParams.from_mapping({k: v for k, v in ctrl.items() if k in fields})
        except ValueError as exc:
            keys = [k for k in ctrl if k in str(exc)]
            key = f"controller.{keys[0]}" if keys else "controller"
            raise ScenarioError(str(exc), key, source_of(key)) from None

    # 4. launcher keys: defaults, then motion and actions
    sc = data.setdefault("scenario", {})
    sc.setdefault("name", stem)
    for key, spec in LAUNCHER_KEYS.items():
        section, name = key.split(".", 1)
        if spec.default is not None:
            data.setdefault(section, {}).setdefault(name, spec.default)
    if sc.get("duration") is None:
        raise ScenarioError("required: the simulated duration of the run, s",
                            "scenario.duration", source)
    duration = float(sc["duration"])
    if source_of("scenario.duration").startswith("--set"):
        cut(data, duration, warnings)  # a run cut short on purpose (--duration) only warns
    plan = check_plan(data, scene.arm_count, source_of)
    check_feasible(plan, node_values["trajectory_generator"], source_of)
    check_teleop(data, plan, scene.arm_count, sc.get("mode", "lockstep"), source_of)
    check_motion_end(sc.get("motion"), duration, source_of("scenario.motion"),
                      source_of("scenario.duration").startswith("--set"), warnings)
    check_cycle(node_values["sim_bridge"], scene, source_of)
    check_faults(data.get("faults"), scene.arm_count, duration, running, source_of,
                 data.get("teleop"))
    result = Scenario(data=data, values=flat, source=source, overrides=pairs, scene=scene,
                      node_values=node_values, warnings=warnings)
    start_configuration(result)  # the start poses, moved with scenario.fulcrum, reachable
    return result
