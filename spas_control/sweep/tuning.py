"""The tuning spec of `spas-tune` (docs/sweeps.md "Tuning"): which declared parameters to tune,
the objective, the training and held-out runs.

A parameter is a scenario key (`controller.g_high_m_per_n_s`); its type and range are those of
the ParamSpec that owns it (launch.routes.owner_spec: the node's declaration), optionally
narrowed by `low` / `high` inside that range, `log: true` for a log-uniform search.
The objective of a set of runs is the mean over the runs of sum_m w_m * metric_m (the Table III
metrics of sweep.summary, worst arm), smaller is better. `train` and `heldout` are each a
sweep's grid / random / seeds over the same scenario and `set`; no held-out run may also be a
training run.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from spas_control.sweep.spec import (
    SpecError,
    SweepSpec,
    as_mapping,
    as_number,
    expand,
    parse_spec,
    read_spec,
)
from spas_control.sweep.summary import METRICS

KEYS = ("scenario", "set", "parameters", "objective", "train", "heldout", "trials", "batch",
        "sampler_seed", "layout", "output", "timeout_s")
RUN_KEYS = ("grid", "random", "seeds")


@dataclass(frozen=True)
class Parameter:
    """A tuned scenario key: kind float/int/bool/choice, [low, high] or choices, its default."""

    key: str
    kind: str
    low: float | None
    high: float | None
    log: bool
    choices: tuple
    default: object
    unit: str


@dataclass(frozen=True)
class TuneSpec:
    source: str
    parameters: tuple[Parameter, ...]
    objective: dict
    train: SweepSpec
    heldout: SweepSpec
    trials: int
    batch: int | None
    sampler_seed: int
    output: str


def _parameter(key: str, value) -> Parameter:
    from spas_control.launch.routes import owner_spec

    where = f"parameters.{key}"
    value = as_mapping(value if value is not None else {}, where)
    if set(value) - {"low", "high", "log"}:
        raise SpecError("unknown key (known: low, high, log)",
                        f"{where}.{sorted(set(value) - {'low', 'high', 'log'})[0]}")
    spec = owner_spec(key)
    if spec is None:
        raise SpecError("not a declared node parameter (a scenario key owned by a node's "
                        "ParamSpec, e.g. controller.K_J)", where)
    if isinstance(spec.default, bool) or spec.choices is not None:
        if value:
            raise SpecError("a boolean or choice parameter takes no range", where)
        choices = (False, True) if isinstance(spec.default, bool) else tuple(spec.choices)
        return Parameter(key, "choice", None, None, False, choices, spec.default, spec.unit)
    if not isinstance(spec.default, (int, float)):
        raise SpecError(f"a {type(spec.default).__name__} parameter cannot be tuned", where)
    kind = "float" if isinstance(spec.default, float) else "int"
    low = value.get("low", spec.min)
    high = value.get("high", spec.max)
    if low is None or high is None:
        raise SpecError("its declaration has no range: give low and high", where)
    low, high = (as_number(v, f"{where}.{k}") for k, v in (("low", low), ("high", high)))
    lo_ok = spec.min is None or low >= spec.min
    hi_ok = spec.max is None or high <= spec.max
    if not (lo_ok and hi_ok and low < high):
        raise SpecError(f"[{low}, {high}] is not a range inside the declared "
                        f"[{spec.min}, {spec.max}] {spec.unit}", where)
    log = value.get("log", False)
    if not isinstance(log, bool) or (log and low <= 0):
        raise SpecError(f"log: expected true or false, and low > 0 for true; got {log!r}",
                        f"{where}.log")
    return Parameter(key, kind, float(low) if kind == "float" else int(low),
                     float(high) if kind == "float" else int(high), log, (), spec.default,
                     spec.unit)


def parse_tune_spec(data, source: str = "<dict>", base_dir: Path | None = None) -> TuneSpec:
    data = as_mapping(data, "spec")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise SpecError(f"unknown key (known: {', '.join(KEYS)})", unknown[0])
    params = as_mapping(data.get("parameters"), "parameters")
    if not params:
        raise SpecError("no parameters to tune", "parameters")
    parameters = tuple(_parameter(k, v) for k, v in params.items())
    objective = as_mapping(data.get("objective"), "objective")
    for name, w in objective.items():
        if name not in METRICS:
            raise SpecError(f"not a metric (metrics: {', '.join(METRICS)})", f"objective.{name}")
        if as_number(w, f"objective.{name}") < 0:
            raise SpecError(f"a weight >= 0, got {w}", f"objective.{name}")
    if not objective or not any(objective.values()):
        raise SpecError("give a weight > 0 to at least one metric", "objective")
    common = {k: data[k] for k in ("scenario", "set", "layout", "timeout_s") if k in data}
    sets = {}
    for part in ("train", "heldout"):
        sub = as_mapping(data.get(part), part)
        bad = sorted(set(sub) - set(RUN_KEYS))
        if bad:
            raise SpecError(f"unknown key (known: {', '.join(RUN_KEYS)})", f"{part}.{bad[0]}")
        try:
            sets[part] = parse_spec({**common, **sub}, source, base_dir)
        except SpecError as exc:
            raise SpecError(str(exc), part) from None
    tuned = {p.key for p in parameters}
    for part, s in sets.items():
        clash = tuned & {k for k, _v in s.base} | tuned & {a.key for a in s.axes}
        if clash:
            raise SpecError("a tuned parameter is also set or swept", f"{part}.{sorted(clash)[0]}")
    train_runs = {(r.group, r.seed) for r in expand(sets["train"])}
    for r in expand(sets["heldout"]):
        if (r.group, r.seed) in train_runs:
            raise SpecError(f"held-out run ({r.group_label}, seed {r.seed}) is also a training "
                            "run", "heldout")
    trials = as_number(data.get("trials", 20), "trials", integer=True)
    batch = data.get("batch")
    if batch is not None and as_number(batch, "batch", integer=True) < 1:
        raise SpecError(f"expected an integer >= 1, got {batch}", "batch")
    if trials < 1:
        raise SpecError(f"expected an integer >= 1, got {trials}", "trials")
    output = data.get("output", f"runs/tune/{Path(source).stem}")
    if not isinstance(output, str) or not output:
        raise SpecError(f"expected a directory, got {output!r}", "output")
    return TuneSpec(source, parameters, dict(objective), sets["train"], sets["heldout"], trials,
                    batch, as_number(data.get("sampler_seed", 0), "sampler_seed", integer=True),
                    output)


def load_tune_spec(path: str | Path) -> TuneSpec:
    return read_spec(path, parse_tune_spec)


def suggest(trial, p: Parameter):
    """The trial's value of parameter p (optuna's suggest_* for its kind and range)."""
    if p.kind == "choice":
        return trial.suggest_categorical(p.key, list(p.choices))
    if p.kind == "int":
        return trial.suggest_int(p.key, p.low, p.high, log=p.log)
    return trial.suggest_float(p.key, p.low, p.high, log=p.log)


def with_values(sweep: SweepSpec, values: dict):
    """The runs of `sweep` with `values` ({key: value}) added to each run's overrides."""
    return [replace(r, base=r.base + tuple(values.items())) for r in expand(sweep)]


def objective_value(results: list[dict], weights: dict) -> float | None:
    """mean over runs of sum_m w_m * metric_m; None if a run did not finish or lacks one."""
    totals = []
    for r in results:
        m = r.get("metrics") or {}
        if r["status"] != "ok" or any(m.get(k) is None for k, w in weights.items() if w):
            return None
        totals.append(sum(w * m[k] for k, w in weights.items()))
    return float(np.mean(totals)) if totals else None
