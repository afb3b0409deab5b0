"""The spas graph contract: topic names, message types, QoS profiles, frame ids, enums and
conversions between ROS messages and numpy. No node logic lives here.

- `topics`: topic and service names as functions of the arm, the topic table (name, type, role).
- `msg_types`: the message class of each contract type name (standard ROS 2 types only).
- `qos`: SENSOR / COMMAND / LOCKSTEP / LATCHED profiles and `profile_for(role, mode)`.
- `frames`: frame ids and joint names.
- `enums`: Table I states, Table II observations, Fig. 3 fusion cases, diagnostic levels.
- `convert`: messages <-> numpy, validated both ways; documents how the values with no standard
  stamped type (tissue state and observation, fusion case, true contact) are carried.
- `paths`: where the installed package's config and robot models live.

`topics`, `frames` and `enums` are pure Python (importable without ROS, e.g. by the algorithms and
the bag analysis); `qos`, `msg_types` and `convert` import the ROS message packages (and `qos`
rclpy.qos), so import the submodule you need: this package imports none of them itself.
"""
