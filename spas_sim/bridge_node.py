"""`sim_bridge`: puts the PyBullet platform on the graph as a robot driver would.

Out: `/clock`, per arm `joint_states` (arm joints + gripper, every array filled) and
`ft_sensor/wrench_raw`, and the ground truth under `/sim/` (after every arm's sample, and only
while a subscriber is matched: nobody in the control stack reads it); in: per arm `joint_command`
(JointState velocities, rad/s) and `gripper/command` (Float64, 0 open … 1 closed).
Every output of a sample carries that sample's stamp (the simulated time). The per-cycle
outputs and the joint_command subscriptions are raw CDR bytes (spas_msgs_py.cdr); the rest
(gripper, /estop, faults, /diagnostics) are messages.

Modes (docs/ARCHITECTURE.md, "Time and the two modes"):
- lockstep: publish sample k, wait until every arm's command stamped with sample k has arrived,
  apply it for one control cycle (`control_period_s` of `sim.physics_dt_s` steps), publish
  sample k+1. An unanswered sample is re-sent every `republish_period_s` of wall time, so a
  controller that joins late catches up. Deterministic for a given seed. With `wait_for_start`
  (the launcher sets it) sample 0 is not sent before the start (below): DDS matches a
  recorder's readers one by one, and a sample sent in between reached only some of them (a bag
  with a /clock without its joint states).
- realtime: a wall-clock timer runs one cycle every `control_period_s` with the latest command;
  a command older than `watchdog_period_s` (by its sample stamp) means zero joint velocity.
  With `wait_for_start` sample 0 is re-sent and time is held at 0 until the start.
- The start (with `wait_for_start`, both modes): `/sim/start` (latched Bool) says true (the
  process launcher publishes it once the graph is up; the composed launcher calls
  `request_start()`) and every subscriber the bridge has discovered on its outputs is matched,
  so no subscriber misses the start of the run (without it a realtime bag lost its first
  1-2 s); or after `start_timeout_s` of wall time, with a warning.

Commands that are non-finite, name other joints or have the wrong length are rejected (logged
once per burst, counted in `/diagnostics`) and never reach the physics (`bridge_logic`).

Protective stop: while `/estop` is true the physics applies zero joint velocity to every arm
whatever the commands say (a driver's brake, behind the controllers' own zero). What the physics
applies each cycle is published as ground truth, `/sim/armN/applied_command` (JointState,
velocity, stamped with the sample the cycle starts at), so a test can see an arm stop.
Fault injection (ground truth side, never used by the stack): `/sim/fault/fulcrum_offset`
(PointStamped, m, world) moves the true fulcrum by that offset, the patient moving on the table.
The scene's parameters are the scenario keys of `spas_sim.scene.SceneConfig`, declared here as
ROS parameters with the same dotted names (`scenario.fulcrum`, `tissue.stiffness`, …).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64

from spas_msgs_py import cdr, convert, frames, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.qos import MODES, profile_for
from spas_node.runtime import ConfigError, ParamSpec, declare_all, run_node
from spas_sim.bridge_logic import CommandGate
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
}


def _scene_specs() -> list[ParamSpec]:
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


BRIDGE_PARAMETERS = [
    ParamSpec("mode", "lockstep", "lockstep (advance when every arm answered) or realtime "
              "(paced to the wall clock)", choices=MODES),
    ParamSpec("control_period_s", 0.015, "control cycle, s (a whole number of physics steps)",
              min=0.0005, max=0.1),
    ParamSpec("watchdog_period_s", 0.045, "realtime: a command older than this (by its sample "
              "stamp) means zero joint velocity, s", min=0.001, max=1.0),
    ParamSpec("republish_period_s", 0.2, "lockstep: re-send an unanswered sample after this "
              "wall time, s (realtime with wait_for_start: re-send sample 0 until the start)",
              min=0.01, max=10.0),
    ParamSpec("wait_for_start", False, "hold sample 0 (lockstep: unsent; realtime: re-sent, "
              "time at 0) until /sim/start is true and every discovered subscriber matched"),
    ParamSpec("start_timeout_s", 60.0, "with wait_for_start: start anyway after this wall "
              "time, s", min=0.1, max=3600.0),
    ParamSpec("diagnostics_period_s", 1.0, "period of /diagnostics, wall s", min=0.05, max=60.0),
    ParamSpec("stop_after_s", 0.0, "end the run at the first sample at or after this simulated "
              "time, s (0: never); lockstep: once every arm has answered that sample, and "
              "the physics never steps past it", min=0.0),
    ParamSpec("publish_ground_truth", True, "publish /sim/ ground truth topics"),
    ParamSpec("gui", False, "open the PyBullet GUI (needs a display)"),
]


class SimBridge(Node):
    """The simulated robot driver (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("sim_bridge", **kwargs)
        p = declare_all(self, BRIDGE_PARAMETERS + _scene_specs())
        self.mode = p["mode"]
        from spas_sim.scene import SpasScene  # PyBullet: imported where the scene is built

        self.scene = SpasScene(self._scene_config(p), gui=p["gui"])
        self.n_arms = self.scene.arm_count
        steps = p["control_period_s"] / self.scene.dt_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(f"parameter 'control_period_s' = {p['control_period_s']} is not a "
                              f"whole number of physics steps of {self.scene.dt_s} s")
        self.steps_per_cycle = int(round(steps))
        self.period_ns = self.steps_per_cycle * self.scene.dt_ns
        self.stop_after_ns = int(round(p["stop_after_s"] * 1e9))
        self.ground_truth = p["publish_ground_truth"]
        self.joint_names = [self.scene.joint_state(a)[0] for a in range(1, self.n_arms + 1)]
        self.gate = CommandGate(self.n_arms, 6, int(round(p["watchdog_period_s"] * 1e9)))
        self.cycles = 0
        self.deadline_misses = 0
        self.stalls = 0  # realtime ticks more than STALL_S late
        self.max_late_s = 0.0  # realtime: the latest any tick ran after its deadline, wall s
        self.late_hist = [0] * (len(self.LATE_BINS_MS) + 1)  # ticks per lateness bin
        # realtime: (start, apply, physics, publish, end, thread CPU) of the last tick, and the
        # machine's steal time (s) at the last sample of it, taken at most once a second
        self._last_tick: tuple | None = None
        self._slowest_publish = (0.0, "")  # (wall s, topic) of this tick's slowest publish
        self._steal: tuple[float, float] | None = None
        self.finished = False
        self.shutdown_when_finished = True  # the composed launcher ends its run itself
        self.estop = False
        self.estop_cycles = 0

        qos = lambda name: profile_for(topics.find_topic(name).role, self.mode)  # noqa: E731
        self.pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos(topics.CLOCK))
        self.pub_joint, self.pub_wrench, self.pub_truth = [], [], []
        for a in range(1, self.n_arms + 1):
            self.pub_joint.append(self.create_publisher(
                JointState, topics.joint_states(a), qos(topics.joint_states(a))))
            self.pub_wrench.append(self.create_publisher(
                WrenchStamped, topics.wrench_raw(a),
                qos(topics.wrench_raw(a))))
            self.create_subscription(JointState, topics.joint_command(a),
                                     lambda m, i=a - 1: self._on_command(i, m),
                                     qos(topics.joint_command(a)), raw=True)
            self.create_subscription(Float64, topics.gripper_command(a),
                                     lambda m, i=a - 1: self._on_gripper(i, m),
                                     qos(topics.gripper_command(a)))
            if self.ground_truth:
                self.pub_truth.append((
                    self.create_publisher(Vector3Stamped, topics.sim_abdominal_force(a),
                                          qos(topics.sim_abdominal_force(a))),
                    self.create_publisher(JointState, topics.sim_tip_contact(a),
                                          qos(topics.sim_tip_contact(a))),
                    self.create_publisher(Vector3Stamped, topics.sim_tip_force(a),
                                          qos(topics.sim_tip_force(a))),
                    self.create_publisher(JointState, topics.sim_applied_command(a),
                                          qos(topics.sim_applied_command(a)))))
        self.create_subscription(Bool, topics.ESTOP, self._on_estop, qos(topics.ESTOP))
        self.create_subscription(PointStamped, topics.SIM_FAULT_FULCRUM_OFFSET,
                                 self._on_fulcrum_offset, qos(topics.SIM_FAULT_FULCRUM_OFFSET))
        if self.ground_truth:
            self.pub_fulcrum = self.create_publisher(PointStamped, topics.SIM_FULCRUM,
                                                     qos(topics.SIM_FULCRUM))
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                              qos(topics.DIAGNOSTICS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics, clock=steady)
        self._hold_timer = None
        if self.mode == "lockstep":
            self._last_publish_wall = time.monotonic()
            self.create_timer(p["republish_period_s"], self._republish, clock=steady)
        if p["wait_for_start"]:
            self._waiting_since = time.monotonic()
            self._start_requested = False
            self._hold_timer = self.create_timer(min(0.05, p["republish_period_s"]),
                                                 self._hold_zero, clock=steady)
            self.create_subscription(Bool, topics.SIM_START, self._on_start,
                                     qos(topics.SIM_START))
        elif self.mode == "realtime":
            self._start_realtime()
        self.get_logger().info(
            f"{self.mode} mode, {self.n_arms} arms, cycle {self.period_ns / 1e6:g} ms = "
            f"{self.steps_per_cycle} physics steps")
        if self.mode == "lockstep" and not p["wait_for_start"]:
            # Sample 0 goes out from the republish timer, not from here: published in the
            # constructor it goes before discovery has matched every subscriber, and a recorder
            # would get its /clock without its joint states.
            self._last_publish_wall = 0.0
        elif not p["wait_for_start"]:
            self._publish_sample()

    def _start_realtime(self) -> None:
        period_s = self.period_ns / 1e9
        self._next_tick = time.monotonic() + period_s
        self.create_timer(period_s, self._realtime_tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _hold_zero(self) -> None:
        """Waiting for /sim/start: start once it came and every subscriber this node has
        discovered on its outputs is matched (the graph lists an endpoint before DDS has matched
        it: seen as a recorder getting nothing for the first 2 s of a run); start anyway after
        the timeout. Until then realtime re-sends sample 0; lockstep sends nothing (a sample
        sent while a recorder's readers match one by one reaches only some of them)."""
        if self._hold_timer is None:
            return
        if time.monotonic() - self._waiting_since > self.get_parameter("start_timeout_s").value:
            unmatched = self._unmatched()
            self.get_logger().warning(
                "starting after start_timeout_s without "
                + ("/sim/start" if not self._start_requested else
                   f"every subscriber matched: {', '.join(unmatched)}"))
            return self._start()
        if self._start_requested and not self._unmatched():
            return self._start()
        if self.mode == "realtime":
            self._publish_sample()

    def _unmatched(self) -> list[str]:
        """Output topics with a discovered subscriber that is not yet matched."""
        pubs = [self.pub_clock, *self.pub_joint, *self.pub_wrench,
                *(p for group in self.pub_truth for p in group)]
        return [p.topic_name for p in pubs
                if p.get_subscription_count() < self.count_subscribers(p.topic_name)]

    def _on_start(self, msg: Bool) -> None:
        if msg.data:
            self.request_start()

    def request_start(self) -> None:
        """What /sim/start = true does, for a launcher in this process (the composed run): the
        start follows once every discovered subscriber is matched (`_hold_zero`)."""
        self._start_requested = True

    def _start(self) -> None:
        if self._hold_timer is None:
            return
        self._hold_timer.cancel()
        self.destroy_timer(self._hold_timer)
        self._hold_timer = None
        self.get_logger().info(f"start: simulated time runs (waited "
                               f"{time.monotonic() - self._waiting_since:.2f} s)")
        self._publish_sample()
        if self.mode == "realtime":
            self._start_realtime()
        elif self.gate.answered(self.scene.sim_time_ns):
            self._lockstep_cycle()  # every arm answered sample 0 before it was sent

    # -- configuration --------------------------------------------------------------------
    def _scene_config(self, p: dict) -> SceneConfig:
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

    # -- inputs ---------------------------------------------------------------------------
    def _on_command(self, i: int, data: bytes) -> None:
        stamp = None
        try:
            stamp = cdr.stamp_from_cdr(data, "joint_command")
            cmd = cdr.joint_command_from_cdr(data, self.joint_names[i][:6])
        except ValueError as exc:
            if self.gate.reject(i, str(exc), stamp if self.mode == "lockstep" else None):
                self.get_logger().warning(f"arm{i + 1}: command rejected, zero velocity applied: "
                                          f"{exc}")
        else:
            if self.mode == "lockstep" and stamp != self.scene.sim_time_ns:
                return  # an answer to an older sample (re-sent): already handled
            self.gate.accept(i, cmd.velocity, stamp)
        if (self.mode == "lockstep" and self._hold_timer is None
                and self.gate.answered(self.scene.sim_time_ns)):
            self._lockstep_cycle()

    def _on_estop(self, msg: Bool) -> None:
        active = convert.estop_from_msg(msg)
        if active != self.estop:
            self.estop = active
            self.get_logger().warning("protective stop: zero velocity applied to every arm"
                                      if active else "protective stop cleared")

    def _on_fulcrum_offset(self, msg: PointStamped) -> None:
        try:
            offset = convert.point_from_msg(msg).vector
            self.scene.shift_fulcrum(offset)
        except ValueError as exc:
            self.get_logger().warning(f"fault fulcrum_offset rejected: {exc}")
            return
        self.get_logger().warning(f"fault injected: true fulcrum moved by "
                                  f"{np.round(1e3 * offset, 1).tolist()} mm at "
                                  f"{self.scene.sim_time_s:.3f} s")

    def _apply(self, i: int, qdot) -> None:
        """Set arm i's joint velocities for the next cycle (zero under a protective stop) and
        publish what is applied (`/sim/armN/applied_command`)."""
        if self.estop:
            qdot = np.zeros(len(qdot))
        self.scene.set_joint_velocity_command(i + 1, qdot)
        if self.ground_truth:
            self._to_subscribers(self.pub_truth[i][3], lambda: cdr.joint_state_to_cdr(
                self.joint_names[i][:6], velocity=qdot, stamp=self.scene.sim_time_ns))

    def _on_gripper(self, i: int, msg: Float64) -> None:
        try:
            self.scene.set_gripper_command(i + 1, convert.gripper_command_from_msg(msg))
        except ValueError as exc:
            if self.gate.reject(i, f"gripper: {exc}", None):
                self.get_logger().warning(f"arm{i + 1}: gripper command rejected: {exc}")

    # -- cycles ---------------------------------------------------------------------------
    def _lockstep_cycle(self) -> None:
        if self.finished:
            return
        now = self.scene.sim_time_ns
        if self.stop_after_ns and now >= self.stop_after_ns:
            return self._finish()  # every arm has answered the last sample: the run is whole
        for i in range(self.n_arms):
            self._apply(i, self.gate.lockstep_command(i, now))
        self.estop_cycles += self.estop
        self._advance()

    STALL_S = 0.1
    LATE_BINS_MS = (1, 5, 15, 30, 100)
    """Realtime: upper edges (ms) of the tick-lateness histogram in `/diagnostics` (`late_hist`:
    ticks <= 1, <= 5, <= 15, <= 30, <= 100 ms and over 100 ms after their deadline)."""
    """Realtime: a tick this late (wall s) is logged with where the previous tick's time went,
    so a clock gap can be told apart: the bridge's own work, or waiting (other callbacks, the
    OS)."""

    def _realtime_tick(self) -> None:
        if self.finished:
            return
        wall = time.monotonic()
        late_s = wall - self._next_tick
        period_s = self.period_ns / 1e9
        self._count_late(late_s)
        if late_s > period_s:
            missed = int(late_s // period_s)
            self.deadline_misses += missed
            self._next_tick += missed * period_s
            if late_s > self.STALL_S:
                self._report_stall(late_s)
        self._next_tick += period_s
        now = self.scene.sim_time_ns
        t0, cpu0, proc0 = time.monotonic(), time.thread_time(), time.process_time()
        self._slowest_publish = (0.0, "")
        for i in range(self.n_arms):
            self._apply(i, self.gate.realtime_command(i, now))
        self.estop_cycles += self.estop
        t1 = time.monotonic()
        step_s = self._advance()
        t2 = time.monotonic()
        self._last_tick = (t0, t1 - t0, step_s, t2 - t1 - step_s, t2, time.thread_time() - cpu0,
                           time.process_time() - proc0, self._slowest_publish)
        if self._steal is None or t2 - self._steal[0] > 1.0:
            steal = machine_steal_s()
            self._steal = None if steal is None else (t2, steal)

    def _count_late(self, late_s: float) -> None:
        """Keep a tick's lateness in the maximum and the histogram (`LATE_BINS_MS`)."""
        self.max_late_s = max(self.max_late_s, late_s)
        late_ms = 1e3 * late_s
        for i, edge in enumerate(self.LATE_BINS_MS):
            if late_ms <= edge:
                self.late_hist[i] += 1
                return
        self.late_hist[-1] += 1

    def late_summary(self) -> str:
        """The realtime ticks' lateness: maximum and histogram, one line."""
        edges = [f"<={e:g}" for e in self.LATE_BINS_MS] + [f">{self.LATE_BINS_MS[-1]:g}"]
        return (f"max tick lateness {1e3 * self.max_late_s:.1f} ms; ticks late by (ms) "
                + ", ".join(f"{e}: {n}" for e, n in zip(edges, self.late_hist)))

    def _report_stall(self, late_s: float) -> None:
        """Log a late tick with where the previous one's time went: its phases, the CPU its
        thread had in it (a phase much longer than that CPU: the thread waited, preempted or
        blocked) and the machine's steal time since (the hypervisor ran another guest)."""
        self.stalls += 1
        last = self._last_tick
        where = "no earlier tick"
        if last is not None:
            start, apply_s, step_s, publish_s, end, cpu_s, proc_s, (slow_s, slow_topic) = last
            where = (f"the previous tick took {1e3 * (end - start):.0f} ms (apply "
                     f"{1e3 * apply_s:.1f}, physics {1e3 * step_s:.1f}, publish "
                     f"{1e3 * publish_s:.1f} ms; CPU of its thread {1e3 * cpu_s:.1f} ms, of the "
                     f"whole process {1e3 * proc_s:.1f} ms; slowest single publish "
                     f"{1e3 * slow_s:.1f} ms, {slow_topic or 'none'}) and ended "
                     f"{1e3 * (time.monotonic() - end):.0f} ms ago")
        steal = machine_steal_s()
        if steal is not None and self._steal is not None:
            where += (f"; machine steal time {1e3 * (steal - self._steal[1]):.0f} ms (all CPUs) "
                      f"in the last {time.monotonic() - self._steal[0]:.2f} s")
        self.get_logger().warning(
            f"realtime tick {1e3 * late_s:.0f} ms late at t = {self.scene.sim_time_s:.3f} s "
            f"(stall {self.stalls}): {where}", throttle_duration_sec=1.0)

    def _advance(self) -> float:
        """One cycle of physics, its sample published; returns the physics' wall time, s."""
        t0 = time.monotonic()
        self.scene.step(self.steps_per_cycle)
        step_s = time.monotonic() - t0
        self.cycles += 1
        self._publish_sample()
        if (self.mode != "lockstep" and self.stop_after_ns
                and self.scene.sim_time_ns >= self.stop_after_ns):
            self._finish()
        return step_s

    def _finish(self) -> None:
        """The end of the run: no more physics. In lockstep this comes once every arm has
        answered the sample at or after `stop_after_s`, so every run of a scenario ends on the
        same sample with that sample's answers, whatever the process layout or the shutdown's
        timing."""
        self.finished = True
        self.get_logger().info(f"stop_after_s reached: last sample t = "
                               f"{self.scene.sim_time_s:.3f} s, {self.cycles} cycles"
                               + (f", {self.deadline_misses} deadline misses, {self.stalls} "
                                  f"stalls, {self.late_summary()}"
                                  if self.mode == "realtime" else ""))
        self._publish_diagnostics()  # the final counts, for the launcher's summary
        if self.shutdown_when_finished:
            self.context.try_shutdown()

    def _republish(self) -> None:
        if (not self.finished and self.mode == "lockstep" and self._hold_timer is None
                and time.monotonic() - self._last_publish_wall > 0.5 * self.get_parameter(
                    "republish_period_s").value):
            self._publish_sample()

    # -- outputs --------------------------------------------------------------------------
    def _publish_sample(self) -> None:
        s = self.scene
        t = s.sim_time_ns
        self._publish(self.pub_clock, cdr.clock_to_cdr(t))
        for i in range(self.n_arms):
            arm = i + 1
            names, q, qd, effort = s.joint_state(arm)
            self._publish(self.pub_joint[i], cdr.joint_state_to_cdr(names, q, qd, effort, t))
            self._publish(self.pub_wrench[i], cdr.wrench_to_cdr(s.wrench_raw(arm),
                                                                frames.ft_sensor_frame(arm), t))
        # Ground truth after every arm's sample (the control stack waits for those, not for
        # these), and only to matched subscribers: without a recorder nobody reads it, and its
        # conversions and publishes were ~9 of the bridge's 14 messages a cycle.
        if self.ground_truth:
            send = self._to_subscribers
            for i in range(self.n_arms):
                force, contact, tip, _applied = self.pub_truth[i]
                arm = i + 1
                send(force, lambda a=arm: cdr.vector_to_cdr(s.abdominal_force(a),
                                                            frames.WORLD, t))
                send(contact, lambda a=arm: cdr.contact_to_cdr(s.tip_contact(a), t))
                send(tip, lambda a=arm: cdr.vector_to_cdr(s.tip_force(a), frames.WORLD, t))
            send(self.pub_fulcrum, lambda: cdr.point_to_cdr(s.true_fulcrum(), frames.WORLD, t))
        if self.mode == "lockstep":
            self._last_publish_wall = time.monotonic()

    def _publish(self, publisher, msg) -> None:
        """publisher.publish(msg), its wall time kept if it is this tick's slowest (a late tick's
        log names it: a stall with little thread CPU was seen inside the publishing phases)."""
        t = time.monotonic()
        publisher.publish(msg)
        took = time.monotonic() - t
        if took > self._slowest_publish[0]:
            self._slowest_publish = (took, publisher.topic_name)

    def _to_subscribers(self, publisher, make_msg) -> None:
        """Publish `make_msg()` only while a subscriber is matched (no encoding for nobody)."""
        if publisher.get_subscription_count():
            self._publish(publisher, make_msg())

    def _publish_diagnostics(self) -> None:
        entries = []
        for i, a in enumerate(self.gate.arms):
            level = DiagnosticLevel.WARN if a.rejects.ongoing else DiagnosticLevel.OK
            entries.append(convert.DiagnosticEntry(
                f"sim_bridge: arm{i + 1} commands", level,
                a.rejects.last_reason if a.rejects.ongoing else "ok",
                {"accepted": str(a.accepted), "rejected": str(a.rejects.total),
                 "last_reject_reason": a.rejects.last_reason,
                 "watchdog_trips": str(a.watchdog_trips)}))
        entries.append(convert.DiagnosticEntry(
            "sim_bridge: loop", DiagnosticLevel.OK, self.mode,
            {"cycles": str(self.cycles), "sim_time_s": f"{self.scene.sim_time_s:.3f}",
             "deadline_misses": str(self.deadline_misses), "stalls": str(self.stalls),
             "max_late_ms": f"{1e3 * self.max_late_s:.1f}",
             "late_hist": " ".join(str(n) for n in self.late_hist),
             "estop": str(self.estop),
             "estop_cycles": str(self.estop_cycles)}))
        self.pub_diag.publish(convert.diagnostics_to_msg(entries, self.scene.sim_time_ns))

    def destroy_node(self):
        """Wait (up to 0.2 s in all) until what was published is acknowledged, then close: a
        writer destroyed right after a publish can lose it (a Ctrl-C'd lockstep bag had a
        /clock without its joint states)."""
        if not self.finished:
            if self.mode == "realtime" and self.cycles:
                self.get_logger().info(f"{self.cycles} cycles, {self.deadline_misses} deadline "
                                       f"misses, {self.stalls} stalls, {self.late_summary()}")
            with contextlib.suppress(Exception):  # the final counts (the launcher's summary)
                self._publish_diagnostics()
        end = time.monotonic() + 0.2
        for pub in list(self.publishers):
            left = end - time.monotonic()
            if left <= 0:
                break
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 - best effort, the context may be shutting down
                break
        self.scene.close()
        return super().destroy_node()




def machine_steal_s() -> float | None:
    """Steal time of all CPUs since boot (s): the time the hypervisor gave this VM's virtual
    CPUs to other guests (/proc/stat, Linux); None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def main(args=None) -> int:
    return run_node(SimBridge, args, name="sim_bridge")


if __name__ == "__main__":
    raise SystemExit(main())
