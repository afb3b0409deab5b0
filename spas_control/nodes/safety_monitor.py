"""safety_monitor (one for the graph): owns the protective stop `/estop`.

A thin adapter over spas_control.safety: it watches, per arm, `ft_sensor/wrench_raw` (validity:
non-finite or beyond the sensor's rated range), `ft_sensor/wrench` (the force limit),
`joint_states` (validity, joint limits), `joint_command` (malformed or non-finite) and, when they
are part of the run, `tissue/state` and `/fulcrum/estimate` (liveness), plus `/clock`. A cause
(spas_control.safety) latches `/estop` = true (std_msgs/Bool, transient local: a node that joins
later still sees it), with the cause on `/diagnostics` (entry `safety_monitor`, level ERROR).
Every controller then commands zero, every trajectory generator aborts its goal and holds, and
the bridge applies zero velocity, until `/estop/reset` (std_srvs/Trigger) is called and the
cause is gone; the reply says why a refused reset was refused.

Liveness (realtime mode, from `liveness_from_s` of simulated time on): a watched stream more than
`stream_timeout_cycles` cycles behind the newest sample, or `/clock` not advancing for
`clock_timeout_s` wall seconds, trips the stop
(killed node, dropped topic, frozen clock, dead bridge). It is checked every cycle on a wall-clock
(steady) timer, so it works when simulated time has stopped. Lockstep: off (the bridge steps
only when every command is in, so nothing moves on stale data).

Every watched stream is a raw subscription (spas_msgs_py.cdr: the liveness streams only have
their stamp read); `/estop`, `/diagnostics` and the reset service are messages.

`/estop` is published false at start (the latched value a late joiner reads), and on every
change. Parameters (validated before the first sample; a bad value exits with code 2): see
PARAMS.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from spas_control.safety import (
    RATED_FORCE_N,
    RATED_TORQUE_NM,
    Cause,
    ProtectiveStop,
    StreamWatch,
    joint_fault,
    wrench_fault,
)
from spas_control.streams import BurstCounter
from spas_description.platform import PLATFORM_FILE, load_description
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import (
    ConfigError,
    ParamSpec,
    declare_all,
    run_node,
)

PARAMS = (
    ParamSpec("arm_count", 2, "number of arms watched (/arm1 ... /armN)", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "lockstep or realtime (liveness is watched in "
              "realtime only)", choices=qos.MODES),
    ParamSpec("control_period_s", 0.015, "control cycle, s", min=0.0005, max=0.1),
    ParamSpec("force_limit_n", 10.0, "protective stop when |F| of a compensated wrench exceeds "
              "this, N", min=0.1, max=RATED_FORCE_N),
    ParamSpec("rated_force_n", RATED_FORCE_N, "sensor rated force per axis (ATI Gamma SI-65-5); "
              "a raw reading beyond it is invalid, N", min=1.0, max=10000.0),
    ParamSpec("rated_torque_nm", RATED_TORQUE_NM, "sensor rated torque per axis; beyond it "
              "invalid, N*m", min=0.1, max=1000.0),
    ParamSpec("burst_samples", 3, "consecutive invalid samples of one input that trip the stop "
              "(fewer are rejected and counted)", min=1, max=1000),
    ParamSpec("joint_limit_margin_rad", 0.0, "stop when a joint comes within this of its URDF "
              "limit, rad", min=0.0, max=1.0),
    ParamSpec("stream_timeout_cycles", 10, "realtime: a watched stream this many cycles behind "
              "the newest sample trips the stop", min=1, max=1000),
    ParamSpec("clock_timeout_s", 0.3, "realtime: /clock not advancing for this wall time trips "
              "the stop, s", min=0.005, max=60.0),
    ParamSpec("liveness_from_s", 1.0, "realtime: liveness is watched from this simulated time "
              "on (the bridge's clock starts before every endpoint has matched: start-up "
              "stalls of 0.3 s were seen on 2 loaded cores), s", min=0.0, max=3600.0),
    ParamSpec("watch_tissue_state", False, "watch each arm's tissue/state (the detector runs)"),
    ParamSpec("watch_estimate", True, "watch /fulcrum/estimate (the estimator runs)"),
    ParamSpec("status_period_s", 1.0, "while a stop is active, repeat its cause on /diagnostics "
              "every this many wall s (ROS diagnostics are periodic: a `spas-estop status` or "
              "`ros2 topic echo` started later still learns why), s; 0: only when it trips",
              min=0.0, max=60.0),
    PLATFORM_FILE,
)


class SafetyMonitor(Node):
    STOP_FIRST = 0  # stops watching before the controllers stop in a shared process
    # (spas_node.runtime): their exit would read as silent streams and latch a stop

    def stop_first(self) -> None:
        self.stop_watching()
    def __init__(self, **kwargs):
        super().__init__("safety_monitor", **kwargs)
        p = declare_all(self, PARAMS)
        platform = load_description(p["platform_file"])
        self.n_arms, self.mode = p["arm_count"], p["mode"]
        self.p = p
        self.limits = []
        what = f"parameter 'arm_count' = {self.n_arms}"
        for setup in platform.arms_up_to(self.n_arms, what, ConfigError):
            self.limits.append((setup.model.q_lower, setup.model.q_upper))
        self.period_ns = int(round(p["control_period_s"] * 1e9))
        self.stop = ProtectiveStop()
        self.bursts: dict[str, BurstCounter] = {}
        self.present: dict[str, Cause] = {}  # where -> cause still present in the newest data
        self.watch = StreamWatch(p["stream_timeout_cycles"] * self.period_ns, p["clock_timeout_s"])
        self.newest_ns = 0
        self.counts = dict(force_limit=0, joint_limit=0, invalid=0, silent=0, starved_checks=0)
        self.last_check_wall_s: float | None = None

        sensor = qos.profile_for(topics.ROLE_SENSOR, self.mode)
        command = qos.profile_for(topics.ROLE_COMMAND, self.mode)
        self.estop_pub = self.create_publisher(message_class(topics.BOOL_TYPE), topics.ESTOP,
                                               qos.profile_for(topics.ROLE_LATCHED, self.mode))
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS,
                                              qos.profile_for(topics.ROLE_STATUS, self.mode))
        for a in range(1, self.n_arms + 1):
            def sub(type_name, topic, handler, profile=sensor, a=a):
                self.create_subscription(message_class(type_name), topic,
                                         lambda m: handler(a, topic, m), profile, raw=True)

            sub(topics.WRENCH_TYPE, topics.wrench_raw(a), self.on_wrench_raw)
            sub(topics.WRENCH_TYPE, topics.wrench(a), self.on_wrench)
            sub(topics.JOINT_STATE_TYPE, topics.joint_states(a), self.on_joint_state)
            sub(topics.JOINT_STATE_TYPE, topics.joint_command(a), self.on_command, command)
            if p["watch_tissue_state"]:
                sub(topics.JOINT_STATE_TYPE, topics.tissue_state(a), self.on_stamped)
        if p["watch_estimate"]:
            self.create_subscription(message_class(topics.POSE_COVARIANCE_TYPE),
                                     topics.FULCRUM_ESTIMATE,
                                     lambda m: self.on_stamped(None, topics.FULCRUM_ESTIMATE, m),
                                     sensor, raw=True)
        self.create_subscription(message_class(topics.CLOCK_TYPE), topics.CLOCK, self.on_clock,
                                 sensor, raw=True)
        self.create_service(message_class(topics.TRIGGER_TYPE), topics.ESTOP_RESET,
                            self.on_reset)
        if self.mode == qos.REALTIME_MODE:
            self.create_timer(p["control_period_s"], self.check_liveness,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        if p["status_period_s"] > 0.0:
            self.create_timer(p["status_period_s"], self.report_active,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.stopping = False  # stop_watching(): no trip while the graph is stopped
        self.estop_pub.publish(convert.estop_to_msg(False))
        self.get_logger().info(
            f"{self.n_arms} arms, {self.mode}: force limit {p['force_limit_n']:g} N, rated "
            f"{p['rated_force_n']:g} N / {p['rated_torque_nm']:g} N*m, burst "
            f"{p['burst_samples']} samples"
            + (f", liveness {p['stream_timeout_cycles']} cycles / clock "
               f"{1e3 * p['clock_timeout_s']:g} ms wall" if self.mode == qos.REALTIME_MODE
               else ", liveness off (lockstep)"))

    # -- inputs ---------------------------------------------------------------------------
    def _stamp(self, data: bytes) -> int | None:
        try:
            return cdr.stamp_from_cdr(data)
        except ValueError:
            return None

    def _judge(self, topic: str, stamp: int | None, reason: str | None) -> None:
        """One sample of an input: valid (reason None) or not; a long enough burst trips."""
        burst = self.bursts.setdefault(topic, BurstCounter(self.p["burst_samples"]))
        if reason is None:
            burst.accept()
            self.present.pop(f"burst:{topic}", None)
            return
        self.counts["invalid"] += 1
        burst.reject(reason)
        if burst.ongoing:  # from the `burst_samples`-th invalid sample on, every one trips
            cause = Cause("burst", topic, f"{burst.run} consecutive invalid samples, last: "
                                          f"{reason}")
            self.present[f"burst:{topic}"] = cause
            self.trip(cause, stamp)

    def on_wrench_raw(self, arm: int, topic: str, data: bytes) -> None:
        stamp = self._stamp(data)
        try:
            reason = wrench_fault(cdr.wrench_from_cdr(data).wrench, self.p["rated_force_n"],
                                  self.p["rated_torque_nm"])
        except ValueError as exc:  # non-finite, unreadable stamp or malformed
            reason = str(exc)
        if stamp is not None:
            self.watch.saw(topic, stamp)
        self._judge(topic, stamp, reason)

    def on_wrench(self, arm: int, topic: str, data: bytes) -> None:
        try:
            w = cdr.wrench_from_cdr(data)
        except ValueError as exc:  # the compensator never publishes one; still a fault
            return self._judge(topic, self._stamp(data), str(exc))
        self.watch.saw(topic, w.stamp_ns)
        self._judge(topic, w.stamp_ns, None)
        F = float(np.linalg.norm(w.wrench[:3]))
        key = f"force_limit:{topic}"
        if F > self.p["force_limit_n"]:
            self.counts["force_limit"] += 1
            cause = Cause("force_limit", topic, f"|F| = {F:.2f} N above the limit "
                                                f"{self.p['force_limit_n']:g} N at "
                                                f"{w.stamp_ns / 1e9:.3f} s")
            self.present[key] = cause
            self.trip(cause, w.stamp_ns)
        else:
            self.present.pop(key, None)

    def on_joint_state(self, arm: int, topic: str, data: bytes) -> None:
        names = frames.arm_joint_names(arm)
        try:
            js = cdr.joint_state_from_cdr(data)
            q = js.position[[js.names.index(n) for n in names]]
        except ValueError as exc:
            return self._judge(topic, self._stamp(data), str(exc))
        self.watch.saw(topic, js.stamp_ns)
        self._judge(topic, js.stamp_ns, None)
        lower, upper = self.limits[arm - 1]
        why = joint_fault(q, lower, upper, self.p["joint_limit_margin_rad"])
        key = f"joint_limit:{topic}"
        if why is not None:
            self.counts["joint_limit"] += 1
            cause = Cause("joint_limit", topic, why)
            self.present[key] = cause
            self.trip(cause, js.stamp_ns)
        else:
            self.present.pop(key, None)

    def on_command(self, arm: int, topic: str, data: bytes) -> None:
        try:
            cmd = cdr.joint_command_from_cdr(data, frames.arm_joint_names(arm))
        except ValueError as exc:
            return self._judge(topic, self._stamp(data), str(exc))
        self.watch.saw(topic, cmd.stamp_ns)
        self._judge(topic, cmd.stamp_ns, None)

    def on_stamped(self, arm, topic: str, data: bytes) -> None:
        stamp = self._stamp(data)
        if stamp is not None:
            self.watch.saw(topic, stamp)

    def on_clock(self, data: bytes) -> None:
        try:
            now = cdr.clock_from_cdr(data)
        except ValueError:
            return
        self.watch.clock(now, time.monotonic())
        self.newest_ns = max(self.newest_ns, now)

    # -- liveness (realtime) -----------------------------------------------------------------
    def check_liveness(self) -> None:
        now = time.monotonic()
        last, self.last_check_wall_s = self.last_check_wall_s, now
        if self.watch.clock_ns < self.p["liveness_from_s"] * 1e9:
            self.watch.clock_wall_s = now if self.watch.clock_ns >= 0 else None
            return
        if last is not None and now - last > 0.5 * self.p["clock_timeout_s"]:
            # this process was not scheduled for a while: the /clock it has not taken yet may
            # be waiting in its queue; judge at the next check, after the callbacks ran
            self.counts["starved_checks"] += 1
            return
        silent = self.watch.silent(now)
        for key in [k for k in self.present if k.startswith("silent:")]:
            del self.present[key]
        for stream, why in silent:
            cause = Cause("silent", stream, why)
            self.present[f"silent:{stream}"] = cause
            self.counts["silent"] += 1
            self.trip(cause, self.watch.newest_ns, self.watch.sim_time_at(now, self.period_ns))

    # -- the stop ----------------------------------------------------------------------------
    def trip(self, cause: Cause, stamp: int | None, decided_ns: int | None = None) -> None:
        """Latch the stop for `cause`, found in the sample stamped `stamp` (None: the newest);
        `decided_ns`: the simulated time of a decision taken on the wall clock between samples
        (liveness), reported beside the tripping sample's stamp."""
        stamp = self.newest_ns if stamp is None else stamp
        if self.stopping:  # the graph is being stopped: its silence is no fault
            return
        if self.stop.trip(cause, stamp):
            self.estop_pub.publish(convert.estop_to_msg(True))
            self.get_logger().error(f"PROTECTIVE STOP at {stamp / 1e9:.3f} s: {cause}")
            self.report(DiagnosticLevel.ERROR, f"protective stop: {cause}", stamp,
                        {"decided_ns": str(decided_ns if decided_ns is not None else stamp)})

    def stop_watching(self) -> None:
        """The process is stopping (`STOP_FIRST`): the controllers' exit that follows would
        read as silent streams; nothing trips from now on."""
        self.stopping = True

    def report_active(self) -> None:
        """While the stop is latched: its cause again, "protective stop active since T s: …"
        (the trip itself is the one "protective stop: …" entry)."""
        if self.stop.active:  # trip() set the cause and since_ns
            self.report(DiagnosticLevel.ERROR, f"protective stop active since "
                        f"{self.stop.since_ns / 1e9:.3f} s: {self.stop.cause}", self.newest_ns)

    def on_reset(self, request, response):
        if self.mode == qos.REALTIME_MODE:
            self.check_liveness()
        granted, message = self.stop.reset(list(self.present.values()))
        response.success, response.message = granted, message
        if granted and "cleared" in message:
            self.estop_pub.publish(convert.estop_to_msg(False))
            self.get_logger().info(message)
            self.report(DiagnosticLevel.OK, message, self.newest_ns)
        elif not granted:
            self.get_logger().warning(f"reset {message}")
            self.report(DiagnosticLevel.ERROR, f"reset {message}", self.newest_ns)
        return response

    def report(self, level: DiagnosticLevel, message: str, stamp: int,
               extra: dict[str, str] | None = None) -> None:
        values = {k: str(v) for k, v in self.counts.items()}
        values.update(extra or {})
        values.update(active=str(self.stop.active), trips=str(self.stop.trips),
                      resets=str(self.stop.resets),
                      cause_kind=self.stop.cause.kind if self.stop.cause else "",
                      cause_where=self.stop.cause.where if self.stop.cause else "",
                      since_ns=str(self.stop.since_ns if self.stop.since_ns is not None else ""),
                      wall_time=f"{time.time():.6f}")
        entry = convert.DiagnosticEntry("safety_monitor", level, message, values, "")
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], max(0, stamp)))


def main(args=None) -> int:
    return run_node(SafetyMonitor, args, name="safety_monitor")


if __name__ == "__main__":
    raise SystemExit(main())
