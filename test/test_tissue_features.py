"""Table II inputs from the graph's signals (spas_control.tissue_features): the tip velocity of
the joint state split along / across the shaft, the compensated force's F_v, F_h, F_t, the
gripper's O/C events — offline (arrays) and online (one sample at a time) giving the same
symbols. Numbers to redo by hand: a tip pushed in at 20 mm/s is "vertical" at 0.020 m/s; a
rotation of 0.15 rad/s about the fulcrum with the tip 0.133 m past it is "horizontal" at
0.15·0.133 = 0.020 m/s; a force (3, 4, −1.5) N has F_h = 5, F_v = 1.5, F_t = √27.25 = 5.22 N."""

import numpy as np
import pytest

from spas_control import tissue_quantizer as tq
from spas_control.tissue_features import (
    OnlineTableIIInputs,
    closure_at,
    observation_symbols,
    table_ii_inputs,
    tip_motion,
)
from spas_description.platform import load_platform

DT_NS = 15_000_000


@pytest.fixture(scope="module")
def arm1():
    platform = load_platform()
    setup = platform.arms["arm1"]
    return setup.model, np.array(setup.q_start), platform.fulcrum_m


def joint_rates(model, q, v_tip, omega=(0.0, 0.0, 0.0)):
    """q̇ (rad/s) that gives the tip the twist (v_tip, ω), by the tip Jacobian."""
    return np.linalg.solve(model.frame_jacobian(q, "tip"), np.concatenate([v_tip, omega]))


def test_a_tip_pushed_in_at_20_mm_s_is_vertical_at_0_020(arm1):
    model, q, _F = arm1
    u = model.sensor_pose(q)[:3, 2]  # shaft axis, into the body
    qd = joint_rates(model, q, 0.020 * u)
    v, axis = tip_motion(model, q[None], qd[None])
    inputs = table_ii_inputs(np.zeros((1, 6)), v, axis)
    print(f"\nin at 20 mm/s: v_axial {inputs.v_axial_m_s[0]:.6f} m/s, v_lateral "
          f"{inputs.v_lateral_m_s[0]:.1e} m/s")
    assert inputs.v_axial_m_s[0] == pytest.approx(0.020, abs=1e-12)
    assert inputs.v_lateral_m_s[0] < 1e-12
    assert inputs.symbols().tolist() == [tq.E1_V]
    # pulled out: the sign is kept in v_axial, the class is the same
    v, axis = tip_motion(model, q[None], -qd[None])
    assert table_ii_inputs(np.zeros((1, 6)), v, axis).v_axial_m_s[0] == pytest.approx(-0.020)


def test_a_rotation_about_the_fulcrum_moves_the_tip_sideways_at_omega_times_rho(arm1):
    model, q, F = arm1
    T = model.sensor_pose(q)
    u, p_tip = T[:3, 2], model.tip_pose(q)[:3, 3]
    rho = p_tip - F
    omega = 0.15 * T[:3, 0]  # 0.15 rad/s about an axis across the shaft through F
    qd = joint_rates(model, q, np.cross(omega, rho), omega)
    v, axis = tip_motion(model, q[None], qd[None])
    inputs = table_ii_inputs(np.zeros((1, 6)), v, axis)
    expected = 0.15 * float(np.linalg.norm(np.cross(T[:3, 0], rho)))
    print(f"\n0.15 rad/s about F, tip {float(rho @ u):.4f} m past it: v_lateral "
          f"{inputs.v_lateral_m_s[0]:.6f} m/s (ω·ρ = {expected:.6f}), v_axial "
          f"{inputs.v_axial_m_s[0]:.1e}")
    # rel 1e-6: the start tip is 0.09 mm off the axis through F, so ω×ρ has a tiny axial part
    assert inputs.v_lateral_m_s[0] == pytest.approx(expected, rel=1e-6)
    assert abs(inputs.v_axial_m_s[0]) < 1e-3 * expected  # the tip is on the axis through F
    assert inputs.symbols().tolist() == [tq.E4_H]


def test_force_components_of_the_compensated_wrench():
    w = np.array([[3.0, 4.0, -1.5, 0.1, 0.2, 0.3]])
    inputs = table_ii_inputs(w, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    assert (inputs.F_h_n[0], inputs.F_v_n[0]) == (5.0, 1.5)
    assert inputs.F_t_n[0] == pytest.approx(np.sqrt(27.25))
    assert inputs.symbols().tolist() == [tq.E8_QF_HIGH]  # still, F_t 5.2 N > F_max


def test_every_table_ii_symbol_from_joint_states_wrenches_and_the_gripper(arm1):
    """Eleven hand-made samples → e1 … e11 in order, through the node's own chain."""
    model, q, F = arm1
    T = model.sensor_pose(q)
    u, x, rho = T[:3, 2], T[:3, 0], model.tip_pose(q)[:3, 3] - F
    vertical = joint_rates(model, q, 0.02 * u)
    omega = (0.02 / float(np.linalg.norm(np.cross(x, rho)))) * x
    horizontal = joint_rates(model, q, np.cross(omega, rho), omega)
    still = np.zeros(6)
    Fz, Fx = (lambda f: [0, 0, f, 0, 0, 0]), (lambda f: [f, 0, 0, 0, 0, 0])
    rows = [(vertical, Fz(0.5), 0.0), (vertical, Fz(-2.5), 0.0), (vertical, Fz(1.5), 0.0),
            (horizontal, Fx(0.5), 0.0), (horizontal, Fx(2.5), 0.0), (horizontal, Fx(1.5), 0.0),
            (still, Fx(0.5), 0.0), (still, Fz(2.5), 0.0), (still, Fx(1.5), 0.0),
            (still, Fz(0.0), 0.0),  # closure 1 → 0 below: O ...
            (still, Fz(0.0), 1.0)]  # ... and 0 → 1: C
    qd = np.array([r[0] for r in rows])
    wrench = np.array([r[1] for r in rows], dtype=float)
    closure = np.array([1.0] * 9 + [0.0, 1.0])  # closed before, opens at e10, closes at e11
    stamps = DT_NS * np.arange(1, 12)
    qs = np.tile(q, (11, 1))
    events = tq.gripper_events(closure, 0.5, initially_closed=True)
    v, axis = tip_motion(model, qs, qd)
    symbols = table_ii_inputs(wrench, v, axis, events).symbols()
    assert symbols.tolist() == list(range(11)), [tq.SYMBOL_NAMES[s] for s in symbols]
    # the same chain with the default start (gripper open): no O on sample 10, C on 11
    assert observation_symbols(model, qs, qd, wrench, np.r_[np.zeros(10), 1.0],
                               stamps).tolist() == [*range(9), tq.E7_Q, tq.E11_C]


def synthetic_sequence(model, q0, n=60, seed=3):
    """n samples of a wandering arm: random joint rates, forces, a gripper closing/opening."""
    rng = np.random.default_rng(seed)
    qd = rng.normal(0.0, 0.05, (n, 6))
    q = q0 + np.cumsum(qd, axis=0) * DT_NS * 1e-9
    wrench = rng.normal(0.0, 1.5, (n, 6))
    closure = (np.arange(n) % 20 >= 10).astype(float) * rng.uniform(0.6, 1.0)
    return q, qd, wrench, closure, DT_NS * np.arange(1, n + 1)


@pytest.mark.parametrize("method", ["jacobian", "difference"])
def test_online_one_sample_at_a_time_equals_offline(arm1, method):
    model, q0, _F = arm1
    q, qd, wrench, closure, stamps = synthetic_sequence(model, q0)
    offline = observation_symbols(model, q, qd, wrench, closure, stamps, method=method)
    online = OnlineTableIIInputs(model, method)
    symbols = []
    for k in range(stamps.size):
        inputs = online.update(stamps[k], q[k], qd[k], wrench[k], closure[k])
        symbols.append(inputs.symbol())
        if k == 25:  # the protocol's re-sent sample: same answer, counted once
            assert online.update(stamps[k], q[k], qd[k], wrench[k], closure[k]) is inputs
    print(f"\n{method}: {len(symbols)} samples, symbols "
          f"{np.bincount(symbols, minlength=11).tolist()}")
    assert symbols == offline.tolist()
    assert set(symbols) >= {tq.E10_O, tq.E11_C}
    with pytest.raises(ValueError, match="older than the last sample"):
        online.update(stamps[3], q[3], qd[3], wrench[3], closure[3])


def test_the_difference_velocity_is_the_jacobian_one_half_a_cycle_late(arm1):
    model, q0, _F = arm1
    u = model.sensor_pose(q0)[:3, 2]
    qd = joint_rates(model, q0, 0.02 * u)
    q = np.array([q0, q0 + qd * DT_NS * 1e-9])
    v, _axis = tip_motion(model, q, stamps_ns=np.array([0, DT_NS]), method="difference")
    assert np.all(v[0] == 0.0)  # no previous sample
    np.testing.assert_allclose(v[1], 0.02 * u, atol=2e-5)  # O(dt) of the curved joint path


def test_the_gripper_command_is_held_between_commands():
    # commands at 20 (close) and 35 (open); samples at 10, 20 (a tie counts), 30, 40
    assert closure_at([10, 20, 30, 40], [20, 35], [1.0, 0.0]).tolist() == [0, 1, 1, 0]
    assert closure_at([10, 20], [], []).tolist() == [0.0, 0.0]  # open before any command


@pytest.mark.parametrize("call, match", [
    (lambda m, q: tip_motion(m, np.vstack([q, q, [np.nan] * 6]), np.zeros((3, 6))),
     r"q: NaN/Inf in row 2"),
    (lambda m, q: tip_motion(m, q[None, :5], np.zeros((1, 6))), r"q: expected shape \(T, 6\)"),
    (lambda m, q: tip_motion(m, q[None], None), r"qd: the 'jacobian' tip velocity needs"),
    (lambda m, q: tip_motion(m, np.vstack([q, q]), method="difference",
                             stamps_ns=np.array([5, 5])), r"stamps_ns: must increase strictly"),
    (lambda m, q: tip_motion(m, q[None], np.zeros((1, 6)), method="fd"), r"method: expected"),
    (lambda m, q: OnlineTableIIInputs(m).update(1, q, np.zeros(6), [0, 0, np.inf, 0, 0, 0],
                                                0.0), r"wrench: expected 6 finite"),
    (lambda m, q: closure_at([1], [2, 1], [0.0, 1.0]), r"command_times_ns must be in time order"),
])
def test_bad_input_raises_naming_the_field(arm1, call, match):
    model, q, _F = arm1
    with pytest.raises(ValueError, match=match):
        call(model, q)
