"""Scenario files: loading, `--set` overrides, validation and per-node parameters.

A scenario (config/experiments/NAME.yaml; docs/CONVENTIONS.md "Scenario files", README
"Scenario keys") has the sections `scenario`, `sim`, `sensor`, `tissue`, `estimator`,
`controller`, `detector`, `trajectory` and `actions`. `load_scenario()` reads one (by name or
path, or a dict), applies `--set key=value` overrides (`parse_set`: dotted key, value parsed as
YAML; a mapping is merged into a mapping, anything else replaces), and validates EVERYTHING
before any process starts. An unknown section or key, a wrong type or a value out of range
raises `ScenarioError` naming the key and where it came from (the file, or `--set`); the CLI
exits with code 2.

Who validates what (no range table is repeated here):
- scene keys (`scenario.fulcrum`, `scenario.abdomen_stiffness`, `tissue.*`, `sensor.*`,
  `sim.physics_dt_s`, …): `spas_sim.scene_config.SceneConfig.from_dict`, then `sim_bridge`'s
  ParamSpecs;
- `controller.*`, `estimator.*`, `trajectory.*`, `detector.*`, the bridge's own `sim.*`: the
  ParamSpec list of the node that receives them (type, range, choices;
  `spas_node.runtime.ParamSpec`), and for the controller also `ControllerParams.from_mapping`
  (cross-field rules);
- `actions` and `scenario.motion`: the experiment's plan parser
  (`spas_control.experiment_plan.plan_from_scenario`), and here that the motion ends in time
  and that every goal point fits the trajectory generator's limits (`trajectory.min_duration`:
  the generator would refuse it at run time and the arm would only hold);
- the cycle: `sim.control_period_s` a whole number of `sim.physics_dt_s` (the bridge's rule);
- the start poses moved with `scenario.fulcrum` reachable (the scene's IK);
- the launcher's own keys (`scenario.name`, `description`, `mode`, `duration`, `motion`,
  `detector.enabled`): `LAUNCHER_KEYS` below.
A duration shortened by `--set`/`--duration` cuts the run: actions at or after the new end are
dropped and a motion still running at the end is kept, each with a warning (`warnings`).

Units: `scenario.duration` s, `scenario.fulcrum` m (world), `scenario.motion` {axis: world
vector, angle: rad, duration: s, start: s}, `estimator.prior_error` m; the others as their
owners document (SceneConfig, ControllerParams, the nodes' ParamSpecs).

Per-node parameters (`node_parameters`): every node of the README's node table gets a dict built
from `ROUTES` (the ONE table mapping scenario keys and derived values to node parameters; fix it
there when a node renames a parameter) plus its section's keys under their own names, with
every value coerced to the parameter's declared type (an integer given for a float parameter is
written as a float: a ROS parameter file is typed by its literals). `write_params_files` writes
`<run_dir>/params/<fqn>.yaml` as `<fully qualified node name>: {ros__parameters: …}`.

Derived values:
- the prior, the only place `scenario.fulcrum` reaches the control stack (the nodes know no true
  fulcrum): each arm's prior point is the scenario's fulcrum displaced by
  `estimator.prior_error` along that arm's START shaft axis (`prior_points`). The estimator gets
  the points as `start_pivots_m` and their mean, the fused x0, as `fulcrum_prior_m`.
  `fulcrum_prior_m` of the controllers and trajectory generators is where each arm starts
  pivoting (`start_pivots`, as `spas_control.estimator.start_pivots`): with the Kalman fusion on
  x0 for every arm, with it off each arm's own point (Table III "Kalman estimation disabled").
  The start configuration is the one the scene will use (`start_configuration`: moved with
  `scenario.fulcrum` as the scene moves it); `load_scenario` checks it is reachable.
- `stop_after_s` (bridge), `shutdown_at_end` (experiment): in lockstep the bridge ends the run
  (`scenario.duration`, once every arm answered the sample at or after it: every run of a
  scenario ends on the same sample) and the experiment stays up; in realtime the experiment's
  exit 0 ends the run (`stop_after_s` 0), or the bridge at `scenario.duration` without an
  experiment (a partial graph, `--nodes`).
"""

from __future__ import annotations

import copy
import importlib
import importlib.util
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

EXIT_CONFIG = 2
"""Exit code of `spas-launch` for a scenario that does not validate (as
`spas_node.runtime.EXIT_CONFIG`)."""
LAYOUTS = ("stack", "isolated", "composed")
"""`spas-launch --layout`: how the nodes are grouped into processes (docs/ARCHITECTURE.md
"Deployment layouts"); the first is the default."""

SECTIONS = ("scenario", "sim", "sensor", "tissue", "estimator", "controller", "detector",
            "trajectory", "safety", "actions", "faults")
MODES = ("lockstep", "realtime")


class ScenarioError(ValueError):
    """A scenario that must not run: names the key and where it came from."""

    def __init__(self, message: str, key: str | None = None, source: str | None = None):
        self.key, self.source = key, source
        where = f"{source}: " if source else ""
        what = f"{key}: " if key else ""
        super().__init__(f"{where}{what}{message}")


# =============================================================================== the node table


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
    (detector.enabled), "bag" (--bag), "faults" (the scenario has a `faults:` list).
    """

    name: str
    module: str
    params: tuple[str, ...]
    per_arm: bool
    section: str | None
    stages: tuple[int, int]
    inputs: Callable[[int | None, int], tuple[tuple[str, str], ...]]
    when: str = "always"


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
             None, (1, 0), lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                                    (_t().wrench_raw(a), "sim_bridge"))),
    NodeKind("trajectory_generator", "spas_control.nodes.trajectory_generator", ("PARAMS",),
             True, "trajectory", (1, 0), lambda a, n: ((_t().joint_states(a), "sim_bridge"),
                                                  (_t().trajectory_goal(a), "experiment"))),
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
    NodeKind("experiment", "spas_control.nodes.experiment", ("PARAMS",), False, None, (1, 0),
             lambda a, n: _per_arm(n, (_t().trajectory_reference, "trajectory_generator"))),
    NodeKind("sim_bridge", "spas_sim.bridge_node", ("BRIDGE_PARAMETERS", "_scene_specs"), False,
             "sim", (0, 1),
             lambda a, n: _per_arm(n, (_t().joint_command, "force_position_controller"),
                                   (_t().gripper_command, "experiment"))),
)
KIND = {k.name: k for k in NODE_KINDS}
SECTION_NODE = {k.section: k.name for k in NODE_KINDS if k.section}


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


# =============================================================================== the route table


@dataclass(frozen=True)
class Route:
    """`source` → parameter `parameter` of node `node`. source: a scenario key (its value, or
    its owner's default when unset) or `@name` (derived, computed in `node_parameters`).
    node "*": every node that declares the parameter; a named node must declare it (else the
    table is out of date).
    """

    source: str
    node: str
    parameter: str


ROUTES: tuple[Route, ...] = (
    # every node that has them: the cycle's mode and period, its arm, the arm count
    Route("scenario.mode", "*", "mode"),
    Route("sim.control_period_s", "*", "control_period_s"),
    Route("@arm", "*", "arm"),
    Route("@arm_count", "*", "arms"),
    Route("@arm_count", "*", "arm_count"),
    # Table III switches and the estimator's prior
    Route("estimator.kalman", "force_position_controller", "kalman"),
    Route("estimator.prior_error", "fulcrum_estimator", "prior_error_m"),
    Route("@fulcrum_prior_m", "fulcrum_estimator", "fulcrum_prior_m"),
    Route("@start_pivots_m", "fulcrum_estimator", "start_pivots_m"),
    Route("sensor.noise_force_n", "fulcrum_estimator", "sensor_noise_force_n"),
    Route("sensor.noise_torque_nm", "fulcrum_estimator", "sensor_noise_torque_nm"),
    Route("@fulcrum_prior_m", "force_position_controller", "fulcrum_prior_m"),
    Route("@fulcrum_prior_m", "trajectory_generator", "fulcrum_prior_m"),
    # tissue detector in the graph or not
    Route("detector.enabled", "fulcrum_estimator", "use_tissue_state"),
    Route("detector.enabled", "force_position_controller", "use_tissue_state"),
    Route("detector.enabled", "safety_monitor", "watch_tissue_state"),
    Route("@plan_file", "fault_injector", "plan_file"),
    # the run
    Route("@plan_file", "experiment", "plan_file"),
    Route("@stop_after_s", "sim_bridge", "stop_after_s"),
    Route("@shutdown_at_end", "experiment", "shutdown_at_end"),
    Route("@gui", "sim_bridge", "gui"),
    Route("@wait_for_start", "sim_bridge", "wait_for_start"),
    Route("@bag_dir", "recorder", "output_dir"),
    Route("@plan_file", "recorder", "scenario_file"),
)
"""The launcher's map from scenario keys to node parameters (module docstring). Keys of a
node's section not named here go to the parameter of the same name."""


@dataclass(frozen=True)
class LauncherKey:
    kind: str  # "str", "float", "bool", "choice"
    description: str
    default: Any = None
    minimum: float | None = None
    minimum_open: bool = False
    choices: tuple = ()


LAUNCHER_KEYS = {
    "scenario.name": LauncherKey("str", "scenario name (default: the file's stem)"),
    "scenario.description": LauncherKey("str", "one line on what the run shows", ""),
    "scenario.mode": LauncherKey("choice", "lockstep or realtime (docs/ARCHITECTURE.md, Time)",
                                 "lockstep", choices=MODES),
    "scenario.duration": LauncherKey("float", "simulated duration of the run, s", None,
                                     minimum=0.0, minimum_open=True),
    "detector.enabled": LauncherKey("bool", "run a tissue_detector per arm", False),
    "scenario.preset": LauncherKey("str", "simulator effects preset: off or realistic "
                                   "(spas_sim.effects.PRESETS, docs/SIMULATOR.md)"),
}
NOT_BRIDGE_PARAMETERS = ("sim.base_poses", "sim.start_q")
"""Scene keys the bridge has no parameter for (the platform's bases and start joints are used,
moved with `scenario.fulcrum`)."""


# ================================================================================== loading


class _Loader(yaml.SafeLoader):
    """YAML with 1.2's floats: PyYAML (YAML 1.1) reads `1e-6` (no dot) as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _yaml_load(stream):
    return yaml.load(stream, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def parse_set(text: str) -> tuple[str, Any]:
    """`"a.b=VALUE"` → ("a.b", VALUE parsed as YAML: `1` int, `1.0` float, `true`, `[1, 2]`,
    `{axis: [0, 1, 0]}`; an empty VALUE is null)."""
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(f"expected KEY=VALUE, got {text!r}", source="--set")
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError(f"expected a dotted key before '=', got {text!r}", source="--set")
    try:
        value = _yaml_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"value {raw!r} is not YAML ({_first_line(exc)})", key,
                            "--set") from None
    return key, value


def _first_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def resolve_scenario_path(scenario: str | Path) -> Path:
    """A scenario name (`exp4` → config/experiments/exp4.yaml of the installed package) or a
    path to a YAML file."""
    from spas_msgs_py.paths import config_path

    text = str(scenario)
    path = Path(text).expanduser()
    if path.suffix in (".yaml", ".yml") or "/" in text or path.exists():
        if not path.is_file():
            raise ScenarioError(f"no such scenario file {str(path)!r}")
        return path
    path = config_path("experiments", f"{text}.yaml")
    if not path.is_file():
        names = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise ScenarioError(f"no scenario named {text!r} (shipped: {', '.join(names)}; or give "
                            "a path to a YAML file)")
    return path


def _read_yaml(path: Path) -> dict:
    try:
        with open(path) as f:
            data = _yaml_load(f)
    except OSError as exc:
        raise ScenarioError(f"cannot read ({exc.strerror})", source=str(path)) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"not valid YAML: {_yaml_problem(exc)}", source=str(path)) from None
    return {} if data is None else data


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's several-line message as one line: the problem and where (1-based)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or _first_line(exc)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    context = getattr(exc, "context", None)
    return f"{problem}{where}" + (f" ({context})" if context else "")


def _set_key(data: dict, key: str, value: Any) -> None:
    """data[a][b] = value for key "a.b"; a mapping is merged into a mapping."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ScenarioError(f"{'.'.join(parts[:i + 1])} is not a mapping (it is "
                                f"{child!r}), so it has no key {parts[i + 1]!r}", key, "--set")
        node = child
    last = parts[-1]
    if isinstance(value, dict) and isinstance(node.get(last), dict):
        merged = copy.deepcopy(node[last])
        for k, v in value.items():
            if not isinstance(k, str):
                raise ScenarioError(f"keys must be strings, got {k!r}", key, "--set")
            _set_key(merged, k, v)
        node[last] = merged
    else:
        node[last] = copy.deepcopy(value)


def _flatten(data: dict, source_of: Callable[[str], str]) -> dict[str, Any]:
    """Nested sections → {dotted key: value}; `actions` and `scenario.motion` stay whole."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict) and prefix not in ("scenario.motion",):
            for k, v in value.items():
                if not isinstance(k, str):
                    raise ScenarioError(f"keys must be strings, got {k!r}",
                                        prefix or None, source_of(prefix))
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            flat[prefix] = value

    for section, body in data.items():
        if section in ("actions", "faults"):
            flat[section] = body
        elif isinstance(body, dict):
            walk(section, body)
        elif body is None:
            continue  # an empty section
        else:
            raise ScenarioError(f"expected a mapping of keys, got {body!r}", section,
                                source_of(section))
    return flat


# ================================================================================ node specs


_SPEC_CACHE: dict[str, Any] = {}


def _scene_config_class():
    """spas_sim.scene_config.SceneConfig (no PyBullet: validating a scenario builds no scene)."""
    from spas_sim.scene_config import SceneConfig

    return SceneConfig


def node_available(kind: str) -> bool:
    """True if the node's module is installed (the others are being written)."""
    try:
        return importlib.util.find_spec(KIND[kind].module) is not None
    except (ImportError, ValueError):
        return False


def node_specs(kind: str) -> dict[str, Any] | None:
    """{parameter name: ParamSpec} of a node, from its module; None if it is not installed."""
    if kind in _SPEC_CACHE:
        return _SPEC_CACHE[kind]
    k = KIND[kind]
    specs = None
    if node_available(kind):
        module = importlib.import_module(k.module)
        found = []
        for attr in k.params:
            value = getattr(module, attr, None)
            if value is None:
                raise ScenarioError(f"launcher table: {k.module} has no {attr!r} (its ParamSpec "
                                    "list); fix NODE_KINDS in spas_control/launch/scenario.py")
            found.extend(value() if callable(value) else value)
        specs = {s.name: s for s in found}
    _SPEC_CACHE[kind] = specs
    return specs


def _type_name(default: Any) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    if isinstance(default, float):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, (list, tuple)) and default:
        return f"a list of {_type_name(default[0]).replace('an ', '').replace('a ', '')}s"
    return type(default).__name__


def _flatten_list(value):
    out = []
    for v in value:
        if isinstance(v, (list, tuple)):
            out.extend(_flatten_list(v))
        else:
            out.append(v)
    return out


def coerce(spec, value: Any, key: str, source: str) -> Any:
    """`value` as the ROS parameter `spec` declares it (type of its default), range-checked by
    `spec.check`. Ints are accepted for floats (and written as floats); a scalar for a list is
    a one-element list; nested lists are flattened (a per-arm table)."""
    default = spec.default

    def bad(what: str):
        return ScenarioError(f"expected {what}, got {value!r} ({spec.description})", key,
                             source)

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("a number")
        value = float(value)
        if not math.isfinite(value):
            raise bad("a finite number")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
    elif isinstance(default, (list, tuple)):
        items = _flatten_list(value) if isinstance(value, (list, tuple)) else [value]
        if not items:
            raise bad(f"{_type_name(default)} (a ROS parameter array cannot be empty)")
        first = default[0]
        out = []
        for x in items:
            if isinstance(first, float):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise bad(_type_name(default) + ", finite")
                out.append(float(x))
            elif isinstance(first, int):
                if isinstance(x, bool) or not isinstance(x, int):
                    raise bad(_type_name(default))
                out.append(int(x))
            elif not isinstance(x, type(first)):
                raise bad(_type_name(default))
            else:
                out.append(x)
        value = out
    try:
        if not isinstance(value, list):
            value = spec.check(value)
        else:
            spec.check(value) if spec.choices is not None else None
    except ValueError as exc:
        raise ScenarioError(str(exc), key, source) from None
    return value


# ================================================================================ the scenario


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
        spec = _owner_spec(key)
        return None if spec is None else spec.default

    def to_yaml(self) -> str:
        head = (f"# Effective scenario {self.name!r} from {self.source}"
                + "".join(f"\n#   --set {k}={_yaml_inline(v)}" for k, v in self.overrides)
                + "\n")
        return head + yaml.safe_dump(self.data, sort_keys=False, default_flow_style=None)


def _yaml_inline(value: Any) -> str:
    """One line of YAML (it goes into a `#` comment: a wrapped line would not be commented)."""
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=float("inf"))
    return " ".join(text.strip().removesuffix("\n...").splitlines())


def section_target(key: str) -> tuple[str, str] | None:
    """(node kind, parameter) that owns a section key: the bridge for scene keys (same dotted
    name); a route whose source is the key; else the section's node, same name (None: no
    owner, or a parameter the launcher sets itself)."""
    SceneConfig = _scene_config_class()

    if key in SceneConfig.KEYS.values():
        return "sim_bridge", key
    section, _, rest = key.partition(".")
    kind = SECTION_NODE.get(section)
    if kind is None or not rest:
        return None
    for r in ROUTES:
        if r.source == key and r.node in ("*", kind):
            return kind, r.parameter
    if "." in rest or _routed(kind, rest):
        return None
    return kind, rest


def _owner_spec(key: str):
    """The ParamSpec that owns a section key (None if none or not installed)."""
    target = section_target(key)
    specs = node_specs(target[0]) if target else None
    return None if specs is None else specs.get(target[1])


def load_scenario(scenario: str | Path | Mapping, overrides: Iterable = (), *,
                  nodes: Sequence[str] | None = None) -> Scenario:
    """Read (a name, a path or a dict), override and validate a scenario (module docstring).

    overrides: `"key=value"` strings or (key, value) pairs, applied in order. nodes: the node
    kinds that will run (default: all of the README's node table); keys of a section whose node is
    not installed are refused unless that node is left out.
    """
    if isinstance(scenario, Mapping):
        data, source, stem = copy.deepcopy(dict(scenario)), "<dict>", "scenario"
    else:
        path = resolve_scenario_path(scenario)
        data, source, stem = _read_yaml(path), str(path), path.stem
    if not isinstance(data, dict):
        raise ScenarioError(f"expected a mapping of sections {SECTIONS}, got {type(data).__name__}",
                            source=source)
    pairs = [parse_set(o) if isinstance(o, str) else tuple(o) for o in overrides]
    from_set: set[str] = set()
    for key, value in pairs:
        if key.split(".", 1)[0] not in SECTIONS:
            raise ScenarioError(f"unknown section {key.split('.', 1)[0]!r} (sections: "
                                f"{', '.join(SECTIONS)})", key, "--set")
        _set_key(data, key, value)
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
    flat = _flatten(data, source_of)
    running = tuple(nodes) if nodes is not None else tuple(KIND)
    for n in running:
        if n not in KIND:
            raise ScenarioError(f"unknown node {n!r} (nodes: {', '.join(KIND)})", source="--nodes")
    return _validate(data, flat, source, source_of, stem, running, pairs)


def _validate(data: dict, flat: dict, source: str, source_of, stem: str,
              running: tuple[str, ...], pairs: list) -> Scenario:
    SceneConfig = _scene_config_class()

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
            _check_launcher_key(key, value, where)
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
            raise ScenarioError(f"unknown key (known: {', '.join(_known_keys(section))})", key,
                                where)
        kind, name = target
        specs = node_specs(kind)
        if specs is None:
            if kind not in running:
                continue  # that node is left out of this run
            raise ScenarioError(f"cannot be checked: the {kind} node ({KIND[kind].module}) is "
                                "not installed", key, where)
        spec = specs.get(name)
        if spec is None:
            raise ScenarioError(f"unknown key (known: {', '.join(_known_keys(section))})", key,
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
        _cut(data, duration, warnings)  # a run cut short on purpose (--duration) only warns
    plan = _check_plan(data, scene.arm_count, source_of)
    _check_feasible(plan, node_values["trajectory_generator"], source_of)
    _check_motion_end(sc.get("motion"), duration, source_of("scenario.motion"),
                      source_of("scenario.duration").startswith("--set"), warnings)
    _check_cycle(node_values["sim_bridge"], scene, source_of)
    _check_faults(data.get("faults"), scene.arm_count, duration, running, source_of)
    result = Scenario(data=data, values=flat, source=source, overrides=pairs, scene=scene,
                      node_values=node_values, warnings=warnings)
    start_configuration(result)  # the start poses, moved with scenario.fulcrum, reachable
    return result


def _check_faults(items, arm_count: int, duration: float, running, source_of) -> None:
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


def relay_remaps(scenario: Scenario, node: NodeInstance) -> list[tuple[str, str]]:
    """Remap rules (from, to) for a node whose output the fault_injector relays: the producer
    of each relayed topic publishes it under spas_control.faults.relay_input(topic)."""
    from spas_control.faults import relay_input, relayed_topics

    out = []
    for topic in relayed_topics(scenario.faults):
        if _producer(topic, scenario.arm_count) == (node.kind, node.arm):
            out.append((topic, relay_input(topic)))
    return out


def _producer(topic: str, arm_count: int) -> tuple[str, int | None] | None:
    """(node kind, arm) that publishes a topic, from the node table's inputs."""
    for k in NODE_KINDS:
        for a in (range(1, arm_count + 1) if k.per_arm else [None]):
            for t, producer in k.inputs(a, arm_count):
                if t == topic:
                    arm = None
                    if KIND[producer].per_arm:
                        arm = int(topic.split("/")[1][3:])
                    return producer, arm
    return None


def _routed(kind: str, parameter: str) -> bool:
    """True if ROUTES sets this parameter of this node (a section key cannot set it too)."""
    return any(r.parameter == parameter and r.node in ("*", kind) for r in ROUTES)


def _known_keys(section: str) -> list[str]:
    SceneConfig = _scene_config_class()

    keys = [k for k in LAUNCHER_KEYS if k.startswith(section + ".")]
    keys += [k for k in SceneConfig.KEYS.values()
             if k.startswith(section + ".") and k not in NOT_BRIDGE_PARAMETERS]
    if section == "scenario":
        keys.append("scenario.motion")
    kind = SECTION_NODE.get(section)
    if kind is not None:
        keys += [r.source for r in ROUTES if r.source.startswith(section + ".")]
        keys += [f"{section}.{name}" for name in (node_specs(kind) or {})
                 if section_target(f"{section}.{name}") == (kind, name)]
    return sorted(set(keys))


def _check_launcher_key(key: str, value: Any, where: str) -> None:
    spec = LAUNCHER_KEYS[key]
    if spec.kind == "str" and not isinstance(value, str):
        raise ScenarioError(f"expected a string, got {value!r} ({spec.description})", key, where)
    if spec.kind == "bool" and not isinstance(value, bool):
        raise ScenarioError(f"expected true or false, got {value!r} ({spec.description})", key,
                            where)
    if spec.kind == "choice" and value not in spec.choices:
        raise ScenarioError(f"expected one of {list(spec.choices)}, got {value!r}", key, where)
    if spec.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            raise ScenarioError(f"expected a finite number, got {value!r} ({spec.description})",
                                key, where)
        if spec.minimum is not None and (value < spec.minimum or (
                spec.minimum_open and value == spec.minimum)):
            bound = f"> {spec.minimum}" if spec.minimum_open else f">= {spec.minimum}"
            raise ScenarioError(f"{value} is out of range: must be {bound} "
                                f"({spec.description})", key, where)


def _cut(data: dict, duration: float, warnings: list[str]) -> None:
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


def _check_motion_end(motion: Any, duration: float, where: str, shortened: bool,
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


def _check_cycle(bridge: dict, scene, source_of) -> None:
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


def _check_plan(data: dict, arm_count: int, source_of):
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


def _check_feasible(plan, trajectory_values: dict, source_of) -> None:
    """Every goal point reachable in its time within the trajectory generator's limits (the
    generator would refuse it at run time and the arm would hold): the rotation angle and an
    insertion change (insertion_delta) each need trajectory.min_duration <= the point's time."""
    from spas_control.trajectory import min_duration

    specs = node_specs("trajectory_generator")
    if specs is None or any(name not in specs for name in LIMIT_PARAMETERS):
        return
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


# ========================================================================= per-node parameters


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
        if k.when == "bag" and not bag:
            continue
        if k.when == "faults" and not scenario.data.get("faults"):
            continue
        kinds.append(k.name)
    return kinds


def start_configuration(scenario: Scenario) -> list:
    """Per-arm start joint angles (6, rad) the scene will use: the platform's start, moved with
    scenario.fulcrum (spas_description.platform.platform_defaults, as the scene moves them);
    ScenarioError if unreachable."""
    from spas_description.platform import platform_defaults

    try:
        _bases, starts = platform_defaults(scenario.arm_count, tuple(scenario.scene.fulcrum_m))
    except ValueError as exc:  # names sim.arm_count or scenario.fulcrum, or the platform file
        key, _, text = str(exc).partition(": ")
        if key not in ("sim.arm_count", "scenario.fulcrum"):
            raise ScenarioError(str(exc)) from None
        raise ScenarioError(text, key, scenario.source_of(key)) from None
    return [list(map(float, q)) for q in starts]


def prior_points(scenario: Scenario):
    """(n, 3) m, world: each arm's prior point, the scenario's (true) fulcrum displaced by
    estimator.prior_error along the arm's start shaft axis (spas_control.estimator.
    start_prior_points); their mean is the prior fulcrum x0. Only the launcher knows
    scenario.fulcrum: the nodes get these points."""
    from spas_control import estimator

    error_m = scenario.owner_value("estimator.prior_error")
    return estimator.start_prior_points(scenario.scene.fulcrum_m, float(error_m),
                                        start_q=start_configuration(scenario))


def start_pivots(scenario: Scenario, points=None):
    """(n, 3) m, world: the point each arm starts pivoting about — its prior point
    (`points`, default `prior_points`), or with estimator.kalman the mean of them all, the fused
    x0 (as spas_control.estimator.start_pivots)."""
    from spas_control import estimator

    points = prior_points(scenario) if points is None else points
    if scenario.owner_value("estimator.kalman"):
        return [estimator.prior_mean(points)] * len(points)
    return points


def node_parameters(scenario: Scenario, *, run_dir: Path, bag_dir: Path | None = None,
                    gui: bool = False, nodes: Sequence[str] | None = None) -> list[NodeInstance]:
    """Every node of the run with its typed parameters (module docstring), in start-up order.
    The bridge waits for the launcher's start (`@wait_for_start`: /sim/start from the process
    launcher, `SimBridge.request_start()` from the composed one)."""
    kinds = selected_kinds(scenario, bag=bag_dir is not None, nodes=nodes)
    unavailable = [k for k in kinds if node_specs(k) is None]
    if unavailable:
        raise ScenarioError(
            "not installed: " + ", ".join(f"{k} ({KIND[k].module})" for k in unavailable)
            + ("; --bag needs the recorder node" if "recorder" in unavailable else "")
            + "; leave them out with --nodes to run the rest", source="launcher")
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
        if name == "@wait_for_start":
            return True
        if name == "@bag_dir":
            return str(bag_dir) if bag_dir is not None else None
        if name in ("@fulcrum_prior_m", "@start_pivots_m") and "points" not in derived_cache:
            derived_cache["points"] = prior_points(scenario)
            derived_cache["pivots"] = start_pivots(scenario, derived_cache["points"])
        if name == "@fulcrum_prior_m":  # a node of one arm: its start pivot; of all: x0
            from spas_control.estimator import prior_mean

            point = (prior_mean(derived_cache["points"]) if arm is None
                     else derived_cache["pivots"][arm - 1])
            return [float(v) for v in point]
        if name == "@start_pivots_m":  # each arm's prior point, flat [x1, y1, z1, x2, ...]
            return [float(v) for point in derived_cache["points"] for v in point]
        raise KeyError(name)

    out = []
    for kind in kinds:
        k = KIND[kind]
        specs = node_specs(kind)
        arms = range(1, scenario.arm_count + 1) if k.per_arm else [None]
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
                        "spas_control/launch/scenario.py", source="launcher")
                if r.source == "@arm" and arm is None:
                    continue
                value = (derived(r.source, arm) if r.source.startswith("@")
                         else scenario.owner_value(r.source))
                if value is None:
                    continue
                params[r.parameter] = coerce(spec, value, r.source, scenario.source)
            params.update(scenario.node_values.get(kind, {}))
            inst = NodeInstance(kind, f"/arm{arm}" if arm else "", arm, params)
            inst.remaps = relay_remaps(scenario, inst)
            out.append(inst)
    return out


def params_file_path(run_dir: Path, node: NodeInstance) -> Path:
    return Path(run_dir) / "params" / f"{node.label}.yaml"


def _nest(params: Mapping[str, Any]) -> dict:
    """Dotted parameter names as nested mappings (how rcl reads `scenario.fulcrum`)."""
    out: dict = {}
    for name, value in params.items():
        node = out
        parts = name.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings, flow lists (`fulcrum: [0.433, 0.0634, -0.4153]`)."""


_ParamsDumper.add_representer(
    list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def params_yaml(node: NodeInstance) -> str:
    """`<fqn>: {ros__parameters: …}` with floats written as floats (`350.0`, not `350`)."""
    body = {node.fqn: {"ros__parameters": _nest(node.parameters)}}
    return (f"# {node.fqn} parameters, written by spas-launch\n"
            + yaml.dump(body, Dumper=_ParamsDumper, sort_keys=False, default_flow_style=False,
                        width=1000))


def write_params_files(nodes: Sequence[NodeInstance], run_dir: Path) -> dict[str, Path]:
    """Write `<run_dir>/params/<fqn>.yaml` for each node; returns {fqn: path}."""
    paths = {}
    for node in nodes:
        path = params_file_path(run_dir, node)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(params_yaml(node))
        paths[node.fqn] = path
    return paths


__all__ = [
    "EXIT_CONFIG", "SECTIONS", "MODES", "ScenarioError", "NodeKind", "NODE_KINDS", "Route",
    "ROUTES", "LAUNCHER_KEYS", "Scenario", "NodeInstance", "parse_set", "resolve_scenario_path",
    "load_scenario", "node_available", "node_specs", "coerce", "selected_kinds",
    "start_configuration", "prior_points", "start_pivots", "node_parameters", "params_file_path",
    "params_yaml",
    "write_params_files",
]
