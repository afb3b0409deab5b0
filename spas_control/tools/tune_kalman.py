"""spas-tune-kalman: tune the fulcrum estimator's Q and R offline on simulated runs, as the paper
did ("the Kalman Filter parameters have been tuned offline simulating the F/T sensors",
section V.C), and write the result as a tuning file (the format of config/kalman_tuning.yaml,
the estimator's defaults): under runs/ unless `-o FILE` says where; the tracked
config/kalman_tuning.yaml changes only when given as `-o` explicitly.

Runs: exp4 (force feedback and Kalman fusion on) and the same with a breathing abdomen, each a
closed loop in-process with no ROS graph (the scene, the gravity compensation, the estimator of
eqs. (3), (4), (6), (7), the force-position law and the trajectory references, one cycle per
15 ms sample in the cycle protocol's order). Search: coordinate descent over a grid of
(Q_m2, R_scale, R_lateral_m2, min_lateral_force_n) for `--rounds` rounds; score: the RMS of the
fused estimate's error over the hold, averaged over the training runs, scored in closed loop
(the estimate steers the arms and so makes the forces it measures). Then the chosen values run
on held-out seeds (`--stiffness-checks`: also at other K_a) and are written with their
provenance. The runs, the search and why: docs/tools.md "spas-tune-kalman".
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spas_control.estimator import (
    TUNED_FIELDS,
    ArmSample,
    EstimatorArm,
    EstimatorParams,
    FulcrumEstimator,
    prior_mean,
    start_prior_points,
)

CONTROL_CYCLE_STEPS = 15  # physics steps of 1 ms per 15 ms control cycle
DEFAULT_GRID = {
    "Q_m2": (1e-9, 1e-8, 3e-8, 1e-7, 3e-7, 1e-6),
    "R_scale": (0.5, 1.0, 2.0, 4.0),
    "R_lateral_m2": (6.25e-8, 2.5e-7, 1e-6, 4e-6),
    "min_lateral_force_n": (0.25, 0.35, 0.5),
}
"""The search grid: Q from a random walk of 0.03 mm to 1 mm per cycle, R around the eq. (3)
noise model, the lateral standard deviation 0.25-2 mm, the gate 0.25-0.5 N. The gate starts at
5 σ_F (σ_F = 0.05 N): below it noise alone passes (|F_lat| of pure noise exceeds g with
probability exp(−g²/2σ_F²) per sample: 1.1 % at 0.15 N, i.e. about one false eq. (3) point per
arm before the motion starts, seen moving the estimate by 0.1 m), eq. (3)'s first-order noise
model no longer holds, and gating on the noisy |F_lat| itself biases the kept f² upwards. The
first tuning searched 0.1-0.5 N and chose 0.15 N."""
START = {"Q_m2": 1e-7, "R_scale": 1.0, "R_lateral_m2": 2.5e-7, "min_lateral_force_n": 0.25}
"""Where the search starts: the noise model taken at its word, 0.5 mm across the shaft (the
channel clearance), Q for a fulcrum moving a few mm/s (breathing)."""
BREATHING = {"breathing_amplitude_m": 0.005, "breathing_frequency_hz": 0.25, "duration_s": 6.0}


@dataclass(frozen=True)
class RunSpec:
    """One simulated run of the control experiment (section V.C) and its variations."""

    seed: int = 1
    prior_error_m: float = 0.035
    axis: tuple = (0.0, 1.0, 0.0)
    angle_rad: float = math.pi / 6
    motion_start_s: float = 0.5
    motion_duration_s: float = 1.5
    duration_s: float = 4.0
    noise_force_n: float = 0.05
    noise_torque_nm: float = 0.002
    K_a: float = 350.0
    fulcrum_m: tuple | None = None
    breathing_amplitude_m: float = 0.0
    breathing_frequency_hz: float = 0.0
    force_feedback: bool = True
    kalman: bool = True

    @property
    def hold_from_s(self) -> float:
        return self.motion_start_s + self.motion_duration_s

    def scene_config(self) -> dict:
        scenario = {"seed": self.seed, "abdomen_stiffness": self.K_a,
                    "breathing": {"amplitude": self.breathing_amplitude_m,
                                  "frequency": self.breathing_frequency_hz}}
        if self.fulcrum_m is not None:
            scenario["fulcrum"] = list(self.fulcrum_m)
        return {"scenario": scenario, "tissue": {"enabled": False},
                "sensor": {"noise_force_n": self.noise_force_n,
                           "noise_torque_nm": self.noise_torque_nm}}


@dataclass
class Recording:
    """A run's estimator inputs and ground truth, one entry per control cycle."""

    spec: RunSpec
    fulcrum_true_m: np.ndarray  # the scenario's fulcrum (the prior's reference)
    t_s: np.ndarray  # (K,)
    stamps_ns: list
    samples: list  # K lists of ArmSample
    true_fulcrum_m: np.ndarray  # (K, 3), breathing included
    estimate_m: np.ndarray  # (K, 3), the recording estimator's fused estimate
    pivots_m: np.ndarray  # (K, n, 3)
    abdominal_force_n: np.ndarray  # (K, n), |true force of the port on the instrument|
    sensor_force_n: np.ndarray  # (K, n), |compensated sensor force|
    wall_s: float = 0.0
    metrics: dict = field(default_factory=dict)


def estimator_arms():
    from spas_description.platform import load_platform

    setups = list(load_platform().arms.values())
    return setups, [EstimatorArm.from_setup(s) for s in setups]


def simulate(spec: RunSpec, params: EstimatorParams, controller_params=None) -> Recording:
    """One closed-loop run in-process (module docstring, step 1)."""
    from spas_control.force_position import (
        ControllerParams,
        ForcePositionController,
        pivot_along_shaft,
    )
    from spas_control.geometry import rotation_about_axis
    from spas_control.trajectory import FulcrumMove, MotionLimits, fulcrum_tip_pose
    from spas_control.wrench import CompensationParams, compensate
    from spas_sim.scene import SpasScene

    t_wall = time.monotonic()
    params = dataclasses.replace(params, kalman=spec.kalman, prior_error_m=spec.prior_error_m,
                                 sensor_noise_force_n=spec.noise_force_n,
                                 sensor_noise_torque_nm=spec.noise_torque_nm)
    scene = SpasScene(spec.scene_config())
    setups, arms = estimator_arms()
    n = len(arms)
    F0 = np.array(scene.config.fulcrum_m)
    # the prior a launcher gives the estimator node, from the shafts of the scene's start
    points = start_prior_points(F0, params.prior_error_m,
                                start_q=[scene.joint_state(i + 1)[1][:6] for i in range(n)])
    estimator = FulcrumEstimator(arms, params, prior_mean(points), points)
    comp = [CompensationParams.nominal(s.instrument.mass_kg, s.instrument.com_m) for s in setups]
    cp = controller_params or ControllerParams(force_feedback=spec.force_feedback)
    ctrls = [ForcePositionController(cp, a.model.qdot_max) for a in arms]
    limits = MotionLimits(1.0, 3.0, 0.05, 0.2)
    dt = CONTROL_CYCLE_STEPS * scene.dt_s
    K = int(round(spec.duration_s / dt)) + 1
    rec = Recording(spec, F0, np.arange(K) * dt, [], [], np.zeros((K, 3)), np.zeros((K, 3)),
                    np.zeros((K, n, 3)), np.zeros((K, n)), np.zeros((K, n)))
    moves, previous_ref, pivots = None, [None] * n, [None] * n
    try:
        for k in range(K):
            samples, poses = [], []
            for i in range(n):
                _names, q, qdot, _effort = scene.joint_state(i + 1)
                q, qdot = q[:6], qdot[:6]
                T = arms[i].model.sensor_pose(q)
                w = compensate(scene.wrench_raw(i + 1), T[:3, :3], comp[i])
                samples.append(ArmSample(q, qdot, w, False))
                poses.append(T)
                rec.sensor_force_n[k, i] = np.linalg.norm(w[:3])
                rec.abdominal_force_n[k, i] = np.linalg.norm(scene.abdominal_force(i + 1))
            out = estimator.step(scene.sim_time_ns, samples)
            if moves is None:  # the trajectory generators hold the first pose, then the goal
                moves = []
                for i in range(n):
                    T, L = poses[i], arms[i].length_m
                    depth = float(T[:3, 2] @ (T[:3, 3] + L * T[:3, 2] - out.pivots_m[i]))
                    start = fulcrum_tip_pose(T[:3, :3], depth)
                    goal = fulcrum_tip_pose(
                        rotation_about_axis(spec.axis, spec.angle_rad) @ T[:3, :3], depth)
                    moves.append(FulcrumMove(start, goal, limits, spec.motion_duration_s))
            for i in range(n):
                ref = moves[i].sample(k * dt - spec.motion_start_s)
                omega, rate = _finite_difference(previous_ref[i], ref, dt)
                previous_ref[i] = ref
                T = poses[i]
                anchor, step = T[:3, 3], None  # pivot: along_shaft, as in exp1-4
                if pivots[i] is not None:
                    anchor, step = pivots[i], cp.pivot_rate_max_m_s * dt
                p_F = pivots[i] = pivot_along_shaft(anchor, out.pivots_m[i], T, step)
                d = float(T[:3, 2] @ (p_F - T[:3, 3]))
                J = arms[i].model.shaft_point_jacobian(samples[i].q_rad, d)
                u = ctrls[i].step(T, J, d, p_F, ref[:3, :3], float(ref[:3, 3] @ ref[:3, 2]),
                                  arms[i].length_m, samples[i].wrench, False, dt, omega, rate)
                scene.set_joint_velocity_command(i + 1, u.qdot_rad_s)
            rec.stamps_ns.append(scene.sim_time_ns)
            rec.samples.append(samples)
            rec.true_fulcrum_m[k] = scene.true_fulcrum()
            rec.estimate_m[k] = out.mean_m
            rec.pivots_m[k] = out.pivots_m
            scene.step(CONTROL_CYCLE_STEPS)
    finally:
        scene.close()
    rec.wall_s = time.monotonic() - t_wall
    rec.metrics = run_metrics(rec)
    return rec


def _finite_difference(previous, ref, dt):
    """(ω_ref rad/s, δ̇_ref m/s): the controller node's backward difference of references."""
    from spas_control.force_position import rotation_log

    if previous is None:
        return np.zeros(3), 0.0
    omega = rotation_log(ref[:3, :3] @ previous[:3, :3].T) / dt
    depth = float(ref[:3, 3] @ ref[:3, 2]) - float(previous[:3, 3] @ previous[:3, 2])
    return omega, depth / dt


def error_figures(rec: Recording, estimates_m: np.ndarray) -> tuple[float, float]:
    """(error at the end, RMS over the hold), mm, of (K, 3) estimates against the truth."""
    e = np.linalg.norm(estimates_m - rec.true_fulcrum_m, axis=-1) * 1e3
    hold = rec.t_s >= rec.spec.hold_from_s
    return float(e[-1]), float(np.sqrt(np.mean(e[hold] ** 2)))


def run_metrics(rec: Recording) -> dict:
    """The analysis' metrics (spas_control/analysis/metrics.py) of a recording: est_error_mm
    (fused, per arm), peak and steady (mean of the last 0.5 s) |force|, true and sensor."""
    end, rms = error_figures(rec, rec.estimate_m)
    steady = rec.t_s >= rec.t_s[-1] - 0.5
    arms = {}
    for i in range(rec.pivots_m.shape[1]):
        a_end, a_rms = error_figures(rec, rec.pivots_m[:, i])
        arms[f"arm{i + 1}"] = {
            "est_error_mm": {"end": a_end, "rms_hold": a_rms},
            "peak_force_n": {"true": float(rec.abdominal_force_n[:, i].max()),
                             "sensor": float(rec.sensor_force_n[:, i].max())},
            "steady_force_n": {"true": float(rec.abdominal_force_n[steady, i].mean()),
                               "sensor": float(rec.sensor_force_n[steady, i].mean())}}
    return {"fused": {"est_error_mm": {"end": end, "rms_hold": rms}}, "arms": arms}


def score(specs, params: EstimatorParams) -> tuple[float, list]:
    """(mean RMS over the hold in mm, recordings) of closed-loop runs with `params`."""
    recs = [simulate(spec, params) for spec in specs]
    return float(np.mean([error_figures(r, r.estimate_m)[1] for r in recs])), recs


def coordinate_search(specs, start: EstimatorParams, grid: dict, rounds: int = 2, log=print):
    """Coordinate descent over `grid` (module docstring); returns the best EstimatorParams and
    every (score mm, candidate) scored, best first."""
    scored: dict[tuple, float] = {}

    def evaluate(values: dict) -> float:
        key = tuple(sorted(values.items()))
        if key not in scored:
            params = dataclasses.replace(start, **values)
            scored[key] = score(specs, params)[0]
            log(f"    {scored[key]:.3f} mm  {_text(values)}")
        return scored[key]

    current = {k: getattr(start, k) for k in grid}
    best = evaluate(current)
    for r in range(1, rounds + 1):
        log(f"  round {r}")
        before = dict(current)
        for name, values in grid.items():
            for value in values:
                trial = {**current, name: value}
                s = evaluate(trial)
                if s < best:
                    best, current = s, trial
        if current == before:
            break
    table = sorted(((s, dict(k)) for k, s in scored.items()), key=lambda row: row[0])
    return dataclasses.replace(start, **current), table


def _text(values: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in values.items())


def _seeds(text: str) -> list[int]:
    """"1-6" or "1,3,5" -> seeds; "" -> none."""
    if not text.strip():
        return []
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(x) for x in text.split(",") if x]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds as 'A-B' or 'A,B,C', got {text!r}") \
            from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected seeds >= 0, got {text!r}")
    return seeds


def _stiffnesses(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K_a values like '200,1000', got {text!r}") \
            from None
    if any(not (math.isfinite(k) and k > 0) for k in values):
        raise argparse.ArgumentTypeError(f"expected K_a > 0 N/m, got {text!r}")
    return values


def _summary(recs, label: str) -> str:
    figures = np.array([error_figures(r, r.estimate_m) for r in recs])
    return (f"{label}: fused error at the end mean {figures[:, 0].mean():.2f} mm, worst "
            f"{figures[:, 0].max():.2f} mm; RMS over the hold mean {figures[:, 1].mean():.2f} mm, "
            f"worst {figures[:, 1].max():.2f} mm")


def _force_summary(recs) -> str:
    peak = np.array([[a["peak_force_n"]["true"] for a in r.metrics["arms"].values()]
                     for r in recs])
    steady = np.array([[a["steady_force_n"]["true"] for a in r.metrics["arms"].values()]
                       for r in recs])
    return (f"true abdominal force: peak worst {peak.max():.2f} N (mean {peak.mean():.2f}), "
            f"steady worst {steady.max():.2f} N (mean {steady.mean():.2f})")


def _figures(recs) -> dict:
    f = np.array([error_figures(r, r.estimate_m) for r in recs])
    peak = max(a["peak_force_n"]["true"] for r in recs for a in r.metrics["arms"].values())
    steady = max(a["steady_force_n"]["true"] for r in recs for a in r.metrics["arms"].values())
    return {"end_mm": {"mean": round(float(f[:, 0].mean()), 3),
                       "worst": round(float(f[:, 0].max()), 3)},
            "rms_hold_mm": {"mean": round(float(f[:, 1].mean()), 3),
                            "worst": round(float(f[:, 1].max()), 3)},
            "peak_true_force_n_worst": round(float(peak), 3),
            "steady_true_force_n_worst": round(float(steady), 3)}


def write_tuning(path: Path, params: EstimatorParams, provenance: dict) -> Path:
    import yaml

    values = {k: float(getattr(params, k)) for k in TUNED_FIELDS}
    header = (
        "# Kalman tuning of the fulcrum estimator, written by spas-tune-kalman (spas_control/\n"
        "# tools/tune_kalman.py): the estimator's defaults for Q_m2 (random-walk variance per\n"
        "# cycle, m^2), R_scale (factor on the eq. (3) noise variance along the shaft),\n"
        "# R_lateral_m2 (variance across the shaft, m^2) and min_lateral_force_n (eq. (3) gate,\n"
        "# N); spas_control/estimator.py explains each. Chosen by the lowest mean RMS error of\n"
        "# the fused estimate over the hold on closed-loop simulated training runs (exp4-like,\n"
        "# static and breathing); `provenance` says how, and what held-out runs showed.\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump({"values": values, "provenance": provenance},
                                            sort_keys=False, default_flow_style=None))
    return path


DESCRIPTION = __doc__.split("\n\n", 1)[0]
EPILOG = """\
Printed: every candidate scored (mean RMS over the hold, mm), the chosen values, then the
held-out runs' fused error (end of run and RMS over the hold, mean and worst) and true abdominal
forces, static, breathing and at other wall stiffnesses. Takes ~2 min with the defaults (one
closed-loop run is ~1 s of wall time per 4 s simulated). Exit code 2 on bad arguments.

Examples:
  spas-tune-kalman                                      # writes runs/kalman_tuning-<time>.yaml
  spas-tune-kalman -o config/kalman_tuning.yaml         # new defaults of the estimator
  spas-tune-kalman --train-seeds 101 --breathing-train-seeds 101 --test-seeds 201 \\
      --breathing-test-seeds 201 --rounds 1 --no-write  # a quick look
  spas-tune-kalman -o /tmp/kalman_tuning.yaml --prior-error 0.055
"""


def default_output(now: float | None = None) -> Path:
    """runs/kalman_tuning-<YYYYmmdd-HHMMSS>.yaml in the working directory: never a tracked file."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    return Path("runs") / f"kalman_tuning-{stamp}.yaml"


def check_output(path: Path) -> str | None:
    """Why `path` cannot be written (checked before the minutes of simulation), or None."""
    if path.is_dir():
        return f"{path} is a directory (give a file name)"
    parent = next((p for p in [path.parent, *path.parent.parents] if p.exists()), None)
    if parent is not None and not parent.is_dir():
        return f"{parent} is not a directory"
    if parent is not None and not os.access(parent, os.W_OK):
        return f"{parent} is not writable"
    return None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spas-tune-kalman", description=DESCRIPTION,
                                 epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    seeds = {"metavar": "SEEDS", "type": _seeds}
    ap.add_argument("--train-seeds", default=_seeds("101-104"), **seeds,
                    help="noise seeds of the static training runs (default 101-104)")
    ap.add_argument("--breathing-train-seeds", default=_seeds("101-102"), **seeds,
                    help="seeds of the breathing training runs (default 101-102; '' for none)")
    ap.add_argument("--test-seeds", default=_seeds("201-204"), **seeds,
                    help="held-out static seeds (default 201-204)")
    ap.add_argument("--breathing-test-seeds", default=_seeds("201-202"), **seeds,
                    help="held-out breathing seeds (default 201-202)")
    ap.add_argument("--stiffness-checks", type=_stiffnesses, default=[200.0, 1000.0],
                    metavar="K,K", help="also run the held-out static seeds with these true K_a "
                    "(N/m; the estimator keeps its nominal abdomen_stiffness_n_m), default "
                    "200,1000; '' for none")
    ap.add_argument("--rounds", type=int, default=2, choices=range(1, 6), metavar="N",
                    help="coordinate-descent rounds (default 2)")
    ap.add_argument("--prior-error", type=float, default=0.035, metavar="M",
                    help="prior error along each shaft, m (default 0.035, Table III)")
    ap.add_argument("--noise-force", type=float, default=0.05, metavar="N",
                    help="F/T force noise per axis and sample, N (default 0.05)")
    ap.add_argument("--noise-torque", type=float, default=0.002, metavar="NM",
                    help="F/T torque noise per axis and sample, N*m (default 0.002)")
    ap.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                    help="where to write the result (default: runs/kalman_tuning-<time>.yaml; "
                    "give config/kalman_tuning.yaml to make it the estimator's defaults)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    for train, test, what in ((args.train_seeds, args.test_seeds, "--test-seeds"),
                              (args.breathing_train_seeds, args.breathing_test_seeds,
                               "--breathing-test-seeds")):
        overlap = sorted(set(train) & set(test))
        if overlap:
            ap.error(f"{what}: {overlap} are also training seeds")
    if args.output is None:
        args.output = default_output()
    problem = None if args.no_write else check_output(args.output)
    if problem:
        ap.error(f"-o/--output: {problem}")
    try:
        start = EstimatorParams(prior_error_m=args.prior_error,
                                sensor_noise_force_n=args.noise_force,
                                sensor_noise_torque_nm=args.noise_torque, **START)
    except ValueError as exc:
        ap.error(str(exc))

    def specs(static, breathing):
        common = {"prior_error_m": args.prior_error, "noise_force_n": args.noise_force,
                  "noise_torque_nm": args.noise_torque}
        return ([RunSpec(seed=s, **common) for s in static]
                + [RunSpec(seed=s, **common, **BREATHING) for s in breathing])

    t0 = time.monotonic()
    train = specs(args.train_seeds, args.breathing_train_seeds)
    print(f"training: static seeds {args.train_seeds}, breathing seeds "
          f"{args.breathing_train_seeds} ({len(train)} closed-loop runs per candidate)")
    params, table = coordinate_search(train, start, DEFAULT_GRID, args.rounds)
    chosen = {k: getattr(params, k) for k in TUNED_FIELDS}
    print(f"chosen ({len(table)} candidates, {time.monotonic() - t0:.0f} s): {_text(chosen)}; "
          f"training score {table[0][0]:.3f} mm")
    static_specs = specs(args.test_seeds, [])
    breathing_specs = specs([], args.breathing_test_seeds)
    static = [simulate(s, params) for s in static_specs]
    breathing = [simulate(s, params) for s in breathing_specs]
    print(f"held-out, static seeds {args.test_seeds}:")
    print("  " + _summary(static, "fused") + "\n  " + _force_summary(static))
    if breathing:
        print(f"held-out, breathing 5 mm 0.25 Hz, seeds {args.breathing_test_seeds}:")
        print("  " + _summary(breathing, "fused") + "\n  " + _force_summary(breathing))
    stiffness = {}
    for K_a in args.stiffness_checks:
        recs = [simulate(dataclasses.replace(s, K_a=K_a), params) for s in static_specs]
        stiffness[K_a] = recs
        print(f"held-out static seeds with the wall at K_a = {K_a:g} N/m (estimator nominal "
              f"{params.abdomen_stiffness_n_m:g} N/m):")
        print("  " + _summary(recs, "fused") + "\n  " + _force_summary(recs))
    provenance = {
        "command": "spas-tune-kalman " + " ".join(argv if argv is not None else sys.argv[1:]),
        "runs": (f"closed loop in-process (scene + compensation + estimator + force_position + "
                 f"trapezoid references): exp4-like, prior error {args.prior_error} m, pi/6 "
                 f"about Y in 1.5 s from 0.5 s, 4 s, noise {args.noise_force} N / "
                 f"{args.noise_torque} N*m; breathing runs the same with 5 mm 0.25 Hz, 6 s"),
        "criterion": "min mean RMS fused error over the hold (from 2.0 s) over the training runs",
        "search": f"coordinate descent, {args.rounds} round(s), from {START}",
        "grid": {k: list(v) for k, v in DEFAULT_GRID.items()},
        "train_seeds": {"static": args.train_seeds, "breathing": args.breathing_train_seeds},
        "train_score_mm": round(table[0][0], 3),
        "test_seeds": {"static": args.test_seeds, "breathing": args.breathing_test_seeds},
        "test_static": _figures(static),
    }
    if breathing:
        provenance["test_breathing"] = _figures(breathing)
    for K_a, recs in stiffness.items():
        provenance[f"test_static_K_a_{K_a:g}"] = _figures(recs)
    if not args.no_write:
        print(f"wrote {write_tuning(args.output, params, provenance)}")
    print(f"total {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
