"""fulcrum_estimator (one node for all arms): the fulcrum point estimator of section IV — per arm
eqs. (3)-(4) from the compensated wrench and FK of the joint state, gated by the arm's tissue
state, fused by the Kalman measurement fusion of eqs. (6)-(7) with the cases of Fig. 3. The math
is spas_control.estimator; this node only matches stamps (`estimator.input_sync`), converts
messages and publishes.

In, per arm N: `/armN/joint_states`, `/armN/ft_sensor/wrench`, and `/armN/tissue/state` when
`use_tissue_state` is true. Out, per sample t_k once EVERY arm's inputs for t_k are in, all
stamped t_k, in this order: `/armN/fulcrum/measurement` (PointStamped, `world`; only a valid
eq. (3)-(4) point of an arm not touching tissue), `/fulcrum/case` (the Fig. 3 case and the arms
used), `/fulcrum/estimate` (PoseWithCovarianceStamped, `world`, m²) every cycle. A repeated
stamp is answered again with the same messages; inputs and outputs are raw CDR.

Bad input never stops the cycle: it completes its sample as "no measurement" (an unknown tissue
state counts as touching), counted and logged once per burst, with a /diagnostics entry.
Realtime: a sample still incomplete `stale_cycles` cycles after a newer input is processed with
what it has. Which point each controller pivots about (kalman on and off), the prior and the
realtime rules: docs/ARCHITECTURE.md "fulcrum_estimator".

Parameters: `arm_count`, `mode`, `use_tissue_state`, `fulcrum_prior_m`, `start_pivots_m`,
`model` (paper: one fulcrum; channels: the port centre, each arm in its own channel at
`channel_offsets_m`, docs/SIMULATOR.md "The estimator under the preset"), `stale_cycles`,
`buffer_cycles`, and every field of estimator.EstimatorParams (defaults:
config/kalman_tuning.yaml for Q_m2, R_scale, R_lateral_m2, min_lateral_force_n).
"""

from __future__ import annotations

from rclpy.node import Node

from spas_control.estimator import (
    JOINT_STATE,
    TISSUE,
    WRENCH,
    EstimatorArm,
    EstimatorParams,
    FulcrumEstimator,
    arm_samples,
    input_sync,
    parameter_spec,
)
from spas_description import PAPER_FULCRUM_M
from spas_description.platform import PLATFORM_FILE, load_description
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import (
    BurstRejects,
    ConfigError,
    ParamSpec,
    declare_all,
    run_node,
)

NODE_PARAMS = (
    ParamSpec("arm_count", 2, "number of arms (/arm1 ... /armN)", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the streams: lockstep (reliable) or realtime "
              "(best effort)", choices=qos.MODES),
    ParamSpec("use_tissue_state", False, "gate each arm's measurement by /armN/tissue/state "
              "(wait for it every sample); false: no detector, tips free"),
    ParamSpec("fulcrum_prior_m", list(PAPER_FULCRUM_M), "prior fulcrum [x, y, z], m, world: "
              "where the fusion starts (x0)"),
    ParamSpec("start_pivots_m", list(PAPER_FULCRUM_M), "kalman false: where each arm pivots "
              "before its first measurement, [x1, y1, z1, x2, ...] m, world (3 per arm, or 3 "
              "for all arms)"),
    ParamSpec("model", "paper", "fusion model: paper (one fulcrum shared by all arms, eqs. "
              "6-7) or channels (each arm pivots in its own channel: the state is the port "
              "centre, arm i enters as its point minus channel_offsets_m[i]; /fulcrum/estimate "
              "is the port centre)", choices=("paper", "channels")),
    ParamSpec("channel_offsets_m", [0.0, 0.0, 0.0], "channels: each arm's channel offset from "
              "the port centre, [x1, y1, z1, x2, ...] m, world (3 per arm, or 3 for all arms)"),
    ParamSpec("stale_cycles", 3, "realtime: process a sample still incomplete this many cycles "
              "after a newer input", min=1, max=1000),
    ParamSpec("buffer_cycles", 10, "drop unmatched inputs older than the newest by this many "
              "cycles", min=1, max=10000),
    PLATFORM_FILE,
)


def _param_specs() -> tuple[ParamSpec, ...]:
    return NODE_PARAMS + parameter_spec()


__all__ = ["JOINT_STATE", "TISSUE", "WRENCH", "FulcrumEstimatorNode", "prior_parameters"]


def prior_parameters(p: dict, n: int) -> tuple[list, list]:
    """(prior point (3,), start pivots (n, 3)) from the parameters `fulcrum_prior_m` and
    `start_pivots_m` (3 numbers per arm, or 3 for every arm); ConfigError naming the one that
    is malformed."""
    prior, flat = list(p["fulcrum_prior_m"]), list(p["start_pivots_m"])
    if len(prior) != 3:
        raise ConfigError(f"parameter 'fulcrum_prior_m': expected [x, y, z] in m, got {prior}")
    if len(flat) == 3:
        flat = flat * n
    if len(flat) != 3 * n:
        raise ConfigError(f"parameter 'start_pivots_m': expected 3 numbers per arm ({3 * n} for "
                          f"{n} arms) or 3 for all, got {len(flat)}")
    return prior, [flat[3 * i:3 * i + 3] for i in range(n)]


def channel_offsets(p: dict, n: int) -> list:
    """(n, 3) the channels model's offsets from the parameter `channel_offsets_m` (3 numbers
    per arm, or 3 for every arm); ConfigError naming it when malformed."""
    flat = list(p["channel_offsets_m"])
    if len(flat) == 3:
        flat = flat * n
    if len(flat) != 3 * n:
        raise ConfigError(f"parameter 'channel_offsets_m': expected 3 numbers per arm ({3 * n} "
                          f"for {n} arms) or 3 for all, got {len(flat)}")
    return [flat[3 * i:3 * i + 3] for i in range(n)]


class FulcrumEstimatorNode(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("fulcrum_estimator", **kwargs)
        p = declare_all(self, _param_specs())
        try:
            params = EstimatorParams.from_mapping(
                {s.name: p[s.name] for s in parameter_spec()})
        except ValueError as exc:
            raise ConfigError(f"parameter {exc}") from exc
        platform = load_description(p["platform_file"])
        n = p["arm_count"]
        setups = platform.arms_up_to(n, f"parameter 'arm_count' = {n}", ConfigError)
        prior, pivots = prior_parameters(p, n)
        offsets = channel_offsets(p, n) if p["model"] == "channels" else None
        self.estimator = FulcrumEstimator([EstimatorArm.from_setup(s) for s in setups],
                                           params, prior, pivots, offsets)
        self.n = n
        self.use_tissue = p["use_tissue_state"]
        realtime = p["mode"] == qos.REALTIME_MODE
        self.sync = input_sync(n, self.use_tissue, params.period_ns, p["buffer_cycles"],
                               p["stale_cycles"] if realtime else None)
        self.joint_names = [frames.arm_joint_names(i) for i in range(1, n + 1)]
        self.sensor_frames = [frames.ft_sensor_frame(i) for i in range(1, n + 1)]
        self.cache: list = []  # (publisher, CDR) of the last processed sample, for a repeat
        self.init_rejects()
        self.rejects_seen = 0  # rejects.total when the previous sample was processed
        self.case = None
        sensor = qos.profile_for(topics.ROLE_SENSOR, p["mode"])
        status = qos.profile_for(topics.ROLE_STATUS, p["mode"])
        point_type = message_class(topics.POINT_TYPE)
        self.meas_pubs = [self.create_publisher(point_type, topics.fulcrum_measurement(i), sensor)
                          for i in range(1, n + 1)]
        self.case_pub = self.create_publisher(message_class(topics.JOINT_STATE_TYPE),
                                              topics.FULCRUM_CASE, sensor)
        self.estimate_pub = self.create_publisher(message_class(topics.POSE_COVARIANCE_TYPE),
                                                  topics.FULCRUM_ESTIMATE, sensor)
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS, status)
        js_type = message_class(topics.JOINT_STATE_TYPE)
        for i in range(n):
            self.create_subscription(js_type, topics.joint_states(i + 1),
                                     lambda m, i=i: self.on_joint_state(i, m), sensor, raw=True)
            self.create_subscription(message_class(topics.WRENCH_TYPE), topics.wrench(i + 1),
                                     lambda m, i=i: self.on_wrench(i, m), sensor, raw=True)
            if self.use_tissue:
                self.create_subscription(js_type, topics.tissue_state(i + 1),
                                         lambda m, i=i: self.on_tissue(i, m), sensor, raw=True)
        self.get_logger().info(
            f"{n} arms, kalman {params.kalman}, Q {params.Q_m2:.3g} m^2/cycle, R_scale "
            f"{params.R_scale:.3g}, R_lateral {params.R_lateral_m2:.3g} m^2, gate "
            f"{params.min_lateral_force_n:g} N, prior error {params.prior_error_m:g} m, "
            f"model {p['model']}, "
            f"tissue gating {self.use_tissue}")

    # -- inputs: every message with a readable stamp completes its part of the sample ---------
    def _stamp(self, data: bytes, what: str) -> int | None:
        try:
            return cdr.stamp_from_cdr(data, what)
        except ValueError as exc:
            self.reject(what, exc)
            return None

    def on_joint_state(self, i: int, data: bytes) -> None:
        stamp = self._stamp(data, JOINT_STATE)
        if stamp is None:
            return
        try:
            js = cdr.joint_state_from_cdr(data)
            order = [js.names.index(name) for name in self.joint_names[i]]
            value = (js.position[order], js.velocity[order])
        except ValueError as exc:
            value = self.reject(f"arm{i + 1} joint_state", exc)
        self.add(i, JOINT_STATE, stamp, value)

    def on_wrench(self, i: int, data: bytes) -> None:
        stamp = self._stamp(data, WRENCH)
        if stamp is None:
            return
        value = None
        try:
            w = cdr.wrench_from_cdr(data)
            if w.frame_id != self.sensor_frames[i]:
                self.reject(f"arm{i + 1} wrench", f"frame {w.frame_id!r}, expected "
                            f"{self.sensor_frames[i]!r}")
            else:
                value = w.wrench
        except ValueError as exc:
            self.reject(f"arm{i + 1} wrench", exc)
        self.add(i, WRENCH, stamp, value)

    def on_tissue(self, i: int, data: bytes) -> None:
        stamp = self._stamp(data, TISSUE)
        if stamp is None:
            return
        try:
            value = cdr.tissue_state_from_cdr(data).contact
        except ValueError as exc:
            value = self.reject(f"arm{i + 1} tissue_state", exc)
        self.add(i, TISSUE, stamp, value)

    def add(self, i: int, kind: str, stamp_ns: int, value) -> None:
        for match in self.sync.add((i, kind), stamp_ns, value):
            if match.repeat:
                self.publish(self.cache)
            else:
                self.process(match)

    # -- one sample -----------------------------------------------------------------------
    def process(self, match) -> None:
        samples = arm_samples(match.values, self.n, self.use_tissue)
        if match.missing:
            self.reject("stale", "no " + ", ".join(f"arm{i + 1} {k}" for i, k in match.missing)
                        + f" for {match.stamp_ns} ns")
        out = self.estimator.step(match.stamp_ns, samples)
        stamp = match.stamp_ns
        messages = []
        try:
            for i, point in enumerate(out.published):
                if point is not None:
                    messages.append((self.meas_pubs[i],
                                     cdr.point_to_cdr(point, frames.WORLD, stamp)))
            messages.append((self.case_pub, cdr.fusion_case_to_cdr(out.case, out.used, stamp)))
            messages.append((self.estimate_pub, cdr.pose_with_covariance_to_cdr(
                out.mean_m, out.covariance_m2, frames.WORLD, stamp)))
        except ValueError as exc:  # a non-finite result: publish nothing of this sample
            self.reject("output", exc)
            return
        self.cache = messages
        self.publish(messages)
        if out.case != self.case:
            self.case = out.case
            self.get_logger().info(f"{stamp / 1e9:.3f} s: case {out.case.abbrev} "
                                   f"({out.case.figure}), arms used {list(out.used)}")
        if self.rejects.total == self.rejects_seen:  # a whole sample without a reject
            self.end_burst(stamp)
        self.rejects_seen = self.rejects.total

    def publish(self, messages) -> None:
        for pub, msg in messages:
            pub.publish(msg)

    def report(self, level, message: str, stamp) -> None:
        values = {f"rejected {k}": str(v) for k, v in sorted(self.rejects.by_cause.items())}
        values["burst"] = str(self.rejects.run)
        values["dropped incomplete samples"] = str(self.sync.dropped)
        entry = convert.DiagnosticEntry("fulcrum_estimator", level, message, values)
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(FulcrumEstimatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
