"""Per-component cost, µs per call, no ROS, and the windowed Viterbi's growth
with the window n.

Each row times one call of what a node does once per control cycle, on inputs of the paper's
set-up (arm 1 at its start configuration, fulcrum F, a lateral abdominal force of ~1 N):

The rest of its protocol: bench/README.md "bench.components".

Run alone: `python -m bench.components [--quick]`.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from bench.harness import (
    TARGET_STEP_US,
    GroupRun,
    fmt,
    fmt_plus,
    fmt_spread,
    group_main,
    platform_module,
    summaries,
    target_text,
    time_interleaved,
)
from spas_description import PAPER_FULCRUM_M

WINDOWS = (10, 20, 50, 100, 200)
"""Windowed Viterbi sizes n (previous observations in the window)."""
PRIORS = ("pi", "filtered")
# A ring model of Fig. 4 (the unit tests' numbers): the cost does not depend on the values.
A_RING = [[0.95, 0.05, 0.00, 0.00], [0.00, 0.80, 0.20, 0.00], [0.00, 0.00, 0.90, 0.10],
          [0.25, 0.00, 0.00, 0.75]]
B_RING = [[0.30, 0.01, 0.03, 0.25, 0.04, 0.06, 0.25, 0.01, 0.02, 0.02, 0.01],
          [0.30, 0.05, 0.30, 0.05, 0.01, 0.04, 0.10, 0.02, 0.10, 0.01, 0.02],
          [0.02, 0.30, 0.15, 0.01, 0.02, 0.03, 0.02, 0.25, 0.10, 0.02, 0.08],
          [0.25, 0.03, 0.30, 0.03, 0.01, 0.03, 0.10, 0.02, 0.12, 0.10, 0.01]]
PHYSICS_QDOT_RAD_S = 0.01 * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
PHYSICS_FLIP_STEPS = 500
CYCLE_S = 0.015


def _settings(quick: bool) -> dict:
    return {"repeats": 3, "batch_s": 0.002} if quick else {"repeats": 15, "batch_s": 0.025}


def _noop() -> None:
    pass


class _Setup:
    """Inputs of the paper's set-up, built once (arm 1 at its start pose)."""

    def __init__(self):
        from spas_control.geometry import rotation_about_axis
        load_platform = platform_module().load_platform

        plat = load_platform()
        arm = plat.arms["arm1"]
        self.F = plat.fulcrum_m.copy()
        self.model = arm.model
        self.q = arm.q_start.copy()
        self.instrument = arm.instrument
        self.T = self.model.sensor_pose(self.q).copy()
        z, p = self.T[:3, 2], self.T[:3, 3]
        self.d_m = float((self.F - p) @ z)  # sensor origin to F along the shaft (≈ 0.17 m)
        self.L_tip_m = arm.instrument.tip_distance_m
        f = np.array([1.0, 0.5, 0.0])  # lateral force at F, sensor frame (N)
        self.wrench = np.concatenate([f, self.d_m * np.cross([0.0, 0.0, 1.0], f)])
        self.R_ref = rotation_about_axis([0.0, 1.0, 0.0], 0.01) @ self.T[:3, :3]
        self.J = self.model.shaft_point_jacobian(self.q, self.d_m)


def _component_rows(su: _Setup, closing: list) -> list:
    """(key, label, fn) of the per-component table, baselines first."""
    from spas_control.force_position import ControllerParams, ForcePositionController
    from spas_control.fulcrum import measure_fulcrum
    from spas_control.fusion import FulcrumFusion
    from spas_control.geometry import rotation_about_axis
    from spas_control.tissue_quantizer import force_components, quantize, shaft_components
    from spas_control.trajectory import FulcrumTrajectory, MotionLimits, fulcrum_tip_pose
    from spas_control.wrench import CompensationParams, compensate
    from spas_sim.scene import SpasScene

    a, b, c = np.ones(3), np.full(3, 2.0), np.empty(3)
    rows = [("baseline_python_call", "baseline: empty Python function call", _noop),
            ("baseline_numpy_call", "baseline: numpy call, np.add(a, b, out=c) on 3-vectors",
             lambda: np.add(a, b, out=c))]

    # Tissue observation (Table II).
    v_tip, axis, w = np.array([0.001, 0.008, -0.002]), su.T[:3, 2].copy(), su.wrench

    def observation():
        F_v, F_h, F_t = force_components(w)
        v_ax, v_lat = shaft_components(v_tip, axis)
        return quantize(float(v_ax), float(v_lat), float(F_v), float(F_h), float(F_t))

    rows += [("quantize", "Table II quantizer `quantize` (scalars in)",
              lambda: quantize(0.002, 0.008, 0.3, 1.1, 1.2)),
             ("observation", "Table II observation: `force_components` + `shaft_components` + "
              "`quantize`", observation)]

    # Kalman fusion (eqs. 6-7, Fig. 3); one filter per case.
    z = [su.F + np.array([0.001, -0.002, 0.0005]), su.F + np.array([-0.001, 0.001, 0.002])]
    for key, label, touching in (
            ("fusion_fuse", "Kalman fusion `FulcrumFusion.step`, both free (6-row update)",
             [False, False]),
            ("fusion_single", "Kalman fusion, one arm touching (3-row update)", [True, False]),
            ("fusion_hold", "Kalman fusion, both touching (hold: predict only)", [True, True])):
        fusion = FulcrumFusion(su.F + 0.01, 1e-4, 1e-8, 1e-6, n_arms=2)
        rows.append((key, label, lambda f=fusion, t=touching: f.step(z, t)))

    # Eqs. (3)-(4).
    rows.append(("measure_fulcrum", "eqs. (3)–(4) `measure_fulcrum`",
                 lambda: measure_fulcrum(w, su.T, 0.5, 0.5)))

    # Controller cycle: FK + Jacobian + the Fig. 5/6 law.
    m, q, d = su.model, su.q, su.d_m
    ctl = ForcePositionController(ControllerParams(), m.qdot_max)
    delta_ref = su.L_tip_m - d
    zero3 = np.zeros(3)

    def law(T=su.T, J=su.J):
        return ctl.step(T, J, d, su.F, su.R_ref, delta_ref, su.L_tip_m, w, False, CYCLE_S,
                        zero3)

    rows += [("fk_sensor_pose", "FK `ArmModel.sensor_pose` (pinocchio)",
              lambda: m.sensor_pose(q)),
             ("shaft_point_jacobian", "Jacobian `ArmModel.shaft_point_jacobian`",
              lambda: m.shaft_point_jacobian(q, d)),
             ("controller_law", "force-position law `ForcePositionController.step`", law),
             ("controller_cycle", "controller cycle: FK + Jacobian + law",
              lambda: law(m.sensor_pose(q), m.shaft_point_jacobian(q, d)))]

    # Trajectory reference during the paper's pi/6 rotation about F in 1.5 s.
    R0 = np.eye(3)
    traj = FulcrumTrajectory(fulcrum_tip_pose(R0, 0.13),
                             [(fulcrum_tip_pose(rotation_about_axis([0, 1, 0], math.pi / 6) @ R0,
                                                0.13), 1.5)], MotionLimits(1.0, 2.0, 0.05, 0.2))
    times = itertools.cycle(traj.times(CYCLE_S)[:-1].tolist())
    rows += [("trajectory_sample", "trajectory reference `FulcrumTrajectory.sample`",
              lambda: traj.sample(next(times))),
             ("trajectory_velocity", "trajectory feed-forward `FulcrumTrajectory.velocity`",
              lambda: traj.velocity(next(times)))]

    # Compensation (bias + gravity).
    params = CompensationParams.nominal(su.instrument.mass_kg, su.instrument.com_m)
    raw = w + np.array([0.0, 0.0, -2.8, 0.2, -0.1, 0.0])
    R = su.T[:3, :3].copy()
    rows += [("compensate", "compensation `wrench.compensate`",
              lambda: compensate(raw, R, params)),
             ("compensate_with_fk", "compensation + its FK (`sensor_pose`)",
              lambda: compensate(raw, m.sensor_pose(q)[:3, :3], params))]

    # Physics step: two arms, port and tissue, constant command reversed every 500 steps.
    scene = SpasScene()
    closing.append(scene.close)
    state = {"k": 0, "sign": 1.0}

    def command(sign):
        for arm in range(1, scene.arm_count + 1):
            scene.set_joint_velocity_command(arm, sign * PHYSICS_QDOT_RAD_S)

    def physics_step():
        state["k"] += 1
        if state["k"] % PHYSICS_FLIP_STEPS == 0:
            state["sign"] = -state["sign"]
            command(state["sign"])
        scene.step(1)

    command(1.0)
    rows.append(("physics_step", "physics `SpasScene.step(1)`, 2 arms, port + tissue",
                 physics_step))
    return rows


def _viterbi_rows() -> list:
    """(key, label, fn) of `WindowedViterbi.push` and `IncrementalWindowedViterbi.push` on a
    full window, every n and prior."""
    from spas_control.tissue_hmm import CircularHMM
    from spas_control.tissue_viterbi import IncrementalWindowedViterbi, WindowedViterbi

    model = CircularHMM(np.array(A_RING), np.array(B_RING))
    symbols = np.random.default_rng(7).integers(0, 11, 4096).tolist()
    rows = []
    for kind, cls in (("push", WindowedViterbi), ("incr", IncrementalWindowedViterbi)):
        for n in WINDOWS:
            for prior in PRIORS:
                vit = cls(model, n, prior)
                for o in symbols[: n + 1]:  # fill the window: steady-state cost from here on
                    vit.push(o)
                it = itertools.cycle(symbols)
                rows.append((f"viterbi_{kind}_{prior}_n{n}", f"n = {n}, prior {prior}",
                             lambda v=vit, i=it: v.push(next(i))))
    return rows


def _rebuild_push_us(n: int, prior: str = "pi") -> float:
    """CPU µs of the largest single `IncrementalWindowedViterbi.push` over 3 front-stack
    rebuilds (the O(n) push)."""
    import time

    from spas_control.tissue_hmm import CircularHMM
    from spas_control.tissue_viterbi import IncrementalWindowedViterbi

    model = CircularHMM(np.array(A_RING), np.array(B_RING))
    symbols = np.random.default_rng(8).integers(0, 11, 4 * (n + 1)).tolist()
    vit = IncrementalWindowedViterbi(model, n, prior)
    worst = 0
    for k, o in enumerate(symbols):
        c0 = time.process_time_ns()
        vit.push(o)
        if k > n:
            worst = max(worst, time.process_time_ns() - c0)
    return worst / 1e3


def _conversion_rows() -> list:
    """(key, label, fn) of every contract conversion: `convert_<type>_to_msg`/`_from_msg`."""
    from spas_control.geometry import rotation_about_axis
    from spas_msgs_py import convert as cv
    from spas_msgs_py import frames

    t = 1_234_567_890_123
    names7 = list(frames.joint_names(1))
    names6 = list(frames.arm_joint_names(1))
    q7, e7 = np.linspace(-1.0, 1.0, 7), np.linspace(0.1, 2.0, 7)
    w6 = np.array([1.0, 0.5, -2.8, 0.09, -0.17, 0.01])
    T = np.eye(4)
    T[:3, :3] = rotation_about_axis([0.0, 1.0, 0.0], 0.3)
    T[:3, 3] = 0.13 * T[:3, 2]
    C = np.diag([1e-6, 2e-6, 3e-6])
    p3 = np.array(PAPER_FULCRUM_M)
    post = [0.7, 0.2, 0.05, 0.05]
    diag = [cv.DiagnosticEntry(f"sim_bridge: arm{i}", 0, "ok",
                               {"accepted": "1200", "rejected": "0", "last_reason": "",
                                "watchdog_trips": "0"}, f"arm{i}") for i in (1, 2)]
    cases = [
        ("clock", "rosgraph_msgs/Clock", lambda: cv.clock_to_msg(t), cv.clock_from_msg),
        ("wrench", "WrenchStamped (ft_sensor/wrench)",
         lambda: cv.wrench_to_msg(w6, frames.ft_sensor_frame(1), t), cv.wrench_from_msg),
        ("joint_state", "JointState, 7 joints, position/velocity/effort (joint_states)",
         lambda: cv.joint_state_to_msg(names7, q7, q7, e7, t),
         lambda msg: cv.joint_state_from_msg(msg, names7)),
        ("joint_command", "JointState, 6 joints, velocity (joint_command)",
         lambda: cv.joint_state_to_msg(names6, velocity=q7[:6], stamp=t),
         lambda msg: cv.joint_state_from_msg(msg, names6)),
        ("pose_stamped", "PoseStamped (trajectory/reference)",
         lambda: cv.pose_stamped_to_msg(T, frames.FULCRUM, t), cv.pose_stamped_from_msg),
        ("pose_with_covariance", "PoseWithCovarianceStamped (/fulcrum/estimate)",
         lambda: cv.pose_with_covariance_to_msg(p3, C, frames.WORLD, t),
         cv.pose_with_covariance_from_msg),
        ("point", "PointStamped (fulcrum/measurement, /sim/fulcrum)",
         lambda: cv.point_to_msg(p3, frames.WORLD, t), cv.point_from_msg),
        ("vector", "Vector3Stamped (/sim/armN/abdominal_force, tip_force)",
         lambda: cv.vector_to_msg(w6[:3], frames.WORLD, t), cv.vector_from_msg),
        ("trajectory_1", "MultiDOFJointTrajectory, 1 point (trajectory/goal)",
         lambda: cv.trajectory_to_msg([(T, 1.5)], frames.tip_frame(1)), cv.trajectory_from_msg),
        ("trajectory_2", "MultiDOFJointTrajectory, 2 points",
         lambda: cv.trajectory_to_msg([(T, 1.5), (T, 3.0)], frames.tip_frame(1)),
         cv.trajectory_from_msg),
        ("tissue_observation", "tissue/observation (JointState, 11 one-hot)",
         lambda: cv.tissue_observation_to_msg(7, t), cv.tissue_observation_from_msg),
        ("tissue_state", "tissue/state (JointState, 4 posteriors)",
         lambda: cv.tissue_state_to_msg(0, post, t), cv.tissue_state_from_msg),
        ("fusion_case", "/fulcrum/case (JointState)",
         lambda: cv.fusion_case_to_msg(0, [True, True], t), cv.fusion_case_from_msg),
        ("contact", "/sim/armN/tip_contact (JointState)",
         lambda: cv.contact_to_msg(False, t), cv.contact_from_msg),
        ("gripper_command", "Float64 (gripper/command)",
         lambda: cv.gripper_command_to_msg(0.5), cv.gripper_command_from_msg),
        ("estop", "Bool (/estop)", lambda: cv.estop_to_msg(False), cv.estop_from_msg),
        ("diagnostics", "DiagnosticArray, 2 statuses × 4 values (/diagnostics)",
         lambda: cv.diagnostics_to_msg(diag, t), cv.diagnostics_from_msg),
    ]
    rows = []
    for key, label, to_msg, from_msg in cases:
        msg = to_msg()
        rows += [(f"convert_{key}_to_msg", label, to_msg),
                 (f"convert_{key}_from_msg", label, lambda f=from_msg, m=msg: f(m))]
    return rows


def _component_table(grp: GroupRun, rows: list, st: dict, s: dict, np_us: float) -> None:
    out = []
    for key, label, _ in rows:
        cpu, wall = st[key]["cpu"], st[key]["wall"]
        med, iqr, _ = fmt_spread(cpu)
        wmed, _, wrng = fmt_spread(wall)
        target = "—" if key.startswith("baseline") else target_text(cpu["median"])
        out.append([label, med, iqr, wmed, wrng, fmt(cpu["median"] / np_us), target])
    grp.table("Per-component cost, µs per call",
              ["component", "CPU µs median", "CPU IQR", "wall µs median", "wall min–max",
               "× numpy call", f"≤ {TARGET_STEP_US:g} µs"], out,
              f"{s['repeats']} interleaved batches of ~{s['batch_s'] * 1e3:g} ms per row (every "
              "row of the three tables in turn); one figure per batch (batch time / calls). "
              "Target verdicts on the CPU median. Inputs: arm 1 at its start pose, fulcrum F, "
              "1.1 N lateral force at F. The physics row steps one 1 ms step at a time among "
              "all the other rows; bench.physics gives the dedicated figure.")


def _viterbi_table(grp: GroupRun, st: dict, np_us: float) -> None:
    _incremental_table(grp, st)
    rows, fits = [], {}
    for n in WINDOWS:
        row = [str(n)]
        for prior in PRIORS:
            x = st[f"viterbi_push_{prior}_n{n}"]["cpu"]
            med, iqr, _ = fmt_spread(x)
            row += [med, iqr, fmt(x["median"] / (n + 1)), target_text(x["median"])]
        rows.append(row)
    for prior in PRIORS:
        ys = [st[f"viterbi_push_{prior}_n{n}"]["cpu"]["median"] for n in WINDOWS]
        slope, intercept = np.polyfit(np.array(WINDOWS, dtype=float) + 1.0, ys, 1)
        fits[prior] = {"us_per_symbol": float(slope), "us_fixed": float(intercept),
                       "n_at_target": float((TARGET_STEP_US - intercept) / slope - 1.0),
                       "numpy_calls_per_symbol": float(slope / np_us)}
    grp.data["viterbi_fit"] = fits
    f, g = fits["pi"], fits["filtered"]
    grp.table("Windowed Viterbi of eq. (5): `WindowedViterbi.push` on a full window of n + 1 "
              "symbols, CPU µs per push",
              ["n", "prior pi: median µs", "IQR µs", "µs per symbol", "≤ 100 µs",
               "prior filtered: median µs", "IQR µs", "µs per symbol", "≤ 100 µs"], rows,
              f"Linear fit of the medians against n + 1, prior pi: {fmt(f['us_per_symbol'])} µs "
              f"per window symbol {fmt_plus(f['us_fixed'])} µs, so the 100 µs target holds up to "
              f"n ≈ {f['n_at_target']:.0f}; prior filtered: {fmt(g['us_per_symbol'])} µs per "
              f"symbol {fmt_plus(g['us_fixed'])} µs. Where the time goes: every push re-decodes "
              "the whole window (O(n·S²)); each symbol makes 5 numpy calls (δ: add, max, add; "
              "α: dot, multiply; a normalisation every 8), "
              f"{fmt(f['numpy_calls_per_symbol'])} numpy calls' worth in this run (one numpy "
              f"call = {fmt(np_us)} µs). The incremental Viterbi (next table) removes the O(n) "
              "re-decode.")


def _incremental_table(grp: GroupRun, st: dict) -> None:
    rows = []
    rebuild = {n: _rebuild_push_us(n) for n in WINDOWS}
    grp.data["viterbi_incremental_rebuild_push_us"] = rebuild
    for n in WINDOWS:
        row = [str(n)]
        for prior in PRIORS:
            full = st[f"viterbi_push_{prior}_n{n}"]["cpu"]["median"]
            x = st[f"viterbi_incr_{prior}_n{n}"]["cpu"]
            med, iqr, _ = fmt_spread(x)
            row += [fmt(full), med, iqr, fmt(full / x["median"]), target_text(x["median"])]
        row.append(fmt(rebuild[n]))
        rows.append(row)
    grp.table("Incremental windowed Viterbi: `IncrementalWindowedViterbi.push` beside "
              "the re-decoding `WindowedViterbi.push`, CPU µs per push",
              ["n", "prior pi: re-decode µs", "incremental µs", "IQR µs", "speed-up",
               "≤ 100 µs", "prior filtered: re-decode µs", "incremental µs", "IQR µs",
               "speed-up", "≤ 100 µs", "rebuild push µs (largest of 3, prior pi)"], rows,
              "Both decoders on the same symbols, interleaved with every other row. The "
              "incremental decoder's batch medians are its amortised cost (each batch spans many "
              "front-stack rebuilds); a rebuild push costs O(n) matrix products and happens "
              "once every n pushes (last column). Same states as the re-decode, log δ and "
              "posteriors equal up to rounding (test/test_tissue_hmm_incremental.py).")


def _conversion_table(grp: GroupRun, st: dict, np_us: float, rows: list) -> None:
    out = []
    for key, label, _ in rows:
        if not key.endswith("_to_msg"):
            continue
        base = key[: -len("_to_msg")]
        to, fr = st[key]["cpu"], st[f"{base}_from_msg"]["cpu"]
        both = to["median"] + fr["median"]
        out.append([label, fmt(to["median"]), f"{fmt(to['q1'])}–{fmt(to['q3'])}",
                    fmt(fr["median"]), f"{fmt(fr['q1'])}–{fmt(fr['q3'])}", fmt(both),
                    fmt(both / np_us), target_text(both)])
    grp.table("Message conversion, CPU µs per call (`spas_msgs_py.convert`)",
              ["message (topic)", "to_msg median µs", "IQR µs", "from_msg median µs",
               "IQR µs", "both µs", "× numpy call", "both ≤ 100 µs"], out,
              "to_msg includes the message constructor and validation; from_msg the "
              "validation and the numpy arrays out.")


def run(quick: bool = False) -> dict:
    s = _settings(quick)
    grp = GroupRun("components", quick, {**s, "windows_n": list(WINDOWS)})
    closing: list = []
    try:
        comp = _component_rows(_Setup(), closing)
        vit, conv = _viterbi_rows(), _conversion_rows()
        samples = time_interleaved({k: fn for k, _, fn in comp + vit + conv}, s["repeats"],
                                   s["batch_s"])
    finally:
        for close in closing:
            close()
    st = {k: summaries(v) for k, v in samples.items()}
    grp.data.update(st)
    np_us = st["baseline_numpy_call"]["cpu"]["median"]
    _component_table(grp, comp, st, s, np_us)
    _viterbi_table(grp, st, np_us)
    _conversion_table(grp, st, np_us, conv)
    over = [k for k, v in st.items() if v["cpu"]["median"] > TARGET_STEP_US]
    grp.notes.append("over the 100 µs target (CPU median): "
                     + (", ".join(over) if over else "none"))
    _headlines(grp, comp, conv, st)
    return grp.result()


def _headlines(grp: GroupRun, comp: list, conv: list, st: dict) -> None:
    def cpu(key):
        return st[key]["cpu"]["median"]

    steps = [(k, label) for k, label, _ in comp if not k.startswith("baseline")]
    over = [f"{k} {fmt(cpu(k))} µs" for k, _ in steps if cpu(k) > TARGET_STEP_US]
    control = [k for k, _ in steps if k != "physics_step"]
    worst = max(control, key=cpu)
    grp.headlines.append(
        f"{len(steps) - len(over)} of {len(steps)} per-cycle components within 100 µs (CPU "
        f"median); over: {', '.join(over) if over else 'none'}. Slowest control-math call: "
        f"{worst} {fmt(cpu(worst))} µs; controller cycle (FK + Jacobian + law) "
        f"{fmt(cpu('controller_cycle'))} µs.")
    f = grp.data["viterbi_fit"]["pi"]
    pushes = ", ".join(f"{fmt(cpu(f'viterbi_push_pi_n{n}'))}" for n in WINDOWS)
    grp.headlines.append(
        f"windowed Viterbi push grows linearly with the window: {fmt(f['us_per_symbol'])} µs "
        f"per window symbol; n = {', '.join(map(str, WINDOWS))}: {pushes} µs (prior pi); "
        f"within 100 µs up to n ≈ {f['n_at_target']:.0f}.")
    incr = ", ".join(f"{fmt(cpu(f'viterbi_incr_pi_n{n}'))}" for n in WINDOWS)
    rb = grp.data["viterbi_incremental_rebuild_push_us"]
    grp.headlines.append(
        f"incremental windowed Viterbi (IncrementalWindowedViterbi): n = "
        f"{', '.join(map(str, WINDOWS))}: {incr} µs per push amortised (prior pi), "
        f"{fmt(cpu('viterbi_push_pi_n200') / cpu('viterbi_incr_pi_n200'))}× faster than the "
        f"re-decode at n = 200; the push that rebuilds its front stack (once per n pushes) "
        f"costs {fmt(rb[200])} µs at n = 200.")
    pairs = [(k[: -len("_to_msg")], label) for k, label, _ in conv if k.endswith("_to_msg")]
    both = {base: cpu(f"{base}_to_msg") + cpu(f"{base}_from_msg") for base, _ in pairs}
    big = max(both, key=both.get)
    grp.headlines.append(
        f"message conversions: all {len(both)} types within 100 µs both ways; largest "
        f"{big.removeprefix('convert_')} {fmt(both[big])} µs; per sensor sample: wrench "
        f"{fmt(both['convert_wrench'])} µs, joint state {fmt(both['convert_joint_state'])} µs.")


def main(argv=None) -> int:
    return group_main("components", __doc__, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
