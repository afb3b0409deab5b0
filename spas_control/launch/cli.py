"""`spas-launch`: run a scenario on the spas graph, its nodes grouped by `--layout`.

The launcher reads the scenario (a name in config/experiments/ or a path), applies `--set`,
validates everything (exit 2, naming the key, before any process starts), writes the run
directory (scenario.yaml, params/<node>.yaml, logs/<node>.log) and runs the nodes of the
README's node table: spas_control.launch.supervisor (the stack and isolated layouts: processes)
or spas_control.launch.compose (one process); docs/ARCHITECTURE.md "Deployment layouts".
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from spas_control.launch.node_table import KIND
from spas_control.launch.scenario import load_scenario
from spas_control.launch.scenario_file import parse_set
from spas_control.launch.schema import EXIT_CONFIG, LAYOUTS, ScenarioError

EPILOG = """\
scenario keys (README "Scenario keys"; any dotted key of the file works with --set):
  scenario.fulcrum=[x,y,z]      true fulcrum, m, world (the start poses move with it)
  scenario.abdomen_stiffness=K  K_a, N/m            scenario.seed=N   noise seed
  scenario.motion={axis: [0,1,0], angle: 0.5236, duration: 1.5, start: 0.5}
  scenario.breathing={amplitude: 0.005, frequency: 0.25}   (m, Hz)
  estimator.prior_error=0.035   m                  estimator.kalman=true|false
  controller.force_feedback=true|false             tissue.stiffness=N/m  tissue.depth=m
  A mapping value is merged into the file's mapping; any other value replaces it.

environment:
  ROS_DOMAIN_ID is used when set; otherwise a free domain is reserved and printed. Discovery
  is localhost-only unless --network is given: the run uses config/fastdds.xml (UDP on
  127.0.0.1, no shared memory), and a shell with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  sees the graph. FASTRTPS_DEFAULT_PROFILES_FILE of your own replaces that profile.

layouts (--layout; the same nodes, names, topics and parameters in each):
  stack     default: sim_bridge in its own process, every other node (recorder included) in
            one process on the EventsExecutor, like a ros2_control controller manager
  isolated  one process per node (chosen for a scenario whose faults kill a node of the stack)
  composed  everything in one process (sweeps, tests)

exit status: 0 the scenario completed; 1 a node died (named, with its exit code) or the run
timed out; 2 the scenario (or a node's configuration) was refused; 3 the scenario ran to its
end but in a protective stop (or over --max-deadline-misses); 130 interrupted (Ctrl-C).
The last line says which; the line before it gives the loop's cycles, deadline misses and
(realtime) sample -> command latency.

examples:
  spas-launch exp4 --bag runs                  # Table III exp. 4, recorded under runs/
  spas-launch exp1 --set scenario.seed=3 --set estimator.prior_error=0.055
  spas-launch grasp --realtime --gui
  spas-launch exp4 --check                     # validate, write the params files, start nothing
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="spas-launch", description="Run a spas scenario: sim_bridge, wrench compensators, "
        "trajectory generators, fulcrum estimator, force-position controllers, safety monitor "
        "and the experiment (like `ros2 launch`), grouped into processes by --layout.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", metavar="SCENARIO",
                   help="scenario name (config/experiments/NAME.yaml: exp1..exp4, grasp, push, "
                   "free_motion) or path to a scenario YAML")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep",
                      help="override scenario.mode: advance when every controller answered "
                      "(deterministic: the same bag for the same seed; as fast as the "
                      "machine allows)")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime",
                      help="override scenario.mode: paced to the wall clock")
    layout = p.add_mutually_exclusive_group()
    layout.add_argument("--layout", choices=LAYOUTS, default=None,
                        help="how the nodes are grouped into processes (the nodes, names, "
                        "topics and parameters are the same in each): stack (default) = "
                        "sim_bridge in its own process, every other node, the recorder "
                        "included, in one process on the EventsExecutor; isolated = one "
                        "process per node (needed by a fault that kills a node other than the "
                        "bridge; chosen by default for a scenario that has one); composed = "
                        "everything in one process")
    layout.add_argument("--composed", dest="layout", action="store_const", const="composed",
                        help="same as --layout composed")
    layout.add_argument("--stack-composed", "--stack", dest="layout", action="store_const",
                        const="stack", help="same as --layout stack")
    layout.add_argument("--isolated", dest="layout", action="store_const", const="isolated",
                        help="same as --layout isolated")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="with --layout composed: rclpy's EventsExecutor (default) or "
                   "SingleThreadedExecutor")
    p.add_argument("--bag", metavar="DIR",
                   help="record every topic with the recorder node: DIR is the bag if it does "
                   "not exist, else the bag is created inside it, named like the run dir")
    p.add_argument("--duration", metavar="S", type=float,
                   help="override scenario.duration (simulated s)")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")
    p.add_argument("--set", dest="overrides", metavar="KEY=VALUE", action="extend", nargs="+",
                   default=[], help="override a dotted scenario key, value parsed as YAML "
                   "(repeatable; put SCENARIO before it)")
    p.add_argument("--run-dir", metavar="DIR",
                   help="where scenario.yaml, params/ and logs/ go (default runs/NAME-TIME)")
    p.add_argument("--network", action="store_true",
                   help="do not restrict discovery to localhost (other machines see the graph)")
    p.add_argument("--nodes", metavar="A,B", type=lambda s: [x for x in s.split(",") if x],
                   help=f"run only these node kinds (of: {', '.join(KIND)}); without the "
                   "experiment the run ends at scenario.duration (needs --realtime without "
                   "controllers)")
    p.add_argument("--timeout", metavar="S", type=float,
                   help="wall-clock limit after start-up (default 60 s + 30 x duration)")
    p.add_argument("--max-deadline-misses", metavar="N", type=int, default=None,
                   help="realtime: a run with more deadline misses than N exits 3 (default: "
                   "no budget; the misses are printed at the end of every run)")
    p.add_argument("--check", action="store_true",
                   help="validate the scenario and every node's parameters, start nothing "
                   "(writes nothing unless --run-dir is given)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import os

    from spas_control.launch.supervisor import dds_environment

    os.environ.update(dds_environment(args.network))  # before this process has a participant
    from spas_control.launch.supervisor import (
        Printer,
        compose_stack,
        default_layout,
        prepare_run,
        process_faults,
        refuse_process_faults,
        run_processes,
    )

    printer = Printer()
    try:
        overrides = [parse_set(o) for o in args.overrides]
        if args.mode is not None:
            overrides.append(("scenario.mode", args.mode))
        if args.duration is not None:
            overrides.append(("scenario.duration", args.duration))
        scenario = load_scenario(args.scenario, overrides, nodes=args.nodes)
        for note in scenario.warnings:
            printer.launch(f"note: {note}")
        layout = args.layout or default_layout(scenario)
        if args.layout is None and layout != "stack":
            printer.launch(f"note: layout {layout}: "
                           f"{', '.join(process_faults(scenario, 'stack'))} act on a node's "
                           f"own process")
        if layout != "isolated":
            refuse_process_faults(scenario, f"--layout {layout}")  # before anything: exit 2
        run_dir = args.run_dir
        if args.check and run_dir is None:  # --check writes nothing unless --run-dir asks
            scratch = tempfile.TemporaryDirectory(prefix="spas-check-")
            run_dir = str(Path(scratch.name) / "run")
        plan = prepare_run(scenario, run_dir=run_dir, bag=args.bag, gui=args.gui,
                           nodes=args.nodes)
        if layout == "stack":
            plan = compose_stack(plan)
    except ScenarioError as exc:
        print(f"spas-launch: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    if args.check:
        kept = args.run_dir is not None
        printer.launch(f"scenario {scenario.name!r} is valid, layout {layout}; "
                       + (f"run dir {plan.run_dir}" if kept else
                          "nothing written (give --run-dir DIR to keep the parameter files)"))
        for node in plan.nodes:
            where = plan.params_files[node.fqn] if kept else "valid parameters"
            printer.launch(f"  {node.fqn}: {where}"
                           + (" (in the composed stack)" if node.fqn in plan.stack else ""))
        return 0
    if layout == "composed":
        from spas_control.launch.compose import run_composed

        result = run_composed(plan, network=args.network, printer=printer,
                              timeout_s=args.timeout, executor=args.executor,
                              max_misses=args.max_deadline_misses)
    else:
        result = run_processes(plan, network=args.network, printer=printer,
                               timeout_s=args.timeout, max_misses=args.max_deadline_misses)
    return result.exit_code


if __name__ == "__main__":
    raise SystemExit(main())
