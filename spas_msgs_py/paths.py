"""Where the installed package's data (config/, urdf/) lives.

Order: the ament index (a colcon install or a sourced ROS 2 workspace), then the environment
prefix a `pip install .` writes `share/spas` to, then the source tree (editable install, tests).
"""

import sys
from pathlib import Path

PACKAGE = "spas"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def share_dir() -> Path:
    """The directory holding `package.xml`, `config/` and `urdf/` of this installation."""
    candidates = []
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            candidates.append(Path(get_package_share_directory(PACKAGE)))
        except (PackageNotFoundError, LookupError, ValueError, OSError):
            pass
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / "share" / PACKAGE)
    for share in candidates:
        if (share / "config").is_dir() and (share / "urdf").is_dir():
            return share
    return _SOURCE_ROOT


def config_path(*parts: str) -> Path:
    """Path of a file under `config/` (e.g. `config_path("experiments", "exp4.yaml")`)."""
    share = share_dir()
    return share / "config" / Path(*parts)


def urdf_path(name: str) -> Path:
    """Path of a robot model shipped with the package (e.g. `urdf_path("arm1.urdf")`)."""
    share = share_dir()
    path = share / "urdf" / name
    if path.exists():
        return path
    return _SOURCE_ROOT / "spas_description" / "urdf" / name


__all__ = ["share_dir", "config_path", "urdf_path", "PACKAGE"]
