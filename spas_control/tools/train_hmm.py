"""spas-train-hmm: train the tissue-interaction HMM of section III (Fig. 4, Table I) from recorded
rosbag2 bags, labelled by the simulator's true contact, and write the model file the
tissue_detector node loads.

Per bag and arm N it reads `/armN/ft_sensor/wrench` (compensated), `/armN/joint_states`,
`/armN/gripper/command` and `/sim/armN/tip_contact`, keeps the samples (header stamps) present in
all three stamped streams (a re-sent sample counts once), turns each sample into its Table II
symbol exactly as the node does (spas_control.tissue_features: tip velocity from the joint
states, F_v/F_h/F_t from the wrench, O/C from the gripper command held at the sample), labels it
from the true contact (tissue_training.contact_labels: S3 in contact, S2 on the k cycles before an
onset, S4 on the k after a release, S1 elsewhere) and trains λ = (A, B, π) with Baum-Welch from
the supervised estimate (tissue_training.train_circular_hmm, hmmlearn), keeping the ring's zeros.
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spas_control import tissue_quantizer as tq
from spas_control import tissue_training as tt
from spas_control import tissue_viterbi as tv
from spas_control.tissue_features import (
    GRIPPER_THRESHOLD,
    VELOCITY_METHODS,
    closure_at,
    observation_symbols,
)
from spas_control.tools import number_type
from spas_msgs_py import frames, topics

EXIT_BAD_INPUT = 2
DEFAULT_K = 3
DEFAULT_ANCHOR = 3.0
"""Why anchored (semi-supervised MAP) EM by default: plain Baum-Welch (anchor 0) is free to
re-purpose the transition states — on the synthetic push/grasp runs of test_tissue_hmm it took
the full-sequence state agreement with the labels from 0.94 to 0.49 and the held-out touching F1
from 0.951 to 0.916, while anchor = 3 (3× the labelled counts added to the Dirichlet priors)
kept F1 at 0.951 with the shorter onset delay of EM (30 ms median vs 45 ms for the labels-only
estimate). S2/S4 must keep Table I's meaning ("near to touch", "near to not touch"), because
the detector's output is the state, not a likelihood."""

DESCRIPTION = __doc__
EPILOG = f"""\
Bags: rosbag2 directories (MCAP or sqlite3) as the recorder writes them, read by
spas_control.analysis.bag; every arm with the stamped topics is used (or those of --arms). The
run's scenario name and seed (`scenario.name`, `scenario.seed` of the scenario the recorder
stores with the bag), when present, go into the model's provenance. The gripper command held at
a sample is the latest one logged at or before that sample's wrench (bag log times: the recorder
logs a command at the latest /clock, so a command sent on sample k applies from sample k).

Printed: per bag and arm the samples, contact cycles and symbol counts; a progress bar of the
Baum-Welch iterations; the training report (log-likelihood, agreement with the labels before and
after EM, off-ring mass); and the windowed detector (eq. 5, --window, --prior) replayed on the
training runs: touching F1 and onset/release delays. These are training-set figures; held-out
evaluation belongs to spas-analyze.

Written: the model YAML (A, B, π, the Table II thresholds it was trained with, provenance: the
command, bags, seeds, k, anchor, the feature settings, and the training figures). The node
refuses a model whose thresholds or tip-velocity method differ from its parameters.

Choices: --anchor {DEFAULT_ANCHOR:g} by default (anchored EM keeps S2/S4 in their Table I meaning;
plain Baum-Welch, --anchor 0, re-purposes them); --k {DEFAULT_K} label cycles ({DEFAULT_K * 15} ms
at 15 ms) before an onset and after a release. --two-state trains the fully connected 2-state
baseline (tissue_baselines) instead; the node only loads the circular model.

Exit code 2 on unreadable bags, no usable arm, or a bad option.

Examples:
  spas-train-hmm bags/grasp_* bags/push_* bags/free_* -o config/tissue_hmm.yaml
  spas-train-hmm run.bag --arms 1 --k 4 --anchor 0 -o /tmp/plain_bw.yaml
  spas-train-hmm bags/* --two-state -o /tmp/two_state.yaml
"""


class BadInput(ValueError):
    """A bag or an option the tool cannot use (exit code 2)."""


# ============================================================================================
# Bags → per-arm arrays
# ============================================================================================


@dataclass
class ArmRecording:
    """One arm's samples of one bag, in stamp order (T samples)."""

    arm: int
    stamps_ns: np.ndarray  # (T,) int64, header stamps
    q: np.ndarray  # (T, 6) rad
    qd: np.ndarray  # (T, 6) rad/s
    wrench: np.ndarray  # (T, 6) N, N·m, compensated, armN_ft_sensor
    closure: np.ndarray  # (T,) gripper command held at the sample, 0 open … 1 closed
    contact: np.ndarray  # (T,) bool, /sim/armN/tip_contact


@dataclass
class BagRecording:
    path: Path
    scenario: str | None = None  # the run's scenario name, if the bag says
    seed: object = None  # the run's scenario.seed, if the bag says
    arms: dict = field(default_factory=dict)  # arm index -> ArmRecording


_WRENCH_TOPIC = re.compile(r"^/arm([1-9][0-9]*)/ft_sensor/wrench$")


def read_bag(path, arms=None) -> BagRecording:
    """A rosbag2 bag → per-arm arrays, through spas_control.analysis.bag (rosbags, Jazzy
    types; the first message of each stamp). Arms: those with a compensated wrench topic, or
    `arms`; an arm lacking a topic or a common sample raises BadInput."""
    from spas_control.analysis.bag import read_bag as read_arrays

    path = Path(path)
    try:  # analysis.bag reads a bag cut short too, and says so in one line when it cannot
        bag = read_arrays(path)
        names = set(bag.topics)
        found = sorted(int(m.group(1)) for m in map(_WRENCH_TOPIC.match, names) if m)
        wanted = found if arms is None else list(arms)
        if not wanted:
            raise BadInput(f"bag {path}: no /armN/ft_sensor/wrench topic")
    except BadInput:
        raise
    except Exception as exc:  # rosbags raises several types for a bad bag
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BadInput(f"bag {path}: cannot be read: {first}") from None
    section = (bag.scenario or {}).get("scenario") or {}
    recording = BagRecording(path, bag.scenario_name, section.get("seed"))
    for arm in wanted:
        recording.arms[arm] = _arm_arrays(path, arm, bag)
    return recording


def _arm_arrays(path: Path, arm: int, bag) -> ArmRecording:
    streams = {}
    for key, name in (("wrench", topics.wrench(arm)), ("joints", topics.joint_states(arm)),
                      ("contact", topics.sim_tip_contact(arm))):
        streams[key] = bag.get(name)
        if streams[key] is None:
            raise BadInput(f"bag {path}: arm {arm}: no message on {name}")
    w, js, c = streams["wrench"], streams["joints"], streams["contact"]
    stamps = np.intersect1d(np.intersect1d(w.stamp_ns, js.stamp_ns), c.stamp_ns)
    if not stamps.size:
        raise BadInput(f"bag {path}: arm {arm}: no sample stamp common to wrench, joint_states "
                       f"and tip_contact")
    names = frames.arm_joint_names(arm)
    missing = [n for n in names if n not in js.names]
    if missing:
        raise BadInput(f"bag {path}: {topics.joint_states(arm)} lacks {missing}")
    index = [js.names.index(n) for n in names]
    rows = np.searchsorted(js.stamp_ns, stamps)
    q, qd = js.values["position"][rows][:, index], js.values["velocity"][rows][:, index]
    rows_w = np.searchsorted(w.stamp_ns, stamps)
    wrench = w.values["wrench"][rows_w]
    for name, a in (("joint_states", np.hstack((q, qd))), ("ft_sensor/wrench", wrench)):
        if not np.all(np.isfinite(a)):
            raise BadInput(f"bag {path}: arm {arm}: NaN/Inf in {name}")
    gripper = bag.get(topics.gripper_command(arm))
    if gripper is None:
        closure = np.zeros(stamps.size)
    else:
        order = np.argsort(gripper.log_ns, kind="stable")
        closure = closure_at(w.log_ns[rows_w], gripper.log_ns[order],
                             gripper.values["data"][order])
    contact = c.values["position"][np.searchsorted(c.stamp_ns, stamps), 0] > 0.5
    return ArmRecording(arm, stamps.astype(np.int64), q, qd, wrench, closure, contact)


# ============================================================================================
# Report helpers
# ============================================================================================


class ProgressBar:
    """A plain text progress bar on a stream (no tqdm/rich in the venv): redrawn in place on a
    terminal, one line per ~10 % otherwise."""

    def __init__(self, total: int, label: str, stream=None, width: int = 30):
        self.total, self.label, self.width = max(int(total), 1), label, width
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def update(self, done: int, text: str = "") -> None:
        fraction = min(done / self.total, 1.0)
        filled = int(round(fraction * self.width))
        line = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                f"{done}/{self.total} {text}")
        if self.tty:
            self.stream.write("\r" + line)
        elif int(fraction * 10) != self._last_decile:
            self._last_decile = int(fraction * 10)
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self, text: str = "") -> None:
        if self.tty:
            self.stream.write("\n")
        if text:
            self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()


def touching_scores(touching: np.ndarray, contact: np.ndarray) -> dict:
    """Frame scores of a touching flag against the true contact, and the delays (cycles) from
    each true onset / release to the first detected change after it (None if it never comes)."""
    tp = int(np.sum(touching & contact))
    detected, true = int(touching.sum()), int(contact.sum())
    edges = np.diff(contact.astype(np.int8), prepend=0, append=0)
    onsets, releases = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)

    def delay(start, target):
        hits = np.flatnonzero(touching[start:] == target)
        return int(hits[0]) if hits.size else None

    return {"accuracy": float(np.mean(touching == contact)),
            "precision": tp / detected if detected else None,
            "recall": tp / true if true else None,
            "f1": 2 * tp / (detected + true) if detected + true else None,
            "onset_delays": [delay(i, True) for i in onsets],
            "release_delays": [delay(i, False) for i in releases if i < contact.size]}


def _fmt(value, spec=".3f") -> str:
    return "n/a" if value is None else format(value, spec)


# ============================================================================================
# Command line
# ============================================================================================


_number = number_type


def _arms(text: str) -> list:
    try:
        arms = [topics.arm_index(int(a)) for a in text.split(",") if a.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected arm indices like 1,2, got {text!r}") from None
    if not arms:
        raise argparse.ArgumentTypeError("expected at least one arm index")
    return arms


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spas-train-hmm", description=DESCRIPTION, epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    count, non_negative, positive = _number(1, kind=int), _number(0.0), _number(0.0, True)
    t = tq.DEFAULT_THRESHOLDS
    ap.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 bag directories")
    ap.add_argument("-o", "--output", type=Path, required=True, metavar="MODEL",
                    help="model YAML to write (e.g. config/tissue_hmm.yaml)")
    ap.add_argument("--arms", type=_arms, default=None, metavar="N[,N…]",
                    help="arms to use (default: every arm with a compensated wrench topic)")
    ap.add_argument("--k", type=count, default=DEFAULT_K, metavar="CYCLES",
                    help=f"label cycles of S2 before an onset and S4 after a release "
                         f"(default {DEFAULT_K})")
    ap.add_argument("--anchor", type=non_negative, default=DEFAULT_ANCHOR,
                    help=f"weight of the labelled counts in the EM priors; 0 = plain Baum-Welch "
                         f"(default {DEFAULT_ANCHOR:g})")
    ap.add_argument("--smoothing", type=positive, default=1.0,
                    help="Dirichlet pseudo-counts on A (allowed entries) and B (default 1)")
    ap.add_argument("--n-iter", type=_number(0, kind=int), default=100,
                    help="maximum Baum-Welch iterations; 0 = the supervised estimate (default 100)")
    ap.add_argument("--tol", type=non_negative, default=1e-3,
                    help="stop when the log-likelihood gains less than this (default 1e-3)")
    ap.add_argument("--F-min-n", type=non_negative, default=t.F_min_n,
                    help=f"Table II F_min, N (default {t.F_min_n:g}, the paper's)")
    ap.add_argument("--F-max-n", type=non_negative, default=t.F_max_n,
                    help=f"Table II F_max, N (default {t.F_max_n:g}, the paper's)")
    ap.add_argument("--v-min-m-s", type=non_negative, default=t.v_min_m_s,
                    help=f"tip speed below which there is no movement, m/s (default "
                         f"{t.v_min_m_s:g})")
    ap.add_argument("--still-force", choices=tq.STILL_FORCES, default=t.still_force,
                    help="force of Table II's no-movement class: total (F_t, as printed; "
                         "default) or axial (F_v; docs/tissue_detection.md)")
    ap.add_argument("--tip-velocity", choices=VELOCITY_METHODS, default=VELOCITY_METHODS[0],
                    help="tip velocity from J_P(q)·qdot or the finite difference of FK "
                         "(default jacobian; the node's parameter must match)")
    ap.add_argument("--window", type=count, default=10,
                    help="n of eq. (5) for the replay on the training runs (default 10)")
    ap.add_argument("--prior", choices=("pi", "filtered"), default="pi",
                    help="window prior of the replay (default pi)")
    ap.add_argument("--two-state", action="store_true",
                    help="train the 2-state baseline (tissue_baselines) instead")
    ap.add_argument("--note", default="", help="free text stored in the provenance")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args, sys.argv[1:] if argv is None else list(argv))
    except BadInput as exc:
        print(f"spas-train-hmm: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def run(args, argv: list) -> int:
    from spas_control.tissue_baselines import train_two_state_hmm
    from spas_description.platform import load_platform

    try:
        thresholds = tq.QuantizerThresholds(args.F_min_n, args.F_max_n, args.v_min_m_s,
                                            args.still_force)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    platform = load_platform()
    runs, bags = [], []
    bar = ProgressBar(len(args.bags), "reading bags")
    for i, path in enumerate(args.bags):
        recording = read_bag(path, args.arms)
        entry = {"bag": path.name, "path": str(path), "scenario": recording.scenario,
                 "seed": recording.seed, "arms": {}}
        for arm, rec in recording.arms.items():
            name = topics.arm_name(arm)
            try:
                setup = platform.arm(arm, f"bag {path}: arm {arm}")
            except ValueError as exc:
                raise BadInput(str(exc)) from None
            symbols = observation_symbols(setup.model, rec.q, rec.qd, rec.wrench,
                                          rec.closure, rec.stamps_ns, method=args.tip_velocity,
                                          thresholds=thresholds)
            runs.append((f"{path.name}:{name}", rec, symbols))
            entry["arms"][name] = {"samples": int(rec.stamps_ns.size),
                                   "contact_cycles": int(rec.contact.sum())}
        bags.append(entry)
        bar.update(i + 1)
    bar.close(f"{len(runs)} arm runs from {len(bags)} bags")
    if not runs:
        raise BadInput("no usable arm in the bags")
    print(f"{'run':<40} {'samples':>7} {'contact':>7}  symbols "
          f"({' '.join(tq.SYMBOL_NAMES)})")
    for name, rec, symbols in runs:
        counts = np.bincount(symbols, minlength=tq.N_SYMBOLS)
        print(f"{name:<40} {rec.stamps_ns.size:>7} {int(rec.contact.sum()):>7}  "
              f"{' '.join(str(c) for c in counts)}")
    period_s = float(np.median(np.concatenate(
        [np.diff(r.stamps_ns) for _, r, _ in runs if r.stamps_ns.size > 1] or [[15e6]]))) * 1e-9

    symbols = [s for _, _, s in runs]
    contacts = [r.contact for _, r, _ in runs]
    provenance = {
        "trained_by": "spas-train-hmm",
        "command": "spas-train-hmm " + shlex.join(argv),
        "note": args.note,
        "bags": bags,
        "labels": {"source": "/sim/armN/tip_contact", "k": args.k},
        "settings": {"anchor": args.anchor, "smoothing": args.smoothing, "n_iter": args.n_iter,
                     "tol": args.tol},
        "features": {"tip_velocity": args.tip_velocity, "gripper_threshold": GRIPPER_THRESHOLD},
    }
    bar = ProgressBar(args.n_iter, "Baum-Welch")

    def progress(iteration, n_iter, log_likelihood):
        bar.update(iteration, f"log L = {log_likelihood:.1f}")

    common = dict(thresholds=thresholds, smoothing=args.smoothing, n_iter=args.n_iter,
                  tol=args.tol, anchor=args.anchor, progress=progress)
    if args.two_state:
        model, report = train_two_state_hmm(symbols, contacts, **common,
                                            provenance=provenance)
    else:
        labels = [tt.contact_labels(c, args.k) for c in contacts]
        model, report = tt.train_circular_hmm(symbols, labels, **common, provenance=provenance)
    bar.close(f"{report.iterations} iterations, {'converged' if report.converged else 'stopped'}")
    print(f"training ({model.kind}, k = {args.k}, anchor = {args.anchor:g}): {report.summary()}")

    print(f"windowed detector replayed on the training runs (n = {args.window}, prior "
          f"{args.prior}; cycle {period_s * 1e3:.1f} ms):")
    f1s, onsets, releases = [], [], []
    for name, rec, s in runs:
        states, _ = tv.decode_windowed(model, s, args.window, args.prior)
        scores = touching_scores(states == model.touching_state, rec.contact)
        f1s += [scores["f1"]] if scores["f1"] is not None else []
        onsets += [d for d in scores["onset_delays"] if d is not None]
        releases += [d for d in scores["release_delays"] if d is not None]
        print(f"  {name:<40} F1 {_fmt(scores['f1'])}  accuracy {scores['accuracy']:.3f}  "
              f"onset delays {scores['onset_delays']}  release delays "
              f"{scores['release_delays']} cycles")
    summary = {"window": args.window, "prior": args.prior,
               "touching_f1_mean": float(np.mean(f1s)) if f1s else None,
               "onset_delay_ms_median": float(np.median(onsets)) * period_s * 1e3
               if onsets else None,
               "release_delay_ms_median": float(np.median(releases)) * period_s * 1e3
               if releases else None}
    print(f"  mean touching F1 {_fmt(summary['touching_f1_mean'])}, median onset delay "
          f"{_fmt(summary['onset_delay_ms_median'], '.0f')} ms, median release delay "
          f"{_fmt(summary['release_delay_ms_median'], '.0f')} ms (training data)")
    model.provenance["replay_on_training_data"] = summary
    args.output.parent.mkdir(parents=True, exist_ok=True)
    model.save(args.output)
    note = f"# PROVENANCE: {args.note}\n" if args.note else "# PROVENANCE: see 'provenance'\n"
    args.output.write_text(note + f"# regenerate: {provenance['command']}\n"
                           + args.output.read_text())
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
