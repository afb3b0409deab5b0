"""The robot description: the two-arm platform of the paper's experiment (section V, Fig. 7) —
arm models, base placement {B1}, {B2} in `world` = {B0}, instruments, and the start
configuration. Read by the control nodes and the simulator alike; no PyBullet, no rclpy.

`config/platform.yaml` is the source of the numbers (or the file named by the environment
variable `SPAS_PLATFORM`: a platform of one's own, read by every node and tool of the run, since
they inherit the launcher's environment; `platform_file()`); `load_platform()` turns it into one
`ArmSetup` per arm (pinocchio `ArmModel` placed at its base, start joint angles, instrument's
nominal values). `paper_start_flange_poses()` gives the paper's start poses H1, H2 (eq. (1)
tuples), with H2 re-aimed at the fulcrum: the paper's H2 shaft misses F by 21 mm (6.4°), so the
platform keeps H2's position and roll and turns its z axis onto F (`geometry.aim_z_at`).
`platform_defaults()` gives the base poses and start joints of a scene whose fulcrum is moved
(`scenario.fulcrum`). The URDFs are `spas_description/urdf/` (`spas_description.make_urdf`
generates them); where the bases stand and what they reach: `spas_description.placement`.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from spas_control.geometry import (
    aim_z_at,
    pose_mm_zyz_to_transform,
    rotate_about_axis_through_point,
    transform,
    transform_to_pose_mm_zyz,
)
from spas_control.kinematics import ArmModel
from spas_control.params import ConfigError, ConfigurationError, ParamSpec
from spas_msgs_py.paths import config_path, urdf_path

CONFIG_NAME = "platform.yaml"
PLATFORM_ENV = "SPAS_PLATFORM"
"""Environment variable: path of a platform file to use instead of config/platform.yaml."""


@dataclass(frozen=True)
class Instrument:
    """Nominal values of everything distal to `armN_ft_joint` (as in the URDF)."""

    mass_kg: float
    com_m: np.ndarray  # COM in armN_ft_sensor
    shaft_diameter_m: float
    tip_distance_m: float  # sensor origin to armN_tip along the sensor z axis
    sensor_offset_m: float  # flange to sensor origin along the flange z axis
    gripper_closed_rad: float  # jaw angle of a closed gripper (command 1)


@dataclass
class ArmSetup:
    """One arm of the platform."""

    name: str  # "arm1"
    urdf_path: Path
    model: ArmModel  # placed at T_world_base
    T_world_base: np.ndarray  # 4x4, armN_base in world
    base_position_m: np.ndarray
    base_orientation_xyzw: np.ndarray  # unit quaternion (x, y, z, w), PyBullet's order
    instrument: Instrument
    paper_pose_mm_zyz: np.ndarray  # the paper's start pose of the flange (eq. 1)
    aim_at_fulcrum: bool
    q_start: np.ndarray  # (6,) rad, arm joints at the start pose


@dataclass
class Platform:
    fulcrum_m: np.ndarray  # the paper's F in world
    arms: dict  # name -> ArmSetup, in arm order
    source: Path  # the platform file it was read from

    def arm(self, arm, what: str, error=ConfigurationError) -> ArmSetup:
        """The setup of `arm` (number 1… or name "armN"). If the platform has no such arm:
        `error` (a ConfigurationError class) whose message starts with `what` (e.g.
        "parameter 'arm' = 3") and names the platform file."""
        return self._named([arm if isinstance(arm, str) else f"arm{arm}"], what, error)[0]

    def arms_up_to(self, count: int, what: str, error=ConfigurationError) -> list:
        """The setups of arms 1 … count (`error` as in `arm` if one is missing)."""
        return self._named([f"arm{n}" for n in range(1, int(count) + 1)], what, error)

    def _named(self, names, what: str, error) -> list:
        missing = [n for n in names if n not in self.arms]
        if missing:
            raise error(f"{what}: {self.source} has no {missing} (its arms: "
                        f"{list(self.arms)})")
        return [self.arms[n] for n in names]


def _finite(value, shape, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected {shape} finite numbers, got {value!r}")
    return a


def quaternion_xyzw_to_matrix(q_xyzw) -> np.ndarray:
    """3x3 rotation of a quaternion (x, y, z, w), normalised first."""
    import pinocchio as pin

    q = _finite(q_xyzw, (4,), "orientation_xyzw")
    n = np.linalg.norm(q)
    if n < 1e-9:
        raise ValueError(f"orientation_xyzw: zero quaternion {q_xyzw!r}")
    x, y, z, w = q / n
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


@lru_cache(maxsize=4)
def _read_config(path: str) -> dict:
    with open(path) as f:
        return yaml.safe_load(f)


def platform_file() -> Path:
    """The platform file in use: $SPAS_PLATFORM when set, else the package's
    config/platform.yaml."""
    env = os.environ.get(PLATFORM_ENV, "")
    return Path(env).expanduser().resolve() if env else config_path(CONFIG_NAME)


def _source(path=None) -> Path:
    """`path`, or the platform file in use."""
    return Path(path) if path is not None else platform_file()


def _config(path=None) -> dict:
    source = _source(path)
    if not source.is_file():
        origin = f" ({PLATFORM_ENV})" if path is None and os.environ.get(PLATFORM_ENV) else ""
        raise ConfigurationError(f"platform file {source}{origin}: no such file")
    return _read_config(str(source))


def _urdf_of(source: Path, name: str) -> Path:
    """An arm's `urdf` entry: beside the platform file when it is there (a platform of one's
    own brings its models), else a model shipped with the package."""
    beside = source.parent / name
    return beside if beside.is_file() else urdf_path(name)


def arm_urdf_file(n: int, path=None) -> Path | None:
    """The URDF of arm `n` named by the platform file in use (None if it has no arm n);
    reads the YAML only (no kinematic models are built)."""
    source = _source(path)
    entry = (_config(path).get("arms") or {}).get(f"arm{n}")
    return _urdf_of(source, entry["urdf"]) if entry else None


def load_platform(path=None) -> Platform:
    """The platform of the platform file in use (`platform_file()`, or `path`): each arm's
    model placed at its base, its instrument and its start joint angles."""
    cfg, source = _config(path), _source(path)
    fulcrum = _finite(cfg.get("fulcrum_m"), (3,), "fulcrum_m")
    arms = {}
    for name, a in cfg["arms"].items():
        base = a["base"]
        p = _finite(base["position_m"], (3,), f"arms.{name}.base.position_m")
        quat = _finite(base["orientation_xyzw"], (4,), f"arms.{name}.base.orientation_xyzw")
        quat = quat / np.linalg.norm(quat)
        T_wb = transform(quaternion_xyzw_to_matrix(quat), p)
        inst = a["instrument"]
        instrument = Instrument(
            mass_kg=float(inst["mass_kg"]),
            com_m=_finite(inst["com_m"], (3,), f"arms.{name}.instrument.com_m"),
            shaft_diameter_m=float(inst["shaft_diameter_m"]),
            tip_distance_m=float(inst["tip_distance_m"]),
            sensor_offset_m=float(inst["sensor_offset_m"]),
            gripper_closed_rad=float(inst["gripper_closed_rad"]),
        )
        path_urdf = _urdf_of(source, a["urdf"])
        if not path_urdf.is_file():
            raise ConfigurationError(f"{source}: arms.{name}.urdf: "
                                     f"{a['urdf']!r} not found ({path_urdf})")
        start = a["start"]
        arms[name] = ArmSetup(
            name=name,
            urdf_path=path_urdf,
            model=ArmModel(path_urdf, T_wb),
            T_world_base=T_wb,
            base_position_m=p,
            base_orientation_xyzw=quat,
            instrument=instrument,
            paper_pose_mm_zyz=_finite(start["paper_pose_mm_zyz"], (6,),
                                      f"arms.{name}.start.paper_pose_mm_zyz"),
            aim_at_fulcrum=bool(start["aim_at_fulcrum"]),
            q_start=_finite(start["q_rad"], (6,), f"arms.{name}.start.q_rad"),
        )
    return Platform(fulcrum_m=fulcrum, arms=arms, source=source)


PLATFORM_FILE = ParamSpec(
    "platform_file", "", "the robot description: a platform YAML (each arm's URDF, base pose, "
    "instrument, start joints; docs/ARCHITECTURE.md 'The robot description'); relative: under "
    "the package config/; empty: $SPAS_PLATFORM, else config/platform.yaml")
"""The parameter every node that needs the robot description declares (spas-launch sets it to
the platform file of the run, so a params file names the description it was run with)."""


def load_description(platform_file: str) -> Platform:
    """The platform a node's `platform_file` parameter names (empty: the platform file in use,
    `platform_file()`); ConfigError naming the parameter if it cannot be loaded."""
    path = None
    if platform_file:
        path = Path(platform_file).expanduser()
        path = path if path.is_absolute() else config_path(platform_file)
    try:
        return load_platform(path)
    except (ConfigurationError, OSError, KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"parameter 'platform_file' = {platform_file!r}: {exc}") from exc


def write_turned_copies(out_dir, path=None) -> Path:
    """A platform of twice the arms, for studies of how the stack grows with the arm count
   : arms 1 … N of the platform (`path`, or the one in use) unchanged, and arm
    N + i a copy of arm i with its base turned by π about the vertical through the fulcrum F, at
    the same start joints. Each copy's instrument therefore passes through F as its original's
    does (mirrored about F's vertical), with the same instrument; there are no collision
    shapes, so overlapping arms do not interact. The copies' URDFs
    (`spas_description.make_urdf`) and the file `platform.yaml` are written into `out_dir`;
    returns the file's path, to be used as `SPAS_PLATFORM` (or `load_platform(path)`)."""
    from spas_description import make_urdf

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, source = _config(path), _source(path)
    F = _finite(cfg["fulcrum_m"], (3,), "fulcrum_m")
    starts = paper_start_flange_poses(path=source)
    arms = {name: {**copy.deepcopy(a), "urdf": str(_urdf_of(source, a["urdf"]))}
            for name, a in cfg["arms"].items()}
    count = len(arms)
    for i, (name, a) in enumerate(cfg["arms"].items(), start=1):
        n = count + i
        urdf = out_dir / f"arm{n}.urdf"
        urdf.write_text(make_urdf.arm_urdf(n, like=int(name.removeprefix("arm"))))
        T_wb = rotate_about_axis_through_point(
            transform(quaternion_xyzw_to_matrix(a["base"]["orientation_xyzw"]),
                      a["base"]["position_m"]), [0.0, 0.0, 1.0], math.pi, F)
        H = rotate_about_axis_through_point(starts[name], [0.0, 0.0, 1.0], math.pi, F)
        arms[f"arm{n}"] = {
            "urdf": urdf.name,
            "base": {"position_m": T_wb[:3, 3].tolist(),
                     "orientation_xyzw": _matrix_to_xyzw(T_wb[:3, :3])},
            "instrument": copy.deepcopy(a["instrument"]),
            "start": {"paper_pose_mm_zyz": transform_to_pose_mm_zyz(H).tolist(),
                      "aim_at_fulcrum": False, "q_rad": list(a["start"]["q_rad"])}}
    out = out_dir / CONFIG_NAME
    out.write_text(f"# {2 * count} arms: {source}'s {count} and their copies turned by pi "
                   "about the\n# vertical through fulcrum_m (spas_description."
                   "platform.write_turned_copies).\n"
                   + yaml.safe_dump({"fulcrum_m": F.tolist(), "arms": arms}, sort_keys=False,
                                    default_flow_style=None))
    return out


def _matrix_to_xyzw(R) -> list:
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, dtype=float))
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


def paper_start_flange_poses(fulcrum_m=None, path=None) -> dict:
    """The start flange poses {H1}, {H2} in `world` (4x4, m), from the paper's eq. (1) tuples;
    arms marked `aim_at_fulcrum` (H2) keep position and roll and have z re-aimed at F.

    With `fulcrum_m` different from the paper's F, both poses keep their pose relative to the
    fulcrum: they are translated by fulcrum_m − F.
    """
    cfg = _config(path)
    F = _finite(cfg["fulcrum_m"], (3,), "fulcrum_m")
    shift = np.zeros(3) if fulcrum_m is None else _finite(fulcrum_m, (3,), "fulcrum_m") - F
    poses = {}
    for name, a in cfg["arms"].items():
        T = pose_mm_zyz_to_transform(a["start"]["paper_pose_mm_zyz"])
        if a["start"]["aim_at_fulcrum"]:
            T = aim_z_at(T, F)
        T[:3, 3] += shift
        poses[name] = T
    return poses


def platform_defaults(arm_count: int, fulcrum_m, with_start: bool = True):
    """(bases, starts): per arm 1 … arm_count its 4x4 T_world_base and its start joint angles
    (6, rad), from the platform file in use. When `fulcrum_m` is not the platform's F (and
    `with_start`), the start flange poses keep their pose relative to the fulcrum
    (`scenario.fulcrum`) and the start joints come from IK. ValueError naming
    `sim.arm_count` (no such arm) or `scenario.fulcrum` (a start pose out of reach)."""
    plat = load_platform()
    setups = plat.arms_up_to(arm_count, "sim.arm_count")
    moved = with_start and not np.allclose(fulcrum_m, plat.fulcrum_m, rtol=0.0, atol=1e-12)
    targets = paper_start_flange_poses(fulcrum_m) if moved else None
    bases, starts = [], []
    for arm in setups:
        name = arm.name
        bases.append(arm.T_world_base)
        q = arm.q_start
        if moved:
            try:
                q = arm.model.ik(targets[name], "flange", q)
            except ValueError as e:
                raise ValueError(f"scenario.fulcrum: {name}'s start pose moved with the fulcrum "
                                 f"to {list(fulcrum_m)} is not reachable ({e})") from None
        starts.append(q)
    return bases, starts
