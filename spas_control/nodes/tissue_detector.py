"""tissue_detector (one per arm, namespace /armN): the interaction-with-tissue detector of section
III — each sample's Table II observation (spas_control.tissue_features) decoded by the circular
HMM with the windowed Viterbi of eq. (5) (spas_control.tissue_viterbi.WindowedViterbi).

In: `ft_sensor/wrench` (compensated), `joint_states` and `gripper/command`. Out:
`tissue/observation` and `tissue/state` (posteriors, decoded state, contact flag ⇔ S3), both
stamped t_k, once it has wrench(t_k) and joint_states(t_k) (a `streams.StampSync`; raw CDR).
Samples are decoded in stamp order, each once; a re-sent sample is answered again with the same
two messages. The gripper state of a sample is the latest `gripper/command` (open until the
first). Non-finite or malformed input is rejected and counted, logged once per burst, on
`/diagnostics`.

Parameters (validated before the first sample; a bad value or model file exits with code 2):
`arm`, `mode`, `model_file` (the λ = (A, B, π) YAML of spas-train-hmm), `window` (n of eq.
(5)), `prior`, `decoder` (redecode | incremental), the Table II thresholds `F_min_n`,
`F_max_n`, `v_min_m_s`, `still_force`, and `tip_velocity`. The thresholds and the velocity
method must equal the model file's, else the node refuses to start: docs/ARCHITECTURE.md
"tissue_detector".
"""

from __future__ import annotations

import math

from rclpy.node import Node

from spas_control.streams import StampSync
from spas_control.tissue_features import VELOCITY_METHODS, OnlineTableIIInputs
from spas_control.tissue_hmm import CircularHMM
from spas_control.tissue_quantizer import DETECTOR_THRESHOLDS, STILL_FORCES
from spas_control.tissue_viterbi import DECODERS
from spas_description.platform import PLATFORM_FILE, load_description
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import (
    BurstRejects,
    ConfigError,
    ParamSpec,
    config_file,
    declare_all,
    run_node,
)

BUFFER = 11
"""Samples kept while waiting for the other half of a pair: the protocol's "drop entries older
than the newest by > 10 cycles" at one sample per cycle."""

PARAMS = (
    ParamSpec("arm", 1, "1-based index of the arm this detector serves (namespace /armN)",
              min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the streams: lockstep (reliable) or realtime "
              "(best effort)", choices=qos.MODES),
    ParamSpec("model_file", "tissue_hmm.yaml", "circular HMM model YAML from spas-train-hmm "
              "(relative: under the package config/)"),
    ParamSpec("window", 10, "n of eq. (5): previous observations in the Viterbi window",
              min=1, max=1000),
    ParamSpec("prior", "pi", "first state of each window: pi (eq. 5 literally) or filtered "
              "(forward-filtered from the observations that left the window)",
              choices=("pi", "filtered")),
    ParamSpec("decoder", "redecode", "windowed Viterbi of eq. (5): redecode (the window "
              "decoded anew at each sample, cost linear in window) or incremental (amortised "
              "cost independent of window; equal up to rounding, so not bit-identical)",
              choices=tuple(DECODERS)),
    ParamSpec("F_min_n", DETECTOR_THRESHOLDS.F_min_n, "Table II F_min, N; must equal the "
              "model's", min=0.0),
    ParamSpec("F_max_n", DETECTOR_THRESHOLDS.F_max_n, "Table II F_max, N; must equal the "
              "model's", min=0.0),
    ParamSpec("v_min_m_s", DETECTOR_THRESHOLDS.v_min_m_s, "tip speed below which there is no "
              "movement (Table II), m/s; must equal the model's", min=0.0),
    ParamSpec("still_force", DETECTOR_THRESHOLDS.still_force, "force of the no-movement class: "
              "total (F_t, Table II as printed) or axial (F_v); must equal the model's",
              choices=STILL_FORCES),
    ParamSpec("tip_velocity", "jacobian", "tip velocity from J_P(q)·qdot (jacobian) or the "
              "finite difference of FK (difference); must match the model's training",
              choices=VELOCITY_METHODS),
    PLATFORM_FILE,
)


def load_model(p: dict) -> CircularHMM:
    """The model file of the parameters, checked against them (ConfigError naming the field)."""
    path = config_file(p["model_file"])
    try:
        model = CircularHMM.load(path)
    except FileNotFoundError:
        raise ConfigError(f"parameter 'model_file': tissue HMM model file not found: "
                          f"{path}") from None
    except ValueError as exc:
        raise ConfigError(f"parameter 'model_file': {exc}") from None
    stored = model.thresholds.to_dict()
    for name in ("F_min_n", "F_max_n", "v_min_m_s", "still_force"):
        same = (p[name] == stored[name] if isinstance(stored[name], str) else
                math.isclose(p[name], stored[name], rel_tol=1e-9, abs_tol=1e-12))
        if not same:
            raise ConfigError(
                f"parameter '{name}' = {p[name]!r} differs from the model file {path} (field "
                f"'quantizer.{name}' = {stored[name]!r}): the model was trained with its "
                f"thresholds; set the parameter to {stored[name]!r} or retrain with "
                f"spas-train-hmm")
    trained = (model.provenance.get("features") or {}).get("tip_velocity")
    if trained is not None and trained != p["tip_velocity"]:
        raise ConfigError(f"parameter 'tip_velocity' = {p['tip_velocity']!r} differs from the "
                          f"model file {path} (field 'provenance.features.tip_velocity' = "
                          f"{trained!r})")
    return model


class TissueDetector(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("tissue_detector", **kwargs)
        p = declare_all(self, PARAMS)
        self.model = load_model(p)
        self.path = config_file(p["model_file"])
        setup = load_description(p["platform_file"]).arm(p["arm"], f"parameter 'arm' = {p['arm']}",
                                                         ConfigError)
        self.features = OnlineTableIIInputs(setup.model, p["tip_velocity"])
        self.decoder = DECODERS[p["decoder"]](self.model, p["window"], p["prior"])
        self.joint_names = frames.arm_joint_names(p["arm"])
        self.frame_id = frames.ft_sensor_frame(p["arm"])
        # (q, qd) and the wrench (6,) by stamp; a re-sent wrench gets the same two messages
        self.sync = StampSync(("joint_state", "wrench"), keep=BUFFER, repeat_on="wrench")
        self.closure = 0.0  # latest gripper command, 0 open … 1 closed
        self.last_out = None  # (observation, state) CDR bytes of the last decoded sample
        self.decoded = 0
        self.init_rejects()
        sensor = qos.profile_for(topics.ROLE_SENSOR, p["mode"])
        command = qos.profile_for(topics.ROLE_COMMAND, p["mode"])
        status = qos.profile_for(topics.ROLE_STATUS, p["mode"])
        js_type = message_class(topics.JOINT_STATE_TYPE)
        self.obs_pub = self.create_publisher(js_type, topics.TISSUE_OBSERVATION, sensor)
        self.state_pub = self.create_publisher(js_type, topics.TISSUE_STATE, sensor)
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS, status)
        self.create_subscription(js_type, topics.JOINT_STATES, self.on_joint_state, sensor,
                                 raw=True)
        self.create_subscription(message_class(topics.WRENCH_TYPE), topics.WRENCH,
                                 self.on_wrench, sensor, raw=True)
        self.create_subscription(message_class(topics.FLOAT64_TYPE), topics.GRIPPER_COMMAND,
                                 self.on_gripper, command)
        t = self.model.thresholds
        self.get_logger().info(
            f"arm {p['arm']}: model {self.path} (window n = {p['window']}, prior "
            f"{p['prior']}, F_min {t.F_min_n} N, F_max {t.F_max_n} N, v_min {t.v_min_m_s} m/s, "
            f"tip velocity {p['tip_velocity']})")

    def on_gripper(self, msg) -> None:
        try:
            self.closure = convert.gripper_command_from_msg(msg)
        except ValueError as exc:
            self.reject("gripper_command", exc)

    def on_joint_state(self, data: bytes) -> None:
        try:
            js = cdr.joint_state_from_cdr(data)
            index = [js.names.index(n) for n in self.joint_names]
        except ValueError as exc:
            return self.reject("joint_state", exc)
        self.match("joint_state", js.stamp_ns, (js.position[index], js.velocity[index]))

    def on_wrench(self, data: bytes) -> None:
        try:
            w = cdr.wrench_from_cdr(data)
        except ValueError as exc:
            return self.reject("wrench", exc)
        if w.frame_id != self.frame_id:
            return self.reject("frame", f"frame_id {w.frame_id!r}, expected {self.frame_id!r}")
        self.match("wrench", w.stamp_ns, w.wrench)

    def match(self, channel: str, stamp_ns: int, value) -> None:
        """Samples are decoded in stamp order, each once (module docstring)."""
        for m in self.sync.add(channel, stamp_ns, value):
            if not m.repeat:
                self.decode(m.stamp_ns, *m.values["joint_state"], m.values["wrench"])
            elif self.last_out is not None:  # the re-sent sample: answer again
                self.publish(*self.last_out)

    def decode(self, stamp_ns: int, q, qd, wrench) -> None:
        try:
            inputs = self.features.update(stamp_ns, q, qd, wrench, self.closure)
            symbol = inputs.symbol(self.model.thresholds)
            state = self.decoder.push(symbol)
            out = (cdr.tissue_observation_to_cdr(symbol, stamp_ns),
                   cdr.tissue_state_to_cdr(state, self.decoder.posteriors.copy(), stamp_ns))
        except ValueError as exc:
            self.last_out = None
            return self.reject("sample", exc)
        self.last_out = out
        self.decoded += 1
        self.publish(*out)
        self.end_burst(stamp_ns)

    def publish(self, observation: bytes, state: bytes) -> None:
        self.obs_pub.publish(observation)
        self.state_pub.publish(state)

    def report(self, level, message: str, stamp) -> None:
        values = {f"rejected_{k}": str(v) for k, v in sorted(self.rejects.by_cause.items())}
        values.update(burst=str(self.rejects.run), decoded=str(self.decoded))
        entry = convert.DiagnosticEntry(f"{self.get_namespace().strip('/')}/tissue_detector",
                                        level, message, values, self.frame_id)
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(TissueDetector, args, name="tissue_detector")


if __name__ == "__main__":
    raise SystemExit(main())
