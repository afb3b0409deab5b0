"""spas: one ament_python package, installable with `pip install .` or `colcon build`."""

import os

from setuptools import find_packages, setup

PACKAGE = "spas"

# Node executables carry the node's name (docs/ARCHITECTURE.md); tools are spas-*.
# Only what exists is listed: an entry point is added with its module.
NODES = {
    "sim_bridge": "spas_sim.bridge_node:main",
    "wrench_compensator": "spas_control.nodes.wrench_compensator:main",
    "trajectory_generator": "spas_control.nodes.trajectory_generator:main",
    "fulcrum_estimator": "spas_control.nodes.fulcrum_estimator:main",
    "force_position_controller": "spas_control.nodes.force_position_controller:main",
    "experiment": "spas_control.nodes.experiment:main",
    "recorder": "spas_control.nodes.recorder:main",
    "tissue_detector": "spas_control.nodes.tissue_detector:main",
    "safety_monitor": "spas_control.nodes.safety_monitor:main",
    "fault_injector": "spas_control.nodes.fault_injector:main",
    "teleoperation": "spas_control.nodes.teleoperation:main",
    "visualizer": "spas_control.nodes.visualizer:main",
}
TOOLS = {
    "spas-calibrate-ft": "spas_control.tools.calibrate_ft:main",
    "spas-tune-kalman": "spas_control.tools.tune_kalman:main",
    "spas-launch": "spas_control.launch.cli:main",
    "spas-analyze": "spas_control.tools.analyze:main",
    "spas-topic": "spas_control.tools.topic:main",
    "spas-train-hmm": "spas_control.tools.train_hmm:main",
    "spas-replay": "spas_control.tools.replay:main",
    "spas-fault-matrix": "spas_control.tools.fault_matrix:main",
    "spas-estop": "spas_control.tools.estop:main",
    "spas-tissue-dataset": "spas_control.tools.tissue_dataset:main",
    "spas-teleop": "spas_control.tools.teleop:main",
    "spas-sweep": "spas_control.tools.sweep:main",
    "spas-tune": "spas_control.tools.tune:main",
}


def tree(src, dst):
    """data_files entries that install directory `src` under share/spas/`dst`, keeping layout."""
    entries = []
    for root, _dirs, files in os.walk(src):
        files = [os.path.join(root, f) for f in files if not f.endswith((".pyc", ".py"))]
        if files:
            rel = os.path.relpath(root, src)
            entries.append((os.path.normpath(os.path.join("share", PACKAGE, dst, rel)), files))
    return entries


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["spas_msgs_py*", "spas_node*", "spas_description*",
                                    "spas_control*", "spas_sim*"]),
    package_data={"spas_description": ["urdf/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        *tree("config", "config"),
        *tree("spas_description/urdf", "urdf"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="spas developers",
    maintainer_email="spas@example.org",
    description="SPAS robot control: tissue HMM, Kalman fulcrum fusion, force-position control",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in {**NODES, **TOOLS}.items()],
    },
)
