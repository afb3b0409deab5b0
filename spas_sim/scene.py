"""The PyBullet scene of the single-port platform: two (or `arm_count`) PowerCube-like arms
under joint speed control, each with an F/T sensor and an instrument through one port on a
compliant abdominal wall (eq. 2), and a tissue surface inside the abdomen. Pure of rclpy;
`spas_sim.bridge_node` puts it on the graph.

In: the scene configuration (`SceneConfig`), joint speed commands per arm (rad/s), gripper
commands. Out, per control cycle: joint states, the F/T reading in the sensor convention of
docs/CONVENTIONS.md (`ft_wrench_map`), and the ground truth (never for the control stack):
`true_fulcrum`, `port_position`, `abdominal_force`, `tip_contact`, `tip_force`,
`instrument_inertial`, and with the simulator effects on, each channel's pivot, the friction
and the sensor bias.

Per 1 ms physics step: the joint speed servo, the port (eq. 2) and tissue loads of the previous
state, `p.stepSimulation()`, the F/T joint reaction through the sensor model, then the port and
tissue forces of the new state. The step order, the solver, why the port is massless, the
plain-float arithmetic and the simulator effects (all off by default): docs/SIMULATOR.md
"The baseline scene" and "The models".

Time is the integer step count (`sim_time_ns` = steps × dt_ns exactly). Two scenes with the same
config and the same call sequence are bit-identical. Arms are numbered 1 … arm_count, as in
the frame names `armN_*`.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys

import numpy as np
import pybullet as p

from spas_description.platform import arm_urdf_file, platform_defaults
from spas_msgs_py.paths import urdf_path
from spas_sim.effects import Backlash, BiasDrift, CommandDelay, ShaftFriction
from spas_sim.port_body import PortBody
from spas_sim.scene_config import SceneConfig
from spas_sim.scene_models import (
    FTSensorModel,
    JointSpeedServo,
    PortModel,
    TissueContact,
    ft_wrench_map,
)

GRAVITY_WORLD = (0.0, 0.0, -9.81)
ARM_DOF = 6
MOTOR_FORCE = 1.0e5
"""Velocity motor force bound (N·m): large, so the arm never yields (not a PowerCube figure)."""


# ------------------------------------------------------------------------------------ scene


def _quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _rotate(q, v) -> tuple:
    """Vector v rotated by the unit quaternion q = (x, y, z, w): v + 2w(q×v) + 2q×(q×v)."""
    x, y, z, w = q
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def _matrix_to_quat(R) -> tuple:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s,
                0.25 * s)
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
    q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
    q[i] = 0.25 * s
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    return tuple(q)


@contextlib.contextmanager
def _c_stdout_silenced():
    """Send what C code prints to stdout (fd 1) during the block to /dev/null."""
    try:
        libc = ctypes.CDLL(None)
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, AttributeError, ValueError):  # no libc / no fd 1: print it, then
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class _Arm:
    """PyBullet indices and per-step state of one arm (internal). The joint arrays q, qdot and
    effort are built from the last `getJointStates` only when read (once a control cycle, by
    `joint_state`), not every physics step; the step itself uses the plain floats `q_list`."""

    def __init__(self, n: int):
        self.n = n
        self.prefix = f"arm{n}"
        self.js: tuple = ()
        self.q_list: list = []
        self._arrays: tuple | None = None

    def set_joint_states(self, js) -> None:
        """Take one `getJointStates` result (arm joints, then the sensor joint)."""
        self.js, self._arrays = js, None
        self.q_list = [s[0] for s in js]  # the six arm joints, the gripper, the sensor joint

    def _joint_arrays(self) -> tuple:
        if self._arrays is None:
            js = self.js[:-1]
            self._arrays = (np.array([s[0] for s in js]), np.array([s[1] for s in js]),
                            np.array([s[3] for s in js]))
        return self._arrays

    @property
    def q(self) -> np.ndarray:
        return self._joint_arrays()[0]

    @property
    def qdot(self) -> np.ndarray:
        return self._joint_arrays()[1]

    @property
    def effort(self) -> np.ndarray:
        return self._joint_arrays()[2]


class SpasScene:
    """The simulated platform (module docstring). `config`: a SceneConfig, a scenario dict
    (SceneConfig.from_dict) or None for the defaults; `gui`: open the PyBullet GUI."""

    def __init__(self, config: SceneConfig | dict | None = None, gui: bool = False):
        if not isinstance(config, SceneConfig):
            config = SceneConfig.from_dict(config)
        self.config = cfg = config
        self.arm_count = cfg.arm_count
        self.dt_s = cfg.physics_dt_s
        self.dt_ns = int(round(cfg.physics_dt_s * 1e9))
        self.step_count = 0
        self._fulcrum0 = np.array(cfg.fulcrum_m)
        self._fulcrum0_floats = tuple(cfg.fulcrum_m)  # the same, for the per-step models
        self._omega = 2.0 * math.pi * cfg.breathing_frequency_hz
        self._client = -1
        bases, starts = cfg.base_poses, cfg.start_q_rad
        if bases is None or starts is None:
            b, q = platform_defaults(cfg.arm_count, self._fulcrum0, with_start=starts is None)
            bases = b if bases is None else bases
            starts = q if starts is None else starts
        if cfg.start_q_rad is None and np.any(cfg.channel_offsets() != 0.0):
            # each arm starts as the platform has it, moved with its channel (S5): its shaft
            # through its channel's centre
            starts = [platform_defaults(cfg.arm_count, self._fulcrum0 + o)[1][i]
                      for i, o in enumerate(cfg.channel_offsets())]
        self._client = c = p.connect(p.GUI if gui else p.DIRECT)
        if c < 0:
            raise RuntimeError("pybullet: could not connect (a GUI is already open?)")
        self._gui = gui
        p.setGravity(*GRAVITY_WORLD, physicsClientId=c)
        p.setTimeStep(self.dt_s, physicsClientId=c)
        with _c_stdout_silenced():  # PyBullet prints "Constraint Solver: MLCP + Dantzig"
            p.setPhysicsEngineParameter(constraintSolverType=p.CONSTRAINT_SOLVER_LCP_DANTZIG,
                                        numSubSteps=0, physicsClientId=c)
        seeds = np.random.SeedSequence(cfg.seed).spawn(2 * cfg.arm_count)
        self.arms: list[_Arm] = []
        for i in range(cfg.arm_count):
            self.arms.append(self._load_arm(i + 1, np.asarray(bases[i]), np.asarray(starts[i]),
                                            seeds[2 * i], seeds[2 * i + 1]))
        if cfg.shared_port:
            self.ports = [PortModel(cfg.K_a, cfg.abdomen_damping, cfg.channel_clearance_m,
                                    cfg.channel_stiffness, self.dt_s)]
            self._channel = [(0, i) for i in range(cfg.arm_count)]
        else:
            self.ports = [PortModel(cfg.K_a, cfg.abdomen_damping, [cfg.channel_clearance_m[i]],
                                    cfg.channel_stiffness, self.dt_s)
                          for i in range(cfg.arm_count)]
            self._channel = [(i, 0) for i in range(cfg.arm_count)]
        self._shaft_length = [a.shaft_length_m for a in self.arms]
        self.bodies = None  # the port bodies of (S5)-(S8) when on: [(PortBody, arm indices)]
        if cfg.has_port_body:
            self._make_port_bodies()
        self.tissue_surface_z_m = self._fulcrum0[2] - cfg.tissue_depth_m
        for a in self.arms:
            a.tissue = TissueContact(self.tissue_surface_z_m, cfg.tissue_stiffness,
                                     cfg.tissue_damping, cfg.tissue_friction,
                                     cfg.grasp_stiffness)
        self._port_visual = None
        if gui:
            self._make_visuals()
        # One settling step at rest so that the F/T joints have a reaction at t = 0 (the motors
        # hold the arms exactly: q does not move); the clock stays at 0.
        p.stepSimulation(physicsClientId=self._client)
        for a in self.arms:
            self._read_arm(a)
            a.sensor.update(a.wrench_true)
        self._update_loads()

    # -- construction --------------------------------------------------------------------
    def _load_arm(self, n, T_world_base, q_start, seed_bias, seed_noise) -> _Arm:
        cfg, c = self.config, self._client
        a = _Arm(n)
        urdf = arm_urdf_file(n) or urdf_path(f"arm{n}.urdf")  # the platform's, else shipped
        if not urdf.is_file():
            raise ValueError(f"sim.arm_count: no robot model {urdf} for arm {n}")
        a.body = p.loadURDF(str(urdf), basePosition=T_world_base[:3, 3].tolist(),
                            baseOrientation=_matrix_to_quat(T_world_base[:3, :3]),
                            useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                            physicsClientId=c)
        names, links, parents, lower, upper, vmax = {}, {}, {}, {}, {}, {}
        for j in range(p.getNumJoints(a.body, physicsClientId=c)):
            info = p.getJointInfo(a.body, j, physicsClientId=c)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
            parents[j] = info[16]
            lower[j], upper[j], vmax[j] = info[8], info[9], info[11]
        pre = a.prefix

        def joint(name):
            if name not in names:
                raise ValueError(f"{urdf}: missing joint {name}")
            return names[name]

        def link(name):
            if name not in links:
                raise ValueError(f"{urdf}: missing link {name}")
            return links[name]

        a.link_index = links
        a.T_world_base = T_world_base.copy()
        a.arm_joints = [joint(f"{pre}_joint{i}") for i in range(1, ARM_DOF + 1)]
        a.gripper_joint = joint(f"{pre}_gripper_joint")
        a.ft_joint = joint(f"{pre}_ft_joint")
        a.joint_names = [f"{pre}_joint{i}" for i in range(1, ARM_DOF + 1)] + [
            f"{pre}_gripper_joint"]
        a.motor_joints = a.arm_joints + [a.gripper_joint]
        a.state_joints = a.motor_joints + [a.ft_joint]
        a.sensor_link = link(f"{pre}_ft_sensor")
        a.instrument_link = link(f"{pre}_instrument")
        a.tip_link = link(f"{pre}_tip")
        if a.instrument_link != a.ft_joint:
            raise ValueError(f"{urdf}: {pre}_ft_joint must have child {pre}_instrument")
        a.gripper_lower = lower[a.gripper_joint]
        a.gripper_upper = upper[a.gripper_joint]
        a.gripper_vmax = vmax[a.gripper_joint]
        a.servo = JointSpeedServo(self.dt_s, cfg.joint_time_constant_s,
                                  [vmax[j] for j in a.arm_joints],
                                  [lower[j] for j in a.arm_joints],
                                  [upper[j] for j in a.arm_joints])
        a.gripper_rate_per_s = (0.0 if cfg.gripper_time_constant_s <= 0 else
                                1.0 / cfg.gripper_time_constant_s)
        a.gripper_command = 0.0
        a.gripper_target = a.gripper_lower + 0.0 * (a.gripper_upper - a.gripper_lower)
        a.external = None  # (force world, point world) applied to the instrument each step
        # Distal links of the sensing joint: the instrument as the sensor carries it.
        distal = {a.ft_joint}
        for j in sorted(parents):
            if parents[j] in distal:
                distal.add(j)
        a.distal_links = sorted(distal)
        for j in range(-1, p.getNumJoints(a.body, physicsClientId=c)):
            p.changeDynamics(a.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             physicsClientId=c)
        p.changeDynamics(a.body, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                         physicsClientId=c)
        q_start = np.asarray(q_start, dtype=float)
        for j, q in zip(a.arm_joints, q_start):
            p.resetJointState(a.body, j, float(q), 0.0, physicsClientId=c)
        p.resetJointState(a.body, a.gripper_joint, a.gripper_lower, 0.0, physicsClientId=c)
        p.enableJointForceTorqueSensor(a.body, a.ft_joint, True, physicsClientId=c)
        a.motor_target = [0.0] * len(a.motor_joints)
        a.motor_forces = [MOTOR_FORCE] * len(a.motor_joints)
        p.setJointMotorControlArray(a.body, a.motor_joints, p.VELOCITY_CONTROL,
                                    targetVelocities=a.motor_target, forces=a.motor_forces,
                                    physicsClientId=c)
        a.frame_links = [a.instrument_link, a.tip_link]
        # Inertial frame C of each link in its URDF frame L (T_LC), to get link frames from the
        # COM states: PyBullet returns the URDF link frame (getLinkState [4], [5]) in float32
        # only, the COM frame ([0], [1]) in double.
        a.inertial = {}
        for j in range(p.getNumJoints(a.body, physicsClientId=c)):
            info = p.getDynamicsInfo(a.body, j, physicsClientId=c)
            R_lc = _quat_to_matrix(info[4])
            a.inertial[j] = (R_lc.T, -R_lc.T @ np.array(info[3]))  # T_CL = T_LC⁻¹
        a.R_cl_instrument, p_cl = a.inertial[a.instrument_link]
        a.p_cl_instrument = tuple(p_cl.tolist())
        a.z_cl_instrument = tuple(a.R_cl_instrument[:, 2].tolist())
        a.p_cl_tip = tuple(a.inertial[a.tip_link][1].tolist())
        # Constant geometry of the sensing joint: instrument COM frame C in the sensor frame S.
        T_ws = self._link_frame(a, a.sensor_link)
        ls_i = p.getLinkState(a.body, a.instrument_link, computeForwardKinematics=1,
                              physicsClientId=c)
        R_wc, o_c = _quat_to_matrix(ls_i[1]), np.array(ls_i[0])
        R_ws, o_s = T_ws[:3, :3], T_ws[:3, 3]
        a.wrench_map = ft_wrench_map(R_ws.T @ R_wc, R_ws.T @ (o_c - o_s))
        T_wi = self._link_frame(a, a.instrument_link)
        a.shaft_length_m = float(np.linalg.norm(self._link_frame(a, a.tip_link)[:3, 3]
                                                - T_wi[:3, 3]))
        # Sensor: bias (given, random from the seed, or zero) and noise.
        if cfg.sensor_bias is not None:
            bias = np.array(cfg.sensor_bias[n - 1])
        else:
            std = np.array([cfg.sensor_bias_random_force_n] * 3 +
                           [cfg.sensor_bias_random_torque_nm] * 3)
            bias = std * np.random.default_rng(seed_bias).standard_normal(6)
        noise = np.array([cfg.sensor_noise_force_n] * 3 + [cfg.sensor_noise_torque_nm] * 3)
        a.sensor = FTSensorModel(self.dt_s, cfg.sensor_time_constant_s, bias, noise,
                                 np.random.default_rng(seed_noise))
        a.wrench_true = np.zeros(6)
        # Simulator effects (docs/SIMULATOR.md): None when off, so the step is today's. Their
        # random draws come from a generator of their own (the seed's stream (7, arm)).
        a.delay = CommandDelay(cfg.command_delay_cycles) if cfg.command_delay_cycles else None
        a.backlash = (Backlash(cfg.joint_backlash_rad, self.dt_s, ARM_DOF)
                      if cfg.joint_backlash_rad > 0.0 else None)
        a.drift = None
        if cfg.has_drift:
            rng = np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(7, n)))
            f, t = cfg.drift_ramp_force_n_per_s, cfg.drift_ramp_torque_nm_per_s
            ramp = np.array([f] * 3 + [t] * 3) * rng.standard_normal(6)
            ramp[0] += cfg.drift_fixed_ramp_force_n_per_s
            walk = [cfg.drift_walk_force_n] * 3 + [cfg.drift_walk_torque_nm] * 3
            a.drift = BiasDrift(self.dt_s, walk, ramp, rng)
        a.friction_model = (ShaftFriction(
            cfg.friction_axial_coulomb_n, cfg.friction_axial_viscous, cfg.friction_axial_band_m_s,
            cfg.friction_torsional_coulomb_nm, cfg.friction_torsional_viscous,
            cfg.friction_torsional_band_rad_s) if cfg.has_friction else None)
        a.friction = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # (force, torque) ON the instrument
        # Loads of the current state as 3-tuples of floats (read once a cycle, used every step)
        a.port_force = a.port_point = a.tip_force = (0.0, 0.0, 0.0)
        return a

    def _make_port_bodies(self) -> None:
        """One body carrying every channel (offset channels, or scenario.shared_port), else one
        one-channel body per arm; and the effects of each arm that are on (docs/SIMULATOR.md)."""
        cfg = self.config
        off = cfg.channel_offsets()
        groups = ([list(range(cfg.arm_count))] if cfg.shared_port or np.any(off != 0.0)
                  else [[i] for i in range(cfg.arm_count)])
        self.bodies = [(PortBody(off[g], [cfg.channel_clearance_m[i] for i in g], cfg.K_a,
                                 cfg.abdomen_damping, cfg.port_rotational_stiffness,
                                 cfg.channel_stiffness, cfg.foam_stiffness,
                                 cfg.wall_stiffening_length_m, cfg.wall_relaxation_fraction,
                                 cfg.wall_relaxation_time_s, self.dt_s), g) for g in groups]
        for a in self.arms:
            a.body_of = next((b, g.index(a.n - 1)) for b, g in self.bodies if a.n - 1 in g)

    def _make_visuals(self) -> None:
        c = self._client
        port = p.createVisualShape(p.GEOM_SPHERE, radius=0.008, rgbaColor=[0.9, 0.8, 0.1, 0.8],
                                   physicsClientId=c)
        self._port_visual = p.createMultiBody(0.0, -1, port, self._fulcrum0.tolist(),
                                              physicsClientId=c)
        if self.config.tissue_enabled:
            plate = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.12, 0.12, 0.002],
                                        rgbaColor=[0.85, 0.45, 0.45, 0.6], physicsClientId=c)
            centre = [self._fulcrum0[0], self._fulcrum0[1], self.tissue_surface_z_m - 0.002]
            p.createMultiBody(0.0, -1, plate, centre, physicsClientId=c)

    # -- state reading -------------------------------------------------------------------
    def _read_arm(self, a: _Arm) -> None:
        """Joint states, F/T reaction, shaft and tip of `a` now (plain floats where the
        per-step models use them: numpy calls on 3-vectors cost more than the arithmetic).
        The tip velocity is not read here: only a tip in the tissue uses it (`_tip_velocity`)."""
        c = self._client
        js = p.getJointStates(a.body, a.state_joints, physicsClientId=c)
        a.set_joint_states(js)
        # ndarray.dot: the same BLAS product as `@`, with less call overhead
        a.wrench_true = a.wrench_map.dot(js[-1][2])
        ls_i, ls_t = p.getLinkStates(a.body, a.frame_links, computeForwardKinematics=1,
                                     physicsClientId=c)
        a.shaft_quat = ls_i[1]
        o = _rotate(ls_i[1], a.p_cl_instrument)
        com = ls_i[0]
        a.shaft_origin = (com[0] + o[0], com[1] + o[1], com[2] + o[2])
        a.shaft_axis = _rotate(ls_i[1], a.z_cl_instrument)
        a.tip_offset = r = _rotate(ls_t[1], a.p_cl_tip)  # tip − tip link COM
        com = ls_t[0]
        a.tip = (com[0] + r[0], com[1] + r[1], com[2] + r[2])

    def _tip_velocity(self, a: _Arm) -> tuple:
        """The tip's velocity now (m/s, world): the tip link's COM velocity + ω × (tip − COM)."""
        ls_t = p.getLinkState(a.body, a.tip_link, computeLinkVelocity=1,
                              computeForwardKinematics=1, physicsClientId=self._client)
        w, v, r = ls_t[7], ls_t[6], a.tip_offset
        return (v[0] + w[1] * r[2] - w[2] * r[1],
                v[1] + w[2] * r[0] - w[0] * r[2],
                v[2] + w[0] * r[1] - w[1] * r[0])

    def _shaft_R(self, a: _Arm) -> np.ndarray:
        """R_world_instrument now."""
        return _quat_to_matrix(a.shaft_quat) @ a.R_cl_instrument

    def _link_frame(self, a: _Arm, link: int) -> np.ndarray:
        """4x4 URDF frame of link index `link` in world, from the double-precision COM state."""
        ls = p.getLinkState(a.body, link, computeForwardKinematics=1,
                            physicsClientId=self._client)
        R_wc = _quat_to_matrix(ls[1])
        R_cl, p_cl = a.inertial[link]
        T = np.eye(4)
        T[:3, :3] = R_wc @ R_cl
        T[:3, 3] = np.array(ls[0]) + R_wc @ p_cl
        return T

    # -- commands ------------------------------------------------------------------------
    def _arm(self, arm) -> _Arm:
        if isinstance(arm, bool) or not isinstance(arm, (int, np.integer)) or not (
                1 <= arm <= self.arm_count):
            raise ValueError(f"arm: expected an arm number 1..{self.arm_count}, got {arm!r}")
        return self.arms[arm - 1]

    def set_joint_velocity_command(self, arm: int, qdot_rad_s) -> None:
        """Speed command of the six arm joints (rad/s), held until the next command."""
        a = self._arm(arm)
        qdot = np.asarray(qdot_rad_s, dtype=float)
        if qdot.shape != (ARM_DOF,):
            raise ValueError(f"qdot_rad_s: expected {ARM_DOF} joint velocities, got shape "
                             f"{qdot.shape}")
        if not np.all(np.isfinite(qdot)):
            raise ValueError(f"qdot_rad_s: must be finite (no NaN/Inf), got {qdot.tolist()}")
        if a.delay is not None:  # (S3): this command acts command_delay_cycles commands later
            qdot = a.delay.push(qdot)
        a.servo.command = qdot

    def set_gripper_command(self, arm: int, closed_0_to_1: float) -> None:
        """Gripper command: 0 open … 1 closed (jaw target lower + c·(upper − lower) rad);
        ≥ 0.5 counts as closed for grasping."""
        a = self._arm(arm)
        if isinstance(closed_0_to_1, bool) or not isinstance(
                closed_0_to_1, (int, float, np.integer, np.floating)):
            raise ValueError(f"closed_0_to_1: expected a number in [0, 1], got {closed_0_to_1!r}")
        cmd = float(closed_0_to_1)
        if not (0.0 <= cmd <= 1.0):
            raise ValueError(f"closed_0_to_1: expected a number in [0, 1], got {closed_0_to_1!r}")
        a.gripper_command = cmd
        a.gripper_target = a.gripper_lower + cmd * (a.gripper_upper - a.gripper_lower)

    def set_external_force(self, arm: int, force_n=None, point_m=None) -> None:
        """A constant force (N, world) on the instrument of `arm` at `point_m` (m, world; moves
        with the instrument: it is re-expressed in the instrument frame now), applied every
        step until cleared with force_n=None. For tests and disturbance experiments."""
        a = self._arm(arm)
        if force_n is None:
            a.external = None
            return
        F = np.asarray(force_n, dtype=float)
        x = np.asarray(point_m, dtype=float)
        if F.shape != (3,) or not np.all(np.isfinite(F)):
            raise ValueError(f"force_n: expected 3 finite numbers (N), got {force_n!r}")
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError(f"point_m: expected 3 finite numbers (m), got {point_m!r}")
        a.external = (F, self._shaft_R(a).T @ (x - np.array(a.shaft_origin)))

    def reset_arm(self, arm: int, q_rad) -> None:
        """Place `arm` at joint angles q (6, rad) at rest (start-up and tests; the servo state
        and the command are zeroed, pending delayed commands dropped, the port and tissue state
        are kept)."""
        a = self._arm(arm)
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (ARM_DOF,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_rad: expected {ARM_DOF} finite joint angles (rad), got {q_rad!r}")
        for j, qj in zip(a.arm_joints, q):
            p.resetJointState(a.body, j, float(qj), 0.0, physicsClientId=self._client)
        a.servo.reset()
        if a.delay is not None:  # no command pending either (S3), the play centred (S4)
            a.delay = CommandDelay(a.delay.cycles)
        if a.backlash is not None:
            a.backlash.gap = [0.0] * ARM_DOF
        self._read_arm(a)

    # -- stepping ------------------------------------------------------------------------
    def shift_fulcrum(self, offset_m) -> None:
        """Move the true fulcrum by `offset_m` (3, m, world) from now on: the patient moves on
        the table (fault injection). The port spring then pulls the instruments."""
        d = np.asarray(offset_m, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"offset_m: expected 3 finite numbers (m), got {offset_m!r}")
        self._fulcrum0 = self._fulcrum0 + d
        self._fulcrum0_floats = tuple(self._fulcrum0.tolist())

    def fulcrum_at(self, t_s: float) -> np.ndarray:
        """True fulcrum (m, world) at time t: scenario.fulcrum plus breathing along world z."""
        return np.array(self._fulcrum_floats_at(t_s))

    def _fulcrum_floats_at(self, t_s: float) -> tuple:
        x, y, z = self._fulcrum0_floats
        if self.config.breathing_amplitude_m > 0.0:
            z += self.config.breathing_amplitude_m * math.sin(self._omega * t_s)
        return x, y, z

    def step(self, n_steps: int = 1) -> None:
        """Advance `n_steps` physics steps of dt."""
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps: expected an integer >= 0, got {n_steps!r}")
        for _ in range(int(n_steps)):
            self._step_once()

    def _step_once(self) -> None:
        c = self._client
        for a in self.arms:
            q = a.q_list
            error = a.gripper_target - q[ARM_DOF]
            v_g = error * a.gripper_rate_per_s if a.gripper_rate_per_s else error / self.dt_s
            # max(−v_max, min(v_max, v_g)) with the same ties, without the builtin calls
            vmax = a.gripper_vmax
            if not v_g < vmax:
                v_g = vmax
            if not v_g > -vmax:
                v_g = -vmax
            motor = a.servo.step_floats(q)  # the servo's zip takes the first ARM_DOF
            if a.backlash is not None:
                motor = a.backlash.step(motor)
            motor = motor + [v_g]
            if motor != a.motor_target:  # unchanged targets: no call
                a.motor_target = motor
                p.setJointMotorControlArray(a.body, a.motor_joints, p.VELOCITY_CONTROL,
                                            targetVelocities=motor, forces=a.motor_forces,
                                            physicsClientId=c)
            # The loads of the current state, held over the step (explicit coupling: the arm
            # does not yield, so this cannot go unstable).
            f = a.port_force
            if f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0:
                p.applyExternalForce(a.body, a.instrument_link, f, a.port_point,
                                     p.WORLD_FRAME, physicsClientId=c)
            f = a.tip_force
            if f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0:
                p.applyExternalForce(a.body, a.tip_link, f, a.tip, p.WORLD_FRAME,
                                     physicsClientId=c)
            if a.friction_model is not None:
                f, m = a.friction
                p.applyExternalForce(a.body, a.instrument_link, f, a.port_point, p.WORLD_FRAME,
                                     physicsClientId=c)
                p.applyExternalTorque(a.body, a.instrument_link, m, p.WORLD_FRAME,
                                      physicsClientId=c)
            if a.external is not None:
                F_ext, r_local = a.external
                point = np.array(a.shaft_origin) + self._shaft_R(a) @ r_local
                p.applyExternalForce(a.body, a.instrument_link, F_ext.tolist(), point.tolist(),
                                     p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        self.step_count += 1
        for a in self.arms:
            self._read_arm(a)
            a.sensor.update(a.wrench_true.tolist())
        self._update_loads()
        if self._port_visual is not None and self.step_count % 15 == 0:
            p.resetBasePositionAndOrientation(self._port_visual, self.port_position(1).tolist(),
                                              (0, 0, 0, 1), physicsClientId=c)

    def _update_loads(self) -> None:
        """Port (eq. 2) and tissue forces of the state now, at the true fulcrum now; they act
        over the next step."""
        F = self._fulcrum_floats_at(self.sim_time_s)
        if self.bodies is not None:
            self._update_port_bodies(F)
        elif self.config.shared_port:
            forces, points = self.ports[0].step_floats(
                F, [a.shaft_origin for a in self.arms], [a.shaft_axis for a in self.arms],
                self._shaft_length)
            for a, f, x in zip(self.arms, forces, points):
                a.port_force, a.port_point = f, x
        else:
            for a, port, length in zip(self.arms, self.ports, self._shaft_length):
                forces, points = port.step_floats(F, (a.shaft_origin,), (a.shaft_axis,),
                                                  (length,))
                a.port_force, a.port_point = forces[0], points[0]
        if self.config.tissue_enabled:
            for a in self.arms:
                tissue = a.tissue
                v = self._tip_velocity(a) if tissue.uses_velocity(a.tip) else None
                a.tip_force = tissue.update_floats(a.tip, v, a.gripper_command >= 0.5)

    def _update_port_bodies(self, F) -> None:
        """(S1), (S5)-(S8): friction from each shaft's velocity in its channel (at the contact
        point of the last step), then each body's step with the friction's reaction on it."""
        for a in self.arms:
            body, k = a.body_of
            if a.friction_model is None or not body.inside[k]:
                a.friction = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                continue
            ls = p.getLinkState(a.body, a.instrument_link, computeLinkVelocity=1,
                                computeForwardKinematics=1, physicsClientId=self._client)
            com, v, w = ls[0], ls[6], ls[7]
            r = [a.port_point[i] - com[i] for i in range(3)]
            v_q = (v[0] + w[1] * r[2] - w[2] * r[1], v[1] + w[2] * r[0] - w[0] * r[2],
                   v[2] + w[0] * r[1] - w[1] * r[0])  # the shaft's velocity at the channel
            ax = a.shaft_axis
            a.friction = a.friction_model.force_torque(
                ax[0] * v_q[0] + ax[1] * v_q[1] + ax[2] * v_q[2],
                ax[0] * w[0] + ax[1] * w[1] + ax[2] * w[2], ax)
        for body, group in self.bodies:
            arms = [self.arms[i] for i in group]
            forces = body.step(F, [a.shaft_origin for a in arms], [a.shaft_axis for a in arms],
                               [self._shaft_length[i] for i in group],
                               load_force=[[-x for x in a.friction[0]] for a in arms],
                               load_torque=[[-x for x in a.friction[1]] for a in arms])
            for k, a in enumerate(arms):
                a.port_force = tuple(forces[k].tolist())
                a.port_point = tuple(body.point[k].tolist())

    # -- outputs -------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        """Simulated time (s): step count × dt."""
        return self.step_count * self.dt_s

    @property
    def sim_time_ns(self) -> int:
        """Simulated time (integer ns): step count × dt_ns, exact."""
        return self.step_count * self.dt_ns

    def joint_state(self, arm: int):
        """(names, q rad, q̇ rad/s, effort N·m) of the six arm joints and the gripper joint."""
        a = self._arm(arm)
        return list(a.joint_names), a.q.copy(), a.qdot.copy(), a.effort.copy()

    def wrench_raw(self, arm: int) -> np.ndarray:
        """The F/T sensor's output at the current time: [Fx, Fy, Fz, Mx, My, Mz] (N, N·m) the
        instrument exerts ON the sensor, in `armN_ft_sensor`, moment about the sensor origin,
        after the internal low-pass, with bias and noise; contains gravity and inertia."""
        a = self._arm(arm)
        if a.drift is not None:
            return a.sensor.sample(self.step_count) + a.drift.at(self.step_count)
        return a.sensor.sample(self.step_count)

    def wrench_physical(self, arm: int) -> np.ndarray:
        """The sensing joint's wrench of the last step in the sensor convention, before the
        sensor's filter, bias and noise (ground truth for tests)."""
        return self._arm(arm).wrench_true.copy()

    def true_fulcrum(self) -> np.ndarray:
        """The true fulcrum F (m, world) now: where the abdominal wall holds the unloaded port."""
        return self.fulcrum_at(self.sim_time_s)

    def port_position(self, arm: int) -> np.ndarray:
        """Centre p (m, world) of the channel `arm`'s instrument passes through: F plus the
        wall's deflection (with a shared port, the one port centre)."""
        a = self._arm(arm)
        if self.bodies is not None:
            return self.true_fulcrum() + a.body_of[0].u
        port, _ = self._channel[a.n - 1]
        return self.true_fulcrum() + self.ports[port].u

    def channel_pivot(self, arm: int) -> np.ndarray:
        """The centre of `arm`'s channel now (m, world): the point its shaft truly pivots
        about, (S5) and (S7); with the effects off, `port_position`."""
        a = self._arm(arm)
        if self.bodies is None:
            return self.port_position(arm)
        body, k = a.body_of
        return body.pivot[k].copy()

    def friction_wrench(self, arm: int) -> np.ndarray:
        """[Fx, Fy, Fz, Mx, My, Mz] (N, N·m, world): the channel's friction ON the instrument
        now (S1), acting over the next step at the shaft point nearest the channel centre."""
        f, m = self._arm(arm).friction
        return np.array(list(f) + list(m))

    def sensor_bias(self, arm: int) -> np.ndarray:
        """The F/T sensor's true bias now (N, N·m, sensor frame): the static bias plus the
        drift (S2)."""
        a = self._arm(arm)
        bias = a.sensor.bias.copy()
        return bias + a.drift.at(self.step_count) if a.drift is not None else bias

    def abdominal_force(self, arm: int) -> np.ndarray:
        """The force the port/abdominal wall exerts ON the instrument now (N, world), at the
        shaft point nearest the port centre; it acts over the next step."""
        return np.array(self._arm(arm).port_force)

    def tip_contact(self, arm: int) -> bool:
        """True tip contact now: the tip penetrates the tissue surface or holds a grasp."""
        a = self._arm(arm)
        return bool(self.config.tissue_enabled and a.tissue.contact)

    def tip_force(self, arm: int) -> np.ndarray:
        """The force the tissue exerts ON the instrument tip now (N, world); it acts over the
        next step."""
        return np.array(self._arm(arm).tip_force)

    def frame_pose(self, arm: int, link: str) -> np.ndarray:
        """4x4 pose (world) of link `armN_<link>` (`ft_sensor`, `flange`, `tip`, …) now."""
        a = self._arm(arm)
        name = link if link.startswith(a.prefix + "_") else f"{a.prefix}_{link}"
        if name == f"{a.prefix}_base_link":
            return np.asarray(a.T_world_base).copy()
        if name not in a.link_index:
            raise ValueError(f"link: unknown link {link!r} of {a.prefix} "
                             f"(known: {sorted(a.link_index)})")
        return self._link_frame(a, a.link_index[name])

    def instrument_inertial(self, arm: int):
        """(mass kg, COM m in `armN_ft_sensor`) of everything distal to `armN_ft_joint`, from
        the loaded model (the truth the gravity compensation estimates)."""
        a = self._arm(arm)
        c = self._client
        T_ws = self._link_frame(a, a.sensor_link)
        R_ws, o_s = T_ws[:3, :3], T_ws[:3, 3]
        ls = p.getLinkStates(a.body, a.distal_links, computeForwardKinematics=1,
                             physicsClientId=c)
        m_total, mc = 0.0, np.zeros(3)
        for j, s in zip(a.distal_links, ls):
            m = p.getDynamicsInfo(a.body, j, physicsClientId=c)[0]
            m_total += m
            mc += m * (R_ws.T @ (np.array(s[0]) - o_s))
        return m_total, mc / m_total

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client >= 0:
            try:
                p.disconnect(physicsClientId=self._client)
            finally:
                self._client = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
