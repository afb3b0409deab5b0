"""One module per rclpy node: parameters, subscriptions, publishing. No math."""
