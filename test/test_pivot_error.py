"""The analysis' per-arm pivot error against each channel's true pivot
(spas_control.analysis.metrics.pivot_error, `/sim/armN/channel_pivot`): with the `channels`
model an arm pivots about the fused estimate + its channel offset, with `paper` about the
fused point itself, with Kalman estimation disabled about its own measurement. In-memory bags,
numbers by hand."""

import numpy as np

from spas_control.analysis.bag import Bag, TopicData
from spas_control.analysis.metrics import arm_pivot_series, channel_offsets, pivot_error
from spas_msgs_py import topics

T = np.arange(1, 5, dtype=np.int64) * 15_000_000  # four samples


def points(name, p, field="point"):
    values = np.tile(np.asarray(p, dtype=float), (len(T), 1))
    return TopicData(name, topics.POINT_TYPE, T, T, {field: values})


def bag(model, kalman=True):
    scenario = {"scenario": {"port": {"channel_offsets": [0.0, -0.01, 0.0, 0.01]}},
                "estimator": {"model": model, "kalman": kalman}}
    c = np.array([0.4, 0.0, -0.4])
    data = [points(topics.FULCRUM_ESTIMATE, c + [0.0, 0.0, 0.001], "position"),
            points(topics.sim_channel_pivot(1), c + [0.0, -0.01, 0.0]),
            points(topics.sim_channel_pivot(2), c + [0.0, 0.01, 0.0]),
            points(topics.fulcrum_measurement(1), c + [0.0, -0.01, 0.003]),
            points(topics.fulcrum_measurement(2), c + [0.0, 0.01, -0.004])]
    return Bag("mem", {d.name: d for d in data}, {}, scenario, None)


def test_each_arm_is_scored_against_its_own_channel():
    """The estimate is 1 mm above the port centre c, the channels 10 mm either side in y."""
    ch, pa, own = bag("channels"), bag("paper"), bag("channels", kalman=False)
    np.testing.assert_array_equal(channel_offsets(ch.scenario, 2), [0.0, 0.01, 0.0])
    assert channel_offsets(pa.scenario, 2) is None
    for n in (1, 2):
        assert abs(pivot_error(ch, n, 0, T[-1])["end"] - 1.0) < 1e-9  # c + o_n: 1 mm off
        assert abs(pivot_error(pa, n, 0, T[-1])["end"] - np.hypot(10.0, 1.0)) < 1e-9
    assert abs(pivot_error(own, 1, 0, T[-1])["end"] - 3.0) < 1e-9  # its own measurement
    assert abs(pivot_error(own, 2, 0, T[-1])["end"] - 4.0) < 1e-9
    np.testing.assert_array_equal(arm_pivot_series(own, 1)[1], own.get(
        topics.fulcrum_measurement(1)).values["point"])


def test_no_channel_truth_no_pivot_error():
    b = bag("channels")
    del b.topics[topics.sim_channel_pivot(1)]
    assert pivot_error(b, 1, 0, T[-1]) == {"end": None, "rms_hold": None}
