"""The two-arm platform of the paper's experiment (section V, Fig. 7): arm models, base
placement {B1}, {B2} in `world` = {B0}, instruments, and the start configuration.

`config/platform.yaml` is the source of the numbers (or the file named by the environment
variable `SPAS_PLATFORM`: a platform of one's own, read by every node and tool of the run, since
they inherit the launcher's environment; `platform_file()`); `load_platform()` turns it into one
`ArmSetup` per arm (pinocchio `ArmModel` placed at its base, start joint angles, instrument's
nominal values). `paper_start_flange_poses()` gives the paper's start poses H1, H2 (eq. (1)
tuples), with H2 re-aimed at the fulcrum: the paper's H2 shaft misses F by 21 mm (6.4°), so the
platform keeps H2's position and roll and turns its z axis onto F (`geometry.aim_z_at`).

Placement check: the control experiment rotates both flanges together about an axis through
the fulcrum, T(α) = Rot_F(axis, α)·T0, α from 0 to π/6 in 1.5 s (Table III runs: the world Y
axis). `check_motion()` follows that path by IK and reports, per arm, the minimum
manipulability (Yoshikawa, flange Jacobian), the minimum joint-limit margin, the peak joint
speed as a fraction of the velocity limit, and the clearance between the arms.
`python -m spas_sim.platform` prints it for ±π/6 about Y, X and the horizontal diagonals;
`--optimise` reruns the base-placement search (scipy; offline only) and `--write` stores it.
"""

from __future__ import annotations

import argparse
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
from spas_control.kinematics import ArmModel, manipulability
from spas_control.params import ConfigurationError
from spas_msgs_py.paths import config_path, urdf_path

CONFIG_NAME = "platform.yaml"
PLATFORM_ENV = "SPAS_PLATFORM"
"""Environment variable: path of a platform file to use instead of config/platform.yaml."""
#: The control experiment's motion (section V): π/6 about the fulcrum in 1.5 s.
MOTION_ANGLE_RAD = math.pi / 6
MOTION_DURATION_S = 1.5
#: Rotation axes (world, horizontal) checked by the placement report; Table III uses "+Y".
MOTION_AXES = {
    "+Y": (0.0, 1.0, 0.0),
    "-Y": (0.0, -1.0, 0.0),
    "+X": (1.0, 0.0, 0.0),
    "-X": (-1.0, 0.0, 0.0),
    "+(X+Y)": (1.0, 1.0, 0.0),
    "-(X+Y)": (-1.0, -1.0, 0.0),
    "+(X-Y)": (1.0, -1.0, 0.0),
    "-(X-Y)": (-1.0, 1.0, 0.0),
}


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


def write_turned_copies(out_dir, path=None) -> Path:
    """A platform of twice the arms, for studies of how the stack grows with the arm count
   : arms 1 … N of the platform (`path`, or the one in use) unchanged, and arm
    N + i a copy of arm i with its base turned by π about the vertical through the fulcrum F, at
    the same start joints. Each copy's instrument therefore passes through F as its original's
    does (mirrored about F's vertical), with the same instrument; there are no collision
    shapes, so overlapping arms do not interact. The copies' URDFs (`spas_sim.make_urdf`) and
    the file `platform.yaml` are written into `out_dir`; returns the file's path, to be used as
    `SPAS_PLATFORM` (or `load_platform(path)`)."""
    from spas_sim import make_urdf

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
                   "about the\n# vertical through fulcrum_m (spas_sim.platform."
                   "write_turned_copies).\n"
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


# -- placement check -----------------------------------------------------------------------

def motion_flange_poses(T0, axis, angle_rad: float, fulcrum_m, steps: int) -> list:
    """T(α) = Rot_F(axis, α)·T0 for α = 0 … angle_rad in `steps` equal steps."""
    return [rotate_about_axis_through_point(T0, axis, a, fulcrum_m)
            for a in np.linspace(0.0, angle_rad, steps + 1)]


def track_path(model: ArmModel, poses, q0, frame: str = "flange") -> np.ndarray:
    """Joint angles (len(poses), 6) following `poses` by IK, each seeded with the previous
    solution (so the arm stays on its branch). Raises ValueError where a pose is not reached
    inside the joint limits."""
    qs = np.empty((len(poses), 6))
    q = np.asarray(q0, dtype=float)
    for i, T in enumerate(poses):
        q = model.ik(T, frame, q, tol_m=1e-7, tol_rad=1e-7, max_iter=100)
        qs[i] = q
    return qs


@dataclass
class ArmMotionCheck:
    reachable: bool
    min_manipulability: float = float("nan")  # Yoshikawa, flange Jacobian (LWA)
    min_margin_rad: float = float("nan")  # distance to the nearest joint limit
    min_margin_joint: str = ""
    peak_speed_ratio: float = float("nan")  # max |q̇_i| / q̇_max_i on the trapezoid
    failed_at_rad: float = float("nan")  # first unreachable α


@dataclass
class MotionCheck:
    axis_name: str
    angle_rad: float
    arms: dict  # name -> ArmMotionCheck
    min_clearance_m: float = float("nan")  # between the two arms' link axes (0 if n/a)

    @property
    def reachable(self) -> bool:
        return all(a.reachable for a in self.arms.values())


def _peak_rate_rad_s(angle_rad: float, duration_s: float) -> float:
    """Peak rate of a trapezoidal profile with acceleration and deceleration each taking a
    third of the duration (the trajectory generator's default shape)."""
    return abs(angle_rad) / (duration_s * 2.0 / 3.0)


def _chain_points(model: ArmModel, q) -> np.ndarray:
    """Base, shoulder, elbow, wrist, sensor and tip origins (world, m): the arm's skeleton."""
    p = model.prefix
    names = ("base_link", "joint2", "joint3", "joint5", "ft_sensor", "tip")
    return np.array([model.fk(q, f"{p}_{n}")[:3, 3] for n in names])


def _skeleton_clearance_m(P1: np.ndarray, P2: np.ndarray, samples: int = 25) -> float:
    """Minimum distance (m) between two skeletons, arm links against arm links and instrument,
    not instrument against instrument (the shafts cross at the port by design)."""
    from scipy.spatial.distance import cdist

    t = np.linspace(0.0, 1.0, samples)[:, None]

    def pts(P, lo, hi):
        return np.concatenate([P[i] + t * (P[i + 1] - P[i]) for i in range(lo, hi)])

    arm1, arm2 = pts(P1, 0, 4), pts(P2, 0, 4)
    inst1, inst2 = pts(P1, 4, 5), pts(P2, 4, 5)
    return float(min(cdist(arm1, arm2).min(), cdist(arm1, inst2).min(),
                     cdist(inst1, arm2).min()))


def check_motion(platform: Platform, axis, angle_rad: float = MOTION_ANGLE_RAD,
                 duration_s: float = MOTION_DURATION_S, steps: int = 30,
                 axis_name: str = "") -> MotionCheck:
    """Follow T(α) = Rot_F(axis, α)·T0 (both arms' flanges rotated together about the axis
    through F) from the start configuration and report margins, speeds and clearance."""
    F = platform.fulcrum_m
    starts = paper_start_flange_poses()
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    omega = k * np.sign(angle_rad) * _peak_rate_rad_s(angle_rad, duration_s)
    alphas = np.linspace(0.0, angle_rad, steps + 1)
    results, skeletons = {}, {}
    for name, arm in platform.arms.items():
        m = arm.model
        poses = motion_flange_poses(starts[name], k, angle_rad, F, steps)
        q = arm.q_start
        w_min, margin_min, joint, ratio = np.inf, np.inf, "", 0.0
        skel = []
        failed = None
        for alpha, T in zip(alphas, poses):
            try:
                q = m.ik(T, "flange", q, tol_m=1e-7, tol_rad=1e-7, max_iter=100)
            except ValueError:
                failed = alpha
                break
            J = m.frame_jacobian(q, "flange")
            w_min = min(w_min, manipulability(J))
            margins = m.joint_limit_margin(q)
            if margins.min() < margin_min:
                margin_min, joint = float(margins.min()), m.joint_names[int(np.argmin(margins))]
            twist = np.concatenate([np.cross(omega, T[:3, 3] - F), omega])
            qdot = np.linalg.solve(J, twist)
            ratio = max(ratio, float(np.max(np.abs(qdot) / m.qdot_max)))
            skel.append(_chain_points(m, q))
        if failed is not None:
            results[name] = ArmMotionCheck(False, failed_at_rad=float(failed))
        else:
            results[name] = ArmMotionCheck(True, float(w_min), margin_min, joint, ratio)
        skeletons[name] = skel
    out = MotionCheck(axis_name, float(angle_rad), results)
    names = list(platform.arms)
    if len(names) == 2 and out.reachable:
        out.min_clearance_m = min(_skeleton_clearance_m(a, b)
                                  for a, b in zip(skeletons[names[0]], skeletons[names[1]]))
    return out


def placement_report(platform: Platform | None = None, steps: int = 30) -> str:
    """Printable table: start-pose margins, then each motion of MOTION_AXES (±π/6)."""
    platform = platform or load_platform()
    lines = [f"fulcrum F = {np.round(platform.fulcrum_m, 4).tolist()} m; motion "
             f"T(a) = Rot_F(axis, a)·T0, |a| = pi/6 in {MOTION_DURATION_S} s (trapezoid, "
             f"peak {_peak_rate_rad_s(MOTION_ANGLE_RAD, MOTION_DURATION_S):.3f} rad/s)"]
    starts = paper_start_flange_poses()
    for name, arm in platform.arms.items():
        m = arm.model
        T = m.flange_pose(arm.q_start)
        err_mm = np.linalg.norm(T[:3, 3] - starts[name][:3, 3]) * 1000
        lines.append(f"{name}: base {np.round(arm.base_position_m, 4).tolist()} m, start q "
                     f"{np.round(arm.q_start, 3).tolist()} rad, start error {err_mm:.2g} mm, "
                     f"w {manipulability(m.frame_jacobian(arm.q_start, 'flange')):.4f}, "
                     f"margin {m.joint_limit_margin(arm.q_start).min():.3f} rad")
    lines.append(f"{'motion':>8} {'arm':>5} {'reach':>5} {'min w':>7} {'margin rad':>10} "
                 f"{'(joint)':>12} {'peak qd/max':>11} {'clearance m':>11}")
    for axis_name, axis in MOTION_AXES.items():
        check = check_motion(platform, axis, MOTION_ANGLE_RAD, steps=steps, axis_name=axis_name)
        for name, r in check.arms.items():
            if r.reachable:
                lines.append(f"{axis_name:>8} {name:>5} {'yes':>5} {r.min_manipulability:7.4f} "
                             f"{r.min_margin_rad:10.3f} {r.min_margin_joint:>12} "
                             f"{r.peak_speed_ratio:11.2f} {check.min_clearance_m:11.3f}")
            else:
                lines.append(f"{axis_name:>8} {name:>5} {'NO':>5}   (IK fails at a = "
                             f"{r.failed_at_rad:.3f} rad)")
    return "\n".join(lines)


# -- base placement search (offline) -------------------------------------------------------

def _placement_score(model: ArmModel, T0, F, q_seeds, steps: int, w_ref: float,
                     margin_ref_rad: float):
    """min over every motion of MOTION_AXES and every step of min(w / w_ref, margin / ref),
    for the best start branch among `q_seeds`; unreachable motions count −1 + reached
    fraction."""
    best, best_q = -np.inf, None
    for seed in q_seeds:
        try:
            q0 = model.ik(T0, "flange", seed, tol_m=1e-6, tol_rad=1e-6, max_iter=100)
        except ValueError:
            continue
        score = np.inf
        for axis in MOTION_AXES.values():
            q = q0
            for i, T in enumerate(motion_flange_poses(T0, axis, MOTION_ANGLE_RAD, F, steps)):
                try:
                    q = model.ik(T, "flange", q, tol_m=1e-6, tol_rad=1e-6, max_iter=60)
                except ValueError:
                    score = min(score, -1.0 + i / (steps + 1))
                    break
                w = manipulability(model.frame_jacobian(q, "flange"))
                score = min(score, w / w_ref, model.joint_limit_margin(q).min() / margin_ref_rad)
        if score > best:
            best, best_q = score, q0
    return best, best_q


def optimise_placement(platform: Platform | None = None, samples: int = 600, seed: int = 1,
                       steps: int = 8, w_ref: float = 0.05, margin_ref_rad: float = 0.5,
                       y_ranges=None) -> dict:
    """Search each arm's base (x, y, z, yaw; upright) maximising the smallest normalised
    margin (manipulability / w_ref, joint margin / margin_ref_rad) over the start pose and all
    motions of MOTION_AXES: random samples, then Nelder–Mead from the best. Arm 1 stays on the
    −y side and arm 2 on the +y side (its instrument points the other way), so the arms do not
    cross. Returns name -> (position_m, yaw_rad, q_start, score)."""
    from scipy.optimize import minimize

    platform = platform or load_platform()
    F = platform.fulcrum_m
    starts = paper_start_flange_poses()
    rng = np.random.default_rng(seed)
    y_ranges = y_ranges or {"arm1": (-0.9, -0.15), "arm2": (0.15, 0.9)}
    seeds = [np.array(s, dtype=float) for s in (
        (0, 0.8, 1.2, 0, 1.0, 0), (0, 0.8, 1.2, 0, -1.0, 0), (0, 0.8, 1.2, 2.3, -1.2, 0),
        (0, 0.8, 1.2, -2.3, -1.2, 0), (0, 0.8, 1.2, -1.9, -1.0, -0.6),
        (0, 0.8, 1.2, 1.9, -1.0, 0.6))]
    out = {}
    for name, arm in platform.arms.items():
        m = ArmModel(arm.urdf_path)
        T0 = starts[name]

        def score(x, m=m, T0=T0):
            m.T_world_base = transform(_rot_z(x[3]), x[:3])
            return _placement_score(m, T0, F, seeds, steps, w_ref, margin_ref_rad)

        lo_y, hi_y = y_ranges[name]
        trials = []
        for _ in range(samples):
            x = np.array([rng.uniform(0.2, 1.2), rng.uniform(lo_y, hi_y),
                          rng.uniform(-1.1, -0.2), 0.0])
            d = T0[:2, 3] - x[:2]
            x[3] = math.atan2(d[1], d[0]) + rng.uniform(-0.8, 0.8)
            trials.append((score(x)[0], x))
        trials.sort(key=lambda r: -r[0])
        best_x, best_s = trials[0][1], trials[0][0]
        for _s, x in trials[:3]:
            res = minimize(lambda x: -score(x)[0], x, method="Nelder-Mead",
                           options={"xatol": 1e-3, "fatol": 1e-3, "maxfev": 150})
            if -res.fun > best_s:
                best_s, best_x = -res.fun, res.x
        best_x = np.round(best_x, 3)
        s, q0 = score(best_x)
        q0 = m.ik(T0, "flange", q0)
        out[name] = (best_x[:3], float(best_x[3]), q0, float(s))
    return out


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_CONFIG_HEADER = """\
# Robot platform: the two arms' models, where their bases stand, the
# instruments' nominal values and the start configuration of the paper's experiment.
#
# Frames: `world` = the paper's {B0}, z up, gravity -z. Positions in m, angles in rad.
# base.position_m / base.orientation_xyzw: pose of armN_base (the URDF root armN_base_link) in
#   `world`; the quaternion is (x, y, z, w), PyBullet's order (both bases are upright, turned
#   about world z by the yaw noted beside it).
# instrument: nominal values of everything distal to armN_ft_joint, as in the URDF (the gravity
#   compensator's nominal mass and COM; COM in armN_ft_sensor). tip_distance_m: sensor origin
#   to armN_tip along the sensor z axis (the shaft). sensor_offset_m: flange to sensor origin.
#   gripper_closed_rad: armN_gripper_joint angle of a closed gripper (0 = open).
# start: the paper's start pose H (section V, mm + ZYZ rad, eq. 1) of the flange. H2's shaft
#   misses the fulcrum by 21 mm (6.4 deg); with aim_at_fulcrum the platform keeps H2's position
#   and roll and re-aims its z axis at fulcrum_m (spas_control.geometry.aim_z_at). q_rad: the
#   arm joints (armN_joint1..6) that put the flange there (pinocchio IK, spas_sim.platform).
# Generated by `python -m spas_sim.platform --optimise --write` (base placement search, ~5 min;
# bases upright, arm 1 on the -y side, arm 2 on the +y side); check with
# `python -m spas_sim.platform` (placement report).
"""


def _list(values, digits: int) -> str:
    return "[" + ", ".join(f"{round(float(v), digits):.{digits}g}" if v else "0.0"
                           for v in values) + "]"


def _urdf_instrument(n: int) -> dict:
    """The instrument block of arm n as the URDF generator builds it."""
    from spas_sim import make_urdf

    tool = make_urdf.INSTRUMENTS[n]
    mass, com = tool.nominal_mass_com()
    return {"mass_kg": round(mass, 6), "com_m": [round(float(c), 6) for c in com],
            "shaft_diameter_m": tool.shaft_diameter_m, "tip_distance_m": tool.tip_distance_m,
            "sensor_offset_m": make_urdf.FT_SENSOR_THICKNESS_M,
            "gripper_closed_rad": make_urdf.GRIPPER_UPPER_RAD}


def write_config(placement: dict, path=None) -> Path:
    """Store a placement (name -> (position_m, yaw_rad, q_start, score), from
    optimise_placement) in config/platform.yaml of the source tree (or `path`); the other
    values are kept."""
    path = Path(path) if path else Path(__file__).resolve().parent.parent / "config" / CONFIG_NAME
    cfg = yaml.safe_load(path.read_text())
    out = [_CONFIG_HEADER, f"fulcrum_m: {_list(cfg['fulcrum_m'], 6)}\n", "arms:\n"]
    for name, a in cfg["arms"].items():
        if name in placement:
            p, yaw, q0, _score = placement[name]
        else:
            quat = np.asarray(a["base"]["orientation_xyzw"], dtype=float)
            p, yaw, q0 = a["base"]["position_m"], 2 * math.atan2(quat[2], quat[3]), \
                a["start"]["q_rad"]
        inst, start = _urdf_instrument(int(name.removeprefix("arm"))), a["start"]
        out.append(
            f"  {name}:\n    urdf: {a['urdf']}\n    base:\n"
            f"      position_m: {_list(p, 4)}\n"
            f"      orientation_xyzw: {_list([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)], 12)}"
            f"  # yaw {yaw:.4f} rad\n    instrument:\n"
            + "".join(f"      {k}: {_list(v, 6) if isinstance(v, list) else v}\n"
                      for k, v in inst.items())
            + f"    start:\n      paper_pose_mm_zyz: {_list(start['paper_pose_mm_zyz'], 6)}\n"
            f"      aim_at_fulcrum: {'true' if start['aim_at_fulcrum'] else 'false'}\n"
            f"      q_rad: {_list(q0, 12)}\n")
    path.write_text("".join(out))
    _read_config.cache_clear()
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m spas_sim.platform",
        description="Print the placement report of config/platform.yaml (start poses and the "
                    "pi/6 rotations about the fulcrum); optionally rerun the base search.")
    parser.add_argument("--optimise", action="store_true",
                        help="search base positions and yaw (slow: ~5 minutes)")
    parser.add_argument("--write", action="store_true",
                        help="with --optimise: store the result in config/platform.yaml")
    parser.add_argument("--samples", type=int, default=600, help="random samples per arm")
    parser.add_argument("--seed", type=int, default=1, help="random seed of the search")
    args = parser.parse_args(argv)
    if args.optimise:
        placement = optimise_placement(samples=args.samples, seed=args.seed)
        for name, (p, yaw, q0, s) in placement.items():
            print(f"{name}: position_m {p.tolist()} yaw {yaw:.3f} rad score {s:.3f} "
                  f"q_start {np.round(q0, 6).tolist()}")
        if args.write:
            print("wrote", write_config(placement))
    print(placement_report())


if __name__ == "__main__":
    main()
