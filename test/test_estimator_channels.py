"""The `channels` fusion model of spas_control/estimator.py: each arm pivots in its own channel
c + o_i of a port centred at c; the fusion state is c (docs/SIMULATOR.md "The estimator under
the preset"). Checked against the paper's single fulcrum on the same samples, and with offsets
0 bit for bit the paper's."""

import numpy as np
import pytest

from spas_control.estimator import (
    ArmSample,
    EstimatorArm,
    EstimatorParams,
    FulcrumEstimator,
    fused_start_pivots,
    prior_mean,
    start_pivots,
    start_prior_points,
)
from spas_description.platform import load_platform

PERIOD_NS = 15_000_000
Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def make(platform, offsets=None, **overrides):
    values = dict(Q_m2=0.0, R_scale=1.0, R_lateral_m2=4e-6, R_floor_m2=1e-8,
                  min_lateral_force_n=0.5, prior_error_m=0.035, abdomen_stiffness_n_m=0.0)
    values.update(overrides)
    setups = list(platform.arms.values())
    points = start_prior_points(platform.fulcrum_m, values["prior_error_m"], offsets_m=offsets)
    est = FulcrumEstimator([EstimatorArm.from_setup(s) for s in setups],
                           EstimatorParams(**values), prior_mean(points, offsets), points,
                           offsets)
    return est, setups


def samples_at(arms, pivots, force_n=1.0):
    """Each arm at its start pose feels `force_n` along its sensor x at the point of its shaft
    `pivots[i]` (m, world, on the shaft): M = d·(z × F)."""
    out = []
    for arm, P in zip(arms, pivots):
        T = arm.model.sensor_pose(arm.q_start)
        d = float(T[:3, 2] @ (np.asarray(P) - T[:3, 3]))
        F = np.array([force_n, 0.0, 0.0])
        out.append(ArmSample(arm.q_start, np.zeros(6), np.concatenate([F, d * np.cross(Z, F)])))
    return out


def shaft_axes(arms):
    return [a.model.sensor_pose(a.q_start)[:3, 2] for a in arms]


def test_each_arm_pivots_in_its_own_channel_where_one_fulcrum_misses_both(platform):
    """Both start shafts pass through F. The channels sit 10 mm up arm 1's shaft and 10 mm down
    arm 2's (o_i = ±10 mm·z_i from the port centre c = F): the paper's single point goes to where
    the shafts cross, F, 10 mm from each channel; `channels` finds c = F and each c + o_i."""
    F = np.asarray(platform.fulcrum_m)
    _, arms = make(platform)
    z1, z2 = shaft_axes(arms)
    offsets = np.array([0.010 * z1, -0.010 * z2])
    channels = F + offsets
    paper, _ = make(platform)
    model, _ = make(platform, offsets)
    for k in range(200):
        s = samples_at(arms, channels)
        out_p, out_c = paper.step(k * PERIOD_NS, s), model.step(k * PERIOD_NS, s)
    paper_mm = np.linalg.norm(out_p.pivots_m - channels, axis=1) * 1e3
    chan_mm = np.linalg.norm(out_c.pivots_m - channels, axis=1) * 1e3
    print(f"\npivot errors: paper {paper_mm.round(2)} mm, channels {chan_mm.round(4)} mm")
    assert np.all(np.abs(paper_mm - 10.0) < 0.5)
    assert np.all(chan_mm < 0.15)
    assert np.linalg.norm(out_c.mean_m - F) * 1e3 < 0.15  # /fulcrum/estimate: the port centre


def test_zero_offsets_are_the_paper_model_bit_for_bit(platform):
    F = np.asarray(platform.fulcrum_m)
    paper, arms = make(platform, Q_m2=1e-9)
    zero, _ = make(platform, np.zeros((2, 3)), Q_m2=1e-9)
    z1, z2 = shaft_axes(arms)
    for k in range(50):
        s = samples_at(arms, [F + 0.004 * z1, F - 0.002 * z2], force_n=0.8 + 0.01 * k)
        a, b = paper.step(k * PERIOD_NS, s), zero.step(k * PERIOD_NS, s)
        assert a.mean_m.tobytes() == b.mean_m.tobytes()
        assert a.covariance_m2.tobytes() == b.covariance_m2.tobytes()
        assert a.pivots_m.tobytes() == b.pivots_m.tobytes()


def test_the_prior_is_each_channel_moved_along_its_shaft_and_x0_the_port_centre(platform):
    """prior_i = F + o_i + e·z_i; x0 = mean(prior_i − o_i) = mean(F + e·z_i), today's x0; a
    fused arm starts pivoting about x0 + o_i; without offsets every helper is today's."""
    F = np.asarray(platform.fulcrum_m)
    offsets = np.array([[0.0, -0.01, 0.0], [0.0, 0.01, 0.0]])
    today = start_prior_points(F, 0.035)
    points = start_prior_points(F, 0.035, offsets_m=offsets)
    np.testing.assert_allclose(points, today + offsets, atol=1e-15)
    np.testing.assert_allclose(prior_mean(points, offsets), prior_mean(today), atol=1e-15)
    np.testing.assert_allclose(fused_start_pivots(points, offsets),
                               prior_mean(today) + offsets, atol=1e-15)
    np.testing.assert_allclose(start_pivots(F, 0.035, True, offsets_m=offsets),
                               prior_mean(today) + offsets, atol=1e-15)
    np.testing.assert_array_equal(start_pivots(F, 0.035, True),
                                  np.tile(prior_mean(today), (2, 1)))


def test_offsets_of_the_wrong_shape_are_refused(platform):
    arms = [EstimatorArm.from_setup(s) for s in platform.arms.values()]
    with pytest.raises(ValueError, match="offsets_m"):
        FulcrumEstimator(arms, EstimatorParams(), platform.fulcrum_m, None, np.zeros((3, 3)))


def test_the_launcher_routes_each_channels_offset_to_the_estimator_and_its_controller(tmp_path):
    """exp4_realistic with estimator.model=channels: the estimator gets the preset's offsets
    (3 per arm), each controller its own, the trajectory generators and controllers start at
    x0 + o_i; with the default `paper` no node gets an offset (their defaults: 0)."""
    from spas_control.launch.node_params import node_parameters
    from spas_control.launch.scenario import load_scenario

    offsets = np.array([[0.0, -0.01, 0.0], [0.0, 0.01, 0.0]])
    for model in ("paper", "channels"):
        s = load_scenario("exp4_realistic", [f"estimator.model={model}"])
        nodes = {n.fqn: n.parameters for n in node_parameters(s, run_dir=tmp_path)}
        est = nodes["/fulcrum_estimator"]
        x0 = np.asarray(est["fulcrum_prior_m"])
        points = np.reshape(est["start_pivots_m"], (2, 3))
        if model == "paper":
            assert "channel_offsets_m" not in est
            assert all("channel_offset_m" not in nodes[f"/arm{a}/force_position_controller"]
                       for a in (1, 2))
            np.testing.assert_array_equal(x0, points.mean(axis=0))
            continue
        assert est["model"] == "channels"
        np.testing.assert_allclose(np.reshape(est["channel_offsets_m"], (2, 3)), offsets)
        np.testing.assert_allclose(x0, (points - offsets).mean(axis=0), atol=1e-15)
        for a in (1, 2):
            ctrl = nodes[f"/arm{a}/force_position_controller"]
            np.testing.assert_allclose(ctrl["channel_offset_m"], offsets[a - 1])
            for kind in ("force_position_controller", "trajectory_generator"):
                np.testing.assert_allclose(nodes[f"/arm{a}/{kind}"]["fulcrum_prior_m"],
                                           x0 + offsets[a - 1], atol=1e-15)
