"""The package installs as documented: data files resolvable, package.xml well-formed."""

import xml.etree.ElementTree as ET
from pathlib import Path

from spas_msgs_py.paths import share_dir, urdf_path

ROOT = Path(__file__).resolve().parent.parent


def test_package_xml_declares_runtime_dependencies():
    root = ET.parse(share_dir() / "package.xml").getroot()
    assert root.get("format") == "3"
    deps = {e.text for e in root.iter("exec_depend")}
    for dep in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "trajectory_msgs",
                "diagnostic_msgs", "rosgraph_msgs", "std_srvs", "python3-numpy"):
        assert dep in deps, dep
    assert root.find("export/build_type").text == "ament_python"


def test_urdf_path_finds_the_description_models():
    """The arm models live in the description layer (spas_description/urdf) and are what
    urdf_path resolves, in an editable install or an installed share/spas/urdf alike."""
    for n in (1, 2):
        shipped = ROOT / "spas_description" / "urdf" / f"arm{n}.urdf"
        assert urdf_path(f"arm{n}.urdf").read_text() == shipped.read_text()
    assert not (ROOT / "spas_sim" / "urdf").exists()
