"""How a node process runs (spas_node.runtime.run_node): what it does before it spins."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_NODE = textwrap.dedent("""
    import gc
    import rclpy
    from rclpy.node import Node
    from spas_node.runtime import run_node

    class Probe(Node):
        def __init__(self):
            super().__init__("gc_probe")
            self.create_timer(0.01, self.once)

        def once(self):  # the first callback
            print(f"frozen {gc.get_freeze_count()}", flush=True)
            self.context.try_shutdown()

    raise SystemExit(run_node(Probe, name="gc_probe"))
""")


def test_a_node_process_freezes_its_start_up_objects_before_it_spins():
    """The first full collection of a run must not traverse the ~10^5 objects of the imports
    and the construction (45-210 ms per node process in a realtime run, beyond the safety
    monitor's 165 ms liveness window): run_node freezes them before the first callback."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}  # the session's ROS_DOMAIN_ID (conftest)
    out = subprocess.run([sys.executable, "-c", _NODE], env=env, capture_output=True,
                         text=True, timeout=60, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    line = next(x for x in out.stdout.splitlines() if x.startswith("frozen"))
    frozen = int(line.split()[1])
    assert frozen > 10_000  # rclpy, numpy and the node itself: all in the permanent generation
