"""teleoperation (one per teleoperated arm, namespace /armN): a haptic master drives the arm's
tip about the estimated fulcrum and feels the tip force; the alternative to that arm's
trajectory_generator (same output, `trajectory/reference`). A thin adapter around
spas_control.teleoperation (mapping, feedback) and spas_control.tip_force (eq. (3) with F_P).

In: `/masterN/pose` (PoseStamped, stylus in the device's base frame, m), the clutch
(`clutch_source`: `buttons` = `/masterN/buttons` sensor_msgs/Joy, button `clutch_button`,
stamped; `clutch` = `/masterN/clutch` std_msgs/Bool, its latest value), `joint_states` (the
cycle trigger; FK gives the sensor pose and the tip), `ft_sensor/wrench` (compensated),
`/fulcrum/estimate` (before any: `fulcrum_prior_m`), `/estop` (while true: held, as unclutched).
Out, per sample t_k, stamped t_k: `trajectory/reference` (fulcrum frame, the controller's input),
`tip/wrench_estimate` (the tissue's force on the tip in `armN_tip`, low-passed at
`tip_force_cutoff_hz`, torque zero; zeros when the tip is too near the fulcrum to separate the
forces), `/masterN/force_command` (device frame, the pose's frame_id) and `/diagnostics`
(rejects, limits, insertion, cone, tip force, residual, feedback).

Cycle (docs/CONVENTIONS.md "The cycle protocol"; matched by spas_control.streams.StampSync):
lockstep: t_k is computed once joint_states, wrench, the estimate (`wait_for_estimate`) and the
master's pose and buttons of t_k (`wait_for_master`; spas-teleop answers each /clock) are in; a
repeated stamp is answered again with the same bytes. Without waiting, the newest master sample
≤ t_k is used and is stale when more than `stale_cycles` cycles older. realtime: computed on
joint_states with the latest of the others; the master is stale when no pose arrived for
`stale_cycles` cycles of wall time. A stale master, a non-finite or malformed master message,
or a master jump holds the arm (spas_control.teleoperation), counted per cause and logged and
reported once per burst (spas_node.runtime.BurstRejects).
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Joy

from spas_control.streams import StampSync
from spas_control.teleoperation import (
    FeedbackParams,
    ForceFeedback,
    MappingParams,
    MasterSample,
    TeleopMapping,
)
from spas_control.tip_force import TipForceFilter, estimate_tip_force
from spas_description import PAPER_FULCRUM_M
from spas_description.platform import PLATFORM_FILE, load_description
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.enums import DiagnosticLevel
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import (
    BurstRejects,
    ConfigError,
    ParamSpec,
    declare_all,
    run_node,
)

BUFFER_CYCLES = 10  # protocol: drop entries older than the newest by more than 10 cycles
HISTORY = ("estimate", "pose", "buttons", "wrench")  # looked up by stamp (newest at or before)
CLUTCH_SOURCES = ("buttons", "clutch")

PARAMS = (
    ParamSpec("arm", 1, "1-based index of the arm (namespace /armN)", min=1, max=64),
    ParamSpec("master", 0, "index N of the master device (/masterN); 0: the arm's index",
              min=0, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "lockstep (answer each sample once its inputs are "
              "in) or realtime (on joint_states, with the latest of the others)",
              choices=qos.MODES),
    ParamSpec("control_period_s", 0.015, "control cycle, s (the bridge's)", min=0.0005,
              max=0.1),
    ParamSpec("wait_for_estimate", True, "lockstep: wait for /fulcrum/estimate of each sample"),
    ParamSpec("wait_for_master", True, "lockstep: wait for the master's pose (and buttons) of "
              "each sample (a virtual master answering /clock); false: newest sample <= t_k"),
    ParamSpec("stale_cycles", 3, "a master sample older than this many cycles holds the arm "
              "(realtime: of wall time since the last pose)", min=1, max=1000),
    ParamSpec("clutch_source", "buttons", "buttons: /masterN/buttons (sensor_msgs/Joy, "
              "stamped, lockstep-deterministic); clutch: /masterN/clutch (std_msgs/Bool, "
              "latest value)", choices=CLUTCH_SOURCES),
    ParamSpec("clutch_button", 0, "index of the clutch in Joy.buttons (non-zero = closed)",
              min=0, max=63),
    ParamSpec("fulcrum_prior_m", list(PAPER_FULCRUM_M), "fulcrum estimate [x, y, z] before any "
              "/fulcrum/estimate, m, world"),
    ParamSpec("channel_offset_m", [0.0, 0.0, 0.0], "the shaft passes through /fulcrum/estimate "
              "plus this offset, m, world (estimator model channels: this arm's channel offset "
              "from the port centre; 0: the paper's shared fulcrum)"),
    ParamSpec("motion_scale", 0.3, "tip displacement per stylus displacement, m/m",
              min=0.001, max=10.0),
    ParamSpec("device_to_world_rpy_rad", [0.0, 0.0, 0.0], "rotation of the device's base "
              "frame in world, roll-pitch-yaw about fixed x, y, z (URDF rpy), rad"),
    ParamSpec("port_axis_world", [0.0, 0.0, -1.0], "the port axis, into the body, world "
              "(unit vector; the cone is about it)"),
    ParamSpec("insertion_min_m", 0.03, "smallest tip depth beyond the fulcrum, m (the tip "
              "never leaves the port)", min=0.001, max=1.0),
    ParamSpec("insertion_max_m", 0.25, "largest tip depth beyond the fulcrum, m",
              min=0.001, max=1.0),
    ParamSpec("max_cone_angle_rad", math.pi / 4, "half-angle of the cone about the port axis "
              "the shaft stays in, rad", min=0.01, max=3.1),
    ParamSpec("max_tip_speed_m_s", 0.05, "tip speed limit, m/s", min=1e-4, max=1.0),
    ParamSpec("max_master_step_m", 0.01, "a larger stylus step in one cycle is a jump: "
              "rejected, held, never followed, m", min=1e-4, max=1.0),
    ParamSpec("follow_roll", False, "stylus roll about its axis turns the instrument about "
              "its shaft"),
    ParamSpec("stylus_roll_axis", [0.0, 0.0, 1.0], "the stylus axis in the stylus frame "
              "(unit vector) whose roll is followed"),
    ParamSpec("max_roll_speed_rad_s", 1.0, "instrument roll speed limit, rad/s",
              min=1e-3, max=20.0),
    ParamSpec("max_master_step_rad", 0.3, "a larger stylus roll in one cycle is a jump, rad",
              min=1e-3, max=3.1),
    ParamSpec("force_scale", 1.0, "stylus force per estimated tip force, N/N", min=0.0,
              max=10.0),
    ParamSpec("feedback_cutoff_hz", 5.0, "cutoff of the feedback's first-order low-pass, Hz",
              min=0.01, max=1000.0),
    ParamSpec("max_feedback_force_n", 3.0, "saturation of the stylus force, N", min=0.0,
              max=20.0),
    ParamSpec("max_feedback_rate_n_s", 30.0, "rate limit of the stylus force, N/s",
              min=0.01, max=10000.0),
    ParamSpec("sigma_force_n", 0.05, "sensor force noise, the tip-force solver's force-row "
              "weight 1/sigma, N", min=1e-6, max=100.0),
    ParamSpec("sigma_moment_nm", 0.002, "sensor moment noise, the moment-row weight, N*m",
              min=1e-7, max=100.0),
    ParamSpec("tip_force_cutoff_hz", 10.0, "cutoff of the first-order low-pass of the "
              "published tip-force estimate, Hz (the feedback filters the unfiltered one)",
              min=0.01, max=1000.0),
    ParamSpec("min_lever_m", 0.005, "tip nearer the fulcrum along the shaft than this: no "
              "tip-force estimate (zeros), m", min=1e-4, max=0.1),
    ParamSpec("diagnostics_period_s", 0.5, "period of the /diagnostics entry, simulated s",
              min=0.001, max=3600.0),
    PLATFORM_FILE,
)


class _Invalid:
    """A master input of a sample that could not be read (non-finite, malformed)."""

    def __init__(self, reason: str):
        self.reason = reason


def _vector3(p: dict, name: str) -> np.ndarray:
    v = np.asarray(p[name], dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ConfigError(f"parameter '{name}': expected 3 finite numbers, got {p[name]}")
    return v


class TeleoperationNode(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("teleoperation", **kwargs)
        p = declare_all(self, PARAMS)
        from scipy.spatial.transform import Rotation

        self.R_world_device = Rotation.from_euler(
            "xyz", _vector3(p, "device_to_world_rpy_rad")).as_matrix()
        try:
            self.map_params = MappingParams(
                motion_scale=p["motion_scale"], R_world_device=self.R_world_device,
                port_axis_world=tuple(_vector3(p, "port_axis_world")),
                insertion_min_m=p["insertion_min_m"], insertion_max_m=p["insertion_max_m"],
                max_cone_angle_rad=p["max_cone_angle_rad"],
                max_tip_speed_m_s=p["max_tip_speed_m_s"],
                max_master_step_m=p["max_master_step_m"], follow_roll=p["follow_roll"],
                stylus_roll_axis=tuple(_vector3(p, "stylus_roll_axis")),
                max_roll_speed_rad_s=p["max_roll_speed_rad_s"],
                max_master_step_rad=p["max_master_step_rad"])
            self.feedback = ForceFeedback(FeedbackParams(
                p["force_scale"], p["feedback_cutoff_hz"], p["max_feedback_force_n"],
                p["max_feedback_rate_n_s"]), self.R_world_device)
        except ValueError as exc:
            raise ConfigError(f"parameter {exc}") from exc
        self.prior = _vector3(p, "fulcrum_prior_m")
        offset = _vector3(p, "channel_offset_m")
        self.channel_offset = offset if offset.any() else None  # None: the estimate as it is
        self.tip_filter = TipForceFilter(p["tip_force_cutoff_hz"])
        self.arm = p["arm"]
        self.model = load_description(p["platform_file"]).arm(
            self.arm, f"parameter 'arm' = {self.arm}", ConfigError).model
        self.master = p["master"] or self.arm
        self.p = p
        self.mode = p["mode"]
        self.period_ns = int(round(p["control_period_s"] * 1e9))
        self.stale_ns = p["stale_cycles"] * self.period_ns
        self.diag_period_ns = int(round(p["diagnostics_period_s"] * 1e9))
        self.joint_names = frames.arm_joint_names(self.arm)
        self.tip_frame = frames.tip_frame(self.arm)
        self.use_buttons = p["clutch_source"] == "buttons"
        self.required = ["joint_states", "wrench"]
        if p["wait_for_estimate"]:
            self.required.append("estimate")
        self.wait_master = p["wait_for_master"] and self.mode == qos.LOCKSTEP_MODE
        if self.wait_master:
            self.required += ["pose", "buttons"] if self.use_buttons else ["pose"]
        self.init_rejects()
        self.mapping: TeleopMapping | None = None
        keep_ns = BUFFER_CYCLES * self.period_ns
        # lockstep: the sample's inputs by stamp; the answer to the last one is sent again
        self.sync = StampSync(self.required, keep_ns=keep_ns, repeat_on="joint_states")
        self.history = StampSync(HISTORY, required=(), keep_ns=keep_ns)  # valid values only
        self.answer: tuple = ()  # the CDR messages of the last answered sample
        self.answered_ns = -1  # its stamp
        self.latest: dict = {}  # realtime: input -> (stamp, value)
        self.pose_wall_s: float | None = None  # realtime: arrival of the newest master pose
        self.clutch_bool = False
        self.device_frame = f"master{self.master}_base"
        self.estop = False
        self.last_stamp: int | None = None
        self.next_diag_ns = 0
        self.cycles = 0
        self.last = {}  # figures of the last cycle, for /diagnostics

        sensor = qos.profile_for(topics.ROLE_SENSOR, self.mode)
        command = qos.profile_for(topics.ROLE_COMMAND, self.mode)
        wrench_type = message_class(topics.WRENCH_TYPE)
        self.ref_pub = self.create_publisher(message_class(topics.POSE_TYPE),
                                             topics.TRAJECTORY_REFERENCE, sensor)
        self.tip_pub = self.create_publisher(wrench_type, topics.TIP_WRENCH_ESTIMATE, sensor)
        self.force_pub = self.create_publisher(wrench_type,
                                               topics.master_force_command(self.master), command)
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS,
                                              qos.profile_for(topics.ROLE_STATUS, self.mode))

        def sub(type_name, topic, name):
            self.create_subscription(message_class(type_name), topic,
                                     lambda m: self.on_input(name, m), sensor, raw=True)

        sub(topics.JOINT_STATE_TYPE, topics.JOINT_STATES, "joint_states")
        sub(topics.WRENCH_TYPE, topics.WRENCH, "wrench")
        sub(topics.POSE_COVARIANCE_TYPE, topics.FULCRUM_ESTIMATE, "estimate")
        sub(topics.POSE_TYPE, topics.master_pose(self.master), "pose")
        if self.use_buttons:
            self.create_subscription(Joy, topics.master_buttons(self.master),
                                     lambda m: self.on_input("buttons", m), command)
        else:
            self.create_subscription(message_class(topics.BOOL_TYPE),
                                     topics.master_clutch(self.master), self.on_clutch, command)
        self.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP, self.on_estop,
                                 qos.profile_for(topics.ROLE_LATCHED, self.mode))
        self.get_logger().info(
            f"arm {self.arm} from {topics.master_namespace(self.master)}, {self.mode}: waits "
            f"for {self.required}, scale {p['motion_scale']:g}, clutch from "
            f"{p['clutch_source']}, feedback <= {p['max_feedback_force_n']:g} N")

    # -- inputs ---------------------------------------------------------------------------
    def _read(self, name: str, data):
        """(stamp_ns, value) of an input; value is _Invalid when it cannot be used."""
        if name == "buttons":
            try:
                stamp = convert.stamp_from_msg(data.header.stamp, "buttons.header.stamp")
            except ValueError:
                return None, None
            k = self.p["clutch_button"]
            if k >= len(data.buttons):
                return stamp, _Invalid(f"buttons: no index {k} in {list(data.buttons)}")
            return stamp, bool(data.buttons[k])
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
            if name == "estimate":
                return stamp, cdr.pose_with_covariance_from_cdr(data).mean
            pose = cdr.pose_stamped_from_cdr(data)
            if pose.frame_id:
                self.device_frame = pose.frame_id
            return stamp, pose.pose
        except ValueError as exc:
            return stamp, _Invalid(f"{name}: {exc}")

    def on_input(self, name: str, data) -> None:
        stamp, value = self._read(name, data)
        if stamp is None:
            return self.reject(name, "unreadable header stamp")
        if name == "joint_states" and isinstance(value, _Invalid):
            return self.reject(name, value.reason)  # no FK: this sample cannot be answered
        if name in HISTORY and not (name in ("estimate", "wrench")
                                    and isinstance(value, _Invalid)):
            self.history.add(name, stamp, value)
        if self.mode == qos.REALTIME_MODE:
            if name == "pose":
                self.pose_wall_s = time.monotonic()
            self.latest[name] = (stamp, value)
            if name == "joint_states":
                self.realtime_cycle(stamp, value)
            return None
        if name not in self.sync.channels:
            return None
        for match in self.sync.add(name, stamp, value):
            if not match.repeat:
                self.lockstep_cycle(match.stamp_ns, match.values)
            elif match.stamp_ns == self.answered_ns:  # a re-sent sample: never recompute
                for pub, data_out in zip((self.ref_pub, self.tip_pub, self.force_pub),
                                         self.answer):
                    pub.publish(data_out)
        return None

    def on_clutch(self, msg) -> None:
        self.clutch_bool = bool(msg.data)

    def on_estop(self, msg) -> None:
        self.estop = convert.estop_from_msg(msg)

    # -- cycles ---------------------------------------------------------------------------
    def _newest(self, name: str, stamp: int):
        """(stamp, value) of the newest `name` at or before `stamp`, or (None, None)."""
        found = self.history.latest(name, stamp)
        return found if found is not None else (None, None)

    def lockstep_cycle(self, stamp: int, slots: dict) -> None:
        p_F = slots.get("estimate", self._newest("estimate", stamp)[1])
        if self.wait_master:
            pose, buttons, problem = slots["pose"], slots.get("buttons"), ""
        else:
            pose_stamp, pose = self._newest("pose", stamp)
            buttons = self._newest("buttons", stamp)[1]
            problem = "" if pose_stamp is None or stamp - pose_stamp <= self.stale_ns else (
                f"stale: newest master pose {(stamp - pose_stamp) / 1e6:.0f} ms older")
        wrench = slots["wrench"]
        self.cycle(stamp, slots["joint_states"], None if isinstance(wrench, _Invalid) else
                   wrench, p_F, pose, buttons, problem)

    def realtime_cycle(self, stamp: int, q) -> None:
        if stamp <= self.answered_ns:
            return  # repeated or late
        wrench = self.latest.get("wrench", (None, None))
        wrench = wrench[1] if wrench[0] is not None and stamp - wrench[0] <= self.stale_ns \
            and not isinstance(wrench[1], _Invalid) else None
        estimate = self.latest.get("estimate", (None, None))[1]
        pose = self.latest.get("pose", (None, None))[1]
        problem = ""
        if self.pose_wall_s is not None:
            age_s = time.monotonic() - self.pose_wall_s
            if age_s > self.stale_ns / 1e9:
                problem = f"stale: no master pose for {age_s * 1e3:.0f} ms"
        self.cycle(stamp, q, wrench, estimate if not isinstance(estimate, _Invalid) else None,
                   pose, self.latest.get("buttons", (None, None))[1], problem)

    def cycle(self, stamp: int, q, wrench, p_F, pose, buttons, problem: str) -> None:
        """One sample: mapping, tip force, feedback; publish and remember the answer."""
        if p_F is None or isinstance(p_F, _Invalid):
            p_F = self.prior
        elif self.channel_offset is not None:  # this arm's channel of the estimated port
            p_F = p_F + self.channel_offset
        T_sensor = self.model.sensor_pose(q)
        T_tip = self.model.tip_pose(q)
        if self.mapping is None:
            self.mapping = TeleopMapping(self.map_params, T_sensor[:3, :3], T_tip[:3, 3])
        clutched = self.clutch_bool if not self.use_buttons else buttons
        if not problem:
            for value in (pose, buttons if self.use_buttons else None):
                if isinstance(value, _Invalid):
                    problem = f"invalid: {value.reason}"
        if problem:
            sample = MasterSample(None, None, True, problem)
        elif pose is None:  # no master yet: hold, nothing to reject
            sample = MasterSample(np.zeros(3), None, False)
        else:
            sample = MasterSample(pose[:3, 3], pose[:3, :3], bool(clutched) and not self.estop)
        dt_s = self.period_ns / 1e9 if self.last_stamp is None else min(
            max(stamp - self.last_stamp, 0), self.stale_ns) / 1e9
        self.last_stamp = stamp
        out = self.mapping.step(sample, p_F, dt_s)
        if out.rejected:
            self.reject(out.rejected, out.reason)
        else:
            self.end_burst(stamp)

        F_world, residual = None, math.nan
        if wrench is not None:
            est = estimate_tip_force(wrench, T_sensor, p_F, T_tip[:3, 3],
                                     self.p["sigma_force_n"], self.p["sigma_moment_nm"],
                                     self.p["min_lever_m"])
            if est.solution.valid:
                F_world, residual = est.tip_force_world_n, est.solution.residual_moment_nm
        F_tip = T_tip[:3, :3].T @ self.tip_filter.step(F_world, dt_s)
        feel = sample.clutched and out.rejected in ("", "jump")
        F_dev = self.feedback.step(F_world, feel, dt_s)
        answer = (cdr.pose_stamped_to_cdr(out.reference, frames.FULCRUM, stamp),
                  cdr.wrench_to_cdr(np.concatenate([F_tip, np.zeros(3)]), self.tip_frame, stamp),
                  cdr.wrench_to_cdr(np.concatenate([F_dev, np.zeros(3)]), self.device_frame,
                                    stamp))
        for pub, data in zip((self.ref_pub, self.tip_pub, self.force_pub), answer):
            pub.publish(data)
        self.answer, self.answered_ns = answer, stamp
        self.cycles += 1
        self.last = dict(following=str(out.following), insertion_mm=f"{out.insertion_m * 1e3:.2f}",
                         cone_deg=f"{math.degrees(out.cone_rad):.2f}",
                         tip_force_n="none" if F_world is None else
                         f"{float(np.linalg.norm(F_world)):.3f}",
                         tip_residual_nm="none" if F_world is None else f"{residual:.5f}",
                         feedback_n=f"{float(np.linalg.norm(F_dev)):.3f}",
                         limited=",".join(out.limited))
        if stamp >= self.next_diag_ns:
            self.report(DiagnosticLevel.OK, "ok", stamp)

    # -- diagnostics ----------------------------------------------------------------------
    def report(self, level, message: str, stamp) -> None:
        self.next_diag_ns = (stamp if isinstance(stamp, int) else 0) + self.diag_period_ns
        values = {f"rejected_{k}": str(v) for k, v in sorted(self.rejects.by_cause.items())}
        if self.mapping is not None:
            values.update({f"limited_{k}": str(v) for k, v in self.mapping.limits.items()})
        values.update(cycles=str(self.cycles), burst=str(self.rejects.run), estop=str(self.estop),
                      **self.last)
        entry = convert.DiagnosticEntry(f"{topics.arm_name(self.arm)}/teleoperation", level,
                                        message, values, topics.arm_name(self.arm))
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(TeleoperationNode, args, name="teleoperation")


if __name__ == "__main__":
    raise SystemExit(main())
