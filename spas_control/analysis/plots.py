"""Figs. 9 and 10 of the paper from a recorded run, as PNG (matplotlib, Agg backend, imported
inside the functions).

- `fig10(result, path)`: the control scheme experiment (section V.C, Fig. 10). One row per arm
  with the abdominal force magnitude — the F/T sensor's |F_H| (compensated,
  `/armN/ft_sensor/wrench`) and the true one (`/sim/armN/abdominal_force`) — then one row per arm
  with the fulcrum estimation error of that arm's measurement-based estimate and of
  `/fulcrum/estimate` (the fused estimate; with Kalman estimation off, the estimator's mean of the
  arms' pivots) (metrics.py defines both), mm, against simulated time. A dotted line marks the start
  of the hold (metrics.py), a red one each protective stop, labelled with its cause.
- `fig9(result, path)`: the interaction-with-tissue experiment (section V.B, Fig. 9), one column
  per arm with a tissue detector: tip height z in `world` (mm, FK of `/armN/joint_states` with the
  platform's arm model), |F_H| (N), the Table II observation and the Table I state decoded by the
  HMM, with the true contact intervals (`/sim/armN/tip_contact`) shaded. None if no arm has a
  detector in the bag.

- `teleop_figure(result, path)`: per teleoperated arm (analysis.teleop), the master's scaled
  goal path against the tip (FK), x/y/z relative to the true fulcrum, mm; then the feedback
  force on the stylus, the true tip force, the tip-force estimate and the true abdominal force,
  N; true contact shaded, the clutch closed marked along the bottom. None without teleoperation.

All: every font at least 9 pt at 100 % (DPI 110), one legend per figure (below the plots), the
time axis from 0 (the run's first sample) to the bag's last sample, the same span as the
report's "s simulated".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spas_control.analysis import metrics
from spas_msgs_py import frames, topics
from spas_msgs_py.enums import OBSERVATION_ABBREVS, STATE_ABBREVS

DPI = 110
FONT_PT = 9  # the smallest font anywhere in a figure
STYLE = {"font.size": FONT_PT, "axes.labelsize": FONT_PT, "axes.titlesize": FONT_PT + 1,
         "xtick.labelsize": FONT_PT, "ytick.labelsize": FONT_PT, "legend.fontsize": FONT_PT,
         "figure.titlesize": FONT_PT + 2}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _time_axis(ax, result) -> None:
    """From 0 (the first sample) to the bag's last sample."""
    ax.set_xlim(0.0, max((result.t_end_ns - result.t_start_ns) / 1e9, 1e-3))


def _mark_stops(axes, result) -> None:
    """A red vertical line at each protective stop on every axis, its cause on the top one."""
    from spas_control.analysis.metrics import short_cause

    stops = (result.metrics.get("safety") or {}).get("stops") or []
    for i, stop in enumerate(stops):
        t = stop["t_s"] - result.t_start_ns / 1e9
        for ax in axes:
            ax.axvline(t, color="tab:red", lw=1.2,
                       label="protective stop" if (i == 0 and ax is axes[0]) else None)
        axes[0].annotate(f"stop {stop['t_s']:.2f} s: {short_cause(stop['cause'])}",
                         xy=(t, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                         textcoords="offset points", ha="left", va="top", color="tab:red",
                         fontsize=FONT_PT)


def _figure_legend(fig, axes) -> float:
    """One legend for the whole figure, below the plots, from every axis's labelled artists
    (each label once); returns the height fraction it needs (for tight_layout's rect)."""
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if not handles:
        return 0.0
    ncol = min(len(labels), 2)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, frameon=False)
    rows = -(-len(labels) // ncol)
    return min(0.3, (rows * FONT_PT * 1.6 + 6) / 72 / fig.get_figheight())


def _finish(fig, plt, axes, result, title: str, path):
    """The end every figure shares (its axes share x): the protective stops on every axis, the
    time axis, the title, one legend below, saved to `path`."""
    axes = list(axes)
    _mark_stops(axes, result)
    _time_axis(axes[0], result)
    fig.suptitle(_title(result, title))
    bottom = _figure_legend(fig, axes)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    return _save(fig, plt, path)


def _t(result, stamps_ns) -> np.ndarray:
    """Seconds from the first sample of the run."""
    return (np.asarray(stamps_ns, dtype=np.int64) - result.t_start_ns) / 1e9


def _mark_hold(ax, result) -> None:
    if result.hold_start_ns > result.t_start_ns:
        ax.axvline(_t(result, [result.hold_start_ns])[0], color="0.4", ls=":", lw=1,
                   label="hold starts")


def _title(result, figure: str) -> str:
    name = result.metrics.get("scenario")
    bag = result.bag.path.name
    return f"{figure} — {name} ({bag})" if name and name != bag else f"{figure} — {bag}"


def fig10(result, path) -> Path:
    """Write Fig. 10 of a run (module docstring); returns the PNG's path."""
    plt = _pyplot()
    with plt.rc_context(STYLE):
        return _fig10(plt, result, path)


def _fig10(plt, result, path) -> Path:
    bag = result.bag
    arms = bag.arms or [1]
    fig, axes = plt.subplots(2 * len(arms), 1, figsize=(8, 2.1 * 2 * len(arms)), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    for row, n in enumerate(arms):
        ax = axes[row]
        sensor = bag.get(topics.wrench(n))
        true = bag.get(topics.sim_abdominal_force(n))
        if sensor is not None:
            ax.plot(_t(result, sensor.stamp_ns), metrics.magnitudes(sensor.values["wrench"]),
                    lw=1, color="tab:blue", label="|F_H| sensor (compensated)")
        if true is not None:
            ax.plot(_t(result, true.stamp_ns), metrics.magnitudes(true.values["vector"]),
                    lw=1, ls="--", color="tab:orange", label="true abdominal force")
        ax.set_ylabel(f"arm {n}\n|F| (N)")
        ax.ticklabel_format(axis="y", useOffset=False)
        _mark_hold(ax, result)
        ax.grid(alpha=0.3)
    fused = metrics.estimate_error_series(bag, None)
    kalman = ((bag.scenario or {}).get("estimator") or {}).get("kalman")
    fused_label = {True: "fused (Kalman)", False: "/fulcrum/estimate (Kalman off: mean of the "
                   "arms' pivots)"}.get(kalman, "/fulcrum/estimate")
    for row, n in enumerate(arms):
        ax = axes[len(arms) + row]
        own = metrics.estimate_error_series(bag, n)
        if own is not None:
            ax.plot(_t(result, own[0]), own[1] * 1e3, lw=1, color="tab:green",
                    label="the arm's measurement-based estimate")
        if fused is not None:
            ax.plot(_t(result, fused[0]), fused[1] * 1e3, lw=1, ls="--", color="tab:purple",
                    label=fused_label)
        if own is None and fused is None:
            ax.text(0.5, 0.5, "no fulcrum estimate in the bag", ha="center",
                    transform=ax.transAxes)
        ax.set_ylabel(f"arm {n}\nest. error (mm)")
        _mark_hold(ax, result)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("simulated time (s)")
    return _finish(fig, plt, axes, result, "Fig. 10: abdominal force and fulcrum estimation error",
                   path)


def _save(fig, plt, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _contact_spans(result, contact) -> list[tuple[float, float]]:
    """[(t_on, t_off)] s of the true contact intervals."""
    if contact is None:
        return []
    t = _t(result, contact.stamp_ns)
    on = contact.values["position"][:, 0] > 0.5
    spans, start = [], None
    for ti, c in zip(t, on):
        if c and start is None:
            start = ti
        elif not c and start is not None:
            spans.append((start, ti))
            start = None
    if start is not None:
        spans.append((start, t[-1]))
    return spans


def _tip_z_mm(bag, n: int):
    joints = bag.get(topics.joint_states(n))
    if joints is None:
        return None
    from spas_description.platform import load_platform

    model = load_platform().arms[topics.arm_name(n)].model
    index = [joints.names.index(j) for j in frames.arm_joint_names(n)]
    z = np.array([model.tip_pose(q[index])[2, 3] for q in joints.values["position"]])
    return joints.stamp_ns, z * 1e3


def fig9(result, path) -> Path | None:
    """Write Fig. 9 of a run (module docstring); None if no arm has a tissue detector."""
    bag = result.bag
    arms = [n for n in bag.arms if bag.get(topics.tissue_state(n)) is not None]
    if not arms:
        return None
    plt = _pyplot()
    with plt.rc_context(STYLE):
        return _fig9(plt, result, path, arms)


def _fig9(plt, result, path, arms) -> Path:
    bag = result.bag
    fig, axes = plt.subplots(4, len(arms), figsize=(7 * len(arms), 8), sharex=True,
                             squeeze=False)
    for col, n in enumerate(arms):
        ax_z, ax_f, ax_o, ax_s = axes[:, col]
        spans = _contact_spans(result, bag.get(topics.sim_tip_contact(n)))
        z = _tip_z_mm(bag, n)
        if z is not None:
            ax_z.plot(_t(result, z[0]), z[1], lw=1)
        ax_z.set_ylabel("tip z (mm)")
        ax_z.set_title(f"arm {n}")
        wrench = bag.get(topics.wrench(n))
        if wrench is not None:
            ax_f.plot(_t(result, wrench.stamp_ns), metrics.magnitudes(wrench.values["wrench"]),
                      lw=1)
        ax_f.set_ylabel("|F_H| (N)")
        for ax in (ax_z, ax_f):
            ax.ticklabel_format(axis="y", useOffset=False)
        observation = bag.get(topics.tissue_observation(n))
        if observation is not None:
            ax_o.step(_t(result, observation.stamp_ns),
                      np.argmax(observation.values["position"], axis=1) + 1, where="post", lw=1)
        ax_o.set_yticks(range(1, len(OBSERVATION_ABBREVS) + 1))
        ax_o.set_yticklabels([f"e{i + 1} {a}" for i, a in enumerate(OBSERVATION_ABBREVS)])
        ax_o.set_ylabel("observation")
        state = bag.get(topics.tissue_state(n))
        ax_s.step(_t(result, state.stamp_ns), np.argmax(state.values["velocity"], axis=1) + 1,
                  where="post", lw=1)
        ax_s.set_yticks(range(1, len(STATE_ABBREVS) + 1))
        ax_s.set_yticklabels([f"S{i + 1} {a}" for i, a in enumerate(STATE_ABBREVS)])
        ax_s.set_ylabel("state")
        ax_s.set_xlabel("simulated time (s)")
        for ax in (ax_z, ax_f, ax_o, ax_s):
            for i, (a, b) in enumerate(spans):
                ax.axvspan(a, b, color="tab:orange", alpha=0.2,
                           label="true contact" if i == 0 and ax is ax_z else None)
            ax.grid(alpha=0.3)
    return _finish(fig, plt, axes.ravel(), result, "Fig. 9: interaction with tissue", path)


def teleop_figure(result, path) -> Path | None:
    """Write the teleoperation figure of a run (module docstring); None without teleoperation."""
    from spas_control.analysis.teleop import _teleop_config, arm_series, master_path, teleop_arms

    bag = result.bag
    series = {n: s for n in teleop_arms(bag) if (s := arm_series(bag, n)) is not None}
    if not series:
        return None
    scale, R = _teleop_config(bag.scenario)
    plt = _pyplot()
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, len(series), figsize=(7 * len(series), 7), sharex=True,
                                 squeeze=False)
        truth = bag.get(topics.SIM_FULCRUM)
        F = truth.values["point"][0] if truth is not None else np.zeros(3)
        for col, (n, s) in enumerate(series.items()):
            ax_p, ax_f = axes[:, col]
            t = _t(result, s["t_ns"])
            goal = master_path(s["stylus_m"], s["clutched"], s["commanded_m"], scale, R)
            for i, (axis, colour) in enumerate(zip("xyz", ("tab:blue", "tab:green", "tab:red"))):
                ax_p.plot(t, (s["tip_m"][:, i] - F[i]) * 1e3, color=colour, lw=1.2,
                          label=f"tip {axis} (FK)" if col == 0 else None)
                ax_p.plot(t, (goal[:, i] - F[i]) * 1e3, color=colour, lw=1, ls="--",
                          label=f"master {axis} (scaled)" if col == 0 else None)
            ax_p.set_ylabel("tip − true fulcrum (mm)")
            ax_p.set_title(f"arm {n}: master vs tip")
            for values, label, style in (
                    (s["feedback_n"], "feedback force (stylus)", dict(color="tab:purple")),
                    (s["tip_force_true_n"], "true tip force (/sim)", dict(color="black", lw=1.5)),
                    (s["tip_force_est_n"], "tip-force estimate", dict(color="tab:orange", ls="--")),
                    (s["abdominal_n"], "true abdominal force (/sim)", dict(color="tab:gray"))):
                ax_f.plot(t, np.linalg.norm(values, axis=1), lw=style.pop("lw", 1),
                          label=label if col == 0 else None, **style)
            ax_f.set_ylabel("|force| (N)")
            ax_f.set_xlabel("simulated time (s)")
            spans = _contact_spans(result, bag.get(topics.sim_tip_contact(n)))
            clutch = np.r_[False, s["clutched"], False].astype(int)
            on, off = np.flatnonzero(np.diff(clutch) == 1), np.flatnonzero(np.diff(clutch) == -1)
            for ax in (ax_p, ax_f):
                for i, (a, b) in enumerate(spans):
                    ax.axvspan(a, b, color="tab:orange", alpha=0.15,
                               label="true contact" if i == 0 and col == 0 and ax is ax_p
                               else None)
                for i, (a, b) in enumerate(zip(on, off)):
                    ax.axvspan(t[a], t[min(b, len(t) - 1)], ymin=0.0, ymax=0.03,
                               color="tab:blue", alpha=0.6,
                               label="clutch closed" if i == 0 and col == 0 and ax is ax_p
                               else None)
                ax.grid(alpha=0.3)
        return _finish(fig, plt, axes.ravel(), result, "Teleoperation", path)


__all__ = ["fig9", "fig10", "teleop_figure"]
