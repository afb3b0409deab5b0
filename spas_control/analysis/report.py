"""Reports of analysed runs: Table III of the paper with its values beside ours (Markdown), a
per-run metrics table (Markdown) and the JSON of `spas-analyze --json`.

Table III (the paper's control experiment, section V.C): four runs of the same π/6 rotation about
the fulcrum, with force feedback and Kalman estimation switched on and off. Its columns, and what
we put beside them (the paper reports one number per experiment, the worse of the two arms where
it speaks of both — "the maximum peak level is 3.18 N in manipulator 2"):
- Peak force: max over the arms of `peak_force_n.sensor` (the paper's |F_H|, read by the F/T
  sensors); the true abdominal force (`peak_force_n.true`) in brackets.
- Steady state force: max over the arms of `steady_force_n.sensor` (true in brackets).
- Steady state est. error: the end error of the estimate the arms pivot about — the fused one
  (`fused.est_error_mm.end`) when Kalman estimation is enabled, else the worse arm's
  (`arms.armN.est_error_mm.end`); the RMS over the hold in brackets.
A run is an experiment of Table III when its scenario's `scenario.name` is exp1 ... exp4 (or,
without a scenario, when its bag directory's name starts with one); the switches are read from
the scenario (`controller.force_feedback`, `estimator.kalman`), else taken from the paper's row.
"""

from __future__ import annotations

import json
import re
from typing import NamedTuple


class PaperRow(NamedTuple):
    """One row of the paper's Table III (forces N, error mm; `steady_text` as printed)."""

    force_feedback: bool
    kalman: bool
    peak_force_n: float
    steady_text: str
    steady_force_n: float
    est_error_mm: float


#: Table III of the paper, as printed ("> 6.5 N": the force had not settled below the peak).
PAPER_TABLE_III = {
    "exp1": PaperRow(False, False, 6.5, "> 6.5", 6.5, 35.0),
    "exp2": PaperRow(False, True, 4.84, "> 4.84", 4.84, 21.6),
    "exp3": PaperRow(True, False, 3.87, "1.5", 1.5, 36.0),
    "exp4": PaperRow(True, True, 3.18, "1.5", 1.5, 6.5),
}

_EXP = re.compile(r"^(exp[1-4])(?:$|[^0-9])")
NA = "n/a"


def experiment_id(result) -> str | None:
    """"exp1" ... "exp4" if the run is one of Table III's experiments, else None."""
    name = result.metrics.get("scenario")
    if name in PAPER_TABLE_III:
        return name
    if name is None:
        match = _EXP.match(result.bag.path.name)
        if match:
            return match.group(1)
    return None


def _switches(result, exp: str) -> tuple[bool, bool, bool]:
    """(force_feedback, kalman, taken from the scenario)."""
    scenario = result.scenario or {}
    controller = scenario.get("controller") or {}
    estimator = scenario.get("estimator") or {}
    paper = PAPER_TABLE_III[exp]
    if "force_feedback" in controller or "kalman" in estimator:
        return (bool(controller.get("force_feedback", paper.force_feedback)),
                bool(estimator.get("kalman", paper.kalman)), True)
    return paper.force_feedback, paper.kalman, False


def _worst(values) -> float | None:
    values = [v for v in values if v is not None]
    return max(values) if values else None


def _n(value, digits: int = 2, unit: str = "") -> str:
    if value is None:
        return NA
    text = f"{value:.{digits}f}"
    return f"{text} {unit}".rstrip() if unit else text


def table_iii_values(result) -> dict:
    """Our numbers for the run's Table III row (module docstring): forces N, errors mm."""
    arms = result.metrics["arms"].values()
    exp = experiment_id(result)
    _ff, kalman, _given = _switches(result, exp) if exp else (None, True, False)
    if kalman:
        error = result.metrics["fused"]["est_error_mm"]
        which = "fused"
    else:
        ends = {name: a["est_error_mm"]["end"] for name, a in result.metrics["arms"].items()}
        which = max((k for k in ends if ends[k] is not None), key=lambda k: ends[k],
                    default=None)
        error = (result.metrics["arms"][which]["est_error_mm"] if which
                 else {"end": None, "rms_hold": None})
    return {
        "peak_sensor": _worst(a["peak_force_n"]["sensor"] for a in arms),
        "peak_true": _worst(a["peak_force_n"]["true"] for a in arms),
        "steady_sensor": _worst(a["steady_force_n"]["sensor"] for a in arms),
        "steady_true": _worst(a["steady_force_n"]["true"] for a in arms),
        "error_end": error["end"],
        "error_rms_hold": error["rms_hold"],
        "error_of": which,
    }


def md_cell(value) -> str:
    """A Markdown table cell's text: `|` escaped as `\\|` (an unescaped one, as in |F_H|,
    splits the cell on GitHub), line breaks as spaces."""
    return " ".join(str(value).split()).replace("|", "\\|")


def md_row(cells) -> str:
    """One Markdown table row of `cells`, each escaped (md_cell)."""
    return "| " + " | ".join(md_cell(c) for c in cells) + " |"


TABLE_III_COLUMNS = ("Exp.", "Force feedback", "Kalman estimation", "Peak force: paper",
                     "ours |F_H| (true)", "Steady state force: paper", "ours |F_H| (true)",
                     "Steady state est. error: paper", "ours end (RMS hold)")
TABLE_III_HEADER = md_row(TABLE_III_COLUMNS) + "\n|" + "---|" * len(TABLE_III_COLUMNS)


def stop_text(result) -> str | None:
    """"stopped at 0.90 s: force_limit /arm2/ft_sensor/wrench" (each stop, "; "-joined), None
    for a run without a protective stop."""
    from spas_control.analysis.metrics import short_cause

    stops = (result.metrics.get("safety") or {}).get("stops") or []
    if not stops:
        return None
    return "; ".join(f"stopped at {s['t_s']:.2f} s: {short_cause(s['cause'])}" for s in stops)


def table_iii_row(result) -> str | None:
    """The Markdown row of a Table III run, None for other runs."""
    exp = experiment_id(result)
    if exp is None:
        return None
    paper = PAPER_TABLE_III[exp]
    ff, kalman, given = _switches(result, exp)
    ours = table_iii_values(result)
    on = {True: "Enabled", False: "Disabled"}
    note = "" if given else " (paper's; no scenario)"
    error_of = f", {ours['error_of']}" if ours["error_of"] else ""
    stopped = stop_text(result)
    return md_row([
        exp[3:] + (f" ({stopped})" if stopped else ""), on[ff] + note, on[kalman] + note,
        f"{paper.peak_force_n:g} N",
        f"{_n(ours['peak_sensor'])} N ({_n(ours['peak_true'])} N)",
        f"{paper.steady_text} N",
        f"{_n(ours['steady_sensor'])} N ({_n(ours['steady_true'])} N)",
        f"{paper.est_error_mm:g} mm",
        f"{_n(ours['error_end'], 1)} mm ({_n(ours['error_rms_hold'], 1)} mm{error_of})"])


def table_iii_markdown(results) -> str | None:
    """Table III with the paper's values beside ours, one row per exp1-exp4 run (in order);
    None if no run is one of them."""
    rows = sorted(((experiment_id(r), table_iii_row(r)) for r in results
                   if experiment_id(r) is not None), key=lambda x: x[0])
    if not rows:
        return None
    lines = ["TABLE III. Experimental results: the paper's and ours (F/T sensor |F_H|; true "
             "abdominal force in brackets; the estimate the arms pivot about: fused with Kalman "
             "estimation, else the worse arm)", "", TABLE_III_HEADER]
    lines.extend(row for _exp, row in rows)
    return "\n".join(lines)


def run_markdown(result) -> str:
    """One run's metrics as a Markdown table (arms and fused as columns) plus the loop line."""
    m = result.metrics
    arm_names = list(m["arms"])
    cols = [*arm_names, "fused"]
    hold_s = (result.hold_start_ns - result.t_start_ns) / 1e9
    score = result.score_end_ns if result.score_end_ns is not None else result.t_end_ns
    scored = ("" if score >= result.t_end_ns else
              f", scored up to t = {score / 1e9:.3f} s (scenario.duration)")
    lines = [f"### {m['bag']}",
             "",
             f"scenario {m['scenario'] or NA}, mode {result.bag.mode or NA}, "
             f"{m['sim_duration_s']:.3f} s simulated (the bag's /clock, first to last sample)"
             f"{scored}, hold from t = {result.hold_start_ns / 1e9:.3f} s ({hold_s:.3f} s after "
             f"the first sample)"]
    stops = (m.get("safety") or {}).get("stops")
    if stops:
        lines += [""] + [f"**protective stop** at {s['t_s']:.3f} s: {s['cause'] or NA}"
                         for s in stops]
    elif stops is None:
        lines += ["", "no safety monitor in the bag (no /estop): stops unknown"]
    if m.get("truncated"):
        lines += ["", f"**{m['truncated']}**"]
    lines += ["", md_row(["metric", *cols]), "|---|" + "---|" * len(cols)]

    def row(label, get, digits=2, fused=None):
        cells = [_n(get(m["arms"][a]), digits) for a in arm_names]
        cells.append(NA if fused is None else _n(fused, digits))
        lines.append(md_row([label, *cells]))

    row("peak force true, N", lambda a: a["peak_force_n"]["true"])
    row("peak force sensor |F_H|, N", lambda a: a["peak_force_n"]["sensor"])
    row("steady force true, N", lambda a: a["steady_force_n"]["true"])
    row("steady force sensor |F_H|, N", lambda a: a["steady_force_n"]["sensor"])
    fused = m["fused"]["est_error_mm"]
    row("est. error end, mm", lambda a: a["est_error_mm"]["end"], 1, fused["end"])
    row("est. error RMS hold, mm", lambda a: a["est_error_mm"]["rms_hold"], 1,
        fused["rms_hold"])
    if any(m["arms"][a].get("pivot_error_mm", {}).get("end") is not None for a in arm_names):
        row("pivot error vs its channel, end, mm", lambda a: a["pivot_error_mm"]["end"], 1)
        row("pivot error vs its channel, RMS hold, mm",
            lambda a: a["pivot_error_mm"]["rms_hold"], 1)
    row("tissue accuracy", lambda a: a["tissue"]["accuracy"], 3)
    row("tissue precision", lambda a: a["tissue"]["precision"], 3)
    row("tissue recall", lambda a: a["tissue"]["recall"], 3)
    row("tissue F1", lambda a: a["tissue"]["f1"], 3)
    row("tissue onset latency, ms", lambda a: a["tissue"]["onset_latency_ms"], 0)
    row("tissue release latency, ms", lambda a: a["tissue"]["release_latency_ms"], 0)
    if m.get("teleop"):
        lines += ["", *teleop_markdown(m)]
    loop = m["loop"]
    lines += ["", f"loop: {loop['cycles'] if loop['cycles'] is not None else NA} cycles, "
              f"{loop['deadline_misses'] if loop['deadline_misses'] is not None else NA} "
              f"deadline misses, sample -> command latency p50 "
              f"{_n(loop['latency_ms']['p50'])} ms, p99 {_n(loop['latency_ms']['p99'])} ms"]
    return "\n".join(lines)


def teleop_markdown(m: dict) -> list[str]:
    """The teleoperation goals of a run (analysis.teleop.GOALS), one column per teleoperated
    arm: value, and "ok" or "MISSED" against the goal."""
    from spas_control.analysis.teleop import FULCRUM_END_GOAL_MM, GOALS, goal_value

    teleop = m["teleop"]["arms"]
    arms = list(teleop)
    lines = ["teleoperation (from the first clutch close; tracking over the clutched samples "
             "with no mapping limit active):", "",
             md_row(["goal", *arms, "bound"]), "|---|" + "---|" * (len(arms) + 1)]

    def verdict(value, bound):
        return "" if value is None else (" ok" if value <= bound else " MISSED")

    for label, path, bound, unit in GOALS:
        digits = 0 if unit == "cycles" else (3 if unit == "N" else 2)
        cells = []
        for a in arms:
            value = goal_value(teleop[a], path)
            n = goal_value(teleop[a], path[:-1] + ("n",)) if len(path) > 1 else None
            count = f" (n={n})" if isinstance(n, int) else ""
            cells.append(f"{_n(value, digits)}{verdict(value, bound)}{count}")
        lines.append(md_row([f"{label}, {unit}", *cells, f"<= {bound:g}"]))
    for label, path, digits in (("tracking where a limit was active, RMS / max, mm",
                                 "tracking_limited_mm", 2),
                                ("master goal vs tip, RMS / max, mm", "master_to_tip_mm", 2)):
        cells = [f"{_n(teleop[a][path]['rms'], digits)} / "
                 f"{_n(teleop[a][path]['max'], digits)} (n={teleop[a][path]['n']})"
                 for a in arms]
        lines.append(md_row([label, *cells, "reported"]))
    for label, key in (("true tip force peak, N", "tip_force_peak_n"),
                       ("feedback force peak, N", "feedback_peak_n"),
                       ("tip in contact, s", "contact_s"), ("clutch closed, s", "clutched_s")):
        lines.append(md_row([label, *[_n(teleop[a][key]) for a in arms], ""]))
    fe = m["teleop"]["fulcrum_error_mm"]
    lines += ["", f"fulcrum estimate error at the end: {_n(fe['end'])} mm"
              f"{verdict(fe['end'], FULCRUM_END_GOAL_MM)} (goal <= {FULCRUM_END_GOAL_MM:g} mm);"
              f" from the first clutch close: RMS {_n(fe['rms'])} mm, max {_n(fe['max'])} mm, "
              f"max while a teleoperated tip touches {_n(fe['max_in_contact'])} mm"]
    return lines


def markdown(results) -> str:
    """The whole report: Table III (when runs are exp1-exp4), then every run."""
    parts = []
    table = table_iii_markdown(results)
    if table is not None:
        parts += ["## Table III", "", table, ""]
    parts += ["## Runs", ""]
    for r in results:
        parts += [run_markdown(r), ""]
    return "\n".join(parts).rstrip() + "\n"


def to_json(results, indent: int | None = 2) -> str:
    """{"runs": [one metrics object per run]}; null where nothing applies."""
    return json.dumps({"runs": [r.metrics for r in results]}, indent=indent, allow_nan=False)


__all__ = ["PAPER_TABLE_III", "PaperRow", "experiment_id", "table_iii_values", "table_iii_row",
           "table_iii_markdown", "run_markdown", "markdown", "to_json", "md_cell", "md_row",
           "stop_text"]
