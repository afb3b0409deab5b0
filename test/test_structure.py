"""The layers' dependency rules (docs/ARCHITECTURE.md "Layers"), read from the imports of every
module (ast: module-level and function-level imports alike), and the control stack without
PyBullet: in a Python where `import pybullet` fails, a scenario validates and every control node
(all but sim_bridge) comes up with its default parameters; the wrench compensator answers a
hand-made sample.

Dynamic imports (`importlib.import_module` of a node's module by the launcher) are not imports
in this sense: the launcher is not under a rule here.
"""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("spas_msgs_py", "spas_node", "spas_description", "spas_control", "spas_sim")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_names(path: Path) -> set[str]:
    """Every module `path` imports anywhere in it: `import a.b` gives a.b; `from a import b`
    gives a and a.b (b may be a module); relative imports resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package[:len(package) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def modules(where: str, recursive: bool = True) -> list[Path]:
    top = ROOT / where
    found = top.rglob("*.py") if recursive else top.glob("*.py")
    return sorted(found)


def within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


# (who, modules, forbidden prefixes, why)
RULES = [
    ("algorithms", modules("spas_control", recursive=False),
     ("rclpy", "spas_node", "spas_sim", "pybullet", "spas_control.nodes", "spas_control.launch"),
     "numpy in, numpy out: no ROS, no simulator, no node or launcher code"),
    ("graph contract", modules("spas_msgs_py"),
     ("spas_control", "spas_sim", "spas_node", "spas_description", "pybullet"),
     "the contract is the bottom layer: every other layer may use it, it uses none"),
    ("node runtime", modules("spas_node"),
     ("spas_sim", "spas_description", "pybullet", "spas_control.nodes", "spas_control.launch"),
     "plumbing shared by the control nodes and the bridge: it knows neither"),
    ("description", modules("spas_description"),
     ("rclpy", "spas_node", "spas_sim", "pybullet", "spas_control.nodes", "spas_control.launch"),
     "the robot description is read by control and simulator alike"),
    ("nodes", modules("spas_control/nodes"), ("spas_sim", "pybullet"),
     "the control nodes run on a robot without the simulator"),
    ("analysis", modules("spas_control/analysis"), ("spas_sim", "pybullet"),
     "bags are analysed without the simulator"),
    ("simulator", modules("spas_sim"), ("spas_control.nodes", "spas_control.launch"),
     "the simulator uses the description and the algorithms' math, never the control nodes"),
]


@pytest.mark.parametrize("who, paths, forbidden, why", RULES, ids=[r[0] for r in RULES])
def test_layer_imports(who, paths, forbidden, why):
    assert paths, f"{who}: no modules found"
    broken = []
    for path in paths:
        bad = sorted(n for n in imported_names(path) if any(within(n, f) for f in forbidden))
        if bad:
            broken.append(f"{path.relative_to(ROOT)}: {', '.join(bad)}")
    assert not broken, f"{who} ({why}) import what they must not:\n" + "\n".join(broken)


def test_every_module_is_under_a_rule_or_known():
    """A new top-level package gets a rule (or is added here knowingly)."""
    tops = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}
    assert tops - {"bench"} == set(PACKAGES)


BLOCKED = textwrap.dedent('''
    import importlib, sys, time

    class Blocker:
        """`import pybullet` fails, as on a robot without the simulator."""
        def find_spec(self, name, path=None, target=None):
            if name == "pybullet" or name.startswith("pybullet."):
                raise ImportError("pybullet is blocked (test_structure)")
            return None

    sys.meta_path.insert(0, Blocker())
''')

NODES_UP = BLOCKED + textwrap.dedent('''
    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from spas_control.launch.node_params import node_parameters
    from spas_control.launch.scenario import load_scenario
    from spas_msgs_py import convert, frames, qos, topics
    from spas_msgs_py.msg_types import message_class
    from spas_msgs_py.paths import config_path

    scenario = load_scenario("exp4")  # validation: the scene keys, the start poses, the nodes
    node_parameters(scenario, run_dir=".", bag_dir=None)
    node_parameters(load_scenario("teleop_palpate"), run_dir=".", bag_dir=None)  # its scripts
    NODES = [  # (module, class, namespace, overrides: only what has no default)
        ("wrench_compensator", "WrenchCompensator", "/arm1", {}),
        ("tissue_detector", "TissueDetector", "/arm1", {}),
        ("fulcrum_estimator", "FulcrumEstimatorNode", "/", {}),
        ("trajectory_generator", "TrajectoryGenerator", "/arm1", {}),
        ("force_position_controller", "ForcePositionControllerNode", "/arm1", {}),
        ("teleoperation", "TeleoperationNode", "/arm2", {"arm": 2}),
        ("experiment", "Experiment", "/",
         {"plan_file": str(config_path("experiments", "exp4.yaml"))}),
        ("safety_monitor", "SafetyMonitor", "/", {}),
        ("fault_injector", "FaultInjector", "/", {}),
        ("recorder", "Recorder", "/", {}),
        ("visualizer", "Visualizer", "/", {}),
    ]
    context = rclpy.Context()
    rclpy.init(context=context)
    for module, cls, ns, overrides in NODES:
        make = getattr(importlib.import_module("spas_control.nodes." + module), cls)
        node = make(context=context, namespace=ns, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])
        print("up", node.get_fully_qualified_name())
        node.destroy_node()

    # A hand-made sample: joint_states + wrench_raw of arm 1 at t = 15 ms -> one wrench.
    from spas_control.nodes.wrench_compensator import WrenchCompensator
    from spas_description.platform import load_platform

    node = WrenchCompensator(context=context, namespace="/arm1")
    peer = Node("peer", context=context, namespace="/arm1")
    profile = qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE)
    wrench_type = message_class(topics.WRENCH_TYPE)
    js_pub = peer.create_publisher(message_class(topics.JOINT_STATE_TYPE), topics.JOINT_STATES,
                                   profile)
    raw_pub = peer.create_publisher(wrench_type, topics.WRENCH_RAW, profile)
    got = []
    peer.create_subscription(wrench_type, topics.WRENCH, got.append, profile)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(peer)

    def spin_until(done, limit_s=20.0):
        end = time.monotonic() + limit_s  # a guard against a hang
        while not done() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        return done()

    assert spin_until(lambda: js_pub.get_subscription_count() > 0
                      and raw_pub.get_subscription_count() > 0
                      and node.pub.get_subscription_count() > 0), "no match"
    stamp = 15_000_000
    js = convert.joint_state_to_msg(frames.joint_names(1), stamp=stamp)
    js.position = [*map(float, load_platform().arms["arm1"].q_start), 0.0]
    js_pub.publish(js)
    raw_pub.publish(convert.wrench_to_msg(np.array([0.0, 0.0, -2.8, 0.0, 0.0, 0.0]),
                                          frames.ft_sensor_frame(1), stamp))
    assert spin_until(lambda: got), "no compensated wrench"
    out = convert.wrench_from_msg(got[0])  # refuses a non-finite value
    assert out.frame_id == frames.ft_sensor_frame(1) and out.stamp_ns == stamp, out
    print("answered", stamp)
    executor.shutdown()
    node.destroy_node()
    peer.destroy_node()
    rclpy.shutdown(context=context)
    assert "pybullet" not in sys.modules
    print("no pybullet")
''')


@pytest.mark.graph
def test_control_nodes_come_up_without_pybullet(tmp_path):
    result = subprocess.run([sys.executable, "-c", NODES_UP], cwd=tmp_path, capture_output=True,
                            text=True, timeout=240)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    for fqn in ("/arm1/wrench_compensator", "/arm1/tissue_detector", "/fulcrum_estimator",
                "/arm1/trajectory_generator", "/arm1/force_position_controller", "/experiment",
                "/safety_monitor", "/fault_injector", "/recorder", "/visualizer"):
        assert f"up {fqn}\n" in result.stdout, out
    assert "answered 15000000" in result.stdout and "no pybullet" in result.stdout, out


def test_blocker_blocks_pybullet():
    """The blocker is effective (so the test above proves something)."""
    code = BLOCKED + "\ntry:\n    import pybullet\nexcept ImportError:\n    print('blocked')\n"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.stdout.strip() == "blocked", result.stdout + result.stderr
