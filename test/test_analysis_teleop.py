"""The teleoperation metrics (spas_control.analysis.teleop) on arrays checkable by hand; the
metrics of recorded teleoperated runs are shown by spas-analyze on the scenarios' bags."""

import numpy as np
import pytest

from spas_control.analysis.teleop import (
    GOALS,
    goals_met,
    master_path,
    response_latency_cycles,
    rms_max_mm,
    rms_n,
)

PERIOD = 15_000_000


def test_the_master_path_anchors_at_the_clutch_and_adds_the_scaled_rotated_stylus_steps():
    stylus = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.03, 0, 0], [0.04, 0, 0]], float)
    clutched = [False, False, True, True, False]
    commanded = np.array([[1, 0, 0], [1, 0, 0], [1, 0, 0], [1.5, 0, 0], [2, 0, 0]], float)
    R = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)  # device x = world y
    g = master_path(stylus, clutched, commanded, 0.5, R)
    # unclutched: the commanded tip; the clutch closes at 2: anchored on the commanded tip of
    # sample 1; at 3: + 0.5 * R @ (0.01, 0, 0) = (0, 0.005, 0); open again at 4
    np.testing.assert_allclose(g, [[1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0.005, 0], [2, 0, 0]])


def test_latency_counts_cycles_from_a_stylus_onset_to_the_command_of_the_first_moved_target():
    t = np.arange(8) * PERIOD
    stylus = np.zeros((8, 3))
    stylus[4:, 0] = [0.001, 0.002, 0.003, 0.004]  # the stylus starts moving at sample 4
    commanded = np.zeros((8, 3))
    commanded[5:, 0] = [0.1, 0.2, 0.3]  # the target one sample later
    clutched = np.ones(8, bool)
    assert response_latency_cycles(t, stylus, clutched, commanded, t, PERIOD) == [1]
    # the command of that sample comes a sample late: 2 cycles
    assert response_latency_cycles(t, stylus, clutched, commanded, t[t != 5 * PERIOD],
                                   PERIOD) == [2]
    # unclutched, a stylus motion is no onset
    assert response_latency_cycles(t, stylus, np.zeros(8, bool), commanded, t, PERIOD) == []


def test_summaries_and_goals():
    assert rms_max_mm([0.003, 0.004]) == {"rms": pytest.approx(np.sqrt(12.5)),
                                          "max": pytest.approx(4.0), "n": 2}
    assert rms_max_mm([]) == {"rms": None, "max": None, "n": 0}
    assert rms_n([0.3, 0.4]) == {"rms": pytest.approx(np.sqrt(0.125)), "max": 0.4, "n": 2}
    arm = {"tracking_mm": {"rms": 0.5, "max": 3.5}, "abdominal_peak_n": 2.0,
           "tip_force_error_n": {"contact": {"rms": 0.1}, "free": {"rms": None}},
           "latency_cycles": {"max": 0}}
    met = goals_met(arm)
    assert set(met) == {label for label, *_ in GOALS}
    assert met["tip tracking RMS"] is True and met["tip tracking max"] is False
    assert met["abdominal force peak"] is True  # <= 2.0 N
    assert met["tip-force error free RMS"] is None  # no free sample: not judged


def test_a_commanded_tip_on_a_mapping_bound_is_at_a_limit():
    from spas_control.analysis.teleop import at_limit
    from spas_control.teleoperation import MappingParams

    p = MappingParams(max_cone_angle_rad=0.5, insertion_min_m=0.03, insertion_max_m=0.25,
                      max_tip_speed_m_s=0.05)
    F = np.zeros((5, 3))
    c = np.array([[0.0, 0.0, -0.1],  # on the axis, 0.1 m deep: free
                  [0.1 * np.sin(0.5), 0.0, -0.1 * np.cos(0.5)],  # on the cone
                  [0.0, 0.0, -0.25],  # deepest
                  [0.0, 0.0, -0.2],  # 50 mm in one 15 ms cycle: on the speed limit
                  [0.0, 0.0, -0.2]])
    assert at_limit(c, F, p, 0.015).tolist() == [False, True, True, True, False]
