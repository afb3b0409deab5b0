"""BiasObserver (spas_control.bias_observer): convergence, the ramp lag s·τ, and every gate
(moving, tip touching, a real load, the still time), saturation, bad input."""

import numpy as np
import pytest

from spas_control.bias_observer import BiasObserver, BiasObserverParams

DT = 0.015


def run(obs, wrenches, speed=0.0, free=True):
    return [obs.step(w, speed, free, DT) for w in wrenches]


def test_constant_bias_converges_geometrically():
    p = BiasObserverParams(time_constant_s=1.0, still_time_s=0.0)
    obs = BiasObserver(p)
    b = np.array([0.2, -0.1, 0.05, 0.01, -0.02, 0.005])
    n = 400
    run(obs, [b] * n)
    a = p.time_constant_s / (p.time_constant_s + DT)
    np.testing.assert_allclose(obs.bias, b * (1.0 - a ** n), rtol=1e-9)


def test_ramp_is_tracked_with_lag_slope_times_tau():
    tau = 10.0
    obs = BiasObserver(BiasObserverParams(time_constant_s=tau, still_time_s=0.0))
    s = 0.1 / 60.0                                    # N/s: 0.1 N/min on Fx
    k = np.arange(1, 120.0 / DT + 1)
    out = run(obs, [np.array([s * DT * i, 0, 0, 0, 0, 0]) for i in k])
    lag = s * tau                 # e = w − b̂ after the update: e ← a·(e + s·dt), a = τ/(τ+dt)
    assert out[-1][0] == pytest.approx(lag, rel=1e-3)
    assert max(o[0] for o in out) < 0.1               # the compensated resting force stays small


@pytest.mark.parametrize("speed,free,load", [(0.05, True, 0.0), (0.0, False, 0.0),
                                             (0.0, True, 0.6)])
def test_held_when_moving_touching_or_loaded(speed, free, load):
    obs = BiasObserver(BiasObserverParams(still_time_s=0.0))
    w = np.array([0.05 + load, 0, 0, 0, 0, 0])
    out = run(obs, [w] * 100, speed=speed, free=free)
    assert np.all(obs.bias == 0.0) and not obs.active
    np.testing.assert_array_equal(out[-1], w)


def test_waits_for_the_still_time():
    obs = BiasObserver(BiasObserverParams(still_time_s=0.5))
    w = np.array([0.1, 0, 0, 0, 0, 0])
    run(obs, [w] * 33)                                # 33 · 15 ms = 0.495 s < 0.5 s
    assert np.all(obs.bias == 0.0)
    run(obs, [w] * 2)
    assert obs.active and obs.bias[0] > 0.0
    obs.step(w, 1.0, True, DT)                        # a motion restarts the count
    assert obs.still_s == 0.0 and not obs.active


def test_saturates_and_says_so():
    p = BiasObserverParams(time_constant_s=DT, still_time_s=0.0, max_force_n=10.0,
                           max_correction_force_n=0.3)
    obs = BiasObserver(p)
    run(obs, [np.array([1.0, 0, 0, 0, 0, 0])] * 50)
    assert np.linalg.norm(obs.bias[:3]) == pytest.approx(0.3)
    assert obs.saturated


def test_bad_input_and_parameters():
    obs = BiasObserver()
    with pytest.raises(ValueError, match="wrench"):
        obs.step([np.nan, 0, 0, 0, 0, 0], 0.0, True, DT)
    with pytest.raises(ValueError, match="dt_s"):
        obs.step(np.zeros(6), 0.0, True, 0.0)
    with pytest.raises(ValueError, match="time_constant_s"):
        BiasObserverParams(time_constant_s=0.0)
    with pytest.raises(ValueError, match="max_force_n"):
        BiasObserverParams(max_force_n=-1.0)
