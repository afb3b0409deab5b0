"""The scene's configuration (`SceneConfig`): the scenario keys of the simulated platform
(README "Scenario keys"), validated. No PyBullet here: the launcher validates a scenario with
it before anything starts; `spas_sim.scene.SpasScene` builds the scene from it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from spas_description import PAPER_FULCRUM_M as FULCRUM_M  # the paper's F, m, world

# ------------------------------------------------------------------------------ configuration

_KEYS = {
    # field: (scenario key, meaning for the error message)
    "arm_count": ("sim.arm_count", "an integer >= 1"),
    "fulcrum_m": ("scenario.fulcrum", "[x, y, z] in m, finite"),
    "K_a": ("scenario.abdomen_stiffness", "a finite number > 0 (N/m)"),
    "abdomen_damping": ("scenario.abdomen_damping", "a finite number >= 0 (N·s/m)"),
    "channel_clearance_m": ("scenario.channel_clearance",
                            "a number >= 0 (m) or one per arm"),
    "channel_stiffness": ("scenario.channel_stiffness", "a finite number > 0 (N/m)"),
    "shared_port": ("scenario.shared_port", "true or false"),
    "breathing_amplitude_m": ("scenario.breathing.amplitude", "a finite number >= 0 (m)"),
    "breathing_frequency_hz": ("scenario.breathing.frequency", "a finite number >= 0 (Hz)"),
    "seed": ("scenario.seed", "an integer >= 0"),
    "tissue_enabled": ("tissue.enabled", "true or false"),
    "tissue_stiffness": ("tissue.stiffness", "a finite number > 0 (N/m)"),
    "tissue_depth_m": ("tissue.depth", "a finite number > 0 (m)"),
    "tissue_damping": ("tissue.damping", "a finite number >= 0 (N·s/m)"),
    "tissue_friction": ("tissue.friction", "a finite number >= 0 (Coulomb μ)"),
    "grasp_stiffness": ("tissue.grasp_stiffness", "a finite number > 0 (N/m)"),
    "sensor_bias": ("sensor.bias", "null, or [Fx, Fy, Fz, Mx, My, Mz] (N, N·m) for every arm "
                                   "or one per arm"),
    "sensor_bias_random_force_n": ("sensor.bias_random.force_n", "a finite number >= 0 (N)"),
    "sensor_bias_random_torque_nm": ("sensor.bias_random.torque_nm",
                                     "a finite number >= 0 (N·m)"),
    "sensor_noise_force_n": ("sensor.noise_force_n", "a finite number >= 0 (N)"),
    "sensor_noise_torque_nm": ("sensor.noise_torque_nm", "a finite number >= 0 (N·m)"),
    "sensor_time_constant_s": ("sensor.time_constant_s", "a finite number >= 0 (s)"),
    "physics_dt_s": ("sim.physics_dt_s", "a finite number in (0, 0.01] (s)"),
    "joint_time_constant_s": ("sim.joint_time_constant_s", "a finite number >= 0 (s)"),
    "gripper_time_constant_s": ("sim.gripper_time_constant_s", "a finite number >= 0 (s)"),
    "base_poses": ("sim.base_poses", "null or one 4x4 T_world_base per arm"),
    "start_q_rad": ("sim.start_q", "null or one list of 6 joint angles (rad) per arm"),
    # simulator effects (docs/SIMULATOR.md), all off by default
    "channel_offsets_m": ("scenario.port.channel_offsets",
                          "[x, y] (m, world, from the port axis) for every arm or one per arm, "
                          "flat [x1, y1, x2, y2, ...], finite"),
    "port_rotational_stiffness": ("scenario.port.rotational_stiffness",
                                  "a finite number > 0 (N·m/rad)"),
    "foam_stiffness": ("scenario.port.foam_stiffness", "a finite number >= 0 (N/m, 0: rigid)"),
    "wall_stiffening_length_m": ("scenario.wall.stiffening_length",
                                 "a finite number >= 0 (m, 0: linear)"),
    "wall_relaxation_fraction": ("scenario.wall.relaxation_fraction",
                                 "a number in [0, 1) (fraction of K_a)"),
    "wall_relaxation_time_s": ("scenario.wall.relaxation_time_s", "a finite number > 0 (s)"),
    "friction_axial_coulomb_n": ("scenario.friction.axial_coulomb_n",
                                 "a finite number >= 0 (N)"),
    "friction_axial_viscous": ("scenario.friction.axial_viscous_n_s_per_m",
                               "a finite number >= 0 (N·s/m)"),
    "friction_axial_band_m_s": ("scenario.friction.axial_stiction_band_m_s",
                                "a finite number > 0 (m/s)"),
    "friction_torsional_coulomb_nm": ("scenario.friction.torsional_coulomb_nm",
                                      "a finite number >= 0 (N·m)"),
    "friction_torsional_viscous": ("scenario.friction.torsional_viscous_nm_s_per_rad",
                                   "a finite number >= 0 (N·m·s/rad)"),
    "friction_torsional_band_rad_s": ("scenario.friction.torsional_stiction_band_rad_s",
                                      "a finite number > 0 (rad/s)"),
    "drift_walk_force_n": ("sensor.drift.random_walk_force_n",
                           "a finite number >= 0 (N/sqrt(s))"),
    "drift_walk_torque_nm": ("sensor.drift.random_walk_torque_nm",
                             "a finite number >= 0 (N·m/sqrt(s))"),
    "drift_ramp_force_n_per_s": ("sensor.drift.ramp_force_n_per_s",
                                 "a finite number >= 0 (N/s, std dev of each axis' rate)"),
    "drift_ramp_torque_nm_per_s": ("sensor.drift.ramp_torque_nm_per_s",
                                   "a finite number >= 0 (N·m/s, std dev of each axis' rate)"),
    "drift_fixed_ramp_force_n_per_s": ("sensor.drift.fixed_ramp_force_n_per_s",
                                       "a finite number (N/s, every arm's F_x bias ramp)"),
    "command_delay_cycles": ("sim.command_delay_cycles", "an integer in 0..3 (commands)"),
    "joint_backlash_rad": ("sim.joint_backlash_rad", "a finite number >= 0 (rad)"),
}
_FIELD_OF_KEY = {key: field for field, (key, _) in _KEYS.items()}
_STRICT_SECTIONS = ("tissue", "sensor", "scenario.port", "scenario.wall", "scenario.friction")
"""Sections owned by the scene: an unknown key there is an error (a typo would be silent)."""


def _bad(field: str, value) -> ValueError:
    key, meaning = _KEYS[field]
    return ValueError(f"{key}: expected {meaning}, got {value!r}")


def _number(field, value, lo=None, lo_open=False, hi=None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _bad(field, value)
    x = float(value)
    if not math.isfinite(x) or (lo is not None and (x < lo or (lo_open and x == lo))) or (
            hi is not None and x > hi):
        raise _bad(field, value)
    return x


def _integer(field, value, lo) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise _bad(field, value)
    return int(value)


def _array(field, value, shape):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _bad(field, value) from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise _bad(field, value)
    return arr


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """Scene parameters; the scenario key of each field is in `SceneConfig.KEYS` (README
    "Scenario keys"). Defaults run the paper's set-up: fulcrum F, K_a = 350 N/m, 0.5 mm
    clearance, tissue 0.15 m below F, no bias, no noise, breathing off. Invalid values raise
    ValueError naming the scenario key."""

    arm_count: int = 2
    fulcrum_m: tuple = FULCRUM_M
    K_a: float = 350.0
    """Abdominal wall stiffness K_a of eq. (2), N/m."""
    abdomen_damping: float = 5.0
    """Abdominal wall damping c_a, N·s/m (port relaxes with c_a/K_a = 14 ms)."""
    channel_clearance_m: float | tuple = 0.0005
    """Radial clearance δ of each instrument's channel, m (one number, or one per arm)."""
    channel_stiffness: float = 1.0e5
    """Channel wall stiffness k_c, N/m (penalty; steady error K_a/(K_a + k_c) = 0.35 %)."""
    shared_port: bool = False
    """False (default): each instrument's channel is held at the fulcrum by the wall on its
    own, so F_m = K_a·(r_m − δ) per instrument (eq. 2). True: one rigid multiport body carries
    all channels, so the instruments push each other through it: a relative displacement of
    the shafts at the port beyond δ_1 + δ_2 meets the channel stiffness k_c (1e5 N/m: 2.6 kN
    after a 0.1 rad joint move of both arms), which the paper's forces of a few N rule out."""
    breathing_amplitude_m: float = 0.0
    breathing_frequency_hz: float = 0.0
    seed: int = 0
    tissue_enabled: bool = True
    tissue_stiffness: float = 300.0
    """Normal stiffness k_t of the tissue surface, N/m."""
    tissue_depth_m: float = 0.15
    """Depth of the tissue surface below scenario.fulcrum along the port axis (world −z), m;
    the surface does not breathe with the fulcrum. 0.15 m is out of the start tips' reach in
    any rotation about F (they are 0.133 m and 0.144 m beyond F along the shafts)."""
    tissue_damping: float = 2.0
    """Tissue damping c_t, N·s/m (normal contact and grasp)."""
    tissue_friction: float = 0.3
    grasp_stiffness: float = 300.0
    """Stiffness k_g of the grasp spring, N/m."""
    sensor_bias: tuple | None = None
    """Bias [N, N, N, N·m, N·m, N·m], one for all arms or one per arm; None: zero, or random
    if bias_random is set."""
    sensor_bias_random_force_n: float = 0.0
    """Standard deviation of a random force bias (N), drawn from `seed` (if sensor_bias None)."""
    sensor_bias_random_torque_nm: float = 0.0
    sensor_noise_force_n: float = 0.0
    """Noise standard deviation per output sample, force axes (N)."""
    sensor_noise_torque_nm: float = 0.0
    sensor_time_constant_s: float = 0.002
    """Time constant of the sensor's internal first-order low-pass, s (0: none)."""
    physics_dt_s: float = 0.001
    joint_time_constant_s: float = 0.01
    """First-order time constant of the joint speed response (PowerCube speed mode), s."""
    gripper_time_constant_s: float = 0.05
    """First-order time constant of the jaw's response to the gripper command, s."""
    base_poses: tuple | None = None
    """Per-arm 4x4 T_world_base; None: config/platform.yaml (spas_description.platform)."""
    start_q_rad: tuple | None = None
    """Per-arm start joint angles (6, rad); None: the platform's start configuration."""
    # -- simulator effects (docs/SIMULATOR.md, eqs. (S1)-(S8)); the defaults are today's world
    channel_offsets_m: tuple = (0.0, 0.0)
    """Each channel's centre from the port axis [x, y] (m, world at rest): one pair for every
    arm or one per arm; all zero: the channels on the axis, today's ports. Non-zero: one port
    body carries every channel (S5), each arm starts with its shaft through its channel."""
    port_rotational_stiffness: float = 0.1
    """K_r of the port body's rotation in the wall, N·m/rad (S5; acts with the port body)."""
    foam_stiffness: float = 0.0
    """k_f of the foam each channel sits in, N/m (S7); 0: channels rigid in the body."""
    wall_stiffening_length_m: float = 0.0
    """r_0 of the exponential wall (S6), m; 0: the linear eq. (2)."""
    wall_relaxation_fraction: float = 0.0
    """β: the fraction of K_a that relaxes (S6); 0: elastic."""
    wall_relaxation_time_s: float = 2.0
    """τ of the relaxation (S6), s."""
    friction_axial_coulomb_n: float = 0.0
    """Coulomb friction of a shaft along its channel (S1), N; 0 with the viscous term: off."""
    friction_axial_viscous: float = 0.0
    friction_axial_band_m_s: float = 0.001
    friction_torsional_coulomb_nm: float = 0.0
    friction_torsional_viscous: float = 0.0
    friction_torsional_band_rad_s: float = 0.01
    drift_walk_force_n: float = 0.0
    """Random-walk intensity σ_w of each force channel's bias (S2), N/sqrt(s)."""
    drift_walk_torque_nm: float = 0.0
    drift_ramp_force_n_per_s: float = 0.0
    """Std dev of each force channel's bias ramp rate, drawn once per arm (S2), N/s."""
    drift_ramp_torque_nm_per_s: float = 0.0
    drift_fixed_ramp_force_n_per_s: float = 0.0
    """A deterministic ramp of every arm's F_x bias (S2), N/s, on top of the random ones (a
    drift test: 0.1 N/min = 0.001667 N/s)."""
    command_delay_cycles: int = 0
    """Commands a joint command waits before it acts (S3): 0..3."""
    joint_backlash_rad: float = 0.0
    """Dead band h of every arm joint (S4), rad; 0: none."""

    KEYS = {field: key for field, (key, _) in _KEYS.items()}

    # -- which effects are on (docs/SIMULATOR.md); off, the scene runs today's code path
    def channel_offsets(self) -> np.ndarray:
        """(arm_count, 3) each channel's offset o_i from the port axis, m, world at rest."""
        xy = np.array(self.channel_offsets_m).reshape(-1, 2)
        xy = np.broadcast_to(xy, (self.arm_count, 2))
        return np.hstack([xy, np.zeros((self.arm_count, 1))])

    @property
    def has_friction(self) -> bool:
        return any(getattr(self, f) > 0.0 for f in (
            "friction_axial_coulomb_n", "friction_axial_viscous",
            "friction_torsional_coulomb_nm", "friction_torsional_viscous"))

    @property
    def has_port_body(self) -> bool:
        """The port body of (S5)-(S8) instead of today's `PortModel`s."""
        return (any(x != 0.0 for x in self.channel_offsets_m) or self.foam_stiffness > 0.0
                or self.wall_stiffening_length_m > 0.0 or self.wall_relaxation_fraction > 0.0
                or self.has_friction)

    @property
    def has_drift(self) -> bool:
        return any(getattr(self, f) > 0.0 for f in (
            "drift_walk_force_n", "drift_walk_torque_nm", "drift_ramp_force_n_per_s",
            "drift_ramp_torque_nm_per_s")) or self.drift_fixed_ramp_force_n_per_s != 0.0

    def __post_init__(self):
        put = object.__setattr__  # frozen
        n = _integer("arm_count", self.arm_count, 1)
        put(self, "fulcrum_m", tuple(_array("fulcrum_m", self.fulcrum_m, (3,)).tolist()))
        put(self, "K_a", _number("K_a", self.K_a, 0.0, lo_open=True))
        put(self, "abdomen_damping", _number("abdomen_damping", self.abdomen_damping, 0.0))
        c = self.channel_clearance_m
        if np.ndim(c) == 0:
            c = [c] * n
        if isinstance(c, (str, bytes)) or len(c) != n:
            raise _bad("channel_clearance_m", self.channel_clearance_m)
        put(self, "channel_clearance_m",
            tuple(_number("channel_clearance_m", x, 0.0) for x in c))
        put(self, "channel_stiffness",
            _number("channel_stiffness", self.channel_stiffness, 0.0, lo_open=True))
        for f in ("breathing_amplitude_m", "breathing_frequency_hz", "tissue_damping",
                  "tissue_friction", "sensor_bias_random_force_n",
                  "sensor_bias_random_torque_nm", "sensor_noise_force_n",
                  "sensor_noise_torque_nm", "sensor_time_constant_s", "joint_time_constant_s",
                  "gripper_time_constant_s"):
            put(self, f, _number(f, getattr(self, f), 0.0))
        for f in ("tissue_stiffness", "tissue_depth_m", "grasp_stiffness"):
            put(self, f, _number(f, getattr(self, f), 0.0, lo_open=True))
        put(self, "physics_dt_s", _number("physics_dt_s", self.physics_dt_s, 0.0, True, 0.01))
        put(self, "seed", _integer("seed", self.seed, 0))
        for f in ("tissue_enabled", "shared_port"):
            if not isinstance(getattr(self, f), (bool, np.bool_)):
                raise _bad(f, getattr(self, f))
            put(self, f, bool(getattr(self, f)))
        if self.sensor_bias is not None:
            b = self.sensor_bias
            if np.shape(b) == (6,):  # one bias for every arm
                b = [b] * n
            put(self, "sensor_bias", tuple(map(tuple, _array("sensor_bias", b, (n, 6)).tolist())))
        if self.base_poses is not None:
            T = _array("base_poses", self.base_poses, (n, 4, 4))
            for Ti in T:
                R = Ti[:3, :3]
                if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
                    raise _bad("base_poses", self.base_poses)
            put(self, "base_poses", tuple(Ti.copy() for Ti in T))
        if self.start_q_rad is not None:
            put(self, "start_q_rad",
                tuple(map(tuple, _array("start_q_rad", self.start_q_rad, (n, 6)).tolist())))
        off = self.channel_offsets_m
        if isinstance(off, (str, bytes)) or np.ndim(off) != 1 or len(off) not in (2, 2 * n):
            raise _bad("channel_offsets_m", off)
        off = _array("channel_offsets_m", off, (len(off),))
        put(self, "channel_offsets_m", tuple(off.tolist()))
        for f in ("port_rotational_stiffness", "wall_relaxation_time_s",
                  "friction_axial_band_m_s", "friction_torsional_band_rad_s"):
            put(self, f, _number(f, getattr(self, f), 0.0, lo_open=True))
        for f in ("foam_stiffness", "wall_stiffening_length_m", "friction_axial_coulomb_n",
                  "friction_axial_viscous", "friction_torsional_coulomb_nm",
                  "friction_torsional_viscous", "drift_walk_force_n", "drift_walk_torque_nm",
                  "drift_ramp_force_n_per_s", "drift_ramp_torque_nm_per_s",
                  "joint_backlash_rad"):
            put(self, f, _number(f, getattr(self, f), 0.0))
        put(self, "drift_fixed_ramp_force_n_per_s",
            _number("drift_fixed_ramp_force_n_per_s", self.drift_fixed_ramp_force_n_per_s))
        beta = _number("wall_relaxation_fraction", self.wall_relaxation_fraction, 0.0)
        if beta >= 1.0:
            raise _bad("wall_relaxation_fraction", self.wall_relaxation_fraction)
        put(self, "wall_relaxation_fraction", beta)
        k = _integer("command_delay_cycles", self.command_delay_cycles, 0)
        if k > 3:
            raise _bad("command_delay_cycles", self.command_delay_cycles)
        put(self, "command_delay_cycles", k)
        if round(self.physics_dt_s * 1e9) != self.physics_dt_s * 1e9:
            raise _bad("physics_dt_s", self.physics_dt_s)

    @classmethod
    def from_dict(cls, config: dict | None) -> SceneConfig:
        """From a scenario dict: nested (`{"scenario": {"fulcrum": [...]}, "tissue": {...}}`)
        and/or dotted keys (`{"scenario.fulcrum": [...]}`, as `--set` gives them). Keys of
        other sections (estimator, controller, …) and other scenario keys are ignored; an
        unknown key under `tissue` or `sensor` is an error."""
        if config is None:
            return cls()
        if not isinstance(config, dict):
            raise ValueError(f"config: expected a dict of scenario keys, got {config!r}")
        from spas_sim.effects import expand_preset

        config = expand_preset(config)  # scenario.preset: its keys under the scenario's own
        flat: dict = {}

        def walk(prefix, value):
            if isinstance(value, dict):
                for k, v in value.items():
                    if not isinstance(k, str):
                        raise ValueError(f"{prefix}: keys must be strings, got {k!r}")
                    walk(f"{prefix}.{k}" if prefix else k, v)
            else:
                flat[prefix] = value

        walk("", config)
        kwargs = {}
        for key, value in flat.items():
            field = _FIELD_OF_KEY.get(key)
            if field is not None:
                kwargs[field] = value
            elif any(key == s or key.startswith(s + ".") for s in _STRICT_SECTIONS):
                section = next(s for s in _STRICT_SECTIONS
                               if key == s or key.startswith(s + ".")) + "."
                known = sorted(k for k in _FIELD_OF_KEY if k.startswith(section))
                raise ValueError(f"{key}: unknown key (known: {', '.join(known)})")
        return cls(**kwargs)
