"""visualizer (one node for all arms): the run's live 3D scene for Foxglove or RViz, a consumer
only. The scene is spas_control.visual_scene's; this node keeps the latest input of each topic
and serialises the primitives (spas_msgs_py.markers) at its own rate.

In (raw CDR, best effort, depth 1: latest-value caches that never hold a publisher back), per
arm N: `/armN/joint_states` (the trigger), `/armN/ft_sensor/wrench`, and when present
`/armN/tip/wrench_estimate` and `/armN/tissue/state`; `/fulcrum/estimate`, `/sim/fulcrum` (when
present; its first value places the tissue surface). Out: `/spas/markers`
(visualization_msgs/MarkerArray, `world`) once every arm's joint state of a sample t_k with
t_k on or past the next multiple of 1/`rate_hz` of simulated time is in: a DELETEALL stamped t_k,
then every marker (stable namespaces and ids, `lifetime_s`), each stamped with its input's
sample. Nothing is decoded between publications. A malformed input leaves its marker out,
counted and logged once per burst, with a /diagnostics entry.

Parameters: `arm_count`, `mode`, `rate_hz`, `lifetime_s`, `platform_file` and the fields of
visual_scene.SceneStyle (sizes, `force_scale_m_per_n`, `covariance_sigmas`, tissue);
config/visualizer.yaml, docs/visualization.md.
"""

from __future__ import annotations

from rclpy.node import Node

from spas_control.params import parameter_table
from spas_control.streams import StampSync
from spas_control.visual_scene import ArmInputs, SceneInputs, SceneStyle, VisualScene
from spas_description.platform import PLATFORM_FILE, load_description
from spas_msgs_py import cdr, convert, frames, qos, topics
from spas_msgs_py.markers import NS_PER_S, marker_array_to_cdr
from spas_msgs_py.msg_types import message_class
from spas_node.runtime import BurstRejects, ConfigError, ParamSpec, declare_all, run_node

NODE_PARAMS = (
    ParamSpec("arm_count", 2, "number of arms (/arm1 ... /armN)", min=1, max=64),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of /spas/markers as the run's (lockstep: "
              "transient local for a late recorder); inputs are best effort in both",
              choices=qos.MODES),
    ParamSpec("rate_hz", 15.0, "publication rate of /spas/markers, per second of simulated "
              "time (the first sample on or past each multiple of the period)", min=0.1,
              max=1000.0, unit="Hz"),
    ParamSpec("lifetime_s", 0.5, "lifetime of every marker (a viewer drops the scene this long "
              "after the visualizer stopped); 0: forever", min=0.0, max=3600.0, unit="s"),
    PLATFORM_FILE,
)
PARAMS = NODE_PARAMS + parameter_table(SceneStyle())
LATEST = qos.SENSOR  # best effort, depth 1: matches every publisher, keeps only the newest


class Visualizer(BurstRejects, Node):
    def __init__(self, **kwargs):
        super().__init__("visualizer", **kwargs)
        p = declare_all(self, PARAMS)
        setups = load_description(p["platform_file"]).arms_up_to(
            p["arm_count"], f"parameter 'arm_count' = {p['arm_count']}", ConfigError)
        self.scene = VisualScene([(s.model, s.instrument.shaft_diameter_m) for s in setups],
                                 SceneStyle.from_mapping(p))
        self.arms = range(1, p["arm_count"] + 1)
        self.period_ns = round(NS_PER_S / p["rate_hz"])
        self.lifetime_s = p["lifetime_s"]
        self.next_due_ns = 0
        self.latest: dict = {}  # (topic kind, arm) -> the newest CDR bytes
        self.tissue_origin = None  # CDR of the first /sim/fulcrum
        self.sync = StampSync(tuple(self.arms), keep=4)  # every arm's joint state of a stamp
        self.published = 0
        self.init_rejects()
        self.pub = self.create_publisher(message_class(topics.MARKER_ARRAY_TYPE),
                                         topics.MARKERS, qos.profile_for(topics.ROLE_STATUS,
                                                                         p["mode"]))
        self.diag_pub = self.create_publisher(message_class(topics.DIAGNOSTICS_TYPE),
                                              topics.DIAGNOSTICS,
                                              qos.profile_for(topics.ROLE_STATUS, p["mode"]))
        js, wrench = message_class(topics.JOINT_STATE_TYPE), message_class(topics.WRENCH_TYPE)
        for arm in self.arms:
            self.create_subscription(js, topics.joint_states(arm),
                                     lambda data, a=arm: self.on_joint_state(a, data), LATEST,
                                     raw=True)
            for key, cls, name in (("wrench", wrench, topics.wrench(arm)),
                                   ("tip", wrench, topics.tip_wrench_estimate(arm)),
                                   ("tissue", js, topics.tissue_state(arm))):
                self._cache(cls, name, (key, arm))
        self._cache(message_class(topics.POSE_COVARIANCE_TYPE), topics.FULCRUM_ESTIMATE,
                    "estimate")
        self.create_subscription(message_class(topics.POINT_TYPE), topics.SIM_FULCRUM,
                                 self.on_true_fulcrum, LATEST, raw=True)

    def _cache(self, cls, name: str, key) -> None:
        latest = self.latest
        self.create_subscription(cls, name, lambda data: latest.__setitem__(key, data), LATEST,
                                 raw=True)

    def on_true_fulcrum(self, data: bytes) -> None:
        self.latest["true"] = data
        if self.tissue_origin is None:
            self.tissue_origin = data

    def on_joint_state(self, arm: int, data: bytes) -> None:
        self.latest[("joint_state", arm)] = data
        try:
            stamp = cdr.stamp_from_cdr(data, "joint_states")
        except ValueError as exc:
            return self.reject("joint_state", exc)
        if stamp < self.next_due_ns:
            return
        for m in self.sync.add(arm, stamp, data):
            if not m.repeat:
                self.publish_scene(m.stamp_ns, m.values)

    def _decode(self, cause: str, fn, data):
        if data is None:
            return None
        try:
            return fn(data)
        except ValueError as exc:
            return self.reject(cause, exc)

    def publish_scene(self, stamp_ns: int, joint_states: dict) -> None:
        self.next_due_ns = (stamp_ns // self.period_ns + 1) * self.period_ns
        latest, arms, rejected = self.latest, [], self.rejects.total
        for arm in self.arms:
            js = self._decode("joint_state", cdr.joint_state_from_cdr, joint_states[arm])
            names = frames.joint_names(arm)
            if js is not None and not set(names) <= set(js.names):
                js = self.reject("joint_state", f"arm {arm}: expected joints {names}")
            if js is None:
                arms.append(None)
                continue
            arms.append(ArmInputs(
                js.position[[js.names.index(n) for n in names]], js.stamp_ns,
                self._decode("wrench", cdr.wrench_from_cdr, latest.get(("wrench", arm))),
                self._decode("tip_wrench", cdr.wrench_from_cdr, latest.get(("tip", arm))),
                self._decode("tissue_state", cdr.tissue_state_from_cdr,
                             latest.get(("tissue", arm)))))
        inputs = SceneInputs(
            arms, self._decode("estimate", cdr.pose_with_covariance_from_cdr,
                               latest.get("estimate")),
            self._decode("true_fulcrum", cdr.point_from_cdr, latest.get("true")),
            self._decode("true_fulcrum", cdr.point_from_cdr, self.tissue_origin))
        self.pub.publish(marker_array_to_cdr(self.scene.primitives(inputs), stamp_ns,
                                             self.lifetime_s))
        self.published += 1
        if self.rejects.total == rejected:  # every input of this scene was read
            self.end_burst(stamp_ns)

    def report(self, level, message: str, stamp) -> None:
        values = {f"rejected {k}": str(v) for k, v in sorted(self.rejects.by_cause.items())}
        values.update(burst=str(self.rejects.run), published=str(self.published))
        entry = convert.DiagnosticEntry("visualizer", level, message, values)
        self.diag_pub.publish(convert.diagnostics_to_msg([entry], stamp))


def main(args=None) -> int:
    return run_node(Visualizer, args, name="visualizer")


if __name__ == "__main__":
    raise SystemExit(main())
