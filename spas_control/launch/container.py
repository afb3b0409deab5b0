"""A process running several nodes of a run on one executor: the `stack` of
`spas-launch --layout stack`, the default layout (the supervisor starts it;
docs/ARCHITECTURE.md "Deployment layouts").

    python -m spas_control.launch.container --node SPEC [--node SPEC ...]

SPEC is JSON: {"module": "spas_control.nodes.experiment", "name": "experiment",
"namespace": "/arm1" or "", "params_file": "<run_dir>/params/....yaml", "remaps": [[src, dst]]}.
Each node gets its name, namespace, remaps and parameters file as its own node arguments (the
same the supervisor gives a node process), so its parameters, names and topics are those of the
one-process-per-node run. Nodes are constructed in the order given (the supervisor's start-up
order) and destroyed in reverse; `spas_node.runtime.run_nodes` runs them: SIGINT/SIGTERM end
the spin between callbacks, a configuration error exits 2 naming the node, and a node shutting the
context down (the experiment at the end of the scenario) ends the process with 0.
"""

from __future__ import annotations

import argparse
import functools
import json


def node_spec(module: str, name: str, namespace: str, params_file: str,
              remaps=()) -> str:
    """The `--node` argument of one node."""
    return json.dumps({"module": module, "name": name, "namespace": namespace,
                       "params_file": str(params_file), "remaps": [list(r) for r in remaps]})


def _maker(spec: dict):
    from spas_control.launch.compose import node_class

    args = ["--ros-args", "-r", f"__node:={spec['name']}"]
    for src, dst in spec.get("remaps", []):
        args += ["-r", f"{src}:={dst}"]
    args += ["--params-file", spec["params_file"]]
    return functools.partial(node_class(spec["module"]), namespace=spec["namespace"] or None,
                             cli_args=args)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m spas_control.launch.container",
        description="Run several spas nodes in one process on one EventsExecutor (the stack "
        "of `spas-launch --layout stack`).")
    p.add_argument("--node", dest="nodes", metavar="SPEC", action="append", required=True,
                   type=json.loads, help="one node as JSON: module, name, namespace, "
                   "params_file, remaps (repeat, in start-up order)")
    args = p.parse_args(argv)
    from spas_node.runtime import run_nodes

    return run_nodes([_maker(s) for s in args.nodes], None, name="container")


if __name__ == "__main__":
    raise SystemExit(main())
