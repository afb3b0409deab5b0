"""The package installs as documented: data files resolvable, package.xml well-formed."""

import xml.etree.ElementTree as ET

from spas_msgs_py.paths import share_dir


def test_package_xml_declares_runtime_dependencies():
    root = ET.parse(share_dir() / "package.xml").getroot()
    assert root.get("format") == "3"
    deps = {e.text for e in root.iter("exec_depend")}
    for dep in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "trajectory_msgs",
                "diagnostic_msgs", "rosgraph_msgs", "std_srvs", "python3-numpy"):
        assert dep in deps, dep
    assert root.find("export/build_type").text == "ament_python"
