"""force_position_controller (one per arm, namespace /armN): the parallel force-position law of
Fig. 5 / Fig. 6 (spas_control.force_position) on the graph. A thin adapter: messages in, FK and
the shaft-point Jacobian from kinematics.ArmModel, one `ForcePositionController.step`, a joint
velocity command out.

In: `joint_states`, `ft_sensor/wrench`, `trajectory/reference` (R_ref, insertion δ_ref),
the fulcrum p̂_F (`kalman: true`: `/fulcrum/estimate`, eqs. (6)-(7); false, Table III: this
arm's own `fulcrum/measurement`, eqs. (3)-(4)), `tissue/state` with `use_tissue_state`, `/estop`
(and `/clock` in realtime). Out: `joint_command` (velocity, rad/s) stamped with the sample t_k,
and `/diagnostics` (entry `armN/force_position_controller`).

Lockstep: the command of t_k once every input it waits for carries t_k (a
`streams.StampSync`); a re-sent sample is answered again with the same command, never
recomputed. Realtime: computed on each wrench arrival with the latest of the others. Anything
that cannot be used — a non-finite or malformed input, an invalid law output, a stale input, a
protective stop — is an explicit zero command (never silence), logged and reported once per
burst. Inputs and the command travel as raw CDR (spas_msgs_py.cdr). The per-sample rules (what
is waited for, the feed-forward, the watchdogs, shutdown): docs/ARCHITECTURE.md
"force_position_controller".

Parameters (validated before the first sample; a bad value exits with code 2): `arm`, `mode`,
`control_period_s`, `wait_for_estimate`, `use_tissue_state`, `kalman`, `pivot`,
`fulcrum_prior_m`, `channel_offset_m` (kalman: the pivot is the estimate plus it, the
channels fusion model), `stale_cycles`, `diagnostics_period_s`, and every field of
force_position.ControllerParams under its own name (`K_J`, `force_feedback`, ...).
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node

from spas_control.force_position import (
    PARAMETER_SPEC,
    ControllerParams,
    ForcePositionController,
    pivot_along_shaft,
    reference_rates,
)
from spas_control.geometry import axis_point_distance
from spas_control.streams import BurstCounter, StampSync
from spas_control.trajectory import insertion_depth
from spas_description import PAPER_FULCRUM_M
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

BUFFER_CYCLES = 10  # protocol: drop entries older than the newest by more than 10 cycles
HISTORY = ("reference", "estimate", "measurement")  # looked up by stamp, not matched
SHUTDOWN_ACK_S = 0.2  # wall time the last zero command may take to be acknowledged

PARAMS = (
    ParamSpec("arm", 1, "1-based index of the arm this controller drives (namespace /armN)",
              min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "lockstep (answer each sample once all its inputs are "
              "in) or realtime (compute on wrench arrival with the latest of the others)",
              choices=qos.MODES),
    ParamSpec("control_period_s", 0.015, "control cycle dt, s (the bridge's)", min=0.0005,
              max=0.1),
    ParamSpec("wait_for_estimate", True, "lockstep: wait for /fulcrum/estimate of each sample "
              "(false: no estimator in the graph, use the latest or the prior)"),
    ParamSpec("use_tissue_state", False, "wait for tissue/state of each sample and freeze the "
              "force loop while it says touching (false: no detector, tip free)"),
    ParamSpec("kalman", True, "pivot about /fulcrum/estimate (Kalman fusion, eqs. 6-7); false: "
              "about this arm's latest fulcrum/measurement (eqs. 3-4), Table III"),
    ParamSpec("pivot", "point", "how the fulcrum estimate sets the pivot: along_shaft (its "
              "depth along the shaft moves the pivot, eq. (4); lateral correction by the force "
              "loop) or point (the shaft is driven through the estimated point itself)",
              choices=("along_shaft", "point")),
    ParamSpec("fulcrum_prior_m", list(PAPER_FULCRUM_M), "fulcrum estimate [x, y, z] before "
              "any message, m, world"),
    ParamSpec("channel_offset_m", [0.0, 0.0, 0.0], "kalman: pivot about /fulcrum/estimate "
              "plus this offset, m, world (estimator model channels: this arm's channel offset "
              "from the port centre; 0: the paper's shared fulcrum)"),
    ParamSpec("stale_cycles", 3, "realtime: sensor input older than this many cycles gives a "
              "zero command", min=1, max=1000),
    ParamSpec("diagnostics_period_s", 0.5, "period of the /diagnostics entry, simulated s",
              min=0.001, max=3600.0),
    *PARAMETER_SPEC,
    PLATFORM_FILE,
)
_LAW_NAMES = tuple(s.name for s in PARAMETER_SPEC)


class _Invalid:
    """An input of a sample that could not be read (non-finite, malformed)."""

    def __init__(self, name: str, reason: str):
        self.name, self.reason = name, reason


class ForcePositionControllerNode(Node):
    STOP_FIRST = 1  # stopped right after the safety monitor in a shared process: its last zero
    # command goes out while the bridge and the recorder still run (spas_node.runtime)

    def stop_first(self) -> None:
        self.stop()
    def __init__(self, **kwargs):
        super().__init__("force_position_controller", **kwargs)
        p = declare_all(self, PARAMS)
        try:
            law = ControllerParams.from_mapping({k: p[k] for k in _LAW_NAMES})
        except ValueError as exc:
            raise ConfigError(f"parameter {exc}") from exc
        prior = np.asarray(p["fulcrum_prior_m"], dtype=float)
        if prior.shape != (3,) or not np.isfinite(prior).all():
            raise ConfigError(f"parameter 'fulcrum_prior_m': expected [x, y, z] finite in m, "
                              f"got {p['fulcrum_prior_m']}")
        offset = np.asarray(p["channel_offset_m"], dtype=float)
        if offset.shape != (3,) or not np.isfinite(offset).all():
            raise ConfigError(f"parameter 'channel_offset_m': expected [x, y, z] finite in m, "
                              f"got {p['channel_offset_m']}")
        self.channel_offset = offset if offset.any() else None
        platform = load_description(p["platform_file"])
        self.arm = p["arm"]
        setup = platform.arm(self.arm, f"parameter 'arm' = {self.arm}", ConfigError)
        self.model, self.L_tip_m = setup.model, setup.instrument.tip_distance_m
        self.law = ForcePositionController(law, self.model.qdot_max)
        self.mode, self.kalman = p["mode"], p["kalman"]
        self.dt_s = p["control_period_s"]
        self.period_ns = int(round(self.dt_s * 1e9))
        self.stale_ns = p["stale_cycles"] * self.period_ns
        self.diag_period_ns = int(round(p["diagnostics_period_s"] * 1e9))
        self.joint_names = frames.arm_joint_names(self.arm)
        self.required = ["joint_states", "wrench", "reference"]
        if p["wait_for_estimate"]:  # kalman off: the case, and the measurement it announces
            self.required += ["estimate"] if self.kalman else ["estimate", "case", "measurement"]
        if p["use_tissue_state"]:
            self.required.append("tissue")
        keep_ns = BUFFER_CYCLES * self.period_ns
        self.p_F_hat = prior
        self.pivot_mode = p["pivot"]
        self.pivot = None  # along_shaft: the point the shaft is held through (m, world)
        self.fulcrum_source = "prior"
        # lockstep: the sample's inputs by stamp; the answer to the last one is sent again
        self.sync = StampSync(self.required, keep_ns=keep_ns, repeat_on="wrench")
        self.history = StampSync(HISTORY, required=(), keep_ns=keep_ns)  # valid values only
        self.answer_cdr: bytes | None = None  # the command CDR of the last answered sample
        self.answered_ns = -1  # its stamp
        self.latest: dict = {}  # realtime: input -> (stamp, value)
        self.stopped = False  # stop(): the last zero went out, nothing more is commanded
        self.counts = dict(cycles=0, zero=0, invalid=0, stale=0, limited=0, estop=0)
        self.estop = False
        self.newest_ns = 0  # newest sample stamp seen on any input
        self.wrench_wall_s: float | None = None  # realtime: wall time of the newest wrench
        self.last_out = None
        self.zeros = BurstCounter()  # zero commands (and unreadable inputs) since the last law
        self.next_diag_ns = 0
        self.clock_zero_ns = -1  # realtime: stamp of the last watchdog zero

        sensor = qos.profile_for(topics.ROLE_SENSOR, self.mode)
        self.cmd_pub = self.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                             topics.JOINT_COMMAND,
                                             qos.profile_for(topics.ROLE_COMMAND, self.mode))
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS,
                                              qos.profile_for(topics.ROLE_STATUS, self.mode))

        def sub(type_name, topic, input_name):
            self.create_subscription(message_class(type_name), topic,
                                     lambda m: self.on_input(input_name, m), sensor, raw=True)

        sub(topics.JOINT_STATE_TYPE, topics.JOINT_STATES, "joint_states")
        sub(topics.WRENCH_TYPE, topics.WRENCH, "wrench")
        sub(topics.POSE_TYPE, topics.TRAJECTORY_REFERENCE, "reference")
        sub(topics.POSE_COVARIANCE_TYPE, topics.FULCRUM_ESTIMATE, "estimate")
        if not self.kalman:
            sub(topics.POINT_TYPE, topics.FULCRUM_MEASUREMENT, "measurement")
            sub(topics.JOINT_STATE_TYPE, topics.FULCRUM_CASE, "case")
        if p["use_tissue_state"]:
            sub(topics.JOINT_STATE_TYPE, topics.TISSUE_STATE, "tissue")
        self.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP, self.on_estop,
                                 qos.profile_for(topics.ROLE_LATCHED, self.mode))
        if self.mode == qos.REALTIME_MODE:
            self.create_subscription(message_class(topics.CLOCK_TYPE), topics.CLOCK,
                                     self.on_clock, sensor, raw=True)
            self.create_timer(self.dt_s, self.wall_watchdog,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"arm {self.arm}, {self.mode}: fulcrum from "
            f"{'/fulcrum/estimate' if self.kalman else topics.fulcrum_measurement(self.arm)} "
            f"(prior {prior.round(4).tolist()} m), waits for {self.required}, K_J {law.K_J:g} "
            f"1/s, force feedback {'on' if law.force_feedback else 'off'}, qdot_max "
            f"{self.model.qdot_max.round(3).tolist()} rad/s")

    # -- inputs ---------------------------------------------------------------------------
    def _read(self, name: str, data: bytes):
        """(stamp_ns, value) of an input's CDR; value is _Invalid when it cannot be used."""
        try:
            stamp = cdr.stamp_from_cdr(data, name)
        except ValueError:
            return None, None
        try:
            if name == "joint_states":
                js = cdr.joint_state_from_cdr(data)
                return stamp, js.position[[js.names.index(n) for n in self.joint_names]]
            if name == "wrench":
                return stamp, cdr.wrench_from_cdr(data).wrench
            if name == "reference":
                T = cdr.pose_stamped_from_cdr(data).pose
                return stamp, (T[:3, :3], insertion_depth(T, "reference"))
            if name == "estimate":
                return stamp, cdr.pose_with_covariance_from_cdr(data).mean
            if name == "measurement":
                return stamp, cdr.point_from_cdr(data).vector
            if name == "case":
                used = cdr.fusion_case_from_cdr(data).arms_used
                return stamp, self.arm <= len(used) and used[self.arm - 1]
            return stamp, cdr.tissue_state_from_cdr(data).contact
        except ValueError as exc:
            return stamp, _Invalid(name, str(exc))

    def on_input(self, name: str, data: bytes) -> None:
        stamp, value = self._read(name, data)
        if stamp is None:
            return self.note_bad(name, "unreadable header stamp")
        self.newest_ns = max(self.newest_ns, stamp)
        if name == "wrench":
            self.wrench_wall_s = time.monotonic()
        invalid = isinstance(value, _Invalid)
        if name in HISTORY and not invalid:
            self.history.add(name, stamp, value)
        if self.mode == qos.REALTIME_MODE:
            if name != "measurement":  # read from the history when a sample is computed
                self.latest[name] = (stamp, value)
                if name == "wrench":
                    self.realtime_cycle(stamp)
            return None
        if name not in self.sync.channels:
            return None
        matches = self.sync.add(name, stamp, value)
        if name == "case" and value is not True and "measurement" in self.sync.channels:
            matches += self.sync.add("measurement", stamp, None)  # none announced: none due
        for match in matches:
            if not match.repeat:
                self.answer(match.stamp_ns, match.values)
            elif match.stamp_ns == self.answered_ns:  # a re-sent sample: never recompute
                self.cmd_pub.publish(self.answer_cdr)
        return None

    def on_estop(self, msg) -> None:
        active = convert.estop_from_msg(msg)
        if active == self.estop:
            return
        self.estop = active
        if active:
            self.get_logger().error("protective stop: commanding zero until it is reset")
            if self.mode == qos.REALTIME_MODE:  # lockstep: the next sample's answer is zero
                self.zero(self.newest_ns, "estop", "protective stop (/estop)", remember=False)
        else:
            self.get_logger().info("protective stop cleared: commanding again")

    def wall_watchdog(self) -> None:
        """Realtime: no wrench for `stale_cycles` cycles of wall time → explicit zero."""
        if self.wrench_wall_s is None:
            return
        age_s = time.monotonic() - self.wrench_wall_s
        if age_s > self.stale_ns / 1e9:
            self.zero(self.newest_ns, "stale", f"no wrench for {1e3 * age_s:.0f} ms wall",
                      remember=False)

    def on_clock(self, data: bytes) -> None:
        """Realtime watchdog: no wrench for more than `stale_cycles` cycles → zero command,
        stamped with the clock (a later wrench of that stamp may still be answered)."""
        try:
            now = cdr.clock_from_cdr(data)
        except ValueError:
            return
        wrench = self.latest.get("wrench")
        if (wrench is None or now - wrench[0] > self.stale_ns) and now > self.clock_zero_ns:
            self.clock_zero_ns = now
            age = "none yet" if wrench is None else f"{(now - wrench[0]) / 1e6:.0f} ms old"
            self.zero(now, "stale", f"wrench {age} at t = {now / 1e9:.3f} s", remember=False)

    # -- cycles ---------------------------------------------------------------------------
    def realtime_cycle(self, stamp: int) -> None:
        if stamp <= self.answered_ns:
            return  # repeated or late sample: already answered
        slots = {k: v for k, (s, v) in self.latest.items() if k != "joint_states"}
        js = self.latest.get("joint_states")
        if js is None or stamp - js[0] > self.stale_ns:
            age = "none" if js is None else f"{(stamp - js[0]) / 1e6:.0f} ms older than wrench"
            return self.zero(stamp, "stale", f"joint_states {age}")
        slots["joint_states"] = js[1]
        if "reference" not in slots:
            return self.zero(stamp, "invalid", "no trajectory/reference yet")
        self.answer(stamp, slots)

    def answer(self, stamp: int, slots: dict) -> None:
        if self.estop:
            return self.zero(stamp, "estop", "protective stop (/estop)")
        bad = next((v for v in slots.values() if isinstance(v, _Invalid)), None)
        if bad is not None:
            return self.zero(stamp, "invalid", f"{bad.name}: {bad.reason}")
        self.update_fulcrum(stamp)
        q = slots["joint_states"]
        R_ref, delta_ref = slots["reference"]
        T_sensor = self.model.sensor_pose(q)
        pivot = self.p_F_hat
        if self.pivot_mode == "along_shaft":
            anchor, step = T_sensor[:3, 3], None  # the first pivot: the estimate's depth
            if self.pivot is not None:
                anchor, step = self.pivot, self.law.params.pivot_rate_max_m_s * self.dt_s
            pivot = self.pivot = pivot_along_shaft(anchor, self.p_F_hat, T_sensor, step)
        d_HF = axis_point_distance(T_sensor, pivot)[1]
        omega_ref, delta_dot_ref = self.reference_rates(stamp, R_ref, delta_ref)
        out = self.law.step(T_sensor, self.model.shaft_point_jacobian(q, d_HF), d_HF,
                            pivot, R_ref, delta_ref, self.L_tip_m, slots["wrench"],
                            bool(slots.get("tissue", False)), self.dt_s, omega_ref,
                            delta_dot_ref)
        if not out.valid:
            return self.zero(stamp, "invalid", f"controller input {out.invalid_input} "
                                               "not finite")
        self.last_out = out
        self.counts["cycles"] += 1
        self.counts["limited"] += out.velocity_limited
        self.send(stamp, out.qdot_rad_s)
        if self.zeros.run:
            self.get_logger().info(f"commanding again after: {self.zeros.first_reason}")
            self.zeros.accept()
            self.report(stamp, DiagnosticLevel.OK, "recovered")
        elif stamp >= self.next_diag_ns:
            self.report(stamp, DiagnosticLevel.OK, "ok")

    def update_fulcrum(self, stamp: int) -> None:
        """p̂_F for sample `stamp`: the newest estimate (kalman) or this arm's measurement
        (kalman off) stamped at or before it; unchanged (the prior at first) if none."""
        found = self.history.latest("estimate" if self.kalman else "measurement", stamp)
        if found is not None:
            self.p_F_hat = found[1]
            if self.kalman and self.channel_offset is not None:  # this arm's channel
                self.p_F_hat = self.p_F_hat + self.channel_offset
            self.fulcrum_source = "estimate" if self.kalman else "measurement"

    def reference_rates(self, stamp: int, R_ref, delta_ref):
        """Backward difference of the references of t_k and t_k-1 (module docstring)."""
        before = self.history.latest("reference", stamp, before=True)
        if before is None or not 0 < stamp - before[0] <= 2 * self.period_ns:
            return None, 0.0
        (R_prev, delta_prev), dt_ns = before[1], stamp - before[0]
        return reference_rates(R_prev, delta_prev, R_ref, delta_ref, dt_ns / 1e9)

    # -- outputs --------------------------------------------------------------------------
    def send(self, stamp: int, qdot, remember: bool = True) -> None:
        if self.stopped:  # after its last zero (stop) the node commands nothing more
            return
        data = cdr.joint_state_to_cdr(self.joint_names, velocity=qdot, stamp=stamp)
        if remember:  # the answer to sample `stamp`, re-sent if the sample is re-sent
            self.answer_cdr, self.answered_ns = data, stamp
        self.cmd_pub.publish(data)

    def zero(self, stamp: int, kind: str, reason: str, remember: bool = True) -> None:
        """An explicit zero command for sample `stamp`; logged and reported once per burst."""
        self.counts["zero"] += 1
        self.counts[kind] += 1
        self.send(stamp, np.zeros(len(self.joint_names)), remember)
        if self.zeros.reject(reason, kind):
            self.get_logger().warning(f"zero command ({kind}): {reason} (the rest of this "
                                      "burst is counted, not logged)")
            self.report(stamp, DiagnosticLevel.WARN, f"zero command ({kind}): {reason}")

    def destroy_node(self):
        self.stop()
        return super().destroy_node()

    def stop(self) -> None:
        """One last explicit zero, then no more commands (module docstring): when the node is
        destroyed, or first of all in a shared process (`STOP_FIRST`). Realtime only: in
        lockstep the bridge does not step without this node's answer, and a zero stamped with
        an unanswered sample would be taken as its answer (a run's last sample then depends on
        when the shutdown came, and two bags of the same seed differ)."""
        if self.stopped or self.mode != qos.REALTIME_MODE:
            self.stopped = True
            return
        try:
            self.send(self.newest_ns, np.zeros(len(self.joint_names)), remember=False)
            self.stopped = True
            # the simulated time of the decision (realtime: sim time runs with the wall clock),
            # not just the newest sample, which may be cycles old when the signal comes
            since_s = 0.0 if self.wrench_wall_s is None else time.monotonic() - self.wrench_wall_s
            self.report(self.newest_ns, DiagnosticLevel.WARN,
                        "zero command (shutdown): the controller is stopping",
                        {"decided_ns": str(self.newest_ns + int(max(0.0, since_s) * 1e9))})
            # reliable: wait until the bridge has it (a publisher destroyed right after a
            # publish can lose it; seen in a fresh clone's fault matrix: the arm stopped only
            # at the bridge's 45 ms watchdog)
            for pub in (self.cmd_pub, self.diag_pub):
                pub.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_S))
        except Exception:  # noqa: BLE001 - the context may already be shut down
            pass
        self.stopped = True

    def note_bad(self, name: str, reason: str) -> None:
        self.counts["invalid"] += 1
        if self.zeros.reject(f"{name}: {reason}", "invalid"):
            self.get_logger().warning(f"dropped {name}: {reason}")

    def report(self, stamp: int, level: DiagnosticLevel, message: str,
               extra: dict | None = None) -> None:
        self.next_diag_ns = stamp + self.diag_period_ns
        values = {k: str(v) for k, v in self.counts.items()}
        values.update(extra or {})
        values["fulcrum_source"] = self.fulcrum_source
        values["p_F_hat_m"] = str(np.round(self.p_F_hat, 5).tolist())
        out = self.last_out
        if out is not None:
            values.update(
                e_p_mm=f"{1e3 * math.sqrt(float(out.e_p_m @ out.e_p_m)):.3f}",
                e_omega_mrad=f"{1e3 * math.sqrt(float(out.e_omega_rad @ out.e_omega_rad)):.3f}",
                insertion_error_mm=f"{1e3 * out.insertion_error_m:.3f}",
                delta_P_F_mm=str(np.round(1e3 * out.delta_P_F_m, 3).tolist()),
                F_lat_n=f"{out.F_lat_n:.4f}", gain_m_per_n_s=f"{out.gain_m_per_n_s:.5f}",
                velocity_scale=f"{out.velocity_scale:.4f}", sigma_min=f"{out.sigma_min:.4f}",
                damping_lambda=f"{out.damping_lambda:.5f}")
        entry = convert.DiagnosticEntry(f"{topics.arm_name(self.arm)}/force_position_controller",
                                        level, message, values, topics.arm_name(self.arm))
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(ForcePositionControllerNode, args, name="force_position_controller")


if __name__ == "__main__":
    raise SystemExit(main())
