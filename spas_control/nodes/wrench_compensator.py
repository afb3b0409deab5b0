"""wrench_compensator (one per arm, namespace /armN): the raw F/T reading minus bias and the
instrument's weight, i.e. the external wrench on the instrument (spas_control.wrench; the
paper's gravity filter, section V.A, ref. [21]).

In: `ft_sensor/wrench_raw` and `joint_states`. Out: `ft_sensor/wrench` with the raw sample's
stamp and frame (all three as raw CDR bytes, spas_msgs_py.cdr), and `/diagnostics` at the start
and end of each burst of rejects. The sensor orientation comes from FK of the joint state with
the SAME stamp (a `streams.StampSync` of `joint_state_buffer` stamps: a wrench that overtakes
its joint state waits for it; a re-sent raw wrench gets the same answer). A wrench whose joint
state never comes, non-finite input, a reading beyond the sensor's rated range (`rated_force_n`,
`rated_torque_nm`: safety.wrench_fault), a wrong frame and a non-finite result are rejected and
counted, never published.

With `friction_axial_coulomb_n` or `friction_axial_viscous_n_s_per_m` > 0 (default 0) the
trocar seal's identified axial friction is removed too (spas_control.trocar_friction: a pure
F_z, from the shaft's axial speed, J times the joint speeds). With `bias_observer` (default off)
the sensor's drift as well (spas_control.bias_observer: re-zeroed while every joint of the arm
is still, by the joint state's velocities, and the residual is small). The tip state is not
waited for (the compensator runs before the tissue detector): the observer's residual window is
its only guard against absorbing a load.

Parameters (validated before the first sample; a bad value exits with code 2): `arm`,
`calibration_file` (YAML of spas-calibrate-ft; relative: under config/; empty: zero bias and the
nominal instrument of config/platform.yaml), `mode`, `joint_state_buffer`, `rated_force_n`,
`rated_torque_nm` (ATI Gamma SI-65-5: 65 N, 5 N*m), `control_period_s`, the seal's
`friction_axial_*`, `bias_observer` and the observer's `bias_*` tunables; `use_sim_time` is
rclpy's (outputs carry the input stamp either way).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter

from spas_control.bias_observer import BiasObserver, BiasObserverParams
from spas_control.safety import RATED_FORCE_N, RATED_TORQUE_NM, wrench_fault
from spas_control.streams import StampSync
from spas_control.trocar_friction import AxialFriction
from spas_control.wrench import CompensationParams, compensate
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

PARAMS = (
    ParamSpec("arm", 1, "1-based index of the arm this compensator serves (namespace /armN)",
              min=1, max=64),
    ParamSpec("calibration_file", "", "calibration YAML from spas-calibrate-ft (relative: "
              "under the package config/); empty: nominal mass/COM of config/platform.yaml, "
              "zero bias"),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the streams: lockstep (reliable) or realtime "
              "(best effort)", choices=qos.MODES),
    ParamSpec("joint_state_buffer", 32, "joint states kept to match a wrench's stamp",
              min=1, max=10000),
    ParamSpec("rated_force_n", RATED_FORCE_N, "sensor rated force per axis; a raw reading "
              "beyond it is rejected, N", min=1.0, max=10000.0),
    ParamSpec("rated_torque_nm", RATED_TORQUE_NM, "sensor rated torque per axis; a raw reading "
              "beyond it is rejected, N*m", min=0.1, max=1000.0),
    ParamSpec("control_period_s", 0.015, "control cycle (the bridge's): the bias observer's "
              "dt", min=0.0005, max=0.1, unit="s"),
    ParamSpec("friction_axial_coulomb_n", 0.0, "the trocar seal's Coulomb friction along the "
              "shaft, removed from F_z (0: none)", min=0.0, max=20.0, unit="N"),
    ParamSpec("friction_axial_viscous_n_s_per_m", 0.0, "its viscous part", min=0.0,
              max=1000.0, unit="N·s/m"),
    ParamSpec("friction_axial_band_m_s", 0.001, "its stiction band (linear ramp of the Coulomb "
              "part)", min=1e-6, max=1.0, unit="m/s"),
    ParamSpec("bias_observer", False, "remove the sensor's drift online (spas_control."
              "bias_observer); false: the calibrated bias only"),
    ParamSpec("bias_time_constant_s", 10.0, "τ of the observer's re-zeroing low-pass",
              min=0.01, max=3600.0, unit="s"),
    ParamSpec("bias_still_speed_rad_s", 0.01, "the arm is still while every joint is slower "
              "than this", min=0.0, max=1.0, unit="rad/s"),
    ParamSpec("bias_still_time_s", 0.5, "still this long before re-zeroing", min=0.0,
              max=60.0, unit="s"),
    ParamSpec("bias_max_force_n", 0.5, "a residual force above this is a load, never "
              "absorbed", min=0.0, max=10.0, unit="N"),
    ParamSpec("bias_max_torque_nm", 0.05, "the same for the torque", min=0.0, max=1.0,
              unit="N·m"),
    PLATFORM_FILE,
)


def load_arm(arm: int, calibration_file: str, platform_file: str = ""):
    """(ArmModel, CompensationParams, where the parameters came from) of one arm."""
    platform = load_description(platform_file)
    setup = platform.arm(arm, f"parameter 'arm' = {arm}", ConfigError)
    if calibration_file:
        path = config_file(calibration_file)
        try:
            params = CompensationParams.load(path)
        except ValueError as exc:
            raise ConfigError(f"parameter 'calibration_file': {exc}") from exc
        return setup.model, params, str(path)
    params = CompensationParams.nominal(setup.instrument.mass_kg, setup.instrument.com_m)
    return setup.model, params, f"nominal ({platform.source})"


class WrenchCompensator(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("wrench_compensator", **kwargs)
        p = declare_all(self, PARAMS)
        if self.get_parameter("use_sim_time").type_ != Parameter.Type.BOOL:
            raise ConfigError("parameter 'use_sim_time': expected a bool")
        self.model, self.params, source = load_arm(p["arm"], p["calibration_file"],
                                                       p["platform_file"])
        self.frame_id = frames.ft_sensor_frame(p["arm"])
        self.joint_names = frames.arm_joint_names(p["arm"])
        # q (6,) rad and the raw wrench by stamp; a re-sent raw wrench gets the same answer
        self.sync = StampSync(("joint_state", "wrench_raw"), keep=p["joint_state_buffer"],
                              repeat_on="wrench_raw")
        self.last_out: bytes | None = None  # CDR published for the last matched stamp
        self.rated = (p["rated_force_n"], p["rated_torque_nm"])
        self.dt_s = p["control_period_s"]
        self.friction = AxialFriction(p["friction_axial_coulomb_n"],
                                      p["friction_axial_viscous_n_s_per_m"],
                                      p["friction_axial_band_m_s"])
        self.observer = None
        if p["bias_observer"]:
            self.observer = BiasObserver(BiasObserverParams(
                time_constant_s=p["bias_time_constant_s"],
                still_speed_rad_s=p["bias_still_speed_rad_s"],
                still_time_s=p["bias_still_time_s"], max_force_n=p["bias_max_force_n"],
                max_torque_nm=p["bias_max_torque_nm"]))
        self.init_rejects()
        sensor = qos.profile_for(topics.ROLE_SENSOR, p["mode"])
        status = qos.profile_for(topics.ROLE_STATUS, p["mode"])
        wrench_type = message_class(topics.WRENCH_TYPE)
        self.pub = self.create_publisher(wrench_type, topics.WRENCH, sensor)
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS, status)
        self.create_subscription(message_class(topics.JOINT_STATE_TYPE), topics.JOINT_STATES,
                                 self.on_joint_state, sensor, raw=True)
        self.create_subscription(wrench_type, topics.WRENCH_RAW, self.on_wrench_raw, sensor,
                                 raw=True)
        self.get_logger().info(
            f"arm {p['arm']}: mass {self.params.mass_kg:.4f} kg, COM "
            f"{[round(float(c), 5) for c in self.params.com_sensor_m]} m, bias "
            f"{[round(float(b), 4) for b in self.params.bias]} from {source}")

    def on_joint_state(self, data: bytes) -> None:
        try:
            js = cdr.joint_state_from_cdr(data)
            order = [js.names.index(n) for n in self.joint_names]
            q = js.position[order]
            if self.observer is not None or self.friction.active:  # (q, q̇; NaN: none)
                q = (q, js.velocity[order] if len(js.velocity) else np.full(len(order), np.nan))
        except ValueError as exc:
            return self.reject("joint_state", exc)
        self.match("joint_state", js.stamp_ns, q)

    def on_wrench_raw(self, data: bytes) -> None:
        try:
            raw = cdr.wrench_from_cdr(data)
        except ValueError as exc:
            return self.reject("wrench_raw", exc)
        out_of_range = wrench_fault(raw.wrench, *self.rated)
        if out_of_range is not None:
            return self.reject("out_of_range", out_of_range)
        if raw.frame_id != self.frame_id:
            return self.reject("frame", f"frame_id {raw.frame_id!r}, expected {self.frame_id!r}")
        self.match("wrench_raw", raw.stamp_ns, raw.wrench)

    def match(self, channel: str, stamp_ns: int, value) -> None:
        lacking = self.sync.dropped_missing.get("joint_state", 0)
        matches = self.sync.add(channel, stamp_ns, value)
        for _ in range(self.sync.dropped_missing.get("joint_state", 0) - lacking):
            self.reject("no_joint_state",
                        f"no joint state with stamp {self.sync.last_dropped_ns} ns")
        for m in matches:
            if m.repeat:  # the bridge re-sent the sample: the same answer
                if self.last_out is not None:
                    self.pub.publish(self.last_out)
                continue
            q, qdot = m.values["joint_state"], None
            if self.observer is not None or self.friction.active:
                q, qdot = q
            T_world_sensor = self.model.sensor_pose(q)
            try:
                w = compensate(m.values["wrench_raw"], T_world_sensor[:3, :3], self.params)
                if self.friction.active:  # the shaft's axial speed: the sensor origin's
                    v = self.model.shaft_point_jacobian(q, 0.0) @ qdot
                    w = self.friction.remove(w, float(v[:3] @ T_world_sensor[:3, 2]))
                if self.observer is not None:  # a speed that is not finite: not still
                    speed = float(np.max(np.abs(qdot)))
                    w = self.observer.step(w, speed if speed == speed else 1e9, True, self.dt_s)
                out = cdr.wrench_to_cdr(w, self.frame_id, m.stamp_ns)
            except ValueError as exc:
                self.last_out = None
                self.reject("output", exc)
                continue
            self.last_out = out
            self.pub.publish(out)
            self.end_burst(m.stamp_ns)

    def report(self, level, message: str, stamp) -> None:
        values = {f"rejected_{k}": str(v) for k, v in sorted(self.rejects.by_cause.items())}
        values["burst"] = str(self.rejects.run)
        entry = convert.DiagnosticEntry(f"{self.get_namespace().strip('/')}/wrench_compensator",
                                        level, message, values, self.frame_id)
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(WrenchCompensator, args)


if __name__ == "__main__":
    raise SystemExit(main())
