"""Which node parameter each scenario key sets: `ROUTES`, the one table of scenario keys and
derived values (`@name`) → node parameters (fix it there when a node renames a parameter), and
`section_target` for the keys it does not name (a section's key goes to the parameter of the
same name of the section's node; scene keys go to `sim_bridge` under their dotted name).
"""

from __future__ import annotations

from dataclasses import dataclass

from spas_control.launch.node_table import SECTION_NODE, node_specs
from spas_control.launch.schema import LAUNCHER_KEYS, NOT_BRIDGE_PARAMETERS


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
    Route("@platform_file", "*", "platform_file"),  # the robot description of the run
    # Table III switches and the estimator's prior
    Route("estimator.kalman", "force_position_controller", "kalman"),
    Route("estimator.prior_error", "fulcrum_estimator", "prior_error_m"),
    Route("@fulcrum_prior_m", "fulcrum_estimator", "fulcrum_prior_m"),
    Route("@start_pivots_m", "fulcrum_estimator", "start_pivots_m"),
    Route("sensor.noise_force_n", "fulcrum_estimator", "sensor_noise_force_n"),
    Route("sensor.noise_torque_nm", "fulcrum_estimator", "sensor_noise_torque_nm"),
    Route("@fulcrum_prior_m", "force_position_controller", "fulcrum_prior_m"),
    Route("@fulcrum_prior_m", "trajectory_generator", "fulcrum_prior_m"),
    Route("@fulcrum_prior_m", "teleoperation", "fulcrum_prior_m"),
    # the channels fusion model: each channel's offset from the port axis (zeros with paper)
    Route("@channel_offsets_m", "fulcrum_estimator", "channel_offsets_m"),
    Route("@channel_offset_m", "force_position_controller", "channel_offset_m"),
    Route("@channel_offset_m", "teleoperation", "channel_offset_m"),
    # tissue detector in the graph or not
    Route("detector.enabled", "fulcrum_estimator", "use_tissue_state"),
    Route("detector.enabled", "force_position_controller", "use_tissue_state"),
    Route("detector.enabled", "safety_monitor", "watch_tissue_state"),
    # the visualizer draws the simulator's tissue surface
    Route("tissue.enabled", "visualizer", "tissue_enabled"),
    Route("tissue.depth", "visualizer", "tissue_depth_m"),
    Route("@plan_file", "fault_injector", "plan_file"),
    # the run
    Route("@plan_file", "experiment", "plan_file"),
    Route("@stop_after_s", "sim_bridge", "stop_after_s"),
    Route("@shutdown_at_end", "experiment", "shutdown_at_end"),
    Route("@gui", "sim_bridge", "gui"),
    Route("@wait_for_start", "sim_bridge", "wait_for_start"),
    Route("@bag_dir", "recorder", "output_dir"),
    Route("@plan_file", "recorder", "scenario_file"),
    Route("@recorder_topics", "recorder", "topics"),
    # teleoperation: a virtual master per scripted arm, master N drives arm N
    Route("@script_file", "virtual_master", "script_file"),
    Route("@arm", "virtual_master", "master"),
)
"""The launcher's map from scenario keys to node parameters (module docstring). Keys of a
node's section not named here go to the parameter of the same name."""


def scene_config_class():
    """spas_sim.scene_config.SceneConfig (no PyBullet: validating a scenario builds no scene)."""
    from spas_sim.scene_config import SceneConfig

    return SceneConfig


def section_target(key: str) -> tuple[str, str] | None:
    """(node kind, parameter) that owns a section key: the bridge for scene keys (same dotted
    name); a route whose source is the key; else the section's node, same name (None: no
    owner, or a parameter the launcher sets itself)."""
    SceneConfig = scene_config_class()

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


def owner_spec(key: str):
    """The ParamSpec that owns a section key (None if it has no owner)."""
    target = section_target(key)
    return None if target is None else node_specs(target[0]).get(target[1])


def _routed(kind: str, parameter: str) -> bool:
    """True if ROUTES sets this parameter of this node (a section key cannot set it too)."""
    return any(r.parameter == parameter and r.node in ("*", kind) for r in ROUTES)


def known_keys(section: str) -> list[str]:
    SceneConfig = scene_config_class()

    keys = [k for k in LAUNCHER_KEYS if k.startswith(section + ".")]
    keys += [k for k in SceneConfig.KEYS.values()
             if k.startswith(section + ".") and k not in NOT_BRIDGE_PARAMETERS]
    if section == "scenario":
        keys.append("scenario.motion")
    kind = SECTION_NODE.get(section)
    if kind is not None:
        keys += [r.source for r in ROUTES if r.source.startswith(section + ".")]
        keys += [f"{section}.{name}" for name in node_specs(kind)
                 if section_target(f"{section}.{name}") == (kind, name)]
    return sorted(set(keys))
