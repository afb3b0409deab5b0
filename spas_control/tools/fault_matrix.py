"""spas-fault-matrix: inject each fault into the control experiment and print the fault matrix
— one row per fault, measured from the run's bag (spas_control.analysis.faults; the list and
the reactions: docs/SAFETY.md).

Each row is one run of exp4 in REALTIME mode (where watchdogs matter: a lockstep bridge waits
for every answer, so nothing moves on stale data), under the launcher in its default layout
(the bridge apart, every other node in the stack process; the rows that kill a node of the
stack: one process per node), recorded, with one entry in `faults:`
(spas_control.faults) at `--fault-time` s of simulated time, during the π/6 rotation (moved to
start at 1.5 s, `MOTION_START_S`). A row is green when:
- the expected reaction happened: the protective stop latched with the expected cause (kind and
  stream), or for SIGINT/SIGTERM an orderly stop (the launcher exits 130);
- an arm was moving at the fault (> 0.01 rad/s applied: else stopping proves nothing);
- nothing tripped before the fault (a spurious stop would hide a missing reaction);
- every arm applies zero velocity within one cycle of the detection (`/sim/armN/applied_command`);
- no non-finite command was published (0 of all `/armN/joint_command` messages);
- the bag is readable and holds every message that reached the recorder.

Each row runs once: a red row is red (no retry).

Figures: the time from the fault to the safe state in cycles (15 ms), the detection, the cause.
Exit code 0 when every row is green, 1 otherwise, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from spas_control.analysis.faults import FaultRow, analyse_fault_bag

MOTION_START_S = 1.5
"""The rotation starts at 1.5 s (exp4: 0.5 s) and ends at 3.0 s: in realtime the clock starts
with the bridge, before every endpoint has matched (~1 s on two cores), so the fault at 2.0 s
hits a moving arm in a settled graph."""


MOVING_RAD_S = 0.01
"""A row counts only if some arm was moving faster than this at the fault (rad/s)."""


@dataclass(frozen=True)
class MatrixRow:
    name: str
    fault: dict
    expect_kind: str | None  # protective stop cause kind; None: an orderly shutdown
    expect_where: str = ""
    overrides: tuple[str, ...] = ()


ROWS = (
    MatrixRow("NaN wrench burst", {"kind": "nan_wrench", "arm": 1, "duration": 0.15},
              "burst", "/arm1/ft_sensor/wrench_raw"),
    MatrixRow("Inf joint state", {"kind": "inf_joint_state", "arm": 1, "duration": 0.15},
              "burst", "/arm1/joint_states"),
    MatrixRow("wrench spike over range (100 N)", {"kind": "spike_wrench", "arm": 1,
                                                  "duration": 0.15, "force_n": 100.0},
              "burst", "/arm1/ft_sensor/wrench_raw"),
    MatrixRow("stale sensor (compensated wrench dropped)",
              {"kind": "drop", "topic": "/arm1/ft_sensor/wrench", "duration": 0.6},
              "silent", "/arm1/ft_sensor/wrench"),
    MatrixRow("stale command (joint_command dropped)",
              {"kind": "drop", "topic": "/arm1/joint_command", "duration": 0.6},
              "silent", "/arm1/joint_command"),
    MatrixRow("killed controller", {"kind": "kill", "node": "arm1/force_position_controller"},
              "silent", "/arm1/joint_command"),
    MatrixRow("killed estimator", {"kind": "kill", "node": "fulcrum_estimator"},
              "silent", "/fulcrum/estimate"),
    MatrixRow("killed detector", {"kind": "kill", "node": "arm1/tissue_detector"},
              "silent", "/arm1/tissue/state", ("detector.enabled=true",)),
    MatrixRow("killed bridge", {"kind": "kill", "node": "sim_bridge"}, "silent", "/clock"),
    MatrixRow("frozen clock", {"kind": "freeze_clock", "duration": 0.6}, "silent", "/clock"),
    MatrixRow("malformed command (5 of 6 joints)",
              {"kind": "malformed_command", "arm": 1, "duration": 0.15},
              "burst", "/arm1/joint_command"),
    MatrixRow("force over limit (fulcrum moves 40 mm)",
              {"kind": "fulcrum_shift", "offset": [0.04, 0.0, 0.0]}, "force_limit", ""),
    MatrixRow("SIGINT to the launcher", {"kind": "signal", "signal": "SIGINT"}, None),
    MatrixRow("SIGTERM to the launcher", {"kind": "signal", "signal": "SIGTERM"}, None),
)


def _ms(ns) -> str:
    return "—" if ns is None else f"{ns / 1e6:.0f} ms"


def judge(spec: MatrixRow, row: FaultRow, exit_code: int) -> list[str]:
    """Why the row is red ([] = green)."""
    bad = []
    if row.fault_ns is None:
        bad.append("no fault_injector 'injected' entry in the bag")
    if spec.expect_kind is None:
        if exit_code != 130:
            bad.append(f"launcher exit code {exit_code}, expected 130 (interrupted)")
    elif row.cause_kind != spec.expect_kind or spec.expect_where not in row.cause_where:
        bad.append(f"protective stop cause {row.cause_kind or 'none'} "
                   f"({row.cause_where or '-'}), expected {spec.expect_kind} "
                   f"({spec.expect_where or 'any'})")
    if row.stop_before_fault:
        bad.append(f"protective stop before the fault: {row.reaction}")
    if row.moving_at_fault_rad_s < MOVING_RAD_S:
        bad.append(f"the arms were not moving at the fault (max {row.moving_at_fault_rad_s:.4f} "
                   "rad/s): nothing to stop")
    if row.safe_ns is None:
        bad.append("an arm still moving at the end of the bag")
    elif not row.stopped_within_one_cycle:
        arm, lag = max(row.arm_lag_ns.items(), key=lambda kv: kv[1])
        gap = " — samples missing from the bag there" if row.arm_gap.get(arm) else ""
        bad.append(f"an arm applies zero {lag / 1e6:.0f} ms after its detection (> 1 cycle): "
                   f"arm{arm} detected at {_ms(row.arm_detect_ns.get(arm))} (the protective stop "
                   f"tripped at {_ms(row.stop_ns)}; {'; '.join(row.notes) or 'no zero command'}), "
                   "applied |qdot| max by stamp "
                   f"(ms) {row.arm_timeline.get(arm, '')}{gap}")
    if row.nonfinite_commands:
        bad.append(f"{row.nonfinite_commands} non-finite commands")
    if not (row.bag_readable and row.bag_complete):
        bad.append(f"bag: {row.bag_detail}")
    return bad


def run_row(spec: MatrixRow, out_dir: Path, *, fault_time_s: float, duration_s: float,
            quiet: bool = True):
    """Run one row; (FaultRow, launcher exit code, wall s)."""
    from spas_control.launch.scenario import load_scenario
    from spas_control.launch.scenario_file import parse_set
    from spas_control.launch.supervisor import (
        Printer,
        compose_stack,
        default_layout,
        prepare_run,
        run_processes,
    )

    slug = "".join(c if c.isalnum() else "_" for c in spec.name.lower()).strip("_")
    run_dir = out_dir / slug
    run_dir.mkdir(parents=True, exist_ok=True)
    fault = {"time": fault_time_s, **spec.fault}
    overrides = [("scenario.mode", "realtime"), ("scenario.duration", duration_s),
                 ("scenario.motion.start", MOTION_START_S),
                 ("faults", [fault]), *(parse_set(o) for o in spec.overrides)]
    scenario = load_scenario("exp4", overrides)
    plan = prepare_run(scenario, run_dir=run_dir / "run", bag=run_dir / "bag")
    if default_layout(scenario) == "stack":
        plan = compose_stack(plan)
    t0 = time.monotonic()
    with open(run_dir / "launch.log", "w") as log:
        printer = Printer(log if quiet else None, colour=False)
        result = run_processes(plan, printer=printer)
    return analyse_fault_bag(plan.bag_dir), result.exit_code, time.monotonic() - t0


def table(results) -> str:
    """The matrix as Markdown: [(MatrixRow, FaultRow, exit code, problems)]."""
    head = ("| fault | reaction (protective stop cause / end) | joint speed at the fault "
            "(rad/s) | fault → safe (cycles) | non-finite commands | stopped ≤ 1 cycle after "
            "detection | bag readable, complete to the fault | row |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for spec, row, code, bad in results:
        if spec.expect_kind is None:
            reaction = (f"orderly stop, exit {code}; " + (row.notes[0] if row.notes else ""))
        else:
            reaction = (f"{row.cause_kind} ({row.cause_where}) at "
                        f"{(row.stop_ns or 0) / 1e9:.3f} s" if row.cause_kind else "none")
        cycles = row.cycles_to_safe
        lines.append(
            f"| {spec.name} | {reaction} | {row.moving_at_fault_rad_s:.2f} | "
            f"{'-' if cycles is None else f'{cycles:.0f}'} | "
            f"{row.nonfinite_commands} of {row.commands} | "
            f"{'yes' if row.stopped_within_one_cycle else 'NO'} | "
            f"{'yes' if row.bag_readable and row.bag_complete else 'NO'} | "
            f"{'green' if not bad else 'RED: ' + '; '.join(bad)} |")
    return "\n".join(lines)


def run_matrix(out_dir: Path, rows=ROWS, *, fault_time_s: float = 2.0, duration_s: float = 3.5,
               quiet: bool = True, say=print):
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for i, spec in enumerate(rows, 1):
        row, code, wall = run_row(spec, out_dir, fault_time_s=fault_time_s,
                                  duration_s=duration_s, quiet=quiet)
        bad = judge(spec, row, code)
        results.append((spec, row, code, bad))
        say(f"[{i}/{len(rows)}] {spec.name}: {'green' if not bad else 'RED: ' + '; '.join(bad)} "
            f"({wall:.1f} s wall)")
    text = table(results)
    (out_dir / "fault_matrix.md").write_text(text + "\n")
    (out_dir / "fault_matrix.json").write_text(json.dumps([
        {"fault": spec.name, "green": not bad, "problems": bad, "exit_code": code,
         "cause": f"{row.cause_kind} ({row.cause_where})", "cycles_to_safe": row.cycles_to_safe,
         "moving_at_fault_rad_s": row.moving_at_fault_rad_s,
         "nonfinite_commands": row.nonfinite_commands, "commands": row.commands,
         "stopped_within_one_cycle": row.stopped_within_one_cycle,
         "bag_complete": row.bag_complete, "bag": row.bag_detail, "notes": row.notes}
        for spec, row, code, bad in results], indent=2))
    return results, text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="spas-fault-matrix", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--out", metavar="DIR", default="runs/fault_matrix",
                   help="where each row's run dir and bag, fault_matrix.md and .json go "
                   "(default runs/fault_matrix; must not hold an earlier matrix)")
    p.add_argument("--only", metavar="TEXT", action="append", default=[],
                   help="run only rows whose name contains TEXT (repeatable)")
    p.add_argument("--fault-time", type=float, default=2.0, metavar="S",
                   help="simulated time of the fault, s (default 2.0: during the rotation, "
                   f"{MOTION_START_S:g} to {MOTION_START_S + 1.5:g} s)")
    p.add_argument("--duration", type=float, default=3.5, metavar="S",
                   help="simulated duration of each run, s (default 3.5)")
    p.add_argument("--verbose", action="store_true", help="show the launcher's output")
    args = p.parse_args(argv)
    out = Path(args.out)
    if (out / "fault_matrix.md").exists():
        print(f"spas-fault-matrix: {out} holds an earlier matrix; choose another --out",
              file=sys.stderr)
        return 2
    if not 0.0 < args.fault_time < args.duration:
        print("spas-fault-matrix: --fault-time must be inside (0, --duration)", file=sys.stderr)
        return 2
    rows = [r for r in ROWS if not args.only or any(t.lower() in r.name.lower()
                                                     for t in args.only)]
    if not rows:
        print(f"spas-fault-matrix: no row matches {args.only}", file=sys.stderr)
        return 2
    results, text = run_matrix(out, rows, fault_time_s=args.fault_time,
                               duration_s=args.duration, quiet=not args.verbose)
    print(text)
    print(f"\nwritten: {out / 'fault_matrix.md'}, {out / 'fault_matrix.json'}")
    return 0 if all(not bad for *_, bad in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
