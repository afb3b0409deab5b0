"""Simulator effects that make the world harder (docs/SIMULATOR.md): trocar friction, F/T bias
drift, command delay, joint backlash, and the `realistic` preset that turns them all on.

Pure numpy, no pybullet: `spas_sim.scene` owns one of each per arm when the effect is on (the
port body with offset channels and the viscoelastic wall is `spas_sim.port_body`). Units SI.

- Friction of a shaft in its channel (docs/SIMULATOR.md eq. (S1)), axial and about the shaft:
  f(v) = −(F_c·sat(v/v_s) + b·v), sat(x) = max(−1, min(1, x)): Coulomb F_c with a stiction band
  |v| ≤ v_s (a linear ramp, so a shaft at rest reads no friction) plus viscous b.
- Bias drift (S2): b_k = b_0 + r·t_k + W_k, W_k = W_{k−1} + σ_w·sqrt(dt)·n_k (a random walk,
  Var W(t) = σ_w²·t) and a ramp r per axis, drawn from a generator of its own.
- Command delay (S3): the command handed over at cycle k acts from cycle k + d on (zeros first).
- Backlash (S4): the link follows the motor only once the gap g = q_motor − q_link leaves
  [−h/2, h/2] (h the dead band, rad).

`expand_preset` puts a preset's keys under a scenario's own (explicit keys win).
"""

from __future__ import annotations

import math

import numpy as np

PRESET_KEY = "scenario.preset"
PRESETS: dict[str, dict] = {
    # every value and its source: docs/SIMULATOR.md, "The realistic preset"
    "realistic": {
        "scenario.port.channel_offsets": [0.0, -0.010, 0.0, 0.010],
        "scenario.port.rotational_stiffness": 0.1,
        "scenario.port.foam_stiffness": 2000.0,
        "scenario.wall.stiffening_length": 0.010,
        "scenario.wall.relaxation_fraction": 0.3,
        "scenario.wall.relaxation_time_s": 2.0,
        "scenario.friction.axial_coulomb_n": 1.0,
        "scenario.friction.axial_viscous_n_s_per_m": 5.0,
        "scenario.friction.torsional_coulomb_nm": 0.005,
        "scenario.friction.torsional_viscous_nm_s_per_rad": 0.001,
        "sensor.drift.random_walk_force_n": 0.02,
        "sensor.drift.random_walk_torque_nm": 0.001,
        "sensor.drift.ramp_force_n_per_s": 0.01,
        "sensor.drift.ramp_torque_nm_per_s": 0.0005,
        "sim.command_delay_cycles": 1,
        "sim.joint_backlash_rad": 0.0005,
        "sim.joint_time_constant_s": 0.02,
    },
}


PARAMETER_DESCRIPTIONS = {
    # SceneConfig field: sim_bridge parameter description (docs/SIMULATOR.md)
    "channel_offsets_m": "each channel's centre from the port axis [x, y], m, world: one pair "
                         "for every arm or one per arm (all zero: channels on the axis)",
    "port_rotational_stiffness": "port body rotational stiffness in the wall, N*m/rad (S5)",
    "foam_stiffness": "stiffness of the foam each channel sits in, N/m (0: rigid) (S7)",
    "wall_stiffening_length_m": "r_0 of the exponential abdominal wall, m (0: linear) (S6)",
    "wall_relaxation_fraction": "fraction of K_a that relaxes under sustained load (S6)",
    "wall_relaxation_time_s": "stress relaxation time constant of the wall, s (S6)",
    "friction_axial_coulomb_n": "Coulomb friction of a shaft along its channel, N (S1)",
    "friction_axial_viscous": "viscous friction of a shaft along its channel, N*s/m (S1)",
    "friction_axial_band_m_s": "stiction band of the axial friction, m/s (S1)",
    "friction_torsional_coulomb_nm": "Coulomb friction about the shaft, N*m (S1)",
    "friction_torsional_viscous": "viscous friction about the shaft, N*m*s/rad (S1)",
    "friction_torsional_band_rad_s": "stiction band of the torsional friction, rad/s (S1)",
    "drift_walk_force_n": "F/T force bias random walk, N/sqrt(s) (S2)",
    "drift_walk_torque_nm": "F/T torque bias random walk, N*m/sqrt(s) (S2)",
    "drift_ramp_force_n_per_s": "std dev of each F/T force bias ramp rate, N/s (S2)",
    "drift_ramp_torque_nm_per_s": "std dev of each F/T torque bias ramp rate, N*m/s (S2)",
    "drift_fixed_ramp_force_n_per_s": "deterministic ramp of every arm's F_x bias, N/s (S2)",
    "command_delay_cycles": "joint commands a command waits before it acts, 0..3 (S3)",
    "joint_backlash_rad": "dead band of every arm joint, rad (S4)",
}


def _flat(config: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in config.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flat(v, key))
        else:
            out[key] = v
    return out


def preset_name(config: dict) -> str | None:
    """The scenario's `scenario.preset` (nested or dotted), None if unset; ValueError naming
    the key for an unknown preset."""
    name = _flat(config).get(PRESET_KEY)
    if name is None or name in ("", "off"):
        return None
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"{PRESET_KEY}: unknown preset {name!r} (known: off, "
                         f"{', '.join(sorted(PRESETS))})")
    return name


def expand_preset(config: dict) -> dict:
    """A copy of `config` (nested and/or dotted keys) with its preset's keys added, nested,
    where the scenario sets no value of its own (explicit keys win); `config` unchanged without
    a preset. ValueError naming `scenario.preset` for an unknown preset."""
    name = preset_name(config)
    if name is None:
        return config
    out = _copy(config)
    given = _flat(config)
    for key, value in PRESETS[name].items():
        if key in given:
            continue
        node = out
        *path, leaf = key.split(".")
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = list(value) if isinstance(value, list) else value
    return out


def _copy(config: dict) -> dict:
    return {k: _copy(v) if isinstance(v, dict) else v for k, v in config.items()}


# ------------------------------------------------------------------------------- friction


def friction(v, coulomb, viscous, band):
    """Friction (S1) opposing velocity v (m/s or rad/s; scalar or array): −(F_c·sat(v/v_s) +
    b·v), F_c in N or N·m, b in N·s/m or N·m·s/rad, stiction band v_s > 0."""
    v = np.asarray(v, dtype=float)
    return -(coulomb * np.clip(v / band, -1.0, 1.0) + viscous * v)


def _friction1(v: float, coulomb: float, viscous: float, band: float) -> float:
    """`friction` of one float (the scene calls it every step)."""
    x = v / band
    x = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
    return -(coulomb * x + viscous * v)


class ShaftFriction:
    """Friction of one shaft in its channel (S1): `force_torque(v_axial, w_axial, axis)` gives
    the force (N) and torque (N·m) ON the instrument, world, both along the unit shaft axis."""

    def __init__(self, axial_coulomb_n, axial_viscous, axial_band_m_s, torsional_coulomb_nm,
                 torsional_viscous, torsional_band_rad_s):
        self.axial = (float(axial_coulomb_n), float(axial_viscous), float(axial_band_m_s))
        self.torsional = (float(torsional_coulomb_nm), float(torsional_viscous),
                          float(torsional_band_rad_s))

    def force_torque(self, v_axial_m_s: float, w_axial_rad_s: float, axis) -> tuple:
        f = _friction1(v_axial_m_s, *self.axial)
        m = _friction1(w_axial_rad_s, *self.torsional)
        return (f * axis[0], f * axis[1], f * axis[2]), (m * axis[0], m * axis[1], m * axis[2])


# ---------------------------------------------------------------------------- bias drift


class BiasDrift:
    """Drift of the six F/T channels (S2) at physics step k: ramp·k·dt + W_k (N, N·m), with
    W the random walk of intensity `walk_std` (6, per sqrt(s)). The walk of step k depends on
    the generator alone (drawn in blocks, in order), not on when the drift was read."""

    BLOCK = 1024

    def __init__(self, dt_s, walk_std, ramp_per_s, rng: np.random.Generator):
        self.dt_s = float(dt_s)
        self.step_std = np.asarray(walk_std, dtype=float) * math.sqrt(self.dt_s)
        self.ramp = np.asarray(ramp_per_s, dtype=float).copy()
        self.rng = rng
        self._start = 0  # first step of the block
        self._walk = None  # (BLOCK, 6) W of the block's steps
        self._carry = np.zeros(6)  # W before the block

    def _block(self) -> None:
        steps = self.rng.standard_normal((self.BLOCK, 6)) * self.step_std
        self._walk = self._carry + np.cumsum(steps, axis=0)

    def at(self, step: int) -> np.ndarray:
        """The drift (6,) at physics step `step` >= 1 (>= every earlier step asked for);
        step 0: zero."""
        if step <= 0:
            return np.zeros(6)
        k = step - 1  # W_1 is the first increment
        if self._walk is None:
            self._block()
        while k >= self._start + self.BLOCK:
            self._carry = self._walk[-1].copy()
            self._start += self.BLOCK
            self._block()
        return self.ramp * (step * self.dt_s) + self._walk[k - self._start]


# --------------------------------------------------------------------- delay and backlash


class CommandDelay:
    """A command handed over at cycle k comes out at cycle k + `cycles` (S3); zeros (of the
    first command's shape) until then."""

    def __init__(self, cycles: int):
        self.cycles = int(cycles)
        self._queue: list = []

    def push(self, command) -> np.ndarray:
        """Hand over this cycle's command; returns the one that acts now."""
        command = np.asarray(command, dtype=float).copy()
        if self.cycles == 0:
            return command
        if not self._queue:
            self._queue = [np.zeros_like(command)] * self.cycles
        self._queue.append(command)
        return self._queue.pop(0)


class Backlash:
    """Dead band h (rad) between motor and link, per joint (S4): `step(v_motor)` advances the
    motor by v·dt and returns the link velocity (rad/s) over the step. The gap starts centred
    (the link at rest in the middle of its play)."""

    def __init__(self, width_rad, dt_s, n: int):
        self.half = [0.5 * float(w) for w in np.broadcast_to(width_rad, (n,))]
        self.dt_s = float(dt_s)
        self.gap = [0.0] * n  # q_motor − q_link, rad

    def step(self, v_motor) -> list:
        out = []
        dt = self.dt_s
        for i, v in enumerate(v_motor):
            g = self.gap[i] + v * dt
            h = self.half[i]
            link = 0.0
            if g > h:
                link, g = (g - h) / dt, h
            elif g < -h:
                link, g = (g + h) / dt, -h
            self.gap[i] = g
            out.append(link)
        return out
