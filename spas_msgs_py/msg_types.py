"""Message classes of the contract's type names (`spas_msgs_py.topics`): standard ROS 2 types only,
so `ros2 topic` works on any Jazzy install.

`message_class("geometry_msgs/msg/WrenchStamped")` is `geometry_msgs.msg.WrenchStamped`;
`topic_class(name)` is the class of a topic of the table, for any arm index.
"""

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import (
    PointStamped,
    PoseStamped,
    PoseWithCovarianceStamped,
    Vector3Stamped,
    WrenchStamped,
)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Joy
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from spas_msgs_py import topics

_CLASSES = {
    topics.JOINT_STATE_TYPE: JointState,
    topics.WRENCH_TYPE: WrenchStamped,
    topics.FLOAT64_TYPE: Float64,
    topics.POINT_TYPE: PointStamped,
    topics.VECTOR_TYPE: Vector3Stamped,
    topics.POSE_TYPE: PoseStamped,
    topics.POSE_COVARIANCE_TYPE: PoseWithCovarianceStamped,
    topics.TRAJECTORY_TYPE: MultiDOFJointTrajectory,
    topics.CLOCK_TYPE: Clock,
    topics.DIAGNOSTICS_TYPE: DiagnosticArray,
    topics.BOOL_TYPE: Bool,
    topics.JOY_TYPE: Joy,
    topics.TRIGGER_TYPE: Trigger,
    topics.MARKER_ARRAY_TYPE: MarkerArray,
    "builtin_interfaces/msg/Time": Time,
    "builtin_interfaces/msg/Duration": Duration,
}


def message_class(type_name: str) -> type:
    """The class of a contract type name ("pkg/msg/Type" or "pkg/srv/Type")."""
    try:
        return _CLASSES[type_name]
    except KeyError:
        raise ValueError(f"type_name: {type_name!r} is not a spas contract type") from None


def topic_class(name: str) -> type:
    """The message class of a spas topic (absolute name, any arm index)."""
    spec = topics.find_topic(name)
    if spec is None:
        raise ValueError(f"topic: {name!r} is not a spas topic")
    return _CLASSES[spec.type]


def type_name(cls: type) -> str:
    """"pkg/msg/Type" of a message class (what rosbag2 and `ros2 topic` print)."""
    package, kind, _module = cls.__module__.split(".")
    return f"{package}/{kind}/{cls.__name__}"


__all__ = ["message_class", "topic_class", "type_name"]
