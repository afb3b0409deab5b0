"""trajectory_generator (one per arm, namespace /armN): the trapezoidal trajectory generator of
Fig. 5 (section IV), a thin adapter around spas_control.trajectory.

In: `trajectory/goal` (MultiDOFJointTrajectory: one joint `armN_tip`, frame `fulcrum`, each point
the target tip pose relative to the fulcrum with its time_from_start), `joint_states` (the cycle
trigger) and `/estop`. Out, on every joint_states(t_k): `trajectory/reference` (PoseStamped,
frame `fulcrum`, stamp t_k) = the scheduled motion at t_k — rotation R_ref, the desired
orientation of the arm's SENSOR frame; translation insertion·z, the tip's depth beyond the
fulcrum (trajectory.fulcrum_tip_pose) — and `/diagnostics` (goals accepted and refused).
A repeated stamp gets the same answer again; joint_states and the reference are raw CDR.

Before any goal the node holds the pose of the first joint state (insertion measured from
`fulcrum_prior_m`, the point the controller starts pivoting about); after a goal, the goal's
last point. A goal starts at its header stamp (0: now), only when the arm is at rest; one that
cannot be followed (malformed, outside the cone or the insertion range, unreachable within the
limits, during a protective stop) is refused with a reason and the arm keeps holding. A
protective stop aborts the goal in progress and holds. Goal rules, roll handling and the
feed-forward: docs/ARCHITECTURE.md "trajectory_generator".

Parameters (validated before the first cycle; a bad value exits with code 2): `arm`, `mode`,
the four MotionLimits, `max_cone_angle_rad`, `insertion_min_m`/`insertion_max_m`,
`fulcrum_prior_m`, `goal_orientation`.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from spas_control.geometry import aim_z_at, transform
from spas_control.trajectory import (
    FulcrumTrajectory,
    MotionLimits,
    fulcrum_tip_pose,
    insertion_depth,
)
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

PARAMS = (
    ParamSpec("arm", 1, "1-based index of the arm (namespace /armN)", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the streams: lockstep (reliable) or realtime "
              "(best effort)", choices=qos.MODES),
    ParamSpec("angular_velocity_rad_s", 1.0, "rotation speed limit of a move, rad/s",
              min=1e-3, max=10.0),
    ParamSpec("angular_acceleration_rad_s2", 3.0, "rotation acceleration limit, rad/s^2",
              min=1e-3, max=100.0),
    ParamSpec("insertion_velocity_m_s", 0.05, "insertion speed limit, m/s", min=1e-4, max=1.0),
    ParamSpec("insertion_acceleration_m_s2", 0.2, "insertion acceleration limit, m/s^2",
              min=1e-4, max=10.0),
    ParamSpec("max_cone_angle_rad", 1.55, "largest angle between the shaft and the port axis "
              "(world -z) a goal may reach, rad", min=0.0, max=math.pi),
    ParamSpec("insertion_min_m", 0.03, "smallest insertion (tip beyond the fulcrum), m",
              min=0.0, max=1.0),
    ParamSpec("insertion_max_m", 0.25, "largest insertion (tip beyond the fulcrum), m",
              min=0.0, max=1.0),
    ParamSpec("fulcrum_prior_m", list(PAPER_FULCRUM_M), "the point the controller "
              "starts pivoting about [x, y, z], m, world: the start insertion is measured from "
              "it"),
    ParamSpec("goal_orientation", "full", "full: a goal point's rotation is the sensor frame's "
              "target (roll included); shaft: only its z counts, roll carried over",
              choices=("full", "shaft")),
    PLATFORM_FILE,
)
PATH_CHECKS_PER_S = 200
"""Samples per second of motion at which the cone is checked along a goal's path."""


def cone_angle_rad(R) -> float:
    """Angle (rad) between the shaft z = R[:, 2] and the port axis, world −z."""
    return math.acos(min(1.0, max(-1.0, -float(R[2, 2]))))


class ReferenceSchedule:
    """The arm's scheduled motion: the hold pose, then goals as FulcrumTrajectory segments
    (start stamp ns, trajectory), each starting where the previous one ends. Pure of rclpy."""

    def __init__(self, T_hold, limits: MotionLimits, max_cone_rad: float,
                 insertion_range_m: tuple[float, float], orientation: str = "full"):
        self.hold = np.asarray(T_hold, dtype=float).copy()
        self.limits = limits
        self.max_cone_rad = float(max_cone_rad)
        self.insertion_range_m = insertion_range_m
        self.orientation = orientation
        self.segments: list[tuple[int, FulcrumTrajectory]] = []

    def end_ns(self) -> int | None:
        """Stamp (ns) at which the scheduled motion is at rest at its final pose."""
        if not self.segments:
            return None
        t0, traj = self.segments[-1]
        return t0 + round(traj.duration_s * 1e9)

    def final_pose(self) -> np.ndarray:
        return self.segments[-1][1].goal if self.segments else self.hold

    def plan(self, points, start_ns: int) -> FulcrumTrajectory:
        """The trajectory of a goal [(4x4 pose, time_from_start s), ...] starting at
        `start_ns`, or ValueError saying why it is refused."""
        end = self.end_ns()
        if end is not None and start_ns < end:
            raise ValueError(f"busy: the current motion ends at {end / 1e9:.3f} s, the goal "
                             f"would start at {start_ns / 1e9:.3f} s")
        lo, hi = self.insertion_range_m
        R_prev = self.final_pose()[:3, :3]
        targets = []
        for i, (T, t_s) in enumerate(points):
            depth = insertion_depth(T, f"points[{i}]")
            R = T[:3, :3]
            if self.orientation == "shaft":
                R = aim_z_at(transform(R_prev, np.zeros(3)), R[:, 2])[:3, :3]
            cone = cone_angle_rad(R)
            if cone > self.max_cone_rad:
                raise ValueError(f"points[{i}]: shaft {cone:.4g} rad from the port axis, "
                                 f"beyond max_cone_angle_rad = {self.max_cone_rad:g}")
            if not lo <= depth <= hi:
                raise ValueError(f"points[{i}]: insertion {depth:.4g} m outside "
                                 f"[{lo:g}, {hi:g}] m")
            targets.append((fulcrum_tip_pose(R, depth), t_s))
            R_prev = R
        traj = FulcrumTrajectory(self.final_pose(), targets, self.limits)
        n = max(2, math.ceil(traj.duration_s * PATH_CHECKS_PER_S) + 1)
        for t in np.linspace(0.0, traj.duration_s, n):
            cone = cone_angle_rad(traj.sample(t))
            if cone > self.max_cone_rad:
                raise ValueError(f"path: the shaft passes {cone:.4g} rad from the port axis at "
                                 f"{t:.3f} s, beyond max_cone_angle_rad = {self.max_cone_rad:g}")
        return traj

    def abort(self, t_ns: int) -> None:
        """Drop every goal and hold the reference of stamp t_ns (protective stop)."""
        self.hold = self.sample(t_ns)
        self.segments = []

    def accept(self, traj: FulcrumTrajectory, start_ns: int) -> None:
        self.segments.append((int(start_ns), traj))

    def sample(self, t_ns: int) -> np.ndarray:
        """The reference pose (4x4, `fulcrum` frame) at stamp t_ns."""
        while len(self.segments) > 1 and self.segments[1][0] <= t_ns:
            self.segments.pop(0)  # finished: the next one has started
        if not self.segments or t_ns < self.segments[0][0]:
            return (self.segments[0][1].moves[0].start if self.segments else self.hold).copy()
        t0, traj = self.segments[0]
        return traj.sample((t_ns - t0) / 1e9)


class TrajectoryGenerator(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("trajectory_generator", **kwargs)
        p = declare_all(self, PARAMS)
        if not p["insertion_min_m"] < p["insertion_max_m"]:
            raise ConfigError(f"parameters 'insertion_min_m' = {p['insertion_min_m']} and "
                              f"'insertion_max_m' = {p['insertion_max_m']}: min must be < max")
        prior = np.asarray(p["fulcrum_prior_m"], dtype=float)
        if prior.shape != (3,) or not np.all(np.isfinite(prior)):
            raise ConfigError(f"parameter 'fulcrum_prior_m': expected [x, y, z] in m, got "
                              f"{p['fulcrum_prior_m']}")
        platform = load_description(p["platform_file"])
        self.setup = platform.arm(p["arm"], f"parameter 'arm' = {p['arm']}", ConfigError)
        self.p, self.prior = p, prior
        self.limits = MotionLimits(p["angular_velocity_rad_s"], p["angular_acceleration_rad_s2"],
                                   p["insertion_velocity_m_s"], p["insertion_acceleration_m_s2"])
        self.tip_joint = frames.tip_frame(p["arm"])
        self.joint_names = frames.arm_joint_names(p["arm"])
        self.schedule: ReferenceSchedule | None = None
        self.now_ns = -1  # latest joint_states stamp
        self.answer: tuple[int, bytes] = (-1, b"")  # (stamp, reference) of the last sample
        self.accepted = 0
        self.refused = 0
        self.estop = False
        self.init_rejects()  # unusable joint states: logged and reported once per burst
        sensor = qos.profile_for(topics.ROLE_SENSOR, p["mode"])
        command = qos.profile_for(topics.ROLE_COMMAND, p["mode"])
        status = qos.profile_for(topics.ROLE_STATUS, p["mode"])
        self.pub = self.create_publisher(message_class(topics.POSE_TYPE),
                                         topics.TRAJECTORY_REFERENCE, sensor)
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS, status)
        self.create_subscription(message_class(topics.JOINT_STATE_TYPE), topics.JOINT_STATES,
                                 self.on_joint_state, sensor, raw=True)
        self.create_subscription(message_class(topics.TRAJECTORY_TYPE), topics.TRAJECTORY_GOAL,
                                 self.on_goal, command)
        self.create_subscription(message_class(topics.BOOL_TYPE), topics.ESTOP, self.on_estop,
                                 qos.profile_for(topics.ROLE_LATCHED, p["mode"]))

    def on_estop(self, msg) -> None:
        """Protective stop: abort the goal, hold the reference where it is; goals are refused
        until it clears (after a reset the arm resumes from the held reference, not from where
        the aborted motion would be by then)."""
        active = convert.estop_from_msg(msg)
        if active == self.estop:
            return
        self.estop = active
        if active and self.schedule is not None:
            self.schedule.abort(max(self.now_ns, 0))
            self.report(DiagnosticLevel.WARN, "protective stop: goal aborted, holding at "
                                              f"{max(self.now_ns, 0) / 1e9:.3f} s")

    def on_joint_state(self, data: bytes) -> None:
        try:
            stamp_ns = cdr.stamp_from_cdr(data, "joint_state")
        except ValueError as exc:
            return self.reject("joint_state", exc)
        if self.schedule is None:
            try:
                js = cdr.joint_state_from_cdr(data)
                q = js.position[[js.names.index(n) for n in self.joint_names]]
            except ValueError as exc:
                return self.reject("start pose", exc)
            self.schedule = ReferenceSchedule(self.hold_pose(q), self.limits,
                                              self.p["max_cone_angle_rad"],
                                              (self.p["insertion_min_m"],
                                               self.p["insertion_max_m"]),
                                              self.p["goal_orientation"])
        if stamp_ns == self.answer[0]:  # a re-sent sample: the same bytes, whatever goal came
            return self.pub.publish(self.answer[1])  # since (it starts with the next sample)
        self.now_ns = max(self.now_ns, stamp_ns)
        self.answer = (stamp_ns, cdr.pose_stamped_to_cdr(self.schedule.sample(stamp_ns),
                                                         frames.FULCRUM, stamp_ns))
        self.pub.publish(self.answer[1])
        self.end_burst(stamp_ns)

    def hold_pose(self, q) -> np.ndarray:
        """Reference of the arm's current pose: sensor orientation, insertion of the tip
        beyond `fulcrum_prior_m` along the shaft."""
        T_sensor = self.setup.model.sensor_pose(q)
        p_tip = self.setup.model.tip_pose(q)[:3, 3]
        return fulcrum_tip_pose(T_sensor[:3, :3], float(T_sensor[:3, 2] @ (p_tip - self.prior)))

    def on_goal(self, msg) -> None:
        if self.schedule is None:
            return self.refuse("no joint state received yet (no start pose)")
        if self.estop:
            return self.refuse("protective stop active (/estop); call /estop/reset first")
        try:
            goal = convert.trajectory_from_msg(msg)
        except ValueError as exc:
            return self.refuse(f"malformed goal: {exc}")
        if goal.joint_name != self.tip_joint:
            return self.refuse(f"joint {goal.joint_name!r}, expected {self.tip_joint!r}")
        if goal.frame_id != frames.FULCRUM:
            return self.refuse(f"frame {goal.frame_id!r}, expected {frames.FULCRUM!r}")
        start_ns = max(goal.stamp_ns, self.now_ns)
        try:
            traj = self.schedule.plan(goal.points, start_ns)
        except ValueError as exc:
            return self.refuse(str(exc))
        self.schedule.accept(traj, start_ns)
        self.accepted += 1
        message = (f"accepted goal of {len(goal.points)} point(s): {start_ns / 1e9:.3f} s to "
                   f"{(start_ns / 1e9 + traj.duration_s):.3f} s")
        self.get_logger().info(message)
        self.report(DiagnosticLevel.OK, message)

    def refuse(self, reason: str) -> None:
        self.refused += 1
        self.get_logger().warning(f"refused goal: {reason}; holding")
        self.report(DiagnosticLevel.WARN, f"refused goal: {reason}")

    def report(self, level, message: str, stamp=None) -> None:
        """A /diagnostics entry, stamped with the latest joint_states stamp (`stamp` unused)."""
        entry = convert.DiagnosticEntry(
            f"{topics.arm_name(self.p['arm'])}/trajectory_generator", level, message,
            {"accepted": str(self.accepted), "refused": str(self.refused)}, self.tip_joint)
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], max(self.now_ns, 0)))


def main(args=None) -> int:
    return run_node(TrajectoryGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
