"""The spas graph contract: topic names, message types, QoS profiles, frame ids, enums and
conversions between ROS messages and numpy. No node logic lives here."""
