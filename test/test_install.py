"""The package installs both ways: `colcon build` as on a ROS 2 Jazzy machine,
and `pip install .` into a clean virtualenv. Both are built from a copy of the source tree."""

import os
import shutil
import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "runs", "__pycache__",
                              "*.egg-info", ".pytest_cache", ".ruff_cache")


def console_scripts():
    return sorted(ep.name for ep in distribution("spas").entry_points
                  if ep.group == "console_scripts")


def shipped_config():
    return sorted(p.relative_to(ROOT / "config") for p in (ROOT / "config").rglob("*")
                  if p.is_file())


def shipped_urdf():
    """The robot models of the description layer (spas_description/urdf)."""
    names = sorted(p.name for p in (ROOT / "spas_description" / "urdf").glob("*.urdf"))
    assert names, "no URDF in spas_description/urdf"
    return names


@pytest.fixture
def source_copy(tmp_path):
    src = tmp_path / "ws" / "src" / "spas"
    shutil.copytree(ROOT, src, ignore=SKIP)
    return src


@pytest.mark.slow
def test_colcon_build_installs_executables_and_share(source_copy):
    ws = source_copy.parent.parent
    colcon = Path(sys.executable).parent / "colcon"
    env = dict(os.environ, COLCON_LOG_PATH=str(ws / "log"))
    result = subprocess.run([str(colcon), "build", "--event-handlers", "console_direct-"],
                            cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    lib = ws / "install" / "spas" / "lib" / "spas"
    share = ws / "install" / "spas" / "share" / "spas"
    for name in console_scripts():
        assert (lib / name).is_file(), f"{name} missing under install/spas/lib/spas"
    assert (share / "package.xml").is_file()
    for rel in shipped_config():
        assert (share / "config" / rel).is_file(), f"config/{rel} not installed"
    for name in shipped_urdf():
        assert (share / "urdf" / name).is_file(), f"urdf/{name} not installed under share"
        assert list((ws / "install" / "spas" / "lib").glob(
            f"python3*/site-packages/spas_description/urdf/{name}")), f"{name}: no package data"
    assert (ws / "install" / "share" / "ament_index" / "resource_index" / "packages" /
            "spas").exists() or (ws / "install" / "spas" / "share" / "ament_index" /
                                 "resource_index" / "packages" / "spas").exists()


@pytest.mark.slow
def test_pip_install_puts_scripts_on_path_and_share_files(source_copy, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet",
           "--disable-pip-version-check", "--no-deps", str(source_copy)]
    # --no-deps: the dependencies are requirements.txt's business; this checks what the package
    # itself installs (a PEP 517 build in isolation, as a user's `pip install .` does).
    result = subprocess.run(pip, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    for name in console_scripts():
        assert (venv / "bin" / name).is_file(), f"{name} not on PATH of the venv"
    share = venv / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "spas").is_file()
    assert (share / "spas" / "package.xml").is_file()
    for rel in shipped_config():
        assert (share / "spas" / "config" / rel).is_file(), f"share/spas/config/{rel} missing"
    for name in shipped_urdf():
        assert (share / "spas" / "urdf" / name).is_file(), f"share/spas/urdf/{name} missing"
    # paths.py needs nothing but the standard library: the installed copy finds the models
    found = subprocess.run([str(venv / "bin" / "python"), "-c", "from spas_msgs_py.paths "
                            "import urdf_path; print(urdf_path('arm1.urdf'))"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == share / "spas" / "urdf" / "arm1.urdf", found.stdout
