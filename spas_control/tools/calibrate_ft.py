"""spas-calibrate-ft: fit an F/T sensor's bias and its instrument's mass and centre of mass from
static poses (spas_control.wrench.calibrate), once per tool, and write the YAML the
wrench_compensator loads.

Simulated arm (default): a SpasScene runs in-process (no ROS graph). The instrument is mounted
outside the port (the arm is placed with its flange retracted `--retract-m` along the shaft from
the start pose, so the shaft clears the trocar), then the wrist joints 4–6 are driven by joint
velocity commands through small moves around that configuration (±`--wrist-step-rad`, singly
and in pairs, within the joint limits). At each pose the arm stops, waits `--settle-s`, and
`--samples` readings one control cycle (15 ms) apart are averaged. After the fit the instrument
is put back at the start pose in the port and the resting compensated force is measured with
the nominal values and with the fitted ones.

Real robot: the same fit runs on recorded static samples, `--from-samples FILE` (the format
`--save-samples` writes: `arm`, and `samples:` a list of `{q_rad: [6 joint angles], wrench:
[Fx, Fy, Fz, Mx, My, Mz]}` or `{R_world_sensor: 3x3, wrench: ...}`; wrenches in N, N·m in
`armN_ft_sensor`, sign convention of docs/CONVENTIONS.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from spas_control.tools import number_type
from spas_control.wrench import CompensationParams, calibrate, compensate

EXIT_BAD_INPUT = 2
CONTROL_CYCLE_STEPS = 15  # physics steps of 1 ms per control cycle (docs/CONVENTIONS.md)
JOINT_GAIN_PER_S = 20.0  # joint-space P gain of the pose moves (1/s)
JOINT_SPEED_RAD_S = 1.0  # speed cap of the pose moves
JOINT_TOL_RAD = 1e-4  # a pose is reached when every joint is this close
WAYPOINT_TOL_RAD = 5e-3  # intermediate waypoints of a path, passed loosely
LIMIT_MARGIN_RAD = 0.1  # poses closer than this to a joint limit are skipped
PORT_CLEARANCE_M = 0.02  # poses keep the trocar this far beyond the tip along the shaft

DESCRIPTION = __doc__.split("\n\n", 1)[0]
EPILOG = """\
The simulated run: the scene's sensor gets a random bias when --sim-bias-seed is given (normal,
standard deviation --sim-bias-force-n per force axis and --sim-bias-torque-nm per torque axis),
Gaussian noise unless --no-noise, and its nominal instrument values (config/platform.yaml) can be
made deliberately wrong by a factor (1 + --nominal-error) to show what the calibration corrects.
Printed: the fit (bias, mass, COM, condition number, residuals), the simulator's true values
beside it, and the resting compensated force before (nominal) and after (fitted).

On a real robot: record static samples (arm at rest in >= 3 clearly different orientations,
instrument outside the patient, several samples averaged per pose) into the --save-samples
format and run `spas-calibrate-ft --from-samples FILE -o config/ft_calibration/armN.yaml`.
Exit code 2 when the samples do not determine the unknowns (too few or too similar poses).

Examples:
  spas-calibrate-ft --arm 1 -o config/ft_calibration/arm1.yaml
  spas-calibrate-ft --arm 2 --sim-bias-seed 7 --nominal-error 0.2 -o /tmp/arm2.yaml
  spas-calibrate-ft --from-samples recorded.yaml -o arm1.yaml
"""


_number = number_type


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spas-calibrate-ft", description=DESCRIPTION,
                                 epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    count, positive = _number(1, kind=int), _number(0.0, lo_open=True)
    non_negative, seed = _number(0.0), _number(0, kind=int)
    ap.add_argument("--arm", type=count, default=1, metavar="N",
                    help="arm to calibrate, 1-based (default 1)")
    ap.add_argument("-o", "--output", type=Path, metavar="FILE",
                    help="write the calibration YAML here (bias, mass_kg, com_sensor_m, fit)")
    src = ap.add_argument_group("source of the samples")
    src.add_argument("--from-samples", type=Path, metavar="FILE",
                     help="fit recorded static samples instead of driving the simulated arm")
    src.add_argument("--save-samples", type=Path, metavar="FILE",
                     help="also write the averaged samples of the simulated run")
    sim = ap.add_argument_group("simulated arm")
    sim.add_argument("--sim-bias-seed", type=seed, metavar="SEED",
                     help="give the simulated sensor a random bias drawn from SEED "
                          "(default: no bias)")
    sim.add_argument("--sim-bias-force-n", type=non_negative, default=1.0, metavar="F_N",
                     help="standard deviation of the random force bias per axis, N (default 1)")
    sim.add_argument("--sim-bias-torque-nm", type=non_negative, default=0.05, metavar="M_NM",
                     help="standard deviation of the random torque bias per axis, N·m "
                          "(default 0.05)")
    sim.add_argument("--nominal-error", type=_number(-1.0, lo_open=True), default=0.0,
                     metavar="FRACTION",
                     help="scale the nominal mass and COM by (1 + FRACTION) to show the "
                          "uncalibrated error, e.g. 0.2 (default 0)")
    sim.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                     help="sensor noise on (default) or off (--no-noise)")
    sim.add_argument("--noise-force-n", type=non_negative, default=0.05, metavar="F_N",
                     help="noise standard deviation per force axis and sample, N (default 0.05)")
    sim.add_argument("--noise-torque-nm", type=non_negative, default=0.002, metavar="M_NM",
                     help="noise standard deviation per torque axis and sample, N·m "
                          "(default 0.002)")
    sim.add_argument("--seed", type=seed, default=0,
                     help="scene seed (sensor noise; default 0)")
    sim.add_argument("--wrist-step-rad", type=positive, default=0.4, metavar="RAD",
                     help="size of the wrist moves around the calibration pose, rad (default 0.4)")
    sim.add_argument("--retract-m", type=non_negative, default=0.25, metavar="M",
                     help="flange retraction along the shaft from the start pose so the "
                          "instrument is clear of the port, m (default 0.25)")
    sim.add_argument("--settle-s", type=non_negative, default=0.2, metavar="S",
                     help="wait at each pose before sampling, s (default 0.2)")
    sim.add_argument("--samples", type=count, default=60, metavar="COUNT",
                     help="readings averaged per pose, one per 15 ms cycle (default 60)")
    return ap


# ------------------------------------------------------------------------- simulated arm


def sim_bias(seed: int, arm_count: int, force_n: float, torque_nm: float) -> np.ndarray:
    """(arm_count, 6) random sensor biases (N, N·m) drawn from `seed`: normal with the given
    standard deviations per force / torque axis."""
    std = np.array([force_n] * 3 + [torque_nm] * 3)
    return std * np.random.default_rng(seed).standard_normal((arm_count, 6))


def scene_config(args, arm_count: int = 2) -> dict:
    """The scenario keys (spas_sim.scene.SceneConfig) of a calibration run: no tissue, the
    requested bias and noise."""
    cfg = {"sim.arm_count": arm_count, "scenario.seed": args.seed, "tissue.enabled": False,
           "sensor.noise_force_n": args.noise_force_n if args.noise else 0.0,
           "sensor.noise_torque_nm": args.noise_torque_nm if args.noise else 0.0}
    if args.sim_bias_seed is not None:
        cfg["sensor.bias"] = sim_bias(args.sim_bias_seed, arm_count, args.sim_bias_force_n,
                                      args.sim_bias_torque_nm).tolist()
    return cfg


def calibration_poses(model, q_center, step_rad: float, trocar_m=None,
                      tip_distance_m: float = 0.0) -> list[np.ndarray]:
    """q_center and wrist moves around it: ±step on joints 4, 5, 6 singly and +step on pairs.
    Left out: poses within LIMIT_MARGIN_RAD of a joint limit and, given the trocar position
    (m, world) and the sensor-to-tip distance (m), poses whose shaft would reach within
    PORT_CLEARANCE_M of the trocar's depth (the instrument must stay outside the port)."""
    offsets = [np.zeros(3)]
    for j in range(3):
        for s in (1.0, -1.0):
            d = np.zeros(3)
            d[j] = s * step_rad
            offsets.append(d)
    for j, k in ((0, 1), (1, 2), (0, 2)):
        d = np.zeros(3)
        d[j] = d[k] = step_rad
        offsets.append(d)
    poses = []
    for d in offsets:
        q = np.array(q_center, dtype=float)
        q[3:6] += d
        if not np.all(model.joint_limit_margin(q) > LIMIT_MARGIN_RAD):
            continue
        if trocar_m is not None:
            depth_m = trocar_depth_m(model, q, trocar_m)
            if -PORT_CLEARANCE_M < depth_m < tip_distance_m + PORT_CLEARANCE_M:
                continue
        poses.append(q)
    return poses


def retraction_path(model, q_start, retract_m: float, step_m: float = 0.01) -> list:
    """Joint angles withdrawing the instrument along its shaft: the flange moved back by
    step_m, 2·step_m, … up to retract_m along −z of the flange from q_start, each by IK seeded
    with the previous one (the arm stays on its branch). Stops early where the next step
    would come within LIMIT_MARGIN_RAD of a joint limit or is not reachable."""
    T0 = model.flange_pose(q_start).copy()
    path, q = [], np.asarray(q_start, dtype=float)
    for r in np.arange(step_m, retract_m + 0.5 * step_m, step_m):
        T = T0.copy()
        T[:3, 3] -= r * T0[:3, 2]
        try:
            q_next = model.ik(T, "flange", q)
        except ValueError:
            break
        if np.min(model.joint_limit_margin(q_next)) <= LIMIT_MARGIN_RAD:
            break
        path.append(q_next)
        q = q_next
    return path


def trocar_depth_m(model, q, trocar_m) -> float:
    """Distance (m) of the trocar along the shaft from the sensor origin at q."""
    T = model.sensor_pose(q)
    return float((np.asarray(trocar_m) - T[:3, 3]) @ T[:3, 2])


class SimArm:
    """Drives one arm of a SpasScene by joint velocity commands and reads it at rest."""

    def __init__(self, scene, arm: int):
        self.scene, self.arm = scene, arm

    def q(self) -> np.ndarray:
        return self.scene.joint_state(self.arm)[1][:6]

    def move_to(self, q_target, tol_rad: float = JOINT_TOL_RAD, max_s: float = 20.0) -> None:
        """P control in joint space (speed-capped) to within tol_rad of q_target, then stop."""
        for _ in range(int(max_s * 1000 / CONTROL_CYCLE_STEPS)):
            e = np.asarray(q_target) - self.q()
            if np.max(np.abs(e)) < tol_rad:
                break
            qdot = np.clip(JOINT_GAIN_PER_S * e, -JOINT_SPEED_RAD_S, JOINT_SPEED_RAD_S)
            self.scene.set_joint_velocity_command(self.arm, qdot)
            self.scene.step(CONTROL_CYCLE_STEPS)
        else:
            raise RuntimeError(f"arm {self.arm}: pose {np.round(q_target, 4).tolist()} not "
                               f"reached in {max_s} s")
        self.scene.set_joint_velocity_command(self.arm, np.zeros(6))

    def follow(self, path) -> None:
        """Through the joint-space waypoints of `path` (loosely), ending exactly on the last."""
        for q in path[:-1]:
            self.move_to(q, tol_rad=WAYPOINT_TOL_RAD)
        self.move_to(path[-1])

    def average_at_rest(self, settle_s: float, n_samples: int):
        """(mean raw wrench (6,), mean q (6,), max true port force N) over n_samples cycles
        after settle_s. The port force is the simulator's ground truth, reported only to show
        the instrument was clear of the port."""
        self.scene.step(int(round(settle_s * 1000)))
        W, Q, port = [], [], 0.0
        for _ in range(n_samples):
            self.scene.step(CONTROL_CYCLE_STEPS)
            W.append(self.scene.wrench_raw(self.arm))
            Q.append(self.q())
            port = max(port, float(np.linalg.norm(self.scene.abdominal_force(self.arm))))
        return np.mean(W, axis=0), np.mean(Q, axis=0), port


def collect_sim_samples(args, setup, platform):
    """Run the simulated calibration of one arm: withdraw the instrument from the port along
    its shaft, visit the wrist poses, and re-insert it. Returns (samples, truth, arm): the
    averaged samples as {q_rad, wrench} dicts, the simulator's true bias, mass, COM and the
    largest port force seen while sampling (ground truth, only to show the instrument was
    clear of the port), and the SimArm left at rest at the start pose."""
    from spas_sim.scene import SpasScene

    cfg = scene_config(args, arm_count=len(platform.arms))
    scene = SpasScene(cfg)
    arm = SimArm(scene, args.arm)
    tip_m = setup.instrument.tip_distance_m
    path = retraction_path(setup.model, setup.q_start, args.retract_m)
    if not path or trocar_depth_m(setup.model, path[-1], platform.fulcrum_m) < (
            tip_m + PORT_CLEARANCE_M):
        reached = 0.01 * len(path)
        raise ValueError(f"--retract-m {args.retract_m}: the instrument cannot be withdrawn "
                         f"from the port (reached {reached:.2f} m along the shaft inside the "
                         f"joint limits; the tip must clear the trocar by {PORT_CLEARANCE_M} m)")
    q_cal = path[-1]
    poses = calibration_poses(setup.model, q_cal, args.wrist_step_rad, platform.fulcrum_m, tip_m)
    arm.follow(path)
    samples, port_max = [], 0.0
    for q in poses:
        arm.move_to(q_cal)  # every move starts at the centre, so none sweeps into the port
        arm.move_to(q)
        w, q_mean, port = arm.average_at_rest(args.settle_s, args.samples)
        samples.append({"q_rad": q_mean.tolist(), "wrench": w.tolist()})
        port_max = max(port_max, port)
    arm.follow([q_cal, *path[::-1][1:], setup.q_start])  # re-insert
    mass, com = scene.instrument_inertial(args.arm)
    bias = np.array(cfg["sensor.bias"][args.arm - 1]) if "sensor.bias" in cfg else np.zeros(6)
    truth = {"bias": bias, "mass_kg": mass, "com_sensor_m": com, "port_force_max_n": port_max}
    return samples, truth, arm


# ------------------------------------------------------------------------- samples files


def save_samples(path: Path, arm: int, samples: list) -> None:
    import yaml

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"arm": arm, "samples": samples}, sort_keys=False,
                                   default_flow_style=None))


def load_samples(path: Path, model, arm: int):
    """(raw wrenches (N, 6), R_world_sensor (N, 3, 3)) of a samples file; ValueError naming the
    file and the sample on bad content."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ValueError(f"samples file {path}: cannot read ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise ValueError(f"samples file {path}: malformed YAML ({exc})") from exc
    if not isinstance(data, dict) or not isinstance(data.get("samples"), list):
        raise ValueError(f"samples in {path}: expected a mapping with a list 'samples'")
    if "arm" in data and data["arm"] != arm:
        raise ValueError(f"arm in {path}: the samples are of arm {data['arm']!r}, not of "
                         f"--arm {arm}")
    W, R = [], []
    for i, s in enumerate(data["samples"]):
        where = f"samples[{i}] in {path}"
        if not isinstance(s, dict) or "wrench" not in s:
            raise ValueError(f"{where}: expected a mapping with 'wrench' and 'q_rad' or "
                             f"'R_world_sensor'")
        w = np.asarray(s["wrench"], dtype=float)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise ValueError(f"{where}.wrench: expected 6 finite numbers, got {s['wrench']!r}")
        if "R_world_sensor" in s:
            Rk = np.asarray(s["R_world_sensor"], dtype=float)
            if Rk.shape != (3, 3) or not np.all(np.isfinite(Rk)):
                raise ValueError(f"{where}.R_world_sensor: expected a finite 3x3 matrix")
        elif "q_rad" in s:
            Rk = model.sensor_pose(np.asarray(s["q_rad"], dtype=float))[:3, :3]
        else:
            raise ValueError(f"{where}: needs 'q_rad' or 'R_world_sensor'")
        W.append(w)
        R.append(Rk)
    return np.array(W), np.array(R)


# ------------------------------------------------------------------------- main


def _fmt(v, digits=4) -> str:
    return "[" + ", ".join(f"{x:+.{digits}f}" for x in np.atleast_1d(v)) + "]"


def _resting_force(arm: SimArm, model, params: CompensationParams, settle_s, n) -> float:
    w, q, _ = arm.average_at_rest(settle_s, n)
    return float(np.linalg.norm(compensate(w, model.sensor_pose(q)[:3, :3], params)[:3]))


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from spas_description.platform import load_platform

    platform = load_platform()
    name = f"arm{args.arm}"
    try:
        setup = platform.arm(args.arm, f"--arm {args.arm}")
    except ValueError as exc:
        print(f"spas-calibrate-ft: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    truth = arm = None
    try:
        if args.from_samples is not None:
            W, R = load_samples(args.from_samples, setup.model, args.arm)
            source = {"samples_file": str(args.from_samples)}
        else:
            samples, truth, arm = collect_sim_samples(args, setup, platform)
            if args.save_samples is not None:
                save_samples(args.save_samples, args.arm, samples)
            W = np.array([s["wrench"] for s in samples])
            R = np.array([setup.model.sensor_pose(s["q_rad"])[:3, :3] for s in samples])
            source = {"simulated": True, "sim_bias_seed": args.sim_bias_seed,
                      "noise": bool(args.noise), "seed": args.seed,
                      "samples_per_pose": args.samples}
        fit = calibrate(W, R)
    except ValueError as exc:
        print(f"spas-calibrate-ft: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT

    p, s = fit.params, fit.summary()
    print(f"{name}: {s['n_poses']} static poses, condition number {s['condition_number']:.2f}")
    print(f"  bias      {_fmt(p.bias)}  (N, N·m)")
    print(f"  mass_kg   {p.mass_kg:.5f}")
    print(f"  com_m     {_fmt(p.com_sensor_m, 5)}")
    print(f"  residuals rms {s['rms_force_n']:.4f} N, max {s['max_force_n']:.4f} N; "
          f"rms {s['rms_moment_nm']:.5f} N·m, max {s['max_moment_nm']:.5f} N·m")
    if truth is not None:
        print(f"  simulator truth: bias {_fmt(truth['bias'])}, mass {truth['mass_kg']:.5f} kg, "
              f"COM {_fmt(truth['com_sensor_m'], 5)} m; port force on the instrument during "
              f"sampling max {truth['port_force_max_n']:.2e} N")
        factor = 1.0 + args.nominal_error
        nominal = CompensationParams.nominal(setup.instrument.mass_kg * factor,
                                             setup.instrument.com_m * factor)
        before = _resting_force(arm, setup.model, nominal, args.settle_s, args.samples)
        after = _resting_force(arm, setup.model, p, 0.0, args.samples)
        print(f"  resting compensated force at the start pose (mean of {args.samples} "
              f"samples): nominal x{factor:g} {before:.4f} N -> calibrated {after:.4f} N")
    if args.output is not None:
        command = " ".join(["spas-calibrate-ft", *(sys.argv[1:] if argv is None else argv)])
        path = p.save(args.output, extra={"fit": s, "source": {"arm": args.arm, **source}},
                      comment=f"F/T calibration of {name} (spas_control.wrench), written by\n"
                              f"  {command}")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
