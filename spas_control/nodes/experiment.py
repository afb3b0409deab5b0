"""experiment: runs a scenario's plan on simulated time — the timed goals and
gripper commands of `actions`, the `scenario.motion` rotation of every arm about the fulcrum —
and ends the run after `scenario.duration`. The sequencing is spas_control.experiment_plan's
(pure, unit-tested); this node only turns stamps and references into its calls and its
results into messages.

In: `/clock` (simulated time, from sim_bridge; the node keys everything to these stamps, not to
a timer, so a lockstep run fires every action on the same sample every time) and each arm's
`/armN/trajectory/reference` (the pose a goal is relative to), both raw CDR
(spas_msgs_py.cdr). Out: `/armN/trajectory/goal` (convert.trajectory_to_msg: tip poses in the
`fulcrum` frame, time_from_start, header stamp = the reference sample it was computed from, i.e.
its start) and `/armN/gripper/command`.

End: at the first /clock ≥ the duration it logs "scenario complete" with what was sent and
reached, shuts down its context and the executable exits 0 (the launcher's "scenario
completed"). A plan file that does not parse exits 2 before the first sample.

Parameters: `plan_file` (str, required: the scenario YAML with every override applied, as the
launcher writes it; relative: under the package's config/), `arms` (int: arms 1..N), `mode`
(QoS), `duration_s` (float, 0: scenario.duration; > 0 ends the run then, dropping later
actions), `goal_grace_s` (how long after a goal's end its reference may still arrive before it
is reported not reached). Timing uses /clock itself, so the node needs no `use_sim_time`.
"""

from __future__ import annotations

from rclpy.node import Node

from spas_control.experiment_plan import PlanRunner, load_plan
from spas_control.streams import BurstCounter
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import ConfigError, ParamSpec, config_file, declare_all, run_node

PARAMS = (
    ParamSpec("plan_file", "", "scenario YAML (scenario.duration, scenario.motion, actions) with "
              "the overrides applied; relative: under the package config/"),
    ParamSpec("arms", 2, "number of arms of the run (1..N)", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the streams: lockstep (reliable) or realtime "
              "(best effort)", choices=qos.MODES),
    ParamSpec("duration_s", 0.0, "end the run after this simulated time, s (0: "
              "scenario.duration of the plan file)", min=0.0),
    ParamSpec("goal_lead_s", 0.1, "send a goal this long before it is due, stamped with its "
              "start sample, so its start does not depend on message delays, s",
              min=0.0, max=10.0),
    ParamSpec("control_period_s", 0.015, "control cycle, s (goal start samples are multiples)",
              min=0.0005, max=0.1),
    ParamSpec("goal_grace_s", 0.5, "time after a goal's end to wait for its reference before "
              "reporting it not reached, s", min=0.0, max=60.0),
    ParamSpec("shutdown_at_end", True, "shut the node down when the scenario is complete (the "
              "launcher sets false in lockstep, where sim_bridge ends the run once its last "
              "sample is answered)"),
)


class Experiment(Node):
    def __init__(self, **kwargs):
        super().__init__("experiment", **kwargs)
        p = declare_all(self, PARAMS)
        if not p["plan_file"]:
            raise ConfigError("parameter 'plan_file': required (the scenario YAML to run)")
        path = config_file(p["plan_file"])
        arms = tuple(range(1, p["arms"] + 1))
        try:
            plan = load_plan(path, arms)
        except ValueError as exc:
            raise ConfigError(f"parameter 'plan_file': {exc}") from exc
        if p["duration_s"] > 0.0:
            shorter = plan.with_duration(p["duration_s"])
            if plan.dropped_by(shorter):
                self.get_logger().warning(
                    f"duration_s = {p['duration_s']:g} s: {plan.dropped_by(shorter)} action(s) "
                    f"at or after it are not run")
            plan = shorter
        self.runner = PlanRunner(plan, grace_s=p["goal_grace_s"], lead_s=p["goal_lead_s"],
                                 period_s=p["control_period_s"])
        self.done = False
        self.bad_references = BurstCounter()  # unusable references: logged once per burst
        sensor = qos.profile_for(topics.ROLE_SENSOR, p["mode"])
        command = qos.profile_for(topics.ROLE_COMMAND, p["mode"])
        self.goal_pub = {a: self.create_publisher(message_class(topics.TRAJECTORY_TYPE),
                                                  topics.trajectory_goal(a), command)
                         for a in arms}
        self.gripper_pub = {a: self.create_publisher(message_class(topics.FLOAT64_TYPE),
                                                     topics.gripper_command(a), command)
                            for a in arms}
        for a in arms:
            self.create_subscription(message_class(topics.POSE_TYPE),
                                     topics.trajectory_reference(a),
                                     lambda m, a=a: self.on_reference(a, m), sensor, raw=True)
        self.create_subscription(message_class(topics.CLOCK_TYPE), topics.CLOCK, self.on_clock,
                                 sensor, raw=True)
        self.get_logger().info(f"plan {path}: {plan.summary()}")

    def on_reference(self, arm: int, data: bytes) -> None:
        if self.done:
            return
        try:
            ref = cdr.pose_stamped_from_cdr(data)
            goals, reports = self.runner.on_reference(arm, ref.stamp_ns, ref.pose)
        except ValueError as exc:
            if self.bad_references.reject(str(exc)):
                self.get_logger().error(f"arm{arm}: unusable reference, goals held: {exc} "
                                        "(further ones are counted, not logged)")
            return
        unusable = self.bad_references.accept()
        if unusable:
            self.get_logger().info(f"arm{arm}: usable references again after {unusable}")
        for g in goals:
            self.goal_pub[arm].publish(convert.trajectory_to_msg(
                g.points, frames.tip_frame(arm), frames.FULCRUM, g.stamp_ns))
            self.get_logger().info(
                f"t = {g.stamp_ns / 1e9:.3f} s: arm{arm} goal {g.action.name}, "
                f"{len(g.points)} point(s), ends at "
                f"{(g.stamp_ns + g.action.duration_ns) / 1e9:.3f} s")
        for r in reports:
            log = self.get_logger().info if r.outcome == "reached" else self.get_logger().warning
            log(f"t = {r.stamp_ns / 1e9:.3f} s: arm{arm} goal {r.action.name} {r.outcome} "
                f"(reference off by {r.rotation_error_rad:.2e} rad, {r.position_error_m:.2e} m)")

    def on_clock(self, data: bytes) -> None:
        if self.done:
            return
        try:
            now = cdr.clock_from_cdr(data)
        except ValueError:
            return
        for c in self.runner.on_clock(now):
            self.gripper_pub[c.arm].publish(convert.gripper_command_to_msg(c.closure))
            self.get_logger().info(f"t = {now / 1e9:.3f} s: arm{c.arm} gripper {c.closure:g} "
                                   f"({c.action.name})")
        if self.runner.finished(now):
            self.finish(now)

    def finish(self, now: int) -> None:
        self.done = True
        r = self.runner
        reached = sum(rep.outcome == "reached" for rep in r.reports)
        missed = [a.name for a in r.pending()] + [f"{a.name} (arm{a.arm}, open)"
                                                  for a in r.open_goals()]
        if missed or reached < len(r.reports):
            self.get_logger().warning(f"not completed: {missed or 'goals not reached'}")
        self.get_logger().info(
            f"scenario complete at t = {now / 1e9:.3f} s: {r.goals_sent} goal(s) sent, "
            f"{reached} reached, {r.gripper_sent} gripper command(s)")
        if self.get_parameter("shutdown_at_end").value:
            self.context.try_shutdown()


def main(args=None) -> int:
    return run_node(Experiment, args, name="experiment")


if __name__ == "__main__":
    raise SystemExit(main())
