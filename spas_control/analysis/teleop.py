"""Teleoperation metrics of a recorded run (docs/teleoperation.md "Goals"; pure numpy on arrays,
`teleop_metrics` reads them out of a `bag.Bag`). None for a run without teleoperation.

In, per teleoperated arm N (one with `/armN/tip/wrench_estimate`), on the stamps t_k of its
joint states: the tip p(t_k) (FK of `/armN/joint_states`, the platform's model: the simulated
robot's own), the commanded tip c(t_k) = p̂_F(t_k) + reference position (the teleoperation
node's target, world), the master `/masterN/pose` and clutch (`/masterN/buttons`), the
tip-force estimate (rotated from armN_tip to world by FK), `/sim/armN/tip_force`,
`/sim/armN/tip_contact`, `/sim/armN/abdominal_force`, `/armN/joint_command`.
Out:
- `master_path`: g_k = g_k-1 + motion_scale·R_WD·(s_k − s_k-1) while clutched, = c_k otherwise
  (spas_control.teleoperation's goal before its limits, for the figure and `master_to_tip_mm`);
- limited: the commanded tip sits on a mapping bound (`at_limit`: cone, depth range, tip speed;
  the scenario's `teleop.*` or the mapping's defaults) while the master's goal is elsewhere
  (|g − c| > 0.1 mm; a start outside the cone is no limit until the master pushes out);
- `tracking_mm`: |c − p| (RMS, max) over the clutched samples with no limit active, and over
  the limited ones apart;
- `tip_force_error_n`: |F̂ − F_true| RMS in contact with 0.5 N <= |F_true| <= 3 N and
  |abdominal| <= 2 N, and when free (no contact), from the first clutch close on;
- `abdominal_peak_n`: max |true abdominal force| of the arm;
- `latency_cycles`: per master motion onset, the cycles until the joint command stamped with
  the first reference that moved (the protocol: a command answers the sample of its stamp).
"""

from __future__ import annotations

import math

import numpy as np

from spas_msgs_py import frames, topics

LIMIT_TOLERANCE = 1e-6
"""A commanded tip within this (rad, m, m/s·dt) of a mapping bound is on it."""
GOAL_TOLERANCE_M = 1e-4
"""|master goal − commanded tip| above this: the master asks for more than the tip does."""
CONTACT_FORCE_RANGE_N = (0.5, 3.0)
ABDOMINAL_MAX_N = 2.0
MOVE_TOLERANCE_M = 1e-9
"""A commanded tip (or a stylus) that moved less than this in one cycle stood still."""
GOALS = (
    # (label, path into the arm's metrics, upper bound, unit)
    ("tip tracking RMS", ("tracking_mm", "rms"), 1.0, "mm"),
    ("tip tracking max", ("tracking_mm", "max"), 3.0, "mm"),
    ("tip-force error in contact (0.5-3 N, abdominal <= 2 N) RMS",
     ("tip_force_error_n", "contact", "rms"), 0.2, "N"),
    ("tip-force error free RMS", ("tip_force_error_n", "free", "rms"), 0.1, "N"),
    ("abdominal force peak", ("abdominal_peak_n",), 2.0, "N"),
    ("latency master -> joint command, max", ("latency_cycles", "max"), 2, "cycles"),
)
"""The teleoperation goals (docs/teleoperation.md "Goals"), per teleoperated arm; the fulcrum
estimate's at the end (<= 2 mm) is the run's `fused.est_error_mm.end`."""
FULCRUM_END_GOAL_MM = 2.0


def goal_value(arm: dict, path: tuple):
    value = arm
    for key in path:
        value = None if value is None else value.get(key)
    return value


def goals_met(arm: dict) -> dict:
    """{label: True | False | None (no samples)} of GOALS for one arm's metrics."""
    out = {}
    for label, path, bound, _unit in GOALS:
        value = goal_value(arm, path)
        out[label] = None if value is None else bool(value <= bound)
    return out


def quat_to_matrix(q) -> np.ndarray:
    """(n, 3, 3) rotations of (n, 4) quaternions x, y, z, w."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q, dtype=float).reshape(-1, 4)).as_matrix()


def master_path(stylus_m, clutched, commanded_m, motion_scale: float,
                R_world_device=None) -> np.ndarray:
    """The master's tip goal per sample (module docstring), m, world: anchored on the
    commanded tip of the sample before the clutch closed, moved by the scaled stylus steps."""
    s = np.asarray(stylus_m, dtype=float).reshape(-1, 3)
    c = np.asarray(commanded_m, dtype=float).reshape(-1, 3)
    on = np.asarray(clutched, dtype=bool)
    R = np.eye(3) if R_world_device is None else np.asarray(R_world_device, dtype=float)
    g = c.copy()
    for k in range(1, len(s)):
        if on[k] and on[k - 1]:
            g[k] = g[k - 1] + motion_scale * (R @ (s[k] - s[k - 1]))
        elif on[k]:
            g[k] = c[k - 1]  # the clutch closed: anchored where the tip was held
    return g


def at_limit(commanded_m, fulcrum_m, params, dt_s: float) -> np.ndarray:
    """Per sample: the commanded tip is on a bound of the mapping (`params`: a
    spas_control.teleoperation.MappingParams) — the cone about the port axis, the depth range,
    or the tip speed in the step that reached it."""
    c = np.asarray(commanded_m, dtype=float).reshape(-1, 3)
    v = c - np.asarray(fulcrum_m, dtype=float).reshape(-1, 3)
    depth = np.linalg.norm(v, axis=1)
    cos = (v @ np.asarray(params.port_axis_world)) / np.where(depth > 0, depth, 1.0)
    cone = np.arccos(np.clip(cos, -1.0, 1.0))
    step = np.r_[0.0, np.linalg.norm(np.diff(c, axis=0), axis=1)]
    tol = LIMIT_TOLERANCE
    return ((cone >= params.max_cone_angle_rad - tol) | (depth <= params.insertion_min_m + tol)
            | (depth >= params.insertion_max_m - tol)
            | (step >= params.max_tip_speed_m_s * dt_s * (1.0 - 1e-6)))


def rms_max_mm(error_m) -> dict:
    """{"rms", "max", "n"} of distances in m, as mm (None when there are none)."""
    e = np.asarray(error_m, dtype=float).ravel()
    if e.size == 0:
        return {"rms": None, "max": None, "n": 0}
    return {"rms": float(np.sqrt(np.mean(e ** 2)) * 1e3), "max": float(e.max() * 1e3),
            "n": int(e.size)}


def rms_n(error_n) -> dict:
    """{"rms", "max", "n"} of force errors, N."""
    e = np.asarray(error_n, dtype=float).ravel()
    if e.size == 0:
        return {"rms": None, "max": None, "n": 0}
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "max": float(e.max()), "n": int(e.size)}


def response_latency_cycles(t_ns, stylus_m, clutched, commanded_m, command_stamps_ns,
                            period_ns: int) -> list[int]:
    """Per master motion onset while clutched (the stylus moves after standing still), the
    cycles from it to the joint command stamped with the first commanded tip that moved
    (module docstring); an onset never answered counts as the cycles to the end of the run."""
    t = np.asarray(t_ns, dtype=np.int64)
    s = np.asarray(stylus_m, dtype=float).reshape(-1, 3)
    c = np.asarray(commanded_m, dtype=float).reshape(-1, 3)
    on = np.asarray(clutched, dtype=bool)
    commands = np.asarray(command_stamps_ns, dtype=np.int64)
    moved_s = np.r_[False, np.linalg.norm(np.diff(s, axis=0), axis=1) > MOVE_TOLERANCE_M]
    moved_c = np.r_[False, np.linalg.norm(np.diff(c, axis=0), axis=1) > MOVE_TOLERANCE_M]
    out = []
    for k in range(2, len(t)):
        if not (moved_s[k] and not moved_s[k - 1] and on[k] and on[k - 1]):
            continue
        answer = np.flatnonzero(moved_c[k:])
        stamp = t[k + answer[0]] if answer.size else t[-1]
        done = commands[commands >= stamp]
        end = done[0] if done.size else t[-1]
        out.append(int(round((end - t[k]) / period_ns)))
    return out


# ----------------------------------------------------------------------------- from a bag


def mapping_params(scenario: dict | None):
    """The run's spas_control.teleoperation.MappingParams: the scenario's `teleop` keys of the
    mapping, else its defaults."""
    import dataclasses

    from scipy.spatial.transform import Rotation

    from spas_control.teleoperation import MappingParams

    section = (scenario or {}).get("teleop") or {}
    names = {f.name for f in dataclasses.fields(MappingParams)} - {"R_world_device"}
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in section.items()
              if k in names}
    rpy = np.asarray(section.get("device_to_world_rpy_rad", [0.0, 0.0, 0.0]), dtype=float)
    return MappingParams(R_world_device=Rotation.from_euler("xyz", rpy).as_matrix(), **values)


def _teleop_config(scenario: dict | None) -> tuple[float, np.ndarray]:
    """(motion_scale, R_world_device) of the run (`mapping_params`)."""
    params = mapping_params(scenario)
    return params.motion_scale, params.R_world_device


def teleop_arms(bag) -> list[int]:
    """Arms with a tip-force estimate in the bag (teleoperated)."""
    return [n for n in bag.arms if bag.get(topics.tip_wrench_estimate(n)) is not None]


def _on(data, stamps: np.ndarray, field: str, default=0.0) -> np.ndarray:
    """The values of a topic at the given stamps (zero-order hold; `default` before any)."""
    from spas_control.analysis.metrics import held

    if data is None:
        return np.full((stamps.size, 3), default)
    values = np.asarray(data.values[field], dtype=float)
    value, valid = held(stamps, data.stamp_ns, values)
    value[~valid] = default
    return value


def arm_series(bag, n: int, t_end_ns: int | None = None) -> dict | None:
    """Per-sample arrays of arm N's teleoperation (module docstring "In"), on its joint states'
    stamps up to t_end_ns; None without joint states or reference."""
    joints = bag.get(topics.joint_states(n))
    reference = bag.get(topics.trajectory_reference(n))
    if joints is None or reference is None:
        return None
    from spas_description.platform import load_platform

    model = load_platform().arms[topics.arm_name(n)].model
    t = joints.stamp_ns[np.isin(joints.stamp_ns, reference.stamp_ns)]
    if t_end_ns is not None:
        t = t[t <= t_end_ns]
    index = [joints.names.index(j) for j in frames.arm_joint_names(n)]
    q = joints.values["position"][np.searchsorted(joints.stamp_ns, t)][:, index]
    poses = np.array([model.tip_pose(qi) for qi in q])
    estimate = bag.get(topics.FULCRUM_ESTIMATE)
    p_F = _on(estimate, t, "position", np.nan)
    commanded = p_F + reference.values["position"][np.searchsorted(reference.stamp_ns, t)]
    pose = bag.get(topics.master_pose(n))
    buttons = bag.get(topics.master_buttons(n))
    stylus = _on(pose, t, "position")
    clutched = np.zeros(t.size, dtype=bool)
    if buttons is not None and buttons.messages:
        closed = np.array([bool(m.buttons[0]) if len(m.buttons) else False
                           for m in buttons.messages])
        idx = np.searchsorted(buttons.stamp_ns, t, side="right") - 1
        clutched = np.where(idx >= 0, closed[np.clip(idx, 0, None)], False)
    estimate_tip = bag.get(topics.tip_wrench_estimate(n))
    F_tip = _on(estimate_tip, t, "wrench")[:, :3] if estimate_tip is not None else None
    F_est = np.einsum("nij,nj->ni", poses[:, :3, :3], F_tip)
    contact = bag.get(topics.sim_tip_contact(n))
    in_contact = np.zeros(t.size, dtype=bool)
    if contact is not None:
        value, valid = _held_flags(contact, t)
        in_contact = value & valid
    force_cmd = bag.get(topics.master_force_command(n))
    return {
        "t_ns": t, "tip_m": poses[:, :3, 3], "commanded_m": commanded, "fulcrum_m": p_F,
        "stylus_m": stylus, "clutched": clutched, "tip_force_est_n": F_est,
        "tip_force_true_n": _on(bag.get(topics.sim_tip_force(n)), t, "vector"),
        "abdominal_n": _on(bag.get(topics.sim_abdominal_force(n)), t, "vector"),
        "contact": in_contact,
        "feedback_n": (_on(force_cmd, t, "wrench")[:, :3] if force_cmd is not None
                       else np.zeros((t.size, 3))),
    }


def _held_flags(contact, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from spas_control.analysis.metrics import held

    value, valid = held(t, contact.stamp_ns, contact.values["position"][:, :1])
    return value[:, 0] > 0.5, valid


def arm_metrics(series: dict, params, command_stamps_ns, period_ns: int) -> dict:
    """The metrics of one arm's series (module docstring "Out"); params: MappingParams."""
    t, tip, c = series["t_ns"], series["tip_m"], series["commanded_m"]
    on = series["clutched"] & np.isfinite(c).all(axis=1)  # no estimate yet: nothing commanded
    goal = master_path(series["stylus_m"], on, c, params.motion_scale, params.R_world_device)
    limited = at_limit(c, series["fulcrum_m"], params, period_ns / 1e9) & (
        np.linalg.norm(goal - c, axis=1) > GOAL_TOLERANCE_M)
    error = np.linalg.norm(c - tip, axis=1)
    first = np.flatnonzero(on)
    driven = np.zeros(t.size, dtype=bool)
    if first.size:
        driven[first[0]:] = True
    F_err = np.linalg.norm(series["tip_force_est_n"] - series["tip_force_true_n"], axis=1)
    F_true = np.linalg.norm(series["tip_force_true_n"], axis=1)
    abd = np.linalg.norm(series["abdominal_n"], axis=1)
    lo, hi = CONTACT_FORCE_RANGE_N
    contact = series["contact"]
    loaded = driven & contact & (F_true >= lo) & (F_true <= hi) & (abd <= ABDOMINAL_MAX_N)
    free = driven & ~contact
    latencies = response_latency_cycles(t, series["stylus_m"], on, c, command_stamps_ns,
                                        period_ns)
    return {
        "clutched_s": float(on.sum() * period_ns / 1e9),
        "tracking_mm": rms_max_mm(error[on & ~limited]),
        "tracking_limited_mm": rms_max_mm(error[on & limited]),
        "master_to_tip_mm": rms_max_mm(np.linalg.norm(goal - tip, axis=1)[on]),
        "tip_force_error_n": {"contact": rms_n(F_err[loaded]), "free": rms_n(F_err[free])},
        "contact_s": float(contact.sum() * period_ns / 1e9),
        "tip_force_peak_n": float(F_true.max()) if F_true.size else None,
        "abdominal_peak_n": float(abd.max()) if abd.size else None,
        "feedback_peak_n": float(np.linalg.norm(series["feedback_n"], axis=1).max())
        if t.size else None,
        "latency_cycles": {"max": max(latencies) if latencies else None,
                           "onsets": len(latencies)},
    }


def teleop_metrics(bag, period_ns: int | None = None, t_end_ns: int | None = None
                   ) -> dict | None:
    """{"arms": {"armN": arm_metrics} of every teleoperated arm, "fulcrum_error_mm": |fused
    estimate − true fulcrum| from the first clutch close on ("end", "rms", "max", and "max"
    while a teleoperated tip touches: what the tissue gating keeps small)}; None without
    teleoperation. t_end_ns: scored up to it (metrics.score_end_ns)."""
    arms = teleop_arms(bag)
    if not arms:
        return None
    params = mapping_params(bag.scenario)
    if period_ns is None:
        clock = bag.get(topics.CLOCK)
        period_ns = (int(np.median(np.diff(clock.stamp_ns))) if clock is not None
                     and len(clock) > 1 else 15_000_000)
    out, driven_from, touching = {}, None, []
    for n in arms:
        series = arm_series(bag, n, t_end_ns)
        if series is None:
            continue
        command = bag.get(topics.joint_command(n))
        stamps = command.stamp_ns if command is not None else np.zeros(0, dtype=np.int64)
        arm = arm_metrics(series, params, stamps, period_ns)
        arm["goals_met"] = goals_met(arm)
        out[topics.arm_name(n)] = arm
        first = np.flatnonzero(series["clutched"])
        if first.size:
            t0 = int(series["t_ns"][first[0]])
            driven_from = t0 if driven_from is None else min(driven_from, t0)
        touching.append(series["t_ns"][series["contact"]])
    if not out:
        return None
    return {"arms": out, "fulcrum_error_mm": _fulcrum_error(bag, driven_from, touching,
                                                            t_end_ns)}


def _fulcrum_error(bag, t0_ns, touching, t_end_ns) -> dict:
    from spas_control.analysis.metrics import estimate_error_m

    none = {"end": None, "rms": None, "max": None, "max_in_contact": None}
    truth, estimate = bag.get(topics.SIM_FULCRUM), bag.get(topics.FULCRUM_ESTIMATE)
    if truth is None or estimate is None or t0_ns is None:
        return none
    t, e = estimate_error_m(truth.stamp_ns, truth.values["point"], estimate.stamp_ns,
                            estimate.values["position"])
    keep = (t >= t0_ns) & (t <= (t_end_ns if t_end_ns is not None else t.max(initial=0)))
    t, e = t[keep], e[keep] * 1e3
    if not t.size:
        return none
    contact = np.isin(t, np.concatenate(touching)) if touching else np.zeros(t.size, bool)
    return {"end": float(e[-1]), "rms": float(np.sqrt(np.mean(e ** 2))), "max": float(e.max()),
            "max_in_contact": float(e[contact].max()) if contact.any() else None}


def fmt(value, digits: int = 2) -> str:
    """A number for the report ("—" for None)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}"


__all__ = ["GOALS", "FULCRUM_END_GOAL_MM", "goals_met", "goal_value", "master_path",
           "at_limit", "mapping_params",
           "rms_max_mm", "rms_n", "response_latency_cycles", "arm_series", "arm_metrics",
           "teleop_metrics", "teleop_arms", "quat_to_matrix", "fmt"]
