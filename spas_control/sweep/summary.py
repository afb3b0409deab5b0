"""What a sweep reports (docs/sweeps.md "Output"): per run its Table III values
(analysis.report.table_iii_values of the `spas-analyze --json` object), per group of overrides
the mean / worst / std over its runs, whether the exp4 goals hold, sweep.md, and the plots.

The exp4 goals are the paper's Table III exp. 4 row (analysis.report.PAPER_TABLE_III): peak
|F_H| <= 3.18 N, steady |F_H| <= 1.5 N, steady-state estimation error <= 6.5 mm. A group meets
a goal when every one of its runs finished (no failure, no protective stop) and its worst value
is within. Worst = the largest (every metric here is better smaller); std = sample std (ddof 1).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from spas_control.analysis.report import PAPER_TABLE_III, md_row, table_iii_values

METRICS = {  # name: (label, unit)
    "peak_sensor": ("peak |F_H|", "N"),
    "peak_true": ("peak true force", "N"),
    "steady_sensor": ("steady |F_H|", "N"),
    "steady_true": ("steady true force", "N"),
    "error_end": ("est. error end", "mm"),
    "error_rms_hold": ("est. error RMS hold", "mm"),
}
_EXP4 = PAPER_TABLE_III["exp4"]
GOALS = {"peak_sensor": _EXP4.peak_force_n, "steady_sensor": _EXP4.steady_force_n,
         "error_end": _EXP4.est_error_mm}


def table_iii(analysis: dict, scenario_data: dict) -> dict:
    """A run's Table III values {metric: value} from its `spas-analyze --json` object."""
    shim = SimpleNamespace(metrics=analysis, scenario=scenario_data,
                           bag=SimpleNamespace(path=Path(analysis.get("bag") or "bag")))
    values = table_iii_values(shim)
    return {name: values[name] for name in METRICS}


def groups(results: list[dict]) -> dict[str, list[dict]]:
    """{group label: its runs' results}, in the order the groups first appear."""
    out: dict[str, list[dict]] = {}
    for r in results:
        out.setdefault(r["group_label"], []).append(r)
    return out


def stats(runs: list[dict]) -> dict:
    """{metric: {mean, worst, std, n}} over the runs that finished; {goals: {metric: bool}}."""
    ok = [r for r in runs if r["status"] == "ok" and r.get("metrics")]
    out = {}
    for name in METRICS:
        x = np.array([r["metrics"][name] for r in ok if r["metrics"][name] is not None], float)
        out[name] = {"n": int(x.size),
                     "mean": float(x.mean()) if x.size else None,
                     "worst": float(x.max()) if x.size else None,
                     "std": float(x.std(ddof=1)) if x.size > 1 else None}
    complete = len(ok) == len(runs)
    out["goals"] = {name: bool(complete and out[name]["worst"] is not None
                               and out[name]["worst"] <= bound)
                    for name, bound in GOALS.items()}
    return out


def _f(x, digits=2) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def markdown(header: list[str], results: list[dict]) -> str:
    """sweep.md: the header lines, the per-group table, the goals missed, the failed runs."""
    goal_text = ", ".join(f"{METRICS[m][0]} <= {b:g} {METRICS[m][1]}" for m, b in GOALS.items())
    cols = ["group", "runs ok"] + [f"{label}, {unit}: mean / worst / std"
                                   for label, unit in METRICS.values()] + ["exp4 goals"]
    lines = [*header, "",
             f"exp4 goals (the paper's Table III exp. 4 row): {goal_text}; a group meets one "
             "when all its runs finished and its worst run is within.", "",
             md_row(cols), "|---" * len(cols) + "|"]
    missed = []
    for label, runs in groups(results).items():
        s = stats(runs)
        cells = [label, f"{s['peak_sensor']['n'] if runs else 0}/{len(runs)}"]
        for name in METRICS:
            d = 1 if METRICS[name][1] == "mm" else 2
            cells.append(" / ".join(_f(s[name][k], d) for k in ("mean", "worst", "std")))
        bad = [m for m, held in s["goals"].items() if not held]
        cells.append("all held" if not bad else "MISSED: " + ", ".join(METRICS[m][0] for m in bad))
        lines.append(md_row(cells))
        for m in bad:
            missed.append(f"- {label}: {METRICS[m][0]} worst {_f(s[m]['worst'])} "
                          f"{METRICS[m][1]} > {GOALS[m]:g}" if s[m]["worst"] is not None
                          and s[m]["worst"] > GOALS[m] else
                          f"- {label}: {METRICS[m][0]}: not every run finished")
    lines += ["", "Goals missed:" if missed else "Every group meets every exp4 goal.", *missed]
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        lines += ["", "Runs that did not finish:"]
        lines += [f"- {r['group_label']}, seed {r['seed']}: {r['status']}: {r['reason']} "
                  f"(run dir {r.get('run_dir', 'n/a')})" for r in failed]
    return "\n".join(lines) + "\n"


def heatmap(results: list[dict], metric: str, x: str, y: str | None, path: Path) -> Path | None:
    """The worst `metric` over seeds (and the other overrides, one panel per combination of
    the other grid axes) on grid axes x (columns) and y (rows); None without an x axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in results if r["status"] == "ok" and r.get("metrics")]
    if x is None or not ok:
        return None

    def label(r, key):
        return next((lab for k, lab, _v in r["group"] if k == key), "")

    def order(key):
        return list(dict.fromkeys(label(r, key) for r in results))

    others = sorted({k for r in results for k, _l, _v in r["group"]} - {x, y})
    panels = list(dict.fromkeys(tuple(label(r, k) for k in others) for r in results))
    xs, ys = order(x), (order(y) if y else [""])
    fig, axes = plt.subplots(1, len(panels), figsize=(1.6 + 1.1 * len(xs) * len(panels),
                                                      1.9 + 0.55 * len(ys)), squeeze=False,
                             layout="constrained")
    vmax = max(r["metrics"][metric] or 0.0 for r in ok)
    bound = GOALS.get(metric)
    for ax, panel in zip(axes[0], panels):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in ok:
            if tuple(label(r, k) for k in others) != panel or r["metrics"][metric] is None:
                continue
            i, j = ys.index(label(r, y) if y else ""), xs.index(label(r, x))
            grid[i, j] = np.nanmax([grid[i, j], r["metrics"][metric]])
        im = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=vmax, aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            over = bound is not None and v > bound
            ink = "white" if np.isnan(v) or v < 0.6 * vmax else "black"  # legible on viridis
            ax.text(j, i, "fail" if np.isnan(v) else f"{v:.2f}", ha="center", va="center",
                    fontsize=8, color="red" if over or np.isnan(v) else ink)
        ax.set_xticks(range(len(xs)), xs, fontsize=8)
        ax.set_yticks(range(len(ys)), ys, fontsize=8)
        ax.set_xlabel(x, fontsize=8)
        ax.set_ylabel(y or "", fontsize=8)
        ax.set_title(", ".join(f"{k.removeprefix('scenario.')}={v}"
                               for k, v in zip(others, panel)), fontsize=8)
    label_, unit = METRICS[metric]
    fig.colorbar(im, ax=axes[0].tolist(), label=f"{label_}, {unit} (worst over seeds)")
    fig.suptitle(f"{label_}, worst over seeds" + (f" (exp4 goal <= {bound:g} {unit}: red "
                                                   "above)" if bound is not None else ""),
                 fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def boxplots(results: list[dict], path: Path) -> Path | None:
    """One panel per Table III metric: a box per group over its runs (seeds); the exp4 goal
    dashed when the runs come within half of it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_group = {g: [r for r in runs if r["status"] == "ok" and r.get("metrics")]
                for g, runs in groups(results).items()}
    by_group = {g: runs for g, runs in by_group.items() if runs}
    if not by_group:
        return None
    names = list(METRICS)
    fig, axes = plt.subplots(len(names), 1, figsize=(max(6.0, 0.35 * len(by_group) + 2),
                                                     2.0 * len(names)), sharex=True)
    for ax, name in zip(axes, names):
        data = [[r["metrics"][name] for r in runs if r["metrics"][name] is not None]
                for runs in by_group.values()]
        ax.boxplot(data)
        goal = GOALS.get(name)
        top = max((max(d) for d in data if d), default=0.0)
        if goal is not None and top >= 0.5 * goal:  # else the line would flatten the boxes
            ax.axhline(goal, color="red", lw=0.8, ls="--", label="exp4 goal")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_ylabel(f"{METRICS[name][0]}\n{METRICS[name][1]}"
                      + (f"\n(goal <= {goal:g})" if goal is not None else ""), fontsize=8)
    axes[-1].set_xticks(range(1, len(by_group) + 1), list(by_group), rotation=80, fontsize=6)
    fig.suptitle("Table III metrics over seeds, per group (worst arm of each run)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
