"""The per-node parameter files of a run: `<run_dir>/params/<node>.yaml`, each
`<fully qualified node name>: {ros__parameters: …}`, dotted names nested, floats as floats.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from spas_control.launch.node_params import NodeInstance


def params_file_path(run_dir: Path, node: NodeInstance) -> Path:
    return Path(run_dir) / "params" / f"{node.label}.yaml"


def _nest(params: Mapping[str, Any]) -> dict:
    """Dotted parameter names as nested mappings (how rcl reads `scenario.fulcrum`)."""
    out: dict = {}
    for name, value in params.items():
        node = out
        parts = name.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings, flow lists (`fulcrum: [0.433, 0.0634, -0.4153]`)."""


_ParamsDumper.add_representer(
    list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def params_yaml(node: NodeInstance) -> str:
    """`<fqn>: {ros__parameters: …}` with floats written as floats (`350.0`, not `350`)."""
    body = {node.fqn: {"ros__parameters": _nest(node.parameters)}}
    return (f"# {node.fqn} parameters, written by spas-launch\n"
            + yaml.dump(body, Dumper=_ParamsDumper, sort_keys=False, default_flow_style=False,
                        width=1000))


def write_params_files(nodes: Sequence[NodeInstance], run_dir: Path) -> dict[str, Path]:
    """Write `<run_dir>/params/<fqn>.yaml` for each node; returns {fqn: path}."""
    paths = {}
    for node in nodes:
        path = params_file_path(run_dir, node)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(params_yaml(node))
        paths[node.fqn] = path
    return paths
