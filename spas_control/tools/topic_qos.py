"""The QoS `spas-topic echo` subscribes and `pub` publishes with: the contract's profile for a spas
topic in the graph's mode, else a profile that matches the graph's endpoints (transient local
for a latched topic such as /estop), then the `--qos-*` overrides.
"""

from __future__ import annotations


def _copy_profile(profile):
    from rclpy.qos import QoSProfile

    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=profile.reliability, durability=profile.durability,
                      deadline=profile.deadline, lifespan=profile.lifespan,
                      liveliness=profile.liveliness,
                      liveliness_lease_duration=profile.liveliness_lease_duration)


def _apply_overrides(profile, args):
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSReliabilityPolicy

    if args.qos_reliability is not None:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability is not None:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_history is not None:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_depth is not None:
        profile.depth = args.qos_depth
    return profile


def _preset(name: str):
    from rclpy.qos import QoSPresetProfiles

    return _copy_profile(QoSPresetProfiles.get_from_short_key(name))


def subscribe_qos(node, topic: str, args):
    """ros2 echo's choice: the preset (sensor_data), reliable only if every publisher is,
    transient local only if every publisher is; explicit --qos-* options win."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

    profile = _preset(args.qos_profile)
    if any(v is not None for v in (args.qos_reliability, args.qos_durability, args.qos_depth,
                                   args.qos_history)):
        return _apply_overrides(profile, args)
    pubs = node.get_publishers_info_by_topic(topic)
    if not pubs:  # none yet: a latched contract topic (/estop) still gets its last value
        from spas_msgs_py import topics

        spec = topics.find_topic(topic)
        if spec is not None and spec.role == topics.ROLE_LATCHED:
            profile.reliability = QoSReliabilityPolicy.RELIABLE
            profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    if pubs:
        profile.reliability = (QoSReliabilityPolicy.RELIABLE if all(
            p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for p in pubs)
            else QoSReliabilityPolicy.BEST_EFFORT)
        profile.durability = (QoSDurabilityPolicy.TRANSIENT_LOCAL if all(
            p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            else QoSDurabilityPolicy.VOLATILE)
    return profile


def publish_qos(node, topic: str, args):
    """The preset (default: reliable, volatile, depth 10) with the --qos-* options; without
    --qos-durability, transient local when a subscription on the graph asks for it (/estop)."""
    from rclpy.qos import QoSDurabilityPolicy

    profile = _apply_overrides(_preset(args.qos_profile), args)
    if args.qos_durability is None and any(
            s.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
            for s in node.get_subscriptions_info_by_topic(topic)):
        profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    return profile
