"""Where the platform's bases stand and what the arms reach from there: the placement report
and the base-placement search (offline tools over `spas_description.platform`).

The control experiment rotates both flanges together about an axis through the fulcrum,
T(α) = Rot_F(axis, α)·T0, α from 0 to π/6 in 1.5 s (Table III runs: the world Y axis).
`check_motion()` follows that path by IK and reports, per arm, the minimum manipulability
(Yoshikawa, flange Jacobian), the minimum joint-limit margin, the peak joint speed as a fraction
of the velocity limit, and the clearance between the arms. `python -m spas_description.placement`
prints it for ±π/6 about Y, X and the horizontal diagonals; `--optimise` reruns the
base-placement search (scipy; offline only) and `--write` stores it in config/platform.yaml.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from spas_control.geometry import rotate_about_axis_through_point, transform
from spas_control.kinematics import ArmModel, manipulability
from spas_description.platform import (
    CONFIG_NAME,
    Platform,
    _read_config,
    load_platform,
    paper_start_flange_poses,
)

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
#   arm joints (armN_joint1..6) that put the flange there (pinocchio IK).
# Generated by `python -m spas_description.placement --optimise --write` (base placement
# search, ~5 min; bases upright, arm 1 on the -y side, arm 2 on the +y side); check with
# `python -m spas_description.placement` (placement report).
"""


def _list(values, digits: int) -> str:
    return "[" + ", ".join(f"{round(float(v), digits):.{digits}g}" if v else "0.0"
                           for v in values) + "]"


def _urdf_instrument(n: int) -> dict:
    """The instrument block of arm n as the URDF generator builds it."""
    from spas_description import make_urdf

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
        prog="python -m spas_description.placement",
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
