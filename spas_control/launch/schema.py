"""The scenario file's schema: its sections, the launcher's own keys, and the error that names a
key (docs/launcher.md).

Every other key belongs to a node (`routes.section_target`); the launcher validates only these:
`scenario.name`, `description`, `mode`, `duration`, `detector.enabled`, `visualizer.enabled`,
`teleop.arms` and `teleop.scripts` (their rules across sections: `scenario_checks.check_teleop`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

EXIT_CONFIG = 2
"""Exit code of `spas-launch` for a scenario that does not validate (as
`spas_node.runtime.EXIT_CONFIG`)."""
LAYOUTS = ("stack", "isolated", "composed")
"""`spas-launch --layout`: how the nodes are grouped into processes (docs/ARCHITECTURE.md
"Deployment layouts"); the first is the default."""

SECTIONS = ("scenario", "sim", "sensor", "tissue", "estimator", "controller", "detector",
            "trajectory", "safety", "actions", "faults", "teleop", "compensator", "visualizer")
MODES = ("lockstep", "realtime")


class ScenarioError(ValueError):
    """A scenario that must not run: names the key and where it came from."""

    def __init__(self, message: str, key: str | None = None, source: str | None = None):
        self.key, self.source = key, source
        where = f"{source}: " if source else ""
        what = f"{key}: " if key else ""
        super().__init__(f"{where}{what}{message}")


@dataclass(frozen=True)
class LauncherKey:
    kind: str  # "str", "float", "bool", "choice", "arms" (list of arm numbers), "scripts"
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
    "visualizer.enabled": LauncherKey("bool", "run the visualizer (/spas/markers for Foxglove "
                                      "or RViz; docs/visualization.md), recorded with --bag",
                                      False),
    "scenario.preset": LauncherKey("str", "simulator effects preset: off or realistic "
                                   "(spas_sim.effects.PRESETS, docs/SIMULATOR.md)"),
    "teleop.arms": LauncherKey("arms", "the arms driven by a master (a teleoperation node each, "
                               "instead of the trajectory generator), e.g. [2]"),
    "teleop.scripts": LauncherKey("scripts", "{arm: master script (spas-teleop --script YAML, "
                                  "a path or one under config/)}: a virtual master per arm; "
                                  "null: none (a person drives, realtime)"),
}
NOT_BRIDGE_PARAMETERS = ("sim.base_poses", "sim.start_q")
"""Scene keys the bridge has no parameter for (the platform's bases and start joints are used,
moved with `scenario.fulcrum`)."""


def check_launcher_key(key: str, value: Any, where: str) -> None:
    spec = LAUNCHER_KEYS[key]
    if spec.kind == "str" and not isinstance(value, str):
        raise ScenarioError(f"expected a string, got {value!r} ({spec.description})", key, where)
    if spec.kind == "bool" and not isinstance(value, bool):
        raise ScenarioError(f"expected true or false, got {value!r} ({spec.description})", key,
                            where)
    if spec.kind == "choice" and value not in spec.choices:
        raise ScenarioError(f"expected one of {list(spec.choices)}, got {value!r}", key, where)
    if spec.kind == "arms" and (not isinstance(value, list) or any(
            isinstance(a, bool) or not isinstance(a, int) for a in value)):
        raise ScenarioError(f"expected a list of arm numbers, got {value!r} ({spec.description})",
                            key, where)
    if spec.kind == "scripts" and value is not None and (not isinstance(value, dict) or any(
            not isinstance(v, str) or not v for v in value.values())):
        raise ScenarioError(f"expected a mapping {{arm: script file}}, got {value!r} "
                            f"({spec.description})", key, where)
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
