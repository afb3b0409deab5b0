"""The scene's keys as `sim_bridge` ROS parameters: `scene_specs` declares one per key of
`spas_sim.scene_config.SceneConfig` under the scenario's dotted name (`scenario.fulcrum`,
`tissue.stiffness`, ...; units in the descriptions), and `scene_config_from_parameters` turns the
declared values back into the SceneConfig the scene is built from (ConfigError naming the
parameter). No PyBullet.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spas_node.runtime import ConfigError, ParamSpec
from spas_sim.effects import PARAMETER_DESCRIPTIONS
from spas_sim.scene_config import SceneConfig

_NOT_PARAMETERS = ("base_poses", "start_q_rad", "sensor_bias")
_SCENE_DESCRIPTIONS = {
    "arm_count": "number of arms in the scene",
    "fulcrum_m": "true fulcrum [x, y, z], m, world",
    "K_a": "abdominal wall stiffness K_a of eq. (2), N/m",
    "abdomen_damping": "abdominal wall damping, N*s/m",
    "channel_clearance_m": "radial clearance of each instrument's channel, m (one, or per arm)",
    "channel_stiffness": "channel wall penalty stiffness, N/m",
    "breathing_amplitude_m": "breathing motion of the true fulcrum along world z, m (0: off)",
    "breathing_frequency_hz": "breathing frequency, Hz",
    "seed": "noise and random-bias seed",
    "tissue_enabled": "tissue surface present",
    "tissue_stiffness": "tissue normal stiffness, N/m",
    "tissue_depth_m": "tissue surface depth below the fulcrum along the port axis, m",
    "tissue_damping": "tissue damping, N*s/m",
    "tissue_friction": "tissue Coulomb friction coefficient",
    "grasp_stiffness": "grasp spring stiffness, N/m",
    "sensor_bias_random_force_n": "std dev of a random F/T force bias, N",
    "sensor_bias_random_torque_nm": "std dev of a random F/T torque bias, N*m",
    "sensor_noise_force_n": "F/T force noise std dev per sample, N",
    "sensor_noise_torque_nm": "F/T torque noise std dev per sample, N*m",
    "sensor_time_constant_s": "F/T internal low-pass time constant, s",
    "physics_dt_s": "physics step, s",
    "joint_time_constant_s": "first-order joint speed response time constant, s",
    "gripper_time_constant_s": "gripper jaw response time constant, s",
    **PARAMETER_DESCRIPTIONS,  # the simulator effects' keys (docs/SIMULATOR.md)
}


def scene_specs() -> list[ParamSpec]:
    """A ParamSpec per scene key of SceneConfig, same dotted name (`scenario.fulcrum`, ...)."""
    specs = []
    for f in dataclasses.fields(SceneConfig):
        if f.name in _NOT_PARAMETERS or f.name not in SceneConfig.KEYS:
            continue
        default = f.default
        if f.name == "channel_clearance_m":
            default = [float(default)]
        elif isinstance(default, tuple):
            default = [float(x) for x in default]
        elif isinstance(default, float) or (isinstance(default, int)
                                            and not isinstance(default, bool)):
            default = type(default)(default)
        specs.append(ParamSpec(SceneConfig.KEYS[f.name], default,
                               _SCENE_DESCRIPTIONS.get(f.name, f.name),
                               min=0 if isinstance(default, (int, float))
                               and not isinstance(default, bool) else None))
    specs.append(ParamSpec("sensor.bias", [0.0] * 6,
                           "F/T bias [Fx,Fy,Fz,Mx,My,Mz] (N, N*m): 6 values for every arm, or "
                           "6 per arm; all zeros: none (then sensor.bias_random applies)"))
    return specs


def scene_config_from_parameters(p: dict) -> SceneConfig:
    """The declared parameters' values (`p`) → the scene's SceneConfig (ConfigError naming the
    parameter)."""
    values = {key: p[key] for key in SceneConfig.KEYS.values()
              if key in p and key != "sensor.bias"}
    clearance = values.get("scenario.channel_clearance")
    if clearance is not None and len(clearance) == 1:
        values["scenario.channel_clearance"] = clearance[0]
    bias = np.asarray(p["sensor.bias"], dtype=float)
    n = int(p["sim.arm_count"])
    if np.any(bias != 0.0):
        if bias.size == 6:
            bias = np.tile(bias, (n, 1))
        elif bias.size == 6 * n:
            bias = bias.reshape(n, 6)
        else:
            raise ConfigError(f"parameter 'sensor.bias': expected 6 or {6 * n} values, got "
                              f"{bias.size}")
        values["sensor.bias"] = bias.tolist()
    try:
        return SceneConfig.from_dict(values)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
