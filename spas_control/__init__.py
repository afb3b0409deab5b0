"""spas control: pure algorithms (numpy in, numpy out, no rclpy) and, under `nodes/`, the thin
rclpy adapters that put them on the graph."""
