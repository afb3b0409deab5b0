"""spas-tune: an optuna study over declared node parameters, each trial scored on training runs
run through spas-sweep's executor (dask.distributed), then a held-out evaluation of the best
parameters beside the shipped defaults (docs/sweeps.md "Tuning").

    spas-tune SPEC.yaml [--workers N | --scheduler tcp://HOST:PORT] [--trials N] [--output DIR]

Ranges come from each parameter's ParamSpec (narrowed by the spec if asked); the objective is a
weighted sum of Table III metrics averaged over the training runs (smaller is better); the
shipped defaults are trial 0. `batch` trials (default: one per worker) run at a time. Writes
OUTPUT/best.yaml (scenario sections, ready to merge into a scenario or pass as --set),
history.png, tune.md, tune.json; OUTPUT/study.journal holds the study (a rerun continues it),
OUTPUT/runs/ every run (cached as in spas-sweep). Exit 0; 1 no trial finished; 2 a bad spec
(named); 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path

import yaml

from spas_control.tools import number_type
from spas_control.tools.sweep import EXIT_CONFIG, EXIT_INTERRUPTED, progress_line


def build_parser() -> argparse.ArgumentParser:
    from spas_control.sweep.tuning import KEYS

    p = argparse.ArgumentParser(
        prog="spas-tune", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Tune declared node parameters with optuna (TPE) against a weighted sum "
                    "of Table III metrics over training runs, run in parallel on "
                    "dask.distributed; then compare the best with the defaults on held-out "
                    "runs.",
        epilog=f"spec keys (docs/sweeps.md \"Tuning\"): {', '.join(KEYS)}\n\nexample:\n"
               "  spas-tune config/sweeps/tune_fuzzy.yaml --workers 2 --trials 8")
    p.add_argument("spec", metavar="SPEC", help="tuning spec YAML (config/sweeps/tune_*.yaml)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=number_type(1, kind=int), metavar="N",
                       help=f"LocalCluster worker processes (default: one per CPU, "
                            f"{os.cpu_count()} here)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a running dask scheduler")
    p.add_argument("--trials", type=number_type(1, kind=int), metavar="N",
                   help="the study's budget in trials (overrides the spec's `trials`)")
    p.add_argument("--output", metavar="DIR", help="output directory (overrides the spec's)")
    return p


def _value_at(data: dict, key: str):
    node = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def defaults_of(spec, scenario_data: dict) -> dict:
    """{key: the value a run without overrides uses}: the scenario's, else the declared one."""
    out = {}
    for p in spec.parameters:
        given = _value_at(scenario_data, p.key)
        out[p.key] = p.default if given is None else given
    return out


def _fmt(x, d=3) -> str:
    return "n/a" if x is None else f"{x:.{d}g}"


def evaluate(pool, spec, values: dict, runs_spec, out: Path, label: str) -> tuple:
    """(objective, results) of the runs of runs_spec with `values`."""
    from spas_control.sweep import executor, runs, tuning

    tasks = runs.make_tasks(runs_spec.scenario, tuning.with_values(runs_spec, values),
                            runs_spec.layout, out, False, runs_spec.timeout_s)

    def report(r, done, total):
        print(f"  {label} {progress_line(r, done, total)}", flush=True)

    results = executor.execute_runs(pool, tasks, out, report)
    return tuning.objective_value(results, spec.objective), results


def run_study(spec, pool, out: Path, trials: int, batch: int):
    """Ask / run / tell `batch` trials at a time until `trials` have finished."""
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage
    from optuna.trial import TrialState

    from spas_control.launch.schema import ScenarioError
    from spas_control.sweep import executor, runs, tuning

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(out / "study.journal")))
    study = optuna.create_study(study_name="spas-tune", storage=storage, direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=spec.sampler_seed),
                                load_if_exists=True)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)  # asked before an interrupt: not scored
    base = runs.make_tasks(spec.train.scenario, tuning.with_values(spec.train, {}),
                           spec.train.layout, out)
    defaults = defaults_of(spec, base[0]["scenario_data"])
    if not study.trials and all(p.kind == "choice" or p.low <= defaults[p.key] <= p.high
                                for p in spec.parameters):
        study.enqueue_trial(defaults, user_attrs={"defaults": True})

    def finished():
        return sum(t.state in (TrialState.COMPLETE, TrialState.FAIL) for t in study.trials)

    while finished() < trials:
        asked = [study.ask() for _ in range(min(batch, trials - finished()))]
        jobs, tasks = [], []
        for trial in asked:
            values = {p.key: tuning.suggest(trial, p) for p in spec.parameters}
            try:
                mine = runs.make_tasks(spec.train.scenario, tuning.with_values(spec.train, values),
                                       spec.train.layout, out, False, spec.train.timeout_s)
            except ScenarioError as exc:  # a cross-field rule of the node (e.g. g ordering)
                trial.set_user_attr("reason", str(exc))
                study.tell(trial, state=TrialState.FAIL)
                print(f"trial {trial.number}: refused: {exc}", flush=True)
                continue
            jobs.append((trial, values, mine))
            tasks += mine

        def report(r, done, total):
            print(f"  {progress_line(r, done, total)}", flush=True)

        results = {r["key"]: r for r in executor.execute_runs(pool, tasks, out, report)}
        for trial, values, mine in jobs:
            value = tuning.objective_value([results[t["key"]] for t in mine], spec.objective)
            shown = ", ".join(f"{k.split('.')[-1]}={_fmt(v, 4)}" for k, v in values.items())
            if value is None:
                bad = [results[t["key"]] for t in mine if results[t["key"]]["status"] != "ok"]
                trial.set_user_attr("reason", bad[0]["reason"] if bad else "a metric is n/a")
                study.tell(trial, state=TrialState.FAIL)
                print(f"trial {trial.number}: FAILED ({trial.user_attrs['reason']}) {shown}")
            else:
                study.tell(trial, value)
                print(f"trial {trial.number}: J = {value:.4f}  {shown}", flush=True)
    return study, defaults


def _stats_row(name: str, value, results) -> list[str]:
    from spas_control.sweep.summary import METRICS, stats

    s = stats(results)
    return [name, _fmt(value, 4), *(f"{_fmt(s[m]['mean'])} / {_fmt(s[m]['worst'])}"
                                    for m in METRICS)]


def write_outputs(out: Path, spec, study, defaults, best, held) -> list[Path]:
    from optuna.visualization.matplotlib import plot_optimization_history

    from spas_control.analysis.report import md_row
    from spas_control.sweep.summary import METRICS

    (j_def, r_def), (j_best, r_best) = held
    better = j_best is not None and j_def is not None and j_best < j_def
    verdict = (f"better on the held-out runs: J {j_best:.4f} against the defaults' {j_def:.4f} "
               f"({100 * (j_def - j_best) / j_def:.1f} % lower)" if better else
               f"no better on the held-out runs: J {_fmt(j_best, 4)} against the defaults' "
               f"{_fmt(j_def, 4)}; keep the defaults")
    sections: dict = {}
    for key, v in best.params.items():
        section, _, name = key.partition(".")
        sections.setdefault(section, {})[name] = v
    sets = " ".join(f"--set {k}={json.dumps(v)}" for k, v in best.params.items())
    (out / "best.yaml").write_text(
        f"# spas-tune {spec.source}: trial {best.number} of {len(study.trials)}, training J "
        f"{best.value:.4f}\n# held-out: {verdict}\n# use: spas-launch "
        f"{spec.train.scenario} {sets}\n#   or merge these sections into a scenario file\n"
        + yaml.safe_dump(sections, sort_keys=False))
    weights = " + ".join(f"{w:g} x {METRICS[m][0]} [{METRICS[m][1]}]"
                         for m, w in spec.objective.items() if w)
    lines = [f"# Tuning {spec.source}", "",
             f"Objective J = mean over the runs of {weights} (worst arm of each run); "
             f"{len(study.trials)} trials, "
             f"{sum(t.state.name == 'FAIL' for t in study.trials)} failed; best: trial "
             f"{best.number}, training J {best.value:.4f}.", "",
             md_row(["parameter", "searched", "default", "best"]), "|---|---|---|---|"]
    for p in spec.parameters:
        rng = list(p.choices) if p.kind == "choice" else f"[{p.low:g}, {p.high:g}] {p.unit}"
        lines.append(md_row([p.key, f"{rng}{' log' if p.log else ''}",
                             defaults[p.key], _fmt(best.params[p.key], 4)]))
    cols = ["held-out", "J", *(f"{label}, {unit}: mean / worst"
                               for label, unit in METRICS.values())]
    lines += ["", f"Held-out runs ({len(r_def)}: not used in tuning):", "", md_row(cols),
              "|---" * len(cols) + "|", md_row(_stats_row("defaults", j_def, r_def)),
              md_row(_stats_row(f"best (trial {best.number})", j_best, r_best)), "",
              f"Verdict: {verdict}."]
    (out / "tune.md").write_text("\n".join(lines) + "\n")
    (out / "tune.json").write_text(json.dumps({
        "spec": spec.source, "objective": spec.objective, "defaults": defaults,
        "best": {"trial": best.number, "params": best.params, "train_J": best.value},
        "heldout": {"defaults_J": j_def, "best_J": j_best, "better": better},
        "trials": [{"number": t.number, "state": t.state.name, "value": t.value,
                    "params": t.params, "reason": t.user_attrs.get("reason")}
                   for t in study.trials]}, indent=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna's matplotlib plots are "experimental"
        ax = plot_optimization_history(study)
    ax.figure.set_size_inches(7, 4)
    ax.figure.tight_layout()
    ax.figure.savefig(out / "history.png", dpi=110)
    return [out / n for n in ("best.yaml", "tune.md", "tune.json", "history.png")]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from spas_control.launch.schema import ScenarioError
    from spas_control.sweep import executor, runs, tuning
    from spas_control.sweep.spec import SpecError

    try:
        spec = tuning.load_tune_spec(args.spec)
        out = Path(args.output or spec.output).expanduser().resolve()
        for part in (spec.train, spec.heldout):  # every run validates before anything starts
            runs.make_tasks(part.scenario, tuning.with_values(part, {}), part.layout, out)
    except (SpecError, ScenarioError) as exc:
        print(f"spas-tune: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    out.mkdir(parents=True, exist_ok=True)
    trials = args.trials or spec.trials
    try:
        with executor.Pool(args.workers, args.scheduler) as pool:
            batch = spec.batch or (pool.size() if args.scheduler else
                                   args.workers or os.cpu_count() or 1)
            print(f"spas-tune: {trials} trials, {batch} at a time, "
                  f"{len(tuning.expand(spec.train))} training runs each; output {out}")
            study, defaults = run_study(spec, pool, out, trials, batch)
            try:
                best = study.best_trial
            except ValueError:
                print("spas-tune: no trial finished (tune.json lists why)", file=sys.stderr)
                return 1
            print(f"spas-tune: best trial {best.number}: J {best.value:.4f}; held-out runs:")
            held = (evaluate(pool, spec, {}, spec.heldout, out, "defaults"),
                    evaluate(pool, spec, best.params, spec.heldout, out, "best"))
    except executor.Interrupted:
        print("spas-tune: interrupted; rerun to continue the study", file=sys.stderr)
        return EXIT_INTERRUPTED
    except executor.SchedulerError as exc:
        print(f"spas-tune: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    for path in write_outputs(out, spec, study, defaults, best, held):
        print(f"spas-tune: wrote {path}")
    print((out / "tune.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
