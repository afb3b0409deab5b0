"""`sim_bridge`: puts the PyBullet platform on the graph as a robot driver would.

Out, per sample k (stamped t_k, the simulated time): `/clock`, per arm `joint_states` (arm joints
+ gripper) and `ft_sensor/wrench_raw`, then the ground truth under `/sim/` (true fulcrum,
abdominal force, tip contact and force, the applied command; only to matched subscribers).
In: per arm `joint_command` (velocities, rad/s; raw CDR) and `gripper/command` (0 open … 1
closed), `/estop`, `/sim/fault/fulcrum_offset` (m, world), `/sim/start`.

The cycle (docs/CONVENTIONS.md "The cycle protocol"): lockstep publishes sample k, waits for
every arm's command stamped t_k, applies it for `control_period_s` (a whole number of
`sim.physics_dt_s` steps) and publishes k+1; an unanswered sample is re-sent every
`republish_period_s`. Realtime runs a cycle every `control_period_s` of wall time with the latest
command; one older than `watchdog_period_s` means zero velocity (`bridge_logic.CommandGate`,
which also rejects malformed commands). Under `/estop` the physics applies zero velocity. With
`wait_for_start` sample 0 is held until the start (`bridge_start`); realtime tick lateness and
stall forensics are in `bridge_timing`. Scene parameters: the scenario keys of
`spas_sim.scene_config.SceneConfig`, same dotted names (`bridge_scene_params`).
"""

from __future__ import annotations

import contextlib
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
from spas_sim.bridge_scene_params import scene_config_from_parameters, scene_specs
from spas_sim.bridge_start import StartHold
from spas_sim.bridge_timing import STALL_S, TickTiming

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
    ParamSpec("debug_stall_forensics", False, "realtime, debugging: log a tick over 0.1 s late "
              "with the previous tick's phases, thread and process CPU, slowest publish and the "
              "machine's steal time (spas_sim.bridge_timing)"),
]


class SimBridge(Node):
    """The simulated robot driver (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("sim_bridge", **kwargs)
        p = declare_all(self, BRIDGE_PARAMETERS + scene_specs())
        self.mode = p["mode"]
        from spas_sim.scene import SpasScene  # PyBullet: imported where the scene is built

        self.scene = SpasScene(scene_config_from_parameters(p), gui=p["gui"])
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
        self.timing = TickTiming(self.get_logger(), p["debug_stall_forensics"])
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
        # the simulator effects' truth, only for the effects that are on (docs/SIMULATOR.md)
        cfg = self.scene.config
        self.pub_effects = [
            (self.create_publisher(kind, name(a), qos(name(a))), a, make)
            for on, kind, name, make in (
                (cfg.has_port_body, PointStamped, topics.sim_channel_pivot, lambda a, t: cdr.
                 point_to_cdr(self.scene.channel_pivot(a), frames.WORLD, t)),
                (cfg.has_friction, WrenchStamped, topics.sim_friction, lambda a, t: cdr.
                 wrench_to_cdr(self.scene.friction_wrench(a), frames.WORLD, t)),
                (cfg.has_drift, WrenchStamped, topics.sim_sensor_bias, lambda a, t: cdr.
                 wrench_to_cdr(self.scene.sensor_bias(a), frames.ft_sensor_frame(a), t)))
            if on and self.ground_truth for a in range(1, self.n_arms + 1)]
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                              qos(topics.DIAGNOSTICS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics, clock=steady)
        self.hold = None
        if self.mode == "lockstep":
            self._last_publish_wall = time.monotonic()
            self.create_timer(p["republish_period_s"], self._republish, clock=steady)
        if p["wait_for_start"]:
            self.hold = StartHold(
                self, lambda: [self.pub_clock, *self.pub_joint, *self.pub_wrench,
                               *(pub for group in self.pub_truth for pub in group),
                               *(pub for pub, _a, _make in self.pub_effects)],
                p["start_timeout_s"], min(0.05, p["republish_period_s"]), self._start,
                self._publish_sample if self.mode == "realtime" else None)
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

    def _on_start(self, msg: Bool) -> None:
        if msg.data:
            self.request_start()

    def request_start(self) -> None:
        """What /sim/start = true does, for a launcher in this process (the composed run): the
        start follows once every discovered subscriber is matched (`bridge_start.StartHold`)."""
        if self.hold is not None:
            self.hold.request()

    @property
    def holding(self) -> bool:
        """Sample 0 is held for the start (`wait_for_start`)."""
        return self.hold is not None and self.hold.holding

    def _start(self) -> None:
        """The start hold ended: sample 0 goes out and the loop runs."""
        self._publish_sample()
        if self.mode == "realtime":
            self._start_realtime()
        elif self.gate.answered(self.scene.sim_time_ns):
            self._lockstep_cycle()  # every arm answered sample 0 before it was sent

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
        if (self.mode == "lockstep" and not self.holding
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

    def _realtime_tick(self) -> None:
        if self.finished:
            return
        late_s = time.monotonic() - self._next_tick
        period_s = self.period_ns / 1e9
        self.timing.late(late_s)
        if late_s > period_s:
            missed = int(late_s // period_s)
            self.deadline_misses += missed
            self._next_tick += missed * period_s
            if late_s > STALL_S:
                self.timing.stall(late_s, self.scene.sim_time_s)
        self._next_tick += period_s
        now = self.scene.sim_time_ns
        self.timing.tick_started()
        for i in range(self.n_arms):
            self._apply(i, self.gate.realtime_command(i, now))
        self.estop_cycles += self.estop
        applied_at = time.monotonic()
        self.timing.tick_ended(applied_at, self._advance())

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
                               + (f", {self.deadline_misses} deadline misses, "
                                  f"{self.timing.summary()}"
                                  if self.mode == "realtime" else ""))
        self._publish_diagnostics()  # the final counts, for the launcher's summary
        if self.shutdown_when_finished:
            self.context.try_shutdown()

    def _republish(self) -> None:
        if (not self.finished and self.mode == "lockstep" and not self.holding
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
            for pub, arm, make in self.pub_effects:
                send(pub, lambda a=arm, make=make: make(a, t))
        if self.mode == "lockstep":
            self._last_publish_wall = time.monotonic()

    def _publish(self, publisher, msg) -> None:
        self.timing.publish(publisher, msg)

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
             "deadline_misses": str(self.deadline_misses), **self.timing.diagnostics(),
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
                                       f"misses, {self.timing.summary()}")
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


def main(args=None) -> int:
    return run_node(SimBridge, args, name="sim_bridge")


if __name__ == "__main__":
    raise SystemExit(main())
