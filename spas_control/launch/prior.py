"""What the launcher derives from the true fulcrum for the nodes, which never get it: the start
configuration (`start_configuration`, the platform's, moved with `scenario.fulcrum`), each arm's
prior point (`prior_points`: the fulcrum displaced by `estimator.prior_error`, m, along the arm's
start shaft axis, `estimator.start_prior_points`) and the point each arm starts pivoting about
(`start_pivots`: its own point, or with the Kalman fusion their mean x0, eqs. (6), (7)).
With `estimator.model: channels` (`channel_offsets`) each arm's point is its own channel's pivot
F + o_i displaced along its start shaft, x0 = mean(prior_i − o_i) the port centre, and a fused
arm starts pivoting about x0 + o_i.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from spas_control.launch.schema import ScenarioError

if TYPE_CHECKING:
    from spas_control.launch.scenario import Scenario


def start_configuration(scenario: Scenario) -> list:
    """Per-arm start joint angles (6, rad) the scene will use: the platform's start, moved with
    scenario.fulcrum (spas_description.platform.platform_defaults, as the scene moves them);
    ScenarioError if unreachable."""
    from spas_description.platform import platform_defaults

    try:
        _bases, starts = platform_defaults(scenario.arm_count, tuple(scenario.scene.fulcrum_m))
    except ValueError as exc:  # names sim.arm_count or scenario.fulcrum, or the platform file
        key, _, text = str(exc).partition(": ")
        if key not in ("sim.arm_count", "scenario.fulcrum"):
            raise ScenarioError(str(exc)) from None
        raise ScenarioError(text, key, scenario.source_of(key)) from None
    return [list(map(float, q)) for q in starts]


def prior_points(scenario: Scenario):
    """(n, 3) m, world: each arm's prior point, the scenario's (true) fulcrum displaced by
    estimator.prior_error along the arm's start shaft axis (spas_control.estimator.
    start_prior_points); their mean is the prior fulcrum x0. Only the launcher knows
    scenario.fulcrum: the nodes get these points."""
    from spas_control import estimator

    error_m = scenario.owner_value("estimator.prior_error")
    return estimator.start_prior_points(scenario.scene.fulcrum_m, float(error_m),
                                        start_q=start_configuration(scenario),
                                        offsets_m=channel_offsets(scenario))


def channel_offsets(scenario: Scenario):
    """(n, 3) m, world: each arm's channel offset o_i from the port axis
    (`scenario.port.channel_offsets`, the port's geometry) with `estimator.model: channels`;
    None with the paper's single fulcrum (`paper`, the default)."""
    if scenario.owner_value("estimator.model") != "channels":
        return None
    return scenario.scene.channel_offsets()


def start_pivots(scenario: Scenario, points=None):
    """(n, 3) m, world: the point each arm starts pivoting about — its prior point
    (`points`, default `prior_points`), or with estimator.kalman the mean of them all, the fused
    x0 (as spas_control.estimator.start_pivots)."""
    from spas_control import estimator

    points = prior_points(scenario) if points is None else points
    if scenario.owner_value("estimator.kalman"):
        offsets = channel_offsets(scenario)
        if offsets is not None:
            return list(estimator.fused_start_pivots(points, offsets))
        return [estimator.prior_mean(points)] * len(points)
    return points
