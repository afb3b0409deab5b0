"""The sweep spec (docs/sweeps.md "Spec"): a base scenario, `--set` overrides for every run, a
grid and/or a random sample of overrides, seeds, the layout, what to keep, the output dir.

`load_spec(path)` reads and validates the file (SpecError names the key; the tools exit 2);
`expand(spec)` lists the runs: every grid cell x every random draw x every seed, in that order.
A run's group is its overrides without the seed (the unit that sweep.md summarises).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spas_control.launch.schema import LAYOUTS

SEED_KEY = "scenario.seed"
DISTRIBUTIONS = ("uniform", "loguniform", "integers", "choice")


class SpecError(ValueError):
    """A spec that must not run: names the key (and the file)."""

    def __init__(self, message: str, key: str | None = None):
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)


@dataclass(frozen=True)
class Axis:
    """One grid axis: a dotted scenario key, its values and a label per value."""

    key: str
    values: tuple
    labels: tuple[str, ...]


@dataclass(frozen=True)
class Run:
    """One run: `group` = ((key, label, value), ...) of the grid and random overrides."""

    group: tuple
    seed: int
    base: tuple  # ((key, value), ...) of `set`, before the group's

    @property
    def overrides(self) -> list[tuple[str, Any]]:
        """Every --set pair of the run, in order: `set`, the group's, the seed."""
        return [*self.base, *((k, v) for k, _label, v in self.group), (SEED_KEY, self.seed)]

    @property
    def group_label(self) -> str:
        return ", ".join(f"{k.removeprefix('scenario.')}={label}"
                         for k, label, _v in self.group) or "base"


@dataclass(frozen=True)
class SweepSpec:
    source: str
    scenario: str
    base: tuple = ()
    axes: tuple[Axis, ...] = ()
    random: tuple = ()  # ((key, distribution, args), ...)
    random_n: int = 0
    random_seed: int = 0
    seeds: tuple[int, ...] = (1,)
    layout: str = "composed"
    keep_bags: bool = False
    output: str = ""
    timeout_s: float | None = None
    heatmap: dict = field(default_factory=dict)


KEYS = {"scenario": "base scenario: a name in config/experiments/ or a YAML path (relative "
                    "paths: from the spec's directory first)",
        "set": "{dotted key: value} applied to every run",
        "grid": "{dotted key: [values] or {label: value}}: every combination",
        "random": "{n, seed, keys: {dotted key: {uniform|loguniform|integers: [lo, hi]} or "
                  "{choice: [values]}}}: n draws",
        "seeds": "[seeds] or {first: A, last: B} (scenario.seed of each run)",
        "layout": f"one of {list(LAYOUTS)} (default composed)",
        "keep": "{bags: true|false} (metrics, logs and scenario are always kept)",
        "output": "output directory (default runs/sweeps/<spec file stem>)",
        "timeout_s": "wall-clock limit of each run after start-up, s (spas-launch --timeout)",
        "heatmap": "{metric: NAME, x: grid key, y: grid key} (default: peak_sensor, first two "
                   "grid axes)"}


def as_mapping(value, key: str) -> dict:
    if not isinstance(value, dict):
        raise SpecError(f"expected a mapping, got {value!r}", key)
    return value


def _dotted(key, where: str) -> str:
    if not isinstance(key, str) or "." not in key or any(not p for p in key.split(".")):
        raise SpecError(f"expected a dotted scenario key (section.name), got {key!r}", where)
    return key


def _label(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _axis(key: str, values) -> Axis:
    where = f"grid.{key}"
    if isinstance(values, dict):
        if not values:
            raise SpecError("no values", where)
        return Axis(key, tuple(values.values()), tuple(str(k) for k in values))
    if not isinstance(values, list) or not values:
        raise SpecError(f"expected a non-empty list or {{label: value}}, got {values!r}", where)
    return Axis(key, tuple(values), tuple(_label(v) for v in values))


def as_number(value, where: str, integer: bool = False):
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok:
        raise SpecError(f"expected {'an integer' if integer else 'a number'}, got {value!r}",
                        where)
    return value


def _random(value) -> tuple[tuple, int, int]:
    value = as_mapping(value, "random")
    unknown = sorted(set(value) - {"n", "seed", "keys"})
    if unknown:
        raise SpecError("unknown key (known: n, seed, keys)", f"random.{unknown[0]}")
    n = as_number(value.get("n", 0), "random.n", integer=True)
    seed = as_number(value.get("seed", 0), "random.seed", integer=True)
    keys = []
    for key, dist in as_mapping(value.get("keys", {}), "random.keys").items():
        where = f"random.keys.{_dotted(key, 'random.keys')}"
        dist = as_mapping(dist, where)
        if len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
            raise SpecError(f"expected one of {{{', '.join(DISTRIBUTIONS)}: ...}}, got {dist!r}",
                            where)
        (name, args), = dist.items()
        if name == "choice":
            if not isinstance(args, list) or not args:
                raise SpecError(f"choice: expected a non-empty list, got {args!r}", where)
        else:
            if not isinstance(args, list) or len(args) != 2:
                raise SpecError(f"{name}: expected [low, high], got {args!r}", where)
            lo, hi = (as_number(a, f"{where}.{name}", integer=name == "integers") for a in args)
            if not lo <= hi or (name == "loguniform" and lo <= 0):
                raise SpecError(f"{name}: need {'0 < ' if name == 'loguniform' else ''}low <= "
                                f"high, got {args!r}", where)
        keys.append((key, name, tuple(args)))
    if n < 0 or (n and not keys) or (keys and not n):
        raise SpecError(f"n = {n} draws of {len(keys)} keys: give both n >= 1 and keys",
                        "random.n")
    return tuple(keys), n, seed


def _seeds(value) -> tuple[int, ...]:
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"first", "last"})
        if unknown or set(value) != {"first", "last"}:
            raise SpecError("expected {first: A, last: B}", "seeds")
        a = as_number(value["first"], "seeds.first", integer=True)
        b = as_number(value["last"], "seeds.last", integer=True)
        value = list(range(a, b + 1))
    if not isinstance(value, list) or not value:
        raise SpecError(f"expected a non-empty list of integers, got {value!r}", "seeds")
    seeds = tuple(as_number(s, "seeds", integer=True) for s in value)
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"a seed is given twice: {list(seeds)}", "seeds")
    return seeds


def parse_spec(data, source: str = "<dict>", base_dir: Path | None = None) -> SweepSpec:
    """A validated SweepSpec from the spec's mapping (module docstring; KEYS)."""
    data = as_mapping(data, "spec")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise SpecError(f"unknown key (known: {', '.join(KEYS)})", unknown[0])
    scenario = data.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise SpecError(f"expected a scenario name or path, got {scenario!r}", "scenario")
    if base_dir is not None and (base_dir / scenario).is_file():
        scenario = str((base_dir / scenario).resolve())
    base = tuple((_dotted(k, "set"), v) for k, v in as_mapping(data.get("set", {}), "set").items())
    axes = tuple(_axis(_dotted(k, "grid"), v)
                 for k, v in as_mapping(data.get("grid", {}), "grid").items())
    random, n, rseed = _random(data.get("random", {}))
    taken = [k for k, _v in base] + [a.key for a in axes] + [k for k, _d, _a in random]
    for key in taken:
        if taken.count(key) > 1:
            raise SpecError("given more than once (set, grid, random)", key)
        if key == SEED_KEY:
            raise SpecError("the seeds are the spec's `seeds`", key)
    layout = data.get("layout", "composed")
    if layout not in LAYOUTS:
        raise SpecError(f"expected one of {list(LAYOUTS)}, got {layout!r}", "layout")
    keep = as_mapping(data.get("keep", {}), "keep")
    if set(keep) - {"bags"}:
        raise SpecError("unknown key (known: bags)", f"keep.{sorted(set(keep) - {'bags'})[0]}")
    if not isinstance(keep.get("bags", False), bool):
        raise SpecError(f"expected true or false, got {keep['bags']!r}", "keep.bags")
    output = data.get("output", f"runs/sweeps/{Path(source).stem}")
    if not isinstance(output, str) or not output:
        raise SpecError(f"expected a directory, got {output!r}", "output")
    timeout = data.get("timeout_s")
    if timeout is not None and as_number(timeout, "timeout_s") <= 0:
        raise SpecError(f"expected a number > 0, got {timeout!r}", "timeout_s")
    heatmap = _heatmap(data.get("heatmap", {}), axes)
    return SweepSpec(source, scenario, base, axes, random, n, rseed, _seeds(data.get("seeds", [1])),
                     layout, keep.get("bags", False), output, timeout, heatmap)


def _heatmap(value, axes) -> dict:
    from spas_control.sweep.summary import METRICS

    value = as_mapping(value, "heatmap")
    if set(value) - {"metric", "x", "y"}:
        raise SpecError("unknown key (known: metric, x, y)",
                        f"heatmap.{sorted(set(value) - {'metric', 'x', 'y'})[0]}")
    grid = [a.key for a in axes]
    out = {"metric": value.get("metric", "peak_sensor"),
           "x": value.get("x", grid[0] if grid else None),
           "y": value.get("y", grid[1] if len(grid) > 1 else None)}
    if out["metric"] not in METRICS:
        raise SpecError(f"expected one of {list(METRICS)}, got {out['metric']!r}",
                        "heatmap.metric")
    for k in ("x", "y"):
        if out[k] is not None and out[k] not in grid:
            raise SpecError(f"not a grid key (grid: {grid}), got {out[k]!r}", f"heatmap.{k}")
    return out


def read_spec(path: str | Path, parse):
    """parse(data, source, base_dir) of the YAML file at path; SpecError names the file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise SpecError(f"cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not YAML ({str(exc).splitlines()[0]})") from None
    try:
        return parse(data, str(path), path.parent)
    except SpecError as exc:
        raise SpecError(f"{path}: {exc}") from None


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a spec file; SpecError names the file and the key."""
    return read_spec(path, parse_spec)


def draws(spec: SweepSpec) -> list[tuple]:
    """The random sample: n tuples of (key, label, value), from numpy's generator seeded with
    `random.seed` (the same draws every time)."""
    rng = np.random.default_rng(spec.random_seed)
    out = []
    for _ in range(spec.random_n):
        row = []
        for key, name, args in spec.random:
            if name == "choice":
                value = args[int(rng.integers(len(args)))]
            elif name == "integers":
                value = int(rng.integers(args[0], args[1] + 1))
            elif name == "uniform":
                value = float(rng.uniform(*args))
            else:
                value = float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
            row.append((key, _label(value), value))
        out.append(tuple(row))
    return out


def expand(spec: SweepSpec) -> list[Run]:
    """Every run of the spec: grid cells x random draws x seeds (module docstring)."""
    cells = [tuple((a.key, label, value) for a, (label, value) in zip(spec.axes, combo))
             for combo in itertools.product(*(list(zip(a.labels, a.values)) for a in spec.axes))]
    sample = draws(spec) or [()]
    return [Run(cell + draw, seed, spec.base)
            for cell in cells for draw in sample for seed in spec.seeds]
