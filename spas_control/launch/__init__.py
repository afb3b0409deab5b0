"""The launcher: scenario files, per-node parameters, process supervision and the composed run.

- `scenario` (`load_scenario`): read a scenario YAML (config/experiments/*.yaml), apply
  `--set key=value` overrides, validate everything; its pieces: `schema`, `scenario_file`,
  `coerce`, `scenario_checks`; the node table `node_table`, the key → parameter table `routes`,
  the derived prior `prior`, each node's parameters `node_params` and their files `params_files`
  (docs/launcher.md).
- `supervisor`: every node as its own process, as `ros2 launch` would run them.
- `compose`: every node in one process on the EventsExecutor; `run_scenario()` is the Python API.
- `cli`: `spas-launch`.

Importing this package does not import rclpy (the scenario layer is usable without ROS).
"""

from spas_control.launch.scenario import Scenario, load_scenario
from spas_control.launch.scenario_file import parse_set
from spas_control.launch.schema import ScenarioError

__all__ = ["Scenario", "ScenarioError", "load_scenario", "parse_set", "run_scenario"]


def run_scenario(*args, **kwargs):
    """`spas_control.launch.compose.run_scenario` (imported on use: it needs rclpy)."""
    from spas_control.launch.compose import run_scenario as run

    return run(*args, **kwargs)
