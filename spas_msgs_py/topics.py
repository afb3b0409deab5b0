"""Topic and service names of the spas graph (README "The graph"), with their types and QoS roles.

An arm is named by its 1-based index (`1`), its name (`"arm1"`) or its namespace (`"/arm1"`);
every per-arm function accepts any of the three. Arms run from 1 to N (two in the paper).

Two spellings of every per-arm topic:
- absolute, a function of the arm: `wrench(1) == "/arm1/ft_sensor/wrench"`; used by the
  un-namespaced nodes (sim_bridge, fulcrum_estimator, experiment, recorder) and by tools;
- relative, a constant: `WRENCH == "ft_sensor/wrench"`; used by a node started in the arm's
  namespace (`__ns:=/arm1`), which resolves it to the same absolute name.

Global names are constants with a leading slash (`FULCRUM_ESTIMATE`, `CLOCK`, ...). Simulator
ground truth lives under `/sim/` and is for analysis and tests only, never for the control stack.

`topic_table(n_arms)` lists every topic (name, ROS type name, QoS role, meaning) so tools
(spas-topic, the recorder) can list and subscribe without knowing the graph; `find_topic(name)`
looks one up for any arm count. Type names are strings ("geometry_msgs/msg/WrenchStamped", the
form rosbag2 and `ros2 topic` use); `spas_msgs_py.msg_types.message_class` turns one into the
class. The QoS roles are resolved to profiles by `spas_msgs_py.qos.profile_for(role, mode)`.

How values without a standard stamped type travel (tissue state and observation, fusion case,
true contact) is described in `spas_msgs_py.convert`.

Pure Python: importable without ROS (analysis reads bags by these names).
"""

import re
from typing import NamedTuple

# QoS roles (the third column of the table; qos.py maps them to profiles).
ROLE_SENSOR = "sensor"  # periodic streams: only the latest sample matters in realtime mode
ROLE_COMMAND = "command"  # commands and goals: must not be lost
ROLE_STATUS = "status"  # /diagnostics: reliable, not latched
ROLE_LATCHED = "latched"  # /estop: the last value reaches late joiners
ROLES = (ROLE_SENSOR, ROLE_COMMAND, ROLE_STATUS, ROLE_LATCHED)

_ARM_NAME = re.compile(r"^/?arm([1-9][0-9]*)$")


def arm_index(arm: "int | str") -> int:
    """The arm's 1-based index from `1`, `"arm1"` or `"/arm1"`."""
    if isinstance(arm, str):
        match = _ARM_NAME.match(arm)
        if match is None:
            raise ValueError(f"arm: expected 'armN' or '/armN' with N >= 1, got {arm!r}")
        return int(match.group(1))
    if isinstance(arm, bool) or not hasattr(arm, "__index__"):
        raise ValueError(f"arm: expected a 1-based index or 'armN', got {arm!r}")
    index = arm.__index__()
    if index < 1:
        raise ValueError(f"arm: indices are 1-based, got {index}")
    return index


def arm_name(arm: "int | str") -> str:
    """`"arm1"`: the arm's name, the prefix of its frames and joints."""
    return f"arm{arm_index(arm)}"


def arm_namespace(arm: "int | str") -> str:
    """`"/arm1"`: the namespace of the arm's nodes and topics."""
    return f"/arm{arm_index(arm)}"


# Relative names, as a node in the arm's namespace writes them.
JOINT_STATES = "joint_states"
JOINT_COMMAND = "joint_command"
GRIPPER_COMMAND = "gripper/command"
WRENCH_RAW = "ft_sensor/wrench_raw"
WRENCH = "ft_sensor/wrench"
TISSUE_OBSERVATION = "tissue/observation"
TISSUE_STATE = "tissue/state"
FULCRUM_MEASUREMENT = "fulcrum/measurement"
TRAJECTORY_GOAL = "trajectory/goal"
TRAJECTORY_REFERENCE = "trajectory/reference"

# Global names.
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
ESTOP = "/estop"
ESTOP_RESET = "/estop/reset"  # service, std_srvs/srv/Trigger
FULCRUM_ESTIMATE = "/fulcrum/estimate"
FULCRUM_CASE = "/fulcrum/case"

# Simulator ground truth.
SIM_NAMESPACE = "/sim"
SIM_FULCRUM = "/sim/fulcrum"
SIM_ABDOMINAL_FORCE = "abdominal_force"  # relative to /sim/armN
SIM_TIP_CONTACT = "tip_contact"
SIM_TIP_FORCE = "tip_force"
SIM_APPLIED_COMMAND = "applied_command"  # relative to /sim/armN
SIM_CHANNEL_PIVOT = "channel_pivot"  # the simulator effects' truth (docs/SIMULATOR.md)
SIM_FRICTION = "friction"
SIM_SENSOR_BIAS = "sensor_bias"
SIM_FAULT_FULCRUM_OFFSET = "/sim/fault/fulcrum_offset"  # fault injection: the patient moves
SIM_START = "/sim/start"  # the launcher says the graph has matched: sample 0 goes, the clock runs
MARKERS = "/spas/markers"  # the visualizer's 3D scene (docs/visualization.md)


def joint_states(arm: "int | str") -> str:
    """`/armN/joint_states`: arm joints + gripper joint, measured (sim_bridge)."""
    return f"{arm_namespace(arm)}/{JOINT_STATES}"


def joint_command(arm: "int | str") -> str:
    """`/armN/joint_command`: joint velocity command, rad/s (force_position_controller)."""
    return f"{arm_namespace(arm)}/{JOINT_COMMAND}"


def gripper_command(arm: "int | str") -> str:
    """`/armN/gripper/command`: 0 open ... 1 closed (experiment)."""
    return f"{arm_namespace(arm)}/{GRIPPER_COMMAND}"


def wrench_raw(arm: "int | str") -> str:
    """`/armN/ft_sensor/wrench_raw`: F/T reading with bias and gravity (sim_bridge)."""
    return f"{arm_namespace(arm)}/{WRENCH_RAW}"


def wrench(arm: "int | str") -> str:
    """`/armN/ft_sensor/wrench`: bias- and gravity-compensated wrench (wrench_compensator)."""
    return f"{arm_namespace(arm)}/{WRENCH}"


def tissue_observation(arm: "int | str") -> str:
    """`/armN/tissue/observation`: Table II symbol of the sample (tissue_detector)."""
    return f"{arm_namespace(arm)}/{TISSUE_OBSERVATION}"


def tissue_state(arm: "int | str") -> str:
    """`/armN/tissue/state`: Table I state, posteriors, contact flag (tissue_detector)."""
    return f"{arm_namespace(arm)}/{TISSUE_STATE}"


def fulcrum_measurement(arm: "int | str") -> str:
    """`/armN/fulcrum/measurement`: this arm's fulcrum point, eqs. (3)-(4) (fulcrum_estimator)."""
    return f"{arm_namespace(arm)}/{FULCRUM_MEASUREMENT}"


def trajectory_goal(arm: "int | str") -> str:
    """`/armN/trajectory/goal`: target tip poses relative to the fulcrum (experiment)."""
    return f"{arm_namespace(arm)}/{TRAJECTORY_GOAL}"


def trajectory_reference(arm: "int | str") -> str:
    """`/armN/trajectory/reference`: this cycle's tip pose reference (trajectory_generator)."""
    return f"{arm_namespace(arm)}/{TRAJECTORY_REFERENCE}"


def sim_arm_namespace(arm: "int | str") -> str:
    """`/sim/armN`: the namespace of the arm's ground truth."""
    return f"{SIM_NAMESPACE}/{arm_name(arm)}"


def sim_abdominal_force(arm: "int | str") -> str:
    """`/sim/armN/abdominal_force`: force the port exerts ON the instrument, N, `world`."""
    return f"{sim_arm_namespace(arm)}/{SIM_ABDOMINAL_FORCE}"


def sim_tip_contact(arm: "int | str") -> str:
    """`/sim/armN/tip_contact`: true tip-tissue contact flag."""
    return f"{sim_arm_namespace(arm)}/{SIM_TIP_CONTACT}"


def sim_tip_force(arm: "int | str") -> str:
    """`/sim/armN/tip_force`: force the tissue exerts ON the tip, N, `world`."""
    return f"{sim_arm_namespace(arm)}/{SIM_TIP_FORCE}"


def sim_applied_command(arm: "int | str") -> str:
    """`/sim/armN/applied_command`: the joint velocities the physics applies in the cycle that
    starts at the stamp (after the bridge's watchdog and protective stop), rad/s."""
    return f"{sim_arm_namespace(arm)}/{SIM_APPLIED_COMMAND}"


# Teleoperation (spas_control/nodes/teleoperation.py). A master N is the haptic device that
# drives arm N; its topics follow the common haptic-device drivers: the stylus pose in the
# device's own base frame in, a force command in that frame out.
TIP_WRENCH_ESTIMATE = "tip/wrench_estimate"  # relative to /armN
MASTER_POSE = "pose"  # relative to /masterN
MASTER_CLUTCH = "clutch"
MASTER_BUTTONS = "buttons"
MASTER_FORCE_COMMAND = "force_command"


def tip_wrench_estimate(arm: "int | str") -> str:
    """`/armN/tip/wrench_estimate`: the tissue's force on the tip, N, `armN_tip` (teleoperation)."""
    return f"{arm_namespace(arm)}/{TIP_WRENCH_ESTIMATE}"


def master_namespace(master: "int | str") -> str:
    """`/masterN`: the namespace of master device N (the one that drives arm N)."""
    index = arm_index(master.replace("master", "arm") if isinstance(master, str) else master)
    return f"/master{index}"


def master_pose(master: "int | str") -> str:
    """`/masterN/pose`: the stylus pose in the device's base frame, m (the device driver)."""
    return f"{master_namespace(master)}/{MASTER_POSE}"


def master_clutch(master: "int | str") -> str:
    """`/masterN/clutch`: true while the clutch (pedal or button) is closed."""
    return f"{master_namespace(master)}/{MASTER_CLUTCH}"


def master_buttons(master: "int | str") -> str:
    """`/masterN/buttons`: the device's buttons, stamped (the clutch is one of them)."""
    return f"{master_namespace(master)}/{MASTER_BUTTONS}"


def master_force_command(master: "int | str") -> str:
    """`/masterN/force_command`: the force to render on the stylus, N, device base frame."""
    return f"{master_namespace(master)}/{MASTER_FORCE_COMMAND}"
def sim_channel_pivot(arm: "int | str") -> str:
    """`/sim/armN/channel_pivot`: centre of the arm's port channel, the point its shaft truly
    pivots about, m, `world` (published with the port body of docs/SIMULATOR.md on)."""
    return f"{sim_arm_namespace(arm)}/{SIM_CHANNEL_PIVOT}"


def sim_friction(arm: "int | str") -> str:
    """`/sim/armN/friction`: the channel's friction ON the instrument, N and N*m, `world`
    (published with trocar friction on)."""
    return f"{sim_arm_namespace(arm)}/{SIM_FRICTION}"


def sim_sensor_bias(arm: "int | str") -> str:
    """`/sim/armN/sensor_bias`: the F/T sensor's true bias (static + drift), N and N*m,
    `armN_ft_sensor` (published with bias drift on)."""
    return f"{sim_arm_namespace(arm)}/{SIM_SENSOR_BIAS}"


class TopicSpec(NamedTuple):
    """One row of the topic table."""

    name: str  # absolute topic name
    type: str  # ROS type name, "pkg/msg/Type"
    role: str  # QoS role, one of ROLES
    description: str


JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"
FLOAT64_TYPE = "std_msgs/msg/Float64"
POINT_TYPE = "geometry_msgs/msg/PointStamped"
VECTOR_TYPE = "geometry_msgs/msg/Vector3Stamped"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
POSE_COVARIANCE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
TRAJECTORY_TYPE = "trajectory_msgs/msg/MultiDOFJointTrajectory"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
BOOL_TYPE = "std_msgs/msg/Bool"
TRIGGER_TYPE = "std_srvs/srv/Trigger"
JOY_TYPE = "sensor_msgs/msg/Joy"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"

RECEIPT_STAMP_TYPES = frozenset({TRAJECTORY_TYPE})
"""Types whose zero header stamp means "on receipt" (a goal: "start on receipt", as in
trajectory_msgs); every other stamped type's stamp is the sample's, zero included (sample 0)."""

# Per-arm rows: (name function, type, role, description).
_PER_ARM = (
    (joint_states, JOINT_STATE_TYPE, ROLE_SENSOR, "joint positions rad, velocities rad/s, "
     "efforts N*m of the arm joints and the gripper joint"),
    (joint_command, JOINT_STATE_TYPE, ROLE_COMMAND, "arm joint velocity command, rad/s "
     "(velocity field; position and effort are zeros)"),
    (gripper_command, FLOAT64_TYPE, ROLE_COMMAND, "gripper command, 0 open ... 1 closed"),
    (wrench_raw, WRENCH_TYPE, ROLE_SENSOR, "raw F/T reading, N and N*m, armN_ft_sensor"),
    (wrench, WRENCH_TYPE, ROLE_SENSOR, "compensated F/T wrench (external wrench on the "
     "instrument), N and N*m, armN_ft_sensor"),
    (tissue_observation, JOINT_STATE_TYPE, ROLE_SENSOR, "Table II observation symbol, one-hot"),
    (tissue_state, JOINT_STATE_TYPE, ROLE_SENSOR, "Table I state: posteriors, decoded state, "
     "contact flag"),
    (fulcrum_measurement, POINT_TYPE, ROLE_SENSOR, "this arm's fulcrum point, eqs. (3)-(4), "
     "m, world"),
    (trajectory_goal, TRAJECTORY_TYPE, ROLE_COMMAND, "target tip poses relative to the "
     "fulcrum frame, with time_from_start"),
    (trajectory_reference, POSE_TYPE, ROLE_SENSOR, "tip pose reference of the cycle, fulcrum "
     "frame"),
    (sim_abdominal_force, VECTOR_TYPE, ROLE_SENSOR, "ground truth: force of the port on the "
     "instrument, N, world"),
    (sim_tip_contact, JOINT_STATE_TYPE, ROLE_SENSOR, "ground truth: tip-tissue contact flag"),
    (sim_tip_force, VECTOR_TYPE, ROLE_SENSOR, "ground truth: force of the tissue on the tip, "
     "N, world"),
    # a command record, reliable in both modes (ROLE_COMMAND): the fault matrix judges every
    # stop from it, and a best-effort depth-1 stream could lose the very cycles an arm stopped in
    (sim_applied_command, JOINT_STATE_TYPE, ROLE_COMMAND, "ground truth: joint velocities the "
     "physics applies from this sample on (after watchdog and protective stop), rad/s"),
    # the simulator effects' truth, published only while the effect is on (docs/SIMULATOR.md)
    (sim_channel_pivot, POINT_TYPE, ROLE_SENSOR, "ground truth: centre of the arm's port "
     "channel (its true pivot), m, world"),
    (sim_friction, WRENCH_TYPE, ROLE_SENSOR, "ground truth: trocar friction on the "
     "instrument, N and N*m, world"),
    (sim_sensor_bias, WRENCH_TYPE, ROLE_SENSOR, "ground truth: F/T bias with its drift, "
     "N and N*m, armN_ft_sensor"),
)

_GLOBAL = (
    TopicSpec(CLOCK, CLOCK_TYPE, ROLE_SENSOR, "simulated time, published by sim_bridge"),
    TopicSpec(DIAGNOSTICS, DIAGNOSTICS_TYPE, ROLE_STATUS, "node status, rejected inputs"),
    TopicSpec(ESTOP, BOOL_TYPE, ROLE_LATCHED, "protective stop, latched (transient-local)"),
    TopicSpec(FULCRUM_ESTIMATE, POSE_COVARIANCE_TYPE, ROLE_SENSOR, "fused fulcrum estimate, "
              "eqs. (6)-(7), m and m^2, world"),
    TopicSpec(FULCRUM_CASE, JOINT_STATE_TYPE, ROLE_SENSOR, "Fig. 3 case of the update, "
              "one-hot, and the arms used"),
    TopicSpec(SIM_FULCRUM, POINT_TYPE, ROLE_SENSOR, "ground truth: fulcrum point, m, world"),
    TopicSpec(SIM_FAULT_FULCRUM_OFFSET, POINT_TYPE, ROLE_COMMAND, "fault injection only: move "
              "the true fulcrum by this offset, m, world (the patient moves; fault_injector)"),
    TopicSpec(SIM_START, BOOL_TYPE, ROLE_LATCHED, "start: the launcher tells the bridge that "
              "the graph has matched, so sample 0 may go and simulated time start"),
)

# reliable (ROLE_STATUS), so the default subscriptions of RViz and Foxglove match it in realtime
VISUALIZER_TOPICS = (TopicSpec(MARKERS, MARKER_ARRAY_TYPE, ROLE_STATUS, "the run's 3D scene "
                               "for Foxglove / RViz (visualizer), world; docs/visualization.md"),)
"""The visualizer's output: part of `topic_table` only when asked (`visualizer=True`), as the
visualizer runs only when a scenario turns it on (`visualizer.enabled`)."""

#: Services of the graph: (name, ROS type name, meaning).
SERVICES = ((ESTOP_RESET, TRIGGER_TYPE, "clear the protective stop once its cause is gone"),)


_TELEOP_PER_ARM = (
    (tip_wrench_estimate, WRENCH_TYPE, ROLE_SENSOR, "estimated force of the tissue on the tip "
     "(the wall's force at the fulcrum separated out), N, armN_tip; torque zero"),
    (master_pose, POSE_TYPE, ROLE_SENSOR, "master stylus pose, m, the device's base frame"),
    (master_clutch, BOOL_TYPE, ROLE_COMMAND, "master clutch, true while closed"),
    (master_buttons, JOY_TYPE, ROLE_COMMAND, "master buttons, stamped (clutch = one of them)"),
    (master_force_command, WRENCH_TYPE, ROLE_COMMAND, "force feedback to render on the stylus, "
     "N, the device's base frame; torque zero"),
)


def teleop_topic_table(arms=(1, 2)) -> tuple[TopicSpec, ...]:
    """The teleoperation topics of the teleoperated arms (each arm N driven by master N), arm by
    arm; an int n means arms 1..n. Part of `topic_table` only for the arms a run teleoperates:
    a graph without teleoperation has none of them."""
    if isinstance(arms, int) and not isinstance(arms, bool):
        if arms < 1:
            raise ValueError(f"arms: expected an integer >= 1, got {arms!r}")
        arms = range(1, arms + 1)
    indices = [arm_index(a) for a in arms]
    return tuple(TopicSpec(name(arm), type_, role, text) for arm in indices
                 for name, type_, role, text in _TELEOP_PER_ARM)


def topic_table(n_arms: int = 2, teleop_arms=(), visualizer: bool = False
                ) -> tuple[TopicSpec, ...]:
    """Every topic of a graph with `n_arms` arms: global ones first, then arm by arm, then the
    teleoperation topics of `teleop_arms` (none by default: `teleop_topic_table`), then with
    `visualizer` its `/spas/markers`."""
    if isinstance(n_arms, bool) or not isinstance(n_arms, int) or n_arms < 1:
        raise ValueError(f"n_arms: expected an integer >= 1, got {n_arms!r}")
    rows = list(_GLOBAL)
    for arm in range(1, n_arms + 1):
        rows.extend(TopicSpec(name(arm), type_, role, text) for name, type_, role, text in _PER_ARM)
    outside = [a for a in teleop_arms if not 1 <= arm_index(a) <= n_arms]
    if outside:
        raise ValueError(f"teleop_arms: {outside} not among the arms 1..{n_arms}")
    rows.extend(teleop_topic_table(teleop_arms) if teleop_arms else ())
    rows.extend(VISUALIZER_TOPICS if visualizer else ())
    return tuple(rows)


#: The paper's graph: two arms.
TOPICS = topic_table(2)

_GLOBAL_BY_NAME = {spec.name: spec for spec in _GLOBAL + VISUALIZER_TOPICS}
_PER_ARM_NAME = re.compile(r"^/(sim/)?arm([1-9][0-9]*)/(.+)$")


def _split(name: str) -> "tuple[bool, int, str] | None":
    """("/sim/arm2/tip_force") -> (True, 2, "tip_force"); None if not a per-arm name."""
    match = _PER_ARM_NAME.match(name)
    if match is None:
        return None
    sim, index, suffix = match.groups()
    return bool(sim), int(index), suffix


def _key(name: str) -> "tuple[bool, str]":
    sim, _index, suffix = _split(name)
    return sim, suffix


_BY_SUFFIX = {_key(row[0](1)): row for row in _PER_ARM + _TELEOP_PER_ARM
              if row[0](1).startswith(("/arm", "/sim/arm"))}
_MASTER_NAME = re.compile(r"^/master([1-9][0-9]*)/(.+)$")
_BY_MASTER_SUFFIX = {row[0](1).split("/", 2)[2]: row for row in _TELEOP_PER_ARM
                     if row[0](1).startswith("/master")}


def find_topic(name: str) -> "TopicSpec | None":
    """The table row of an absolute topic name, for any arm index; None if not a spas topic."""
    spec = _GLOBAL_BY_NAME.get(name)
    if spec is not None:
        return spec
    parts = _split(name)
    if parts is None:
        master = _MASTER_NAME.match(name)
        row = None if master is None else _BY_MASTER_SUFFIX.get(master.group(2))
        if row is None:
            return None
        fn, type_, role, text = row
        return TopicSpec(fn(int(master.group(1))), type_, role, text)
    sim, index, suffix = parts
    row = _BY_SUFFIX.get((sim, suffix))
    if row is None:
        return None
    fn, type_, role, text = row
    return TopicSpec(fn(index), type_, role, text)

