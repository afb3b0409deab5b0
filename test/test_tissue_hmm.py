"""Section III of the paper: the Table II quantizer, the circular 4-state HMM of Fig. 4 / Table I,
its Baum-Welch training and the windowed Viterbi of eq. (5); plus the comparison baselines."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

from spas_control import tissue_hmm as th
from spas_control import tissue_quantizer as tq
from spas_control import tissue_training as tt
from spas_control import tissue_viterbi as tv
from spas_control.tissue_baselines import (
    ForceThresholdDetector,
    TwoStateHMM,
    train_two_state_hmm,
)
from spas_control.tissue_hmm import S1_NT, S2_NTT, S3_TT, S4_NNTT, CircularHMM
from spas_control.tissue_quantizer import (
    GRIPPER_CLOSED,
    GRIPPER_NONE,
    GRIPPER_OPENED,
    QuantizerThresholds,
)
from spas_control.tissue_viterbi import WindowedViterbi

PAPER = QuantizerThresholds(F_min_n=1.0, F_max_n=2.0, v_min_m_s=0.005)
DT_S = 0.015  # control cycle

# ---------------------------------------------------------------------------------------------
# Table II quantizer
# ---------------------------------------------------------------------------------------------

# (v_axial m/s, v_lateral m/s, F_v N, F_h N, F_t N, gripper event) → symbol
TABLE_II = {
    "e1 V: in at 20 mm/s, F_v 0.5 N (F_h 3 N is not looked at)": (
        (0.020, 0.0, 0.5, 3.0, 3.04, GRIPPER_NONE), tq.E1_V),
    "e2 Vf+: out at 20 mm/s, F_v 2.5 N": ((-0.020, 0.005, 2.5, 0.0, 2.5, GRIPPER_NONE),
                                          tq.E2_VF_HIGH),
    "e3 Vf-: in at 20 mm/s, F_v -1.5 N (sign ignored)": ((0.020, 0.010, -1.5, 0.2, 1.51,
                                                         GRIPPER_NONE), tq.E3_VF_LOW),
    "e4 H: sideways 20 mm/s, F_h 0.5 N (F_v 3 N is not looked at)": (
        (0.001, 0.020, 3.0, 0.5, 3.04, GRIPPER_NONE), tq.E4_H),
    "e5 Hf+: sideways 30 mm/s, F_h 2.5 N": ((0.0, 0.030, 0.0, 2.5, 2.5, GRIPPER_NONE),
                                            tq.E5_HF_HIGH),
    "e6 Hf-: sideways 30 mm/s, F_h 1.5 N": ((0.0, 0.030, 0.0, 1.5, 1.5, GRIPPER_NONE),
                                            tq.E6_HF_LOW),
    "e7 Q: 3+3 mm/s (|v| 4.2 mm/s < 5), F_t 0.7 N": ((0.003, 0.003, 0.5, 0.5, 0.71,
                                                      GRIPPER_NONE), tq.E7_Q),
    "e8 Qf+: still, F_t 2.5 N": ((0.0, 0.0, 0.0, 0.0, 2.5, GRIPPER_NONE), tq.E8_QF_HIGH),
    "e9 Qf-: still, F_t 1.5 N": ((0.0, 0.0, 1.5, 0.0, 1.5, GRIPPER_NONE), tq.E9_QF_LOW),
    "e10 O: gripper opened while moving in with 2.5 N": ((0.020, 0.0, 2.5, 0.0, 2.5,
                                                          GRIPPER_OPENED), tq.E10_O),
    "e11 C: gripper closed, still, no force": ((0.0, 0.0, 0.0, 0.0, 0.0, GRIPPER_CLOSED),
                                               tq.E11_C),
}

BOUNDARIES = {
    "F_v = F_min = 1 N exactly is lower (Vf-)": ((0.02, 0.0, 1.0, 0.0, 1.0), tq.E3_VF_LOW),
    "F_v = F_max = 2 N exactly is lower (Vf-)": ((0.02, 0.0, 2.0, 0.0, 2.0), tq.E3_VF_LOW),
    "F_v = 0.999 N is without (V)": ((0.02, 0.0, 0.999, 0.0, 0.999), tq.E1_V),
    "F_v = 2.001 N is higher (Vf+)": ((0.02, 0.0, 2.001, 0.0, 2.001), tq.E2_VF_HIGH),
    "F_h = F_min exactly is lower (Hf-)": ((0.0, 0.02, 0.0, 1.0, 1.0), tq.E6_HF_LOW),
    "F_h = F_max exactly is lower (Hf-)": ((0.0, 0.02, 0.0, 2.0, 2.0), tq.E6_HF_LOW),
    "F_t = F_min exactly is lower (Qf-)": ((0.0, 0.0, 0.0, 0.0, 1.0), tq.E9_QF_LOW),
    "F_t = F_max exactly is lower (Qf-)": ((0.0, 0.0, 0.0, 0.0, 2.0), tq.E9_QF_LOW),
    "speed = v_min = 5 mm/s exactly is moving (V)": ((0.005, 0.0, 0.0, 0.0, 0.0), tq.E1_V),
    "speed 4.99 mm/s is no movement (Q)": ((0.00499, 0.0, 0.0, 0.0, 0.0), tq.E7_Q),
    "lateral speed = v_min exactly is moving (H)": ((0.0, -0.005, 0.0, 0.0, 0.0), tq.E4_H),
    "|v_axial| = |v_lateral|: vertical wins, F_v decides (V, not Hf+)": (
        (0.01, 0.01, 0.5, 2.5, 2.55), tq.E1_V),
    "gripper closed beats moving with 2.5 N (C)": ((0.02, 0.0, 2.5, 0.0, 2.5, GRIPPER_CLOSED),
                                                   tq.E11_C),
    "gripper opened beats no movement (O)": ((0.0, 0.0, 0.0, 0.0, 0.0, GRIPPER_OPENED),
                                             tq.E10_O),
}


@pytest.mark.parametrize("name", list(TABLE_II) + list(BOUNDARIES))
def test_quantizer_gives_the_table_II_symbol(name):
    sample, expected = {**TABLE_II, **BOUNDARIES}[name]
    args, event = sample[:5], (sample[5] if len(sample) > 5 else GRIPPER_NONE)
    assert tq.quantize(*args, gripper_event=event, thresholds=PAPER) == expected
    assert tq.quantize_array(*(np.array([x]) for x in args), np.array([event]),
                             thresholds=PAPER).tolist() == [expected]
    print(f"{name}: {tq.SYMBOL_NAMES[expected]}")


AXIAL = QuantizerThresholds(F_min_n=1.0, F_max_n=2.0, v_min_m_s=0.005, still_force="axial")


@pytest.mark.parametrize("F_v, F_h, expected", [
    (0.0, 2.5, tq.E7_Q),  # a still instrument pushed sideways by the abdomen: no force
    (1.5, 0.0, tq.E9_QF_LOW),  # pressed along the shaft: lower force
    (-2.5, 1.0, tq.E8_QF_HIGH),  # pulled along the shaft (sign ignored): higher force
    (1.0, 3.0, tq.E9_QF_LOW),  # F_v = F_min exactly: lower, F_h not looked at
])
def test_still_force_axial_classes_no_movement_by_F_v(F_v, F_h, expected):
    F_t = float(np.hypot(F_v, F_h))
    assert tq.quantize(0.0, 0.0, F_v, F_h, F_t, thresholds=AXIAL) == expected
    assert tq.quantize_array([0.0], [0.0], [F_v], [F_h], [F_t], thresholds=AXIAL).tolist() == [
        expected]
    # Table II as printed classes the same samples by F_t
    assert tq.quantize(0.0, 0.0, F_v, F_h, F_t, thresholds=PAPER) == (
        tq.E7_Q if F_t < 1.0 else tq.E9_QF_LOW if F_t <= 2.0 else tq.E8_QF_HIGH)


def test_still_force_is_stored_in_the_model_file_and_old_files_read_as_total(tmp_path):
    model = th.CircularHMM(np.array(th.RING_MASK, float) / 2, np.full((4, 11), 1 / 11),
                           thresholds=AXIAL)
    data = yaml.safe_load(model.save(tmp_path / "m.yaml").read_text())
    assert data["quantizer"]["still_force"] == "axial"
    del data["quantizer"]["still_force"]  # a file written before the variant
    assert th.CircularHMM.from_dict(data).thresholds.still_force == "total"
    data["quantizer"]["still_force"] = "lateral"
    with pytest.raises(ValueError, match=r"quantizer.still_force.*'lateral'"):
        th.CircularHMM.from_dict(data)


def test_table_II_samples_cover_all_eleven_symbols():
    assert sorted(expected for _, expected in TABLE_II.values()) == list(range(11))


def test_speed_threshold_on_a_3_4_5_triangle():
    # v_min = 5 m/s; axial 3, lateral 4 → |v| = 5 exactly: moving, lateral larger → horizontal.
    coarse = QuantizerThresholds(F_min_n=1.0, F_max_n=2.0, v_min_m_s=5.0)
    assert tq.quantize(3.0, 4.0, 0.0, 0.0, 0.0, thresholds=coarse) == tq.E4_H
    assert tq.quantize(3.0, 3.99, 0.0, 0.0, 0.0, thresholds=coarse) == tq.E7_Q


def test_scalar_and_vectorised_quantizers_agree_on_random_and_boundary_values():
    rng = np.random.default_rng(7)
    n = 5000
    pick = lambda values: rng.choice(values, n)  # noqa: E731 - boundary values are over-sampled
    v_ax = np.where(rng.random(n) < 0.3, pick([0.0, 0.005, -0.005, 0.003]),
                    rng.normal(0, 0.01, n))
    v_lat = np.where(rng.random(n) < 0.3, pick([0.0, 0.005, 0.004]), np.abs(rng.normal(0, 0.01, n)))
    F = [np.where(rng.random(n) < 0.3, pick([0.0, 1.0, 2.0]), np.abs(rng.normal(1.5, 1.0, n)))
         for _ in range(3)]
    event = rng.choice([GRIPPER_NONE] * 8 + [GRIPPER_OPENED, GRIPPER_CLOSED], n)
    vectorised = tq.quantize_array(v_ax, v_lat, *F, event, thresholds=PAPER)
    scalar = [tq.quantize(*(float(x[i]) for x in (v_ax, v_lat, *F)), int(event[i]), PAPER)
              for i in range(n)]
    assert vectorised.dtype == np.int64
    assert vectorised.tolist() == scalar
    assert set(scalar) == set(range(11))


@pytest.mark.parametrize("field, args", [
    ("F_h_n", (0.0, 0.0, 0.0, float("nan"), 1.0)),
    ("v_axial_m_s", (float("inf"), 0.0, 0.0, 0.0, 1.0)),
    ("F_t_n", (0.0, 0.0, 0.0, 0.0, -1.0)),
])
def test_quantizer_rejects_bad_input_naming_it(field, args):
    with pytest.raises(ValueError, match=field):
        tq.quantize(*args)
    with pytest.raises(ValueError, match=field):
        tq.quantize_array(*(np.array([a]) for a in args))


def test_quantizer_rejects_unknown_gripper_event_and_bad_thresholds():
    with pytest.raises(ValueError, match="gripper_event"):
        tq.quantize(0.0, 0.0, 0.0, 0.0, 0.0, gripper_event=7)
    with pytest.raises(ValueError, match="gripper_event"):
        tq.quantize_array([0.0], [0.0], [0.0], [0.0], [0.0], [3])
    with pytest.raises(ValueError, match="F_min_n"):
        QuantizerThresholds(F_min_n=2.0, F_max_n=1.0)
    with pytest.raises(ValueError, match="v_min_m_s"):
        QuantizerThresholds(v_min_m_s=float("nan"))


def test_force_and_velocity_components_on_hand_numbers():
    # F = (3, 4, -12) N in the sensor frame: F_v = 12, F_h = 5, F_t = 13.
    F_v, F_h, F_t = tq.force_components([3.0, 4.0, -12.0, 0.1, 0.2, 0.3])
    assert (F_v, F_h, F_t) == (12.0, 5.0, 13.0)
    # v = (30, 40, 120) mm/s, shaft along z (given with length 2): axial 120, lateral 50 mm/s.
    v_axial, v_lateral = tq.shaft_components([0.03, 0.04, 0.12], [0.0, 0.0, 2.0])
    assert v_axial == pytest.approx(0.12) and v_lateral == pytest.approx(0.05)
    with pytest.raises(ValueError, match="shaft_axis"):
        tq.shaft_components([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])


def test_gripper_events_on_the_cycle_it_closes_and_opens():
    closure = [0.0, 0.0, 1.0, 1.0, 0.2, 0.0]
    expected = [GRIPPER_NONE, GRIPPER_NONE, GRIPPER_CLOSED, GRIPPER_NONE, GRIPPER_OPENED,
                GRIPPER_NONE]
    assert tq.gripper_events(closure).tolist() == expected
    online = tq.GripperEventDetector()
    assert [online.update(c) for c in closure] == expected


# ---------------------------------------------------------------------------------------------
# labels
# ---------------------------------------------------------------------------------------------


def test_contact_labels_put_k_transition_states_around_each_contact():
    c = np.array([0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0], dtype=bool)
    assert tt.contact_labels(c, 2).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 0, 0, 0]


def test_contact_labels_share_a_short_gap_and_keep_one_S1():
    # k = 2; gaps of 3, 4 and 5 (= 2k + 1) free cycles between contacts.
    c = np.array([1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1], dtype=bool)
    assert tt.contact_labels(c, 2).tolist() == [
        S3_TT, S4_NNTT, S1_NT, S2_NTT, S3_TT, S4_NNTT, S4_NNTT, S1_NT, S2_NTT, S3_TT,
        S4_NNTT, S4_NNTT, S1_NT, S2_NTT, S2_NTT, S3_TT]
    with pytest.raises(ValueError, match="k"):
        tt.contact_labels(c, 0)


# ---------------------------------------------------------------------------------------------
# model validation and files
# ---------------------------------------------------------------------------------------------

A_RING = np.array([[0.95, 0.05, 0.00, 0.00],
                   [0.00, 0.80, 0.20, 0.00],
                   [0.00, 0.00, 0.90, 0.10],
                   [0.25, 0.00, 0.00, 0.75]])
#                   V     Vf+   Vf-   H     Hf+   Hf-   Q     Qf+   Qf-   O     C
B_RING = np.array([[0.30, 0.01, 0.03, 0.25, 0.04, 0.06, 0.25, 0.01, 0.02, 0.02, 0.01],   # S1
                   [0.30, 0.05, 0.30, 0.05, 0.01, 0.04, 0.10, 0.02, 0.10, 0.01, 0.02],   # S2
                   [0.02, 0.30, 0.15, 0.01, 0.02, 0.03, 0.02, 0.25, 0.10, 0.02, 0.08],   # S3
                   [0.25, 0.03, 0.30, 0.03, 0.01, 0.03, 0.10, 0.02, 0.12, 0.10, 0.01]])  # S4


def test_model_validation_names_the_field():
    cases = [
        (dict(A=np.eye(3)), "'A'.*4x4"),
        (dict(A=A_RING * [[1], [0.9], [1], [1]]), "'A': row 1 sums to"),
        (dict(A=np.vstack([[0.90, 0.05, 0.05, 0.00], A_RING[1:]])), r"'A'.*A\[0\]\[2\] \(NT→TT\)"),
        (dict(B=B_RING[:, :10]), "'B'.*4x11"),
        (dict(B=np.where(B_RING == 0.30, np.nan, B_RING)), "'B'.*NaN"),
        (dict(pi=[0.9, 0.0, 0.0, 0.0]), "'pi'.*sums to"),
    ]
    for override, message in cases:
        kwargs = {"A": A_RING, "B": B_RING, **override}
        with pytest.raises(ValueError, match=message):
            CircularHMM(**kwargs)


def _write_model(path, **changes):
    data = CircularHMM(A_RING, B_RING).to_dict()
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_model_file_round_trip_is_exact(tmp_path):
    model = CircularHMM(A_RING, B_RING, thresholds=QuantizerThresholds(1.0, 2.5, 0.004),
                        provenance={"bags": ["a", "b"], "k": np.int64(3)})
    loaded = CircularHMM.load(model.save(tmp_path / "hmm.yaml"))
    assert np.array_equal(loaded.A, A_RING) and np.array_equal(loaded.B, B_RING)
    assert loaded.pi.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert loaded.thresholds == QuantizerThresholds(1.0, 2.5, 0.004)
    assert loaded.provenance == {"bags": ["a", "b"], "k": 3}
    text = (tmp_path / "hmm.yaml").read_text()
    assert "states: [NT, NTT, TT, NNTT]" in text and "- [0.95, 0.05, 0.0, 0.0]" in text


def test_missing_model_file_is_a_file_not_found_error_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.yaml"):
        CircularHMM.load(tmp_path / "nowhere.yaml")


def test_malformed_yaml_is_a_value_error_naming_the_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("A: [[0.9, 0.1\nB: 3\n")
    with pytest.raises(ValueError, match="broken.yaml: malformed YAML"):
        CircularHMM.load(path)
    path.write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="broken.yaml: expected a YAML mapping"):
        CircularHMM.load(path)


@pytest.mark.parametrize("changes, message", [
    (dict(A=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "field 'A': expected shape 4x4"),
    (dict(B=[[0.5] * 11] * 4), "field 'B': row 0 sums to 5.5"),
    (dict(B=None), "field 'B' is missing"),
    (dict(A=[[0.5, 0.5, 0.0, 0.0], [0.0, 0.5, 0.5, 0.0], [0.5, 0.0, 0.5, 0.0],
             [0.5, 0.0, 0.0, 0.5]]), r"field 'A': A\[2\]\[0\] \(TT→NT\)"),
    (dict(kind="two_state"), "field 'kind'"),
    (dict(symbols=list("abcdefghijk")), "field 'symbols'"),
    (dict(quantizer={"F_min_n": 1.0, "F_max_n": 2.0}), r"field 'quantizer.v_min_m_s'"),
    (dict(quantizer={"F_min_n": 3.0, "F_max_n": 2.0, "v_min_m_s": 0.005}), "'F_min_n' < "),
])
def test_bad_model_file_is_a_value_error_naming_file_and_field(tmp_path, changes, message):
    path = _write_model(tmp_path / "model.yaml", **changes)
    with pytest.raises(ValueError, match=message) as info:
        CircularHMM.load(path)
    assert str(path) in str(info.value)


# ---------------------------------------------------------------------------------------------
# training keeps Fig. 4's ring
# ---------------------------------------------------------------------------------------------


def sample_hmm(A, B, pi, T, rng):
    states = np.empty(T, dtype=np.int64)
    states[0] = rng.choice(len(pi), p=pi)
    for t in range(1, T):
        states[t] = rng.choice(len(pi), p=A[states[t - 1]])
    symbols = np.array([rng.choice(B.shape[1], p=B[s]) for s in states], dtype=np.int64)
    return symbols, states


def test_training_keeps_the_ring_zeros_and_recovers_A_and_B():
    rng = np.random.default_rng(3)
    runs = [sample_hmm(A_RING, B_RING, np.array(th.PI), 500, rng) for _ in range(20)]
    model, report = tt.train_circular_hmm([o for o, _ in runs], [q for _, q in runs], n_iter=50)
    print(f"\n{report.summary()}")
    print(f"max |A - A_true| = {np.abs(model.A - A_RING).max():.3f}, "
          f"max |B - B_true| = {np.abs(model.B - B_RING).max():.3f}")
    assert report.off_ring_mass == 0.0  # hmmlearn's EM itself kept Fig. 4's missing arrows at 0
    assert np.all(model.A[~th.RING_MASK] == 0.0)
    assert np.all(model.A[th.RING_MASK] > 0.0)
    assert model.pi.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert np.abs(model.A - A_RING).max() < 0.05
    assert np.abs(model.B - B_RING).max() < 0.05
    assert model.provenance["training"]["n_frames"] == 10000
    assert report.log_likelihood[-1] >= report.log_likelihood[0]


def test_training_reports_progress_and_counts_forbidden_label_transitions():
    symbols = [np.array([0, 0, 1, 7, 7, 2, 0, 0])]
    labels = [np.array([0, 0, 2, 2, 2, 0, 0, 0])]  # S1→S3 and S3→S1: not arrows of Fig. 4
    calls = []
    model, report = tt.train_circular_hmm(symbols, labels, n_iter=3, tol=0.0,
                                          progress=lambda i, n, ll: calls.append((i, n)))
    assert report.forbidden_label_transitions == 2
    assert calls == [(1, 3), (2, 3), (3, 3)]
    assert np.all(model.A[~th.RING_MASK] == 0.0)


def test_importing_the_detector_does_not_import_hmmlearn():
    code = ("import sys, spas_control.tissue_quantizer, spas_control.tissue_hmm, "
            "spas_control.tissue_viterbi, spas_control.tissue_training, "
            "spas_control.tissue_baselines, spas_control.nodes.tissue_detector; "
            "print('hmmlearn' in sys.modules, 'scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


# ---------------------------------------------------------------------------------------------
# eq. (5): windowed Viterbi vs hmmlearn
# ---------------------------------------------------------------------------------------------


def random_ring_model(rng):
    A = np.zeros((4, 4))
    for i in range(4):
        A[i, i] = rng.uniform(0.5, 0.95)
        A[i, (i + 1) % 4] = 1.0 - A[i, i]
    return CircularHMM(A, rng.dirichlet(np.full(11, 0.7), 4))


@pytest.mark.parametrize("prior", ["pi", "filtered"])
def test_windowed_viterbi_matches_hmmlearn_decode_of_the_same_window(prior):
    rng = np.random.default_rng(11)
    windows = 0
    for _ in range(3):
        model = random_ring_model(rng)
        reference = model.to_hmmlearn()
        symbols = rng.integers(0, 11, 120)
        for n in (1, 4, 12):
            decoder = WindowedViterbi(model, n, prior=prior)
            for k, o in enumerate(symbols.tolist()):
                state = decoder.push(o)
                window = decoder.window()
                assert window.tolist() == symbols[max(0, k - n):k + 1].tolist()
                reference.startprob_ = np.array(decoder.window_prior)
                log_prob, path = reference.decode(window.reshape(-1, 1), algorithm="viterbi")
                assert state == path[-1]
                assert decoder.log_delta.max() == pytest.approx(log_prob, rel=1e-12)
                posterior = reference.predict_proba(window.reshape(-1, 1))[-1]
                np.testing.assert_allclose(decoder.posteriors, posterior, atol=1e-12)
                windows += 1
    print(f"\n{windows} windows: last state, log δ and posteriors equal hmmlearn's ({prior})")


def test_full_viterbi_path_matches_hmmlearn():
    rng = np.random.default_rng(5)
    for _ in range(5):
        model = random_ring_model(rng)
        symbols = rng.integers(0, 11, 300)
        log_prob, path = tv.viterbi(model, symbols)
        ref_log_prob, ref_path = model.to_hmmlearn().decode(symbols.reshape(-1, 1))
        assert path.tolist() == ref_path.tolist()
        assert log_prob == pytest.approx(ref_log_prob, rel=1e-12)


def test_offline_decode_equals_online_pushes_and_posteriors_are_distributions():
    rng = np.random.default_rng(2)
    model = random_ring_model(rng)
    symbols = rng.integers(0, 11, 200)
    states, posteriors = tv.decode_windowed(model, symbols, n=8, prior="filtered")
    online = WindowedViterbi(model, 8, prior="filtered")
    assert states.tolist() == [online.push(o) for o in symbols.tolist()]
    np.testing.assert_allclose(posteriors.sum(axis=1), 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="symbol"):
        online.push(11)
    with pytest.raises(ValueError, match="n"):
        WindowedViterbi(model, 0)


def test_two_state_baseline_decodes_like_hmmlearn_too():
    rng = np.random.default_rng(4)
    model = TwoStateHMM([[0.9, 0.1], [0.2, 0.8]], rng.dirichlet(np.ones(11), 2))
    reference = model.to_hmmlearn()
    decoder = WindowedViterbi(model, 6)
    symbols = rng.integers(0, 11, 60)
    for k, o in enumerate(symbols.tolist()):
        window = symbols[max(0, k - 6):k + 1].reshape(-1, 1)
        assert decoder.push(o) == reference.decode(window)[1][-1]


def test_force_threshold_detector_hysteresis_on_hand_numbers():
    # on above 2 N, off below 1 N; exactly 2.0 does not switch on, exactly 1.0 does not switch off
    F = [0.0, 1.5, 2.0, 2.1, 1.5, 1.0, 0.9, 1.5, 2.5]
    expected = [False, False, False, True, True, True, False, False, True]
    detector = ForceThresholdDetector(F_on_n=2.0, F_off_n=1.0)
    assert [detector.update(f) for f in F] == expected
    assert detector.detect(F).tolist() == expected


# ---------------------------------------------------------------------------------------------
# a synthetic push / grasp is detected
# ---------------------------------------------------------------------------------------------


def synthetic_run(seed, grasp):
    """One cycle-by-cycle run: rest, move in at 20–40 mm/s through a tissue surface 15–30 mm in,
    press 3–6 mm (K 600–1200 N/m), hold, move out, rest, then a 20-cycle sideways move with
    1.5–3 N of abdominal-wall force and no tissue. With `grasp` the gripper closes during the
    hold and opens 2–5 mm above the surface on the way out (the tissue pulls until then).
    Returns (symbols, contact, F_t)."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.02, 0.04)
    surface, press, K = rng.uniform(0.015, 0.03), rng.uniform(0.003, 0.006), rng.uniform(600, 1200)
    rest0, hold, rest1 = (int(x) for x in rng.integers((10, 15, 10), (25, 35, 20)))
    bottom = surface + press
    n_move = int(np.ceil(bottom / speed / DT_S))
    v_in = bottom / (n_move * DT_S)
    v_axial = np.concatenate([np.zeros(rest0), np.full(n_move, v_in), np.zeros(hold),
                              np.full(n_move, -v_in), np.zeros(rest1 + 20)])
    depth = np.cumsum(v_axial) * DT_S
    T = depth.size
    penetration = depth - surface
    closure = np.zeros(T)
    if grasp:
        close = rest0 + n_move + 3
        above = np.flatnonzero((np.arange(T) > close) & (penetration < -rng.uniform(0.002, 0.005)))
        closure[close:above[0]] = 1.0
    grasped = closure > 0.5
    contact = (penetration > 0) | grasped
    F_v = np.where(contact, K * np.abs(penetration), 0.0) + rng.normal(0, 0.15, T)
    F_h = np.abs(0.4 + rng.normal(0, 0.15, T))
    v_lateral = np.abs(rng.normal(0, 0.001, T))
    side = slice(T - 20, T)
    v_lateral[side] = 0.03
    F_h[side] = rng.uniform(1.5, 3.0) + rng.normal(0, 0.1, 20)
    v_axial = v_axial + rng.normal(0, 0.001, T)
    F_t = np.hypot(F_v, F_h)
    symbols = tq.quantize_array(v_axial, v_lateral, F_v, F_h, F_t, tq.gripper_events(closure),
                                thresholds=PAPER)
    return symbols, contact, F_t


def delays(touching, contact):
    onset = int(np.flatnonzero(contact)[0])
    release = int(np.flatnonzero(contact)[-1]) + 1
    on = np.flatnonzero(touching[onset:])
    off = np.flatnonzero(~touching[release:])
    return (int(on[0]) if on.size else None), (int(off[0]) if off.size else None)


def f1(touching, contact):
    tp = np.sum(touching & contact)
    return 2 * tp / (np.sum(touching) + np.sum(contact))


def test_a_synthetic_push_and_grasp_are_detected_with_a_short_delay():
    train = [synthetic_run(seed, grasp=seed % 2 == 1) for seed in range(12)]
    test = [synthetic_run(seed, grasp=seed % 2 == 1) for seed in range(100, 106)]
    symbols, contacts = [s for s, _, _ in train], [c for _, c, _ in train]
    labels = [tt.contact_labels(c, 3) for c in contacts]
    model, report = tt.train_circular_hmm(symbols, labels)
    print(f"\ntraining (k = 3): {report.summary()}")
    labels_only, _ = tt.train_circular_hmm(symbols, labels, n_iter=0)
    anchored, _ = tt.train_circular_hmm(symbols, labels, anchor=3.0)
    two_state, _ = train_two_state_hmm(symbols, contacts)
    n = 10
    detectors = {
        "circular 4-state HMM (Baum-Welch)": lambda s, F: decode(model, s, n),
        "circular 4-state HMM (labels only, n_iter=0)": lambda s, F: decode(labels_only, s, n),
        "circular 4-state HMM (Baum-Welch, anchor=3)": lambda s, F: decode(anchored, s, n),
        "2-state HMM (Baum-Welch)": lambda s, F: decode(two_state, s, n),
        "force threshold on 2 N / off 1 N": lambda s, F: ForceThresholdDetector(2.0, 1.0).detect(F),
    }
    results = {name: [] for name in detectors}
    for seed, (s, contact, F_t) in zip(range(100, 106), test):
        for name, detect in detectors.items():
            detected = detect(s, F_t)
            results[name].append((f1(detected, contact), *delays(detected, contact)))
        detected = detectors["circular 4-state HMM (Baum-Welch)"](s, F_t)
        onset, release = delays(detected, contact)
        print(f"seed {seed} ({'grasp' if seed % 2 else 'push'}, {contact.sum()} contact cycles): "
              f"circular HMM n={n} onset delay {onset} cycles = {onset * 15} ms, release delay "
              f"{release} cycles = {release * 15} ms")
        first, last = np.flatnonzero(contact)[[0, -1]]
        assert onset is not None and onset <= 8
        assert release is not None and release <= 8
        assert not detected[:first].any()  # nothing before the tissue
        assert not detected[last + 1 + 8:].any()  # nothing in the free sideways move (1.5-3 N)
    for name, rows in results.items():
        F1, onsets, releases = zip(*rows)
        print(f"{name}: touching F1 {np.mean(F1):.3f} (min {np.min(F1):.3f}), median onset "
              f"{np.median(onsets) * 15:.0f} ms, median release {np.median(releases) * 15:.0f} ms")
    assert np.mean([row[0] for row in results["circular 4-state HMM (Baum-Welch)"]]) > 0.85


def decode(model, symbols, n):
    return tv.decode_windowed(model, symbols, n)[0] == model.touching_state
