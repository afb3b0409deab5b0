"""PyBullet simulation of the two-arm single-port platform, and the `sim_bridge` node."""
