"""spas-tissue-dataset: simulated, labelled bags for the tissue-interaction detector, its
training on them, and its held-out evaluation against the baselines (docs/tissue_detection.md).

  generate DIR   grasp / push / free_motion runs (lockstep, composed) with randomised tissue,
                 press force, speeds, sensor noise and seed, one bag per run under DIR/train/,
                 DIR/heldout/, DIR/heldout_ff/; DIR/manifest.yaml lists every run's --set values
  train DIR      spas-train-hmm on DIR/train/* (options after `--` go to spas-train-hmm)
  cv DIR         2-fold cross-validation on DIR/train/* over quantizer thresholds, label
                 margin k, anchor, window n and prior
  gating DIR     grasp.yaml with and without the tissue detector in the graph: fused estimate
                 error side by side
  evaluate DIR   the detectors re-run offline on DIR/heldout/* (Table II symbols as the node
                 computes them, eq. (5) as it decodes them): frame accuracy, precision / recall /
                 F1 of touching, onset / release latency (ms), false touching on contact-free
                 arms, for the circular 4-state HMM, the 2-state HMM and the force threshold

The split (TRAIN / HELDOUT): held-out runs use other seeds AND parameter intervals that no
training run uses. The draws come from a fixed numpy seed per split, so `generate` writes the
same runs every time.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from spas_control.tools import tool_command

EXIT_BAD_INPUT = 2
ACTIONS = ("grasp", "push", "free_motion")
SPLITS = ("train", "heldout", "heldout_ff")

REST_DEPTH_ARM2_M = 0.1054
"""Depth of arm 2's tip below the true fulcrum at its start pose, where it stays until the first
action when the controllers pivot about the true fulcrum (grasp/push runs here: no estimator,
FIXED_PIVOT_NODES, prior error 0; measured)."""
VERTICAL_PER_INSERTION = 0.735
"""World-z descent of arm 2's tip per metre of insertion (its shaft is ~43 deg off vertical)."""

RAMP_S = 0.3
"""Added to distance / speed for a goal's duration: the trapezoid's acceleration and braking
(trajectory limits 0.05 m/s, 0.2 m/s^2 need 0.25 s more than distance / 0.05 m/s)."""

# Intervals per split; a draw picks one interval (uniformly) then a value in it.
TRAIN = {
    "seed0": 100,
    "runs": {"grasp": 4, "push": 4, "free_motion": 4},
    "tissue.depth": [(0.109, 0.111), (0.1145, 0.1155)],  # m below the fulcrum
    "tissue.stiffness": [(300.0, 420.0), (760.0, 940.0)],  # N/m
    "press_force_n": [(2.5, 3.4), (5.0, 5.9)],  # N, normal force at the planned press depth
    "speed_m_s": [(0.022, 0.0255), (0.0315, 0.035)],  # m/s, insertion speed of the moves
    "sensor.noise_force_n": [(0.03, 0.039), (0.061, 0.069)],  # N per sample
    "scenario.abdomen_stiffness": [(500.0, 640.0), (800.0, 940.0)],  # N/m, free_motion
    "estimator.prior_error": [(0.030, 0.036), (0.042, 0.048)],  # m, free_motion
    "angle_rad": [(0.15, 0.175), (0.225, 0.25)],  # rad, free_motion lateral moves
}
HELDOUT = {
    "seed0": 200,
    "runs": {"grasp": 3, "push": 3, "free_motion": 3},
    "tissue.depth": [(0.1115, 0.114), (0.116, 0.118)],
    "tissue.stiffness": [(430.0, 750.0), (950.0, 1100.0)],
    "press_force_n": [(3.6, 4.8), (6.1, 6.5)],
    "speed_m_s": [(0.026, 0.031)],
    "sensor.noise_force_n": [(0.04, 0.06), (0.07, 0.08)],
    "scenario.abdomen_stiffness": [(650.0, 790.0), (950.0, 1000.0)],
    "estimator.prior_error": [(0.0365, 0.0415)],
    "angle_rad": [(0.18, 0.22)],
}
HELDOUT_FF = {**HELDOUT, "seed0": 300, "runs": {"grasp": 0, "push": 0, "free_motion": 3},
              "controller.force_feedback": True}
"""A second held-out set: free motion drawn from the held-out intervals with the force loop ON
(the paper's scheme), other seeds."""
RANGES = {"train": TRAIN, "heldout": HELDOUT, "heldout_ff": HELDOUT_FF}


@dataclass
class RunSpec:
    name: str
    split: str
    action: str
    seed: int
    sets: dict  # dotted scenario key -> value (given to spas-launch --set)
    drawn: dict  # the drawn parameters (for the manifest)

    def set_args(self) -> list:
        return [f"{k}={_flow(v)}" for k, v in self.sets.items()]


def _flow(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=10_000).strip().removesuffix(
        "\n...").strip()


def _draw(rng, intervals) -> float:
    lo, hi = intervals[int(rng.integers(len(intervals)))]
    return float(rng.uniform(lo, hi))


def _r(x: float, digits: int = 4) -> float:
    return float(round(x, digits))


def plan(split: str) -> list:
    """The runs of one split, in a fixed order (same draws every call)."""
    ranges = RANGES[split]
    rng = np.random.default_rng(ranges["seed0"])
    runs = []
    seed = ranges["seed0"]
    for action in ACTIONS:
        for _ in range(ranges["runs"][action]):
            seed += 1
            d = {"noise_force_n": _r(_draw(rng, ranges["sensor.noise_force_n"]), 3),
                 "speed_m_s": _r(_draw(rng, ranges["speed_m_s"]))}
            sets = {"scenario.seed": seed, "sensor.noise_force_n": d["noise_force_n"],
                    "detector.enabled": False}
            v = d["speed_m_s"]
            if action in ("grasp", "push"):
                d["depth_m"] = _r(_draw(rng, ranges["tissue.depth"]))
                d["stiffness_n_m"] = _r(_draw(rng, ranges["tissue.stiffness"]), 1)
                d["press_force_n"] = _r(_draw(rng, ranges["press_force_n"]), 2)
                press_m = d["press_force_n"] / d["stiffness_n_m"]
                insertion = _r((d["depth_m"] - REST_DEPTH_ARM2_M + press_m)
                               / VERTICAL_PER_INSERTION)
                t_down = _r(insertion / v + RAMP_S, 3)
                sets.update({"tissue.depth": d["depth_m"], "tissue.stiffness": d["stiffness_n_m"],
                             "estimator.prior_error": 0.0, "controller.wait_for_estimate": False,
                             "controller.force_feedback": False, "controller.pivot": "point"})
                if action == "grasp":
                    t_grasp = _r(1.0 + t_down + 0.2, 3)
                    t_up = _r(t_grasp + 0.4, 3)
                    up = _r(insertion + 0.01)
                    d_up = _r(up / v + RAMP_S, 3)
                    t_release = _r(t_up + 0.6 * d_up, 3)
                    actions = [
                        {"time": 1.0, "arm": 2, "label": "down",
                         "goal": {"insertion_delta": insertion, "duration": t_down}},
                        {"time": t_grasp, "arm": 2, "label": "grasp", "gripper": 1.0},
                        {"time": t_up, "arm": 2, "label": "up",
                         "goal": {"insertion_delta": -up, "duration": d_up}},
                        {"time": t_release, "arm": 2, "label": "release", "gripper": 0.0}]
                    duration = t_up + d_up + 0.8
                else:
                    hold = _r(float(rng.uniform(0.5, 1.0)), 3)
                    t_out = _r(1.0 + t_down + hold, 3)
                    actions = [
                        {"time": 1.0, "arm": 2, "label": "press",
                         "goal": {"insertion_delta": insertion, "duration": t_down}},
                        {"time": t_out, "arm": 2, "label": "withdraw",
                         "goal": {"insertion_delta": -insertion, "duration": t_down}}]
                    duration = t_out + t_down + 0.8
            else:
                d["abdomen_stiffness_n_m"] = _r(_draw(rng, ranges["scenario.abdomen_stiffness"]),
                                                1)
                d["prior_error_m"] = _r(_draw(rng, ranges["estimator.prior_error"]))
                angle = _r(_draw(rng, ranges["angle_rad"]))
                d["angle_rad"] = angle
                sets.update({"scenario.abdomen_stiffness": d["abdomen_stiffness_n_m"],
                             "estimator.prior_error": d["prior_error_m"],
                             "controller.force_feedback": bool(
                                 ranges.get("controller.force_feedback", False)),
                             "controller.pivot": "along_shaft"})
                # along_shaft: the pivot follows the estimate at most at pivot_rate_max_m_s,
                # so the first moves pivot about a wrong point and the abdomen pushes back
                # (pinned: the controller's default pivot mode has changed before)
                scale = 0.03 / v  # move durations scale with the drawn speed
                moves = [("lateral +X", {"axis": [1.0, 0.0, 0.0], "angle": angle}, 1.0),
                         ("lateral -X", {"axis": [1.0, 0.0, 0.0], "angle": -angle}, 1.0),
                         ("in", {"insertion_delta": 0.02}, 0.8),
                         ("out", {"insertion_delta": -0.02}, 0.8),
                         ("lateral +Y", {"axis": [0.0, 1.0, 0.0], "angle": angle}, 1.0)]
                t, actions = 0.5, []
                for label, goal, base in moves:
                    dur = _r(base * scale, 3)
                    actions.append({"time": _r(t, 3), "arm": "all", "label": label,
                                    "goal": {**goal, "duration": dur}})
                    t += dur + 0.2
                duration = t + 0.6
            sets["scenario.duration"] = _r(duration, 3)
            sets["actions"] = actions
            runs.append(RunSpec(f"{action}_s{seed}", split, action, seed, sets, d))
    return runs


FIXED_PIVOT_NODES = ("sim_bridge", "wrench_compensator", "trajectory_generator",
                     "force_position_controller", "experiment", "recorder")
"""The grasp / push runs' graph: no fulcrum_estimator (and no detector), the controllers pivot
about their prior, the true fulcrum (prior error 0), with the force loop off. So the recorded
interaction does not depend on a detector's gating (nor on the model shipped when the data were
made): without gating the estimator would take the tissue force for the abdomen's (eq. 3
assumes F_P = 0) and the controllers would drive the tip along the shaft after the corrupted
estimate, deeper into the tissue. With the detector in the loop the estimate is held while the
tip touches, which is what a fixed pivot at the true fulcrum reproduces."""


def _launcher() -> list:
    return tool_command("spas-launch", "spas_control.launch.cli")


def launch_command(run: RunSpec, root: Path) -> list:
    nodes = [] if run.action == "free_motion" else ["--nodes", ",".join(FIXED_PIVOT_NODES)]
    return (_launcher() + [run.action, "--lockstep", "--composed",
                           "--bag", str(root / run.split / run.name),
                           "--run-dir", str(root / "runs" / run.name)] + nodes + ["--set"]
            + run.set_args())


def write_manifest(root: Path, runs: list) -> Path:
    path = root / "manifest.yaml"
    data = {"generated_by": "spas-tissue-dataset generate",
            "ranges": {s: {k: v for k, v in RANGES[s].items()} for s in SPLITS},
            "runs": [{"name": r.name, "split": r.split, "action": r.action, "seed": r.seed,
                      "drawn": r.drawn, "bag": f"{r.split}/{r.name}",
                      "command": shlex.join(["spas-launch"] + launch_command(r, root)[1:])}
                     for r in runs]}
    path.write_text(yaml.safe_dump(data, sort_keys=False, width=200))
    return path


RUN_PROBLEMS = ("PROTECTIVE STOP", "not completed", "refused goal")
"""Log lines that make a recorded run unusable even when spas-launch exits 0 (the safety
monitor's stop holds the arms; a goal the generator refused leaves the action undone)."""


def run_problems(log: Path) -> list:
    try:
        text = log.read_text()
    except OSError:
        return [f"no log {log}"]
    return [p for p in RUN_PROBLEMS if p in text]


def cmd_generate(args) -> int:
    root = args.dir
    splits = SPLITS if args.split == "all" else (args.split,)
    runs = [r for s in splits for r in plan(s)]
    if args.only:
        runs = [r for r in runs if r.name in args.only]
        if not runs:
            print(f"spas-tissue-dataset: --only {args.only}: no such run", file=sys.stderr)
            return EXIT_BAD_INPUT
    if args.list:
        for r in runs:
            print(f"{r.split:<8} {r.name:<18} {r.drawn}")
        return 0
    root.mkdir(parents=True, exist_ok=True)
    (root / "logs").mkdir(exist_ok=True)
    write_manifest(root, [r for s in SPLITS for r in plan(s)])
    todo = [r for r in runs if args.force or not (root / r.split / r.name).exists()]
    print(f"{len(runs)} runs, {len(runs) - len(todo)} already recorded, {len(todo)} to run "
          f"({args.jobs} at a time)")
    failed = []
    pending = list(todo)
    active: list = []
    started = time.monotonic()
    done = 0
    while pending or active:
        while pending and len(active) < args.jobs:
            r = pending.pop(0)
            bag = root / r.split / r.name
            if bag.exists():
                import shutil

                shutil.rmtree(bag)
            bag.parent.mkdir(parents=True, exist_ok=True)
            log = open(root / "logs" / f"{r.name}.log", "w")
            env = dict(os.environ)
            env.pop("ROS_DOMAIN_ID", None)  # the launcher reserves a free one per run
            active.append((r, subprocess.Popen(launch_command(r, root), stdout=log,
                                               stderr=subprocess.STDOUT, env=env), log))
        for item in list(active):
            r, proc, log = item
            if proc.poll() is None:
                continue
            log.close()
            active.remove(item)
            done += 1
            problems = run_problems(root / "logs" / f"{r.name}.log")
            status = ("ok" if proc.returncode == 0 and not problems
                      else f"FAILED (exit {proc.returncode}{''.join('; ' + p for p in problems)})")
            if status != "ok":
                failed.append(r.name)
            print(f"[{done}/{len(todo)}] {r.split}/{r.name}: {status}  "
                  f"({time.monotonic() - started:.0f} s)", flush=True)
        time.sleep(0.2)
    if failed:
        print(f"failed: {failed} (logs in {root / 'logs'})", file=sys.stderr)
        return 1
    print(f"bags under {', '.join(str(root / s) for s in splits)}; manifest "
          f"{root / 'manifest.yaml'}")
    return 0


def split_bags(root: Path, split: str) -> list:
    bags = sorted(p for p in (root / split).glob("*") if p.is_dir())
    if not bags:
        raise ValueError(f"no bags under {root / split} (run: spas-tissue-dataset generate "
                         f"{root})")
    return bags


def cmd_train(args) -> int:
    from spas_control.tools import train_hmm

    bags = [str(b) for b in split_bags(args.dir, "train")]
    note = (f"trained on {len(bags)} SIMULATED bags (PyBullet scene, lockstep, composed) of "
            f"grasp, push and free_motion written by 'spas-tissue-dataset generate {args.dir}' "
            f"(parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out "
            f"evaluation: 'spas-tissue-dataset evaluate {args.dir} --model {args.output}'. "
            f"Regenerate: spas-tissue-dataset generate {args.dir} && spas-tissue-dataset train "
            f"{args.dir} -o {args.output}"
            + (f" -- {shlex.join(args.extra)}" if args.extra else ""))
    return train_hmm.main(bags + ["-o", str(args.output), "--note", note] + list(args.extra))


# ============================================================================ evaluation


@dataclass
class ArmRun:
    bag: str
    action: str
    arm: str
    symbols: np.ndarray
    contact: np.ndarray
    F_t: np.ndarray
    abdominal_peak_n: float | None


def load_runs(bags, thresholds, method) -> list:
    """Bags → per-arm symbol sequences (as the node computes them), contact, F_t."""
    from spas_control import tissue_quantizer as tq
    from spas_control.analysis.bag import read_bag as read_arrays
    from spas_control.tissue_features import observation_symbols
    from spas_control.tools.train_hmm import read_bag
    from spas_description.platform import load_platform
    from spas_msgs_py import topics

    arms = load_platform().arms
    out = []
    for path in bags:
        rec = read_bag(path)
        action = rec.scenario or Path(path).name.split("_s")[0]
        truth = read_arrays(path, [topics.sim_abdominal_force(a) for a in rec.arms])
        for arm, r in rec.arms.items():
            name = topics.arm_name(arm)
            symbols = observation_symbols(arms[name].model, r.q, r.qd, r.wrench, r.closure,
                                          r.stamps_ns, thresholds=thresholds, method=method)
            abd = truth.get(topics.sim_abdominal_force(arm))
            peak = (float(np.linalg.norm(abd.values["vector"], axis=1).max())
                    if abd is not None else None)
            out.append(ArmRun(Path(path).name, action, name, symbols, r.contact,
                              tq.force_components(r.wrench)[2], peak))
    return out


def evaluate(runs, detectors: dict, period_s: float) -> dict:
    """detectors: name -> callable(ArmRun) -> touching (bool array). Returns
    {detector: {group: scores}} with groups grasp, push, free_motion, contact (grasp + push,
    the arms that touch), free (every arm without contact), all."""
    from spas_control.tissue_evaluation import Tally

    results = {}
    for det, fn in detectors.items():
        tallies = {g: Tally() for g in ("grasp", "push", "free_motion", "contact", "free", "all")}
        for r in runs:
            touching = fn(r)
            groups = [r.action, "all"]
            groups.append("contact" if r.contact.any() else "free")
            for g in groups:
                if g in tallies:
                    tallies[g].add(r.contact, touching)
        results[det] = {g: t.scores(period_s) for g, t in tallies.items()}
    return results


def _f(x, spec=".3f"):
    return "n/a" if x is None else format(x, spec)


def markdown(results: dict) -> str:
    lines = ["| detector | runs | frames | accuracy | precision | recall | F1 | onset ms "
             "median / max | release ms median / max | missed edges | false touching frames "
             "(free arms touched) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for det, groups in results.items():
        for g in ("grasp", "push", "contact", "free_motion", "free", "all"):
            s = groups[g]
            if not s["frames"]:
                continue
            lines.append(
                f"| {det} | {g} | {s['frames']} | {_f(s['accuracy'])} | {_f(s['precision'])} | "
                f"{_f(s['recall'])} | {_f(s['f1'])} | {_f(s['onset_latency_ms_median'], '.0f')}"
                f" / {_f(s['onset_latency_ms_max'], '.0f')} | "
                f"{_f(s['release_latency_ms_median'], '.0f')} / "
                f"{_f(s['release_latency_ms_max'], '.0f')} | "
                f"{s['onsets_missed'] + s['releases_missed']} | {s['false_touching_frames']} "
                f"({s['free_runs_touched']}/{s['free_runs']}) |")
    return "\n".join(lines)


def cmd_evaluate(args) -> int:
    from spas_control import tissue_hmm as th
    from spas_control import tissue_viterbi as tv
    from spas_control.tissue_baselines import (
        ForceThresholdDetector,
        TwoStateHMM,
        train_two_state_hmm,
    )

    model = th.CircularHMM.load(args.model)
    method = (model.provenance.get("features") or {}).get("tip_velocity", "jacobian")
    settings = model.provenance.get("settings") or {}
    q = model.thresholds
    held = load_runs(split_bags(args.dir, args.split), q, method)
    if args.split == "train":
        print("NOTE: --split train scores the TRAINING runs (not a held-out figure)")
    if args.two_state_model:
        two = TwoStateHMM.load(args.two_state_model)
    else:
        train = load_runs(split_bags(args.dir, "train"), q, method)
        two, _ = train_two_state_hmm(
            [r.symbols for r in train], [r.contact for r in train], thresholds=q,
            smoothing=float(settings.get("smoothing", 1.0)),
            n_iter=int(settings.get("n_iter", 100)), tol=float(settings.get("tol", 1e-3)),
            anchor=float(settings.get("anchor", 3.0)))
    n, prior = args.window, args.prior
    force = ForceThresholdDetector(F_on_n=q.F_max_n, F_off_n=q.F_min_n)
    detectors = {
        "circular 4-state HMM": lambda r: tv.decode_windowed(model, r.symbols, n, prior)[0]
        == model.touching_state,
        "2-state HMM": lambda r: tv.decode_windowed(two, r.symbols, n, prior)[0]
        == two.touching_state,
        f"force threshold ({q.F_max_n:g} N on / {q.F_min_n:g} N off)":
            lambda r: force.detect(r.F_t),
    }
    results = evaluate(held, detectors, args.period_s)
    print(f"{args.split} runs of {args.dir}: {len({r.bag for r in held})} bags, {len(held)} arm "
          f"runs; model {args.model}; window n = {n}, prior {prior}; quantizer F_min "
          f"{q.F_min_n:g} N, F_max {q.F_max_n:g} N, v_min {q.v_min_m_s:g} m/s, still force "
          f"{q.still_force}")
    free = [r for r in held if r.action == "free_motion" and r.abdominal_peak_n is not None]
    if free:
        print("free_motion peak true abdominal force per arm run, N: "
              + ", ".join(f"{r.bag}:{r.arm} {r.abdominal_peak_n:.2f}" for r in free))
    print(markdown(results))
    if args.json:
        args.json.write_text(yaml.safe_dump(results, sort_keys=False))
        print(f"wrote {args.json}")
    return 0


def cmd_cv(args) -> int:
    """2-fold cross-validation on the TRAIN split (bags alternately in fold A and B; each fold
    decoded with the model trained on the other): the figures the settings were chosen by, so
    that the held-out split is scored once, with the settings fixed."""
    import itertools

    from spas_control import tissue_hmm as th
    from spas_control import tissue_quantizer as tq
    from spas_control import tissue_training as tt
    from spas_control import tissue_viterbi as tv

    bags = split_bags(args.dir, "train")
    print("| F_min N | F_max N | still force | k | anchor | n | prior | touching F1 | onset ms "
          "median / max | release ms median / max | false touching frames (free arms touched) |")
    print("|---:|---:|---|---:|---:|---:|---|---:|---:|---:|---:|")
    for F_min, F_max, still in itertools.product(args.F_min_n, args.F_max_n, args.still_force):
        q = tq.QuantizerThresholds(F_min, F_max, args.v_min_m_s, still)
        runs = load_runs(bags, q, "jacobian")
        names = sorted({r.bag for r in runs})
        folds = (set(names[0::2]), set(names[1::2]))
        for k, anchor in itertools.product(args.k, args.anchor):
            models = []
            for fold in folds:
                train = [r for r in runs if r.bag not in fold]
                models.append(tt.train_circular_hmm(
                    [r.symbols for r in train], [tt.contact_labels(r.contact, k) for r in train],
                    thresholds=q, anchor=anchor)[0])
            for n, prior in itertools.product(args.window, args.prior):
                def detect(r, n=n, prior=prior, models=models, folds=folds):
                    model = models[0] if r.bag in folds[0] else models[1]
                    return tv.decode_windowed(model, r.symbols, n, prior)[0] == th.S3_TT

                res = evaluate(runs, {"cv": detect}, args.period_s)["cv"]
                c, free = res["contact"], res["free"]
                print(f"| {F_min:g} | {F_max:g} | {still} | {k} | {anchor:g} | {n} | {prior} | "
                      f"{_f(c['f1'])} | {_f(c['onset_latency_ms_median'], '.1f')} / "
                      f"{_f(c['onset_latency_ms_max'], '.0f')} | "
                      f"{_f(c['release_latency_ms_median'], '.1f')} / "
                      f"{_f(c['release_latency_ms_max'], '.0f')} | "
                      f"{free['false_touching_frames']} ({free['free_runs_touched']}/"
                      f"{free['free_runs']}) |", flush=True)
    return 0


# ============================================================================ closed loop


GATING_ARM1_MOTION = {"time": 1.8, "arm": 1, "label": "arm 1 lateral during the grasp",
                      "goal": {"axis": [1.0, 0.0, 0.0], "angle": 0.15, "duration": 1.5}}
"""Added to grasp.yaml's actions by `gating`: arm 1 moves about the fulcrum estimate while arm 2
touches and grasps, so a corrupted estimate shows as abdominal force on arm 1."""


def gating_runs(root: Path, scenario: str, extra_sets: list) -> dict:
    """name -> spas-launch command of the two closed-loop runs: with the tissue detector in the
    graph (it gates the estimator, Fig. 3, and freezes the controllers' force loop while
    touching) and without it (`detector.enabled` routes to both nodes' use_tissue_state)."""
    from spas_control.launch.scenario import load_scenario

    base = load_scenario(scenario, list(extra_sets)).data
    actions = sorted(list(base.get("actions") or []) + [GATING_ARM1_MOTION],
                     key=lambda a: a["time"])
    runs = {}
    for name, gated in (("gating_on", True), ("gating_off", False)):
        sets = [f"detector.enabled={str(gated).lower()}", f"actions={_flow(actions)}"] + list(
            extra_sets)
        runs[name] = (_launcher() + [scenario, "--lockstep", "--composed",
                                     "--bag", str(root / name), "--run-dir",
                                     str(root / "runs" / name), "--set"] + sets)
    return runs


def gating_figures(bag_path: Path) -> dict:
    """Fused estimate error (end, RMS over the hold, max and RMS while an arm touches, mm) and
    peak true abdominal force per arm (N) of one closed-loop run."""
    from spas_control.analysis import metrics
    from spas_control.analysis.bag import read_bag as read_arrays
    from spas_msgs_py import topics

    bag = read_arrays(bag_path)
    result = metrics.run_metrics(bag)
    fused = result.metrics["fused"]["est_error_mm"]
    t, err = metrics.estimate_error_series(bag, None)
    touching = np.zeros(t.size, dtype=bool)
    for n in bag.arms:
        c = bag.get(topics.sim_tip_contact(n))
        if c is not None:
            held, _ = metrics.held(t, c.stamp_ns, c.values["position"][:, 0])
            touching |= np.asarray(held) > 0.5
    during = err[touching] * 1e3
    return {"end_mm": fused["end"], "rms_hold_mm": fused["rms_hold"],
            "max_in_contact_mm": float(during.max()) if during.size else None,
            "rms_in_contact_mm": float(np.sqrt(np.mean(during ** 2))) if during.size else None,
            "peak_abdominal_n": {a: v["peak_force_n"]["true"]
                                 for a, v in result.metrics["arms"].items()}}


def cmd_gating(args) -> int:
    runs = gating_runs(args.dir, args.scenario, args.set or [])
    args.dir.mkdir(parents=True, exist_ok=True)
    for name, cmd in runs.items():
        bag = args.dir / name
        if bag.exists() and not args.force:
            print(f"{name}: {bag} exists (--force re-runs it)")
            continue
        if bag.exists():
            import shutil

            shutil.rmtree(bag)
        print(f"{name}: {shlex.join(['spas-launch'] + cmd[1:])}", flush=True)
        log = args.dir / f"{name}.log"
        with open(log, "w") as f:
            code = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
        if code != 0:
            print(f"{name}: spas-launch exit {code} (log {log})", file=sys.stderr)
            return 1
    print("| run | fused error end, mm | RMS over the hold, mm | max while touching, mm | "
          "RMS while touching, mm | peak true abdominal force arm1 / arm2, N |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in runs:
        f = gating_figures(args.dir / name)
        peaks = " / ".join(_f(v, ".2f") for v in f["peak_abdominal_n"].values())
        print(f"| {name} | {_f(f['end_mm'], '.2f')} | {_f(f['rms_hold_mm'], '.2f')} | "
              f"{_f(f['max_in_contact_mm'], '.2f')} | {_f(f['rms_in_contact_mm'], '.2f')} | "
              f"{peaks} |")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from spas_control.tools import number_type

    ap = argparse.ArgumentParser(prog="spas-tissue-dataset", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="examples:\n"
                                 "  spas-tissue-dataset generate /tmp/spas-tissue\n"
                                 "  spas-tissue-dataset train /tmp/spas-tissue -o "
                                 "config/tissue_hmm.yaml\n"
                                 "  spas-tissue-dataset evaluate /tmp/spas-tissue --model "
                                 "config/tissue_hmm.yaml\n"
                                 "exit status: 0 ok, 1 a run failed, 2 bad input.")
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="record the train and held-out bags")
    g.add_argument("dir", type=Path, metavar="DIR", help="dataset directory")
    g.add_argument("--split", choices=SPLITS + ("all",), default="all")
    g.add_argument("--only", nargs="+", metavar="NAME", help="only these runs (see --list)")
    g.add_argument("--list", action="store_true", help="print the runs and their draws, run "
                   "nothing")
    g.add_argument("--jobs", type=number_type(1, kind=int), default=1,
                   help="runs at a time (default 1)")
    g.add_argument("--force", action="store_true", help="re-record bags that exist")
    g.set_defaults(func=cmd_generate)
    t = sub.add_parser("train", help="spas-train-hmm on DIR/train/*; spas-train-hmm options "
                       "after `--` (train DIR -o MODEL -- --k 1 --anchor 30)")
    t.add_argument("dir", type=Path, metavar="DIR")
    t.add_argument("-o", "--output", type=Path, required=True, metavar="MODEL")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="held-out scores of the three detectors")
    e.add_argument("dir", type=Path, metavar="DIR")
    e.add_argument("--model", type=Path, required=True, help="circular model file")
    e.add_argument("--two-state-model", type=Path, default=None,
                   help="2-state model file (default: trained here on DIR/train)")
    e.add_argument("--split", choices=SPLITS, default="heldout",
                   help="runs to score (default heldout; train = training-set figures)")
    e.add_argument("--window", type=number_type(1, kind=int), default=10,
                   help="n of eq. (5) (default 10, config/tissue_detector.yaml)")
    e.add_argument("--prior", choices=("pi", "filtered"), default="pi")
    e.add_argument("--period-s", type=number_type(0.0, True), default=0.015,
                   help="control cycle, s (default 0.015)")
    e.add_argument("--json", type=Path, default=None, help="also write the scores (YAML)")
    e.set_defaults(func=cmd_evaluate)
    v = sub.add_parser("cv", help="2-fold cross-validation on DIR/train (how the settings "
                       "were chosen); several values per option make a grid")
    v.add_argument("dir", type=Path, metavar="DIR")
    v.add_argument("--F-min-n", type=number_type(0.0), nargs="+", default=[0.5])
    v.add_argument("--F-max-n", type=number_type(0.0), nargs="+", default=[2.0])
    v.add_argument("--v-min-m-s", type=number_type(0.0), default=0.005)
    v.add_argument("--still-force", choices=("total", "axial"), nargs="+", default=["total"])
    v.add_argument("--k", type=number_type(1, kind=int), nargs="+", default=[1])
    v.add_argument("--anchor", type=number_type(0.0), nargs="+", default=[30.0])
    v.add_argument("--window", type=number_type(1, kind=int), nargs="+", default=[10])
    v.add_argument("--prior", choices=("pi", "filtered"), nargs="+", default=["pi"])
    v.add_argument("--period-s", type=number_type(0.0, True), default=0.015)
    v.set_defaults(func=cmd_cv)
    c = sub.add_parser("gating", help="closed loop: the grasp with the estimator gated by the "
                       "detector and without, fused estimate error side by side")
    c.add_argument("dir", type=Path, metavar="DIR", help="where the two bags go")
    c.add_argument("--scenario", default="grasp", help="scenario (default grasp; arm 1 gets a "
                   "lateral move during the contact)")
    c.add_argument("--set", nargs="+", metavar="KEY=VALUE", help="more spas-launch --set")
    c.add_argument("--force", action="store_true", help="re-run bags that exist")
    c.set_defaults(func=cmd_gating)
    return ap


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    args = build_parser().parse_args(argv)
    args.extra = extra
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"spas-tissue-dataset: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
