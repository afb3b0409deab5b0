"""spas-tune's spec (docs/sweeps.md "Tuning"): the ranges are the declared ParamSpecs' (a
narrowed range must stay inside), a bad key exits 2 naming it, held-out runs are not training
runs, and the objective is the weighted sum averaged over the runs."""

import pytest

from spas_control.sweep import tuning
from spas_control.tools import tune

BASE = {"scenario": "exp4", "parameters": {"controller.g_high_m_per_n_s": {}},
        "objective": {"peak_sensor": 1.0}, "train": {"seeds": [1]},
        "heldout": {"seeds": [2]}}


def test_the_range_is_the_declared_one():
    spec = tuning.parse_tune_spec({**BASE, "parameters": {
        "controller.g_high_m_per_n_s": {}, "controller.K_J": {"low": 5.0, "high": 20.0},
        "controller.feed_forward": None}})
    g, k, ff = spec.parameters
    # ControllerParams: g_high_m_per_n_s in [0, 0.1] m/(N s), default 0.01; K_J in [0.1, 60]
    assert (g.kind, g.low, g.high, g.default) == ("float", 0.0, 0.1, 0.01)
    assert (k.low, k.high, k.default) == (5.0, 20.0, 10.0)
    assert (ff.kind, ff.choices) == ("choice", (False, True))


@pytest.mark.parametrize("change, named", [
    ({"parameters": {"controller.K_J": {"low": 0.0, "high": 20.0}}},
     "parameters.controller.K_J: [0.0, 20.0] is not a range inside the declared [0.1, 60.0]"),
    ({"parameters": {"controller.nope": {}}}, "parameters.controller.nope: not a declared"),
    ({"objective": {"peak": 1.0}}, "objective.peak: not a metric"),
    ({"heldout": {"seeds": [1]}}, "heldout: held-out run (base, seed 1) is also a training run"),
    ({"train": {"seeds": [1], "layout": "composed"}}, "train.layout: unknown key"),
    ({"trials": "many"}, "trials: expected an integer, got 'many'"),
])
def test_a_bad_tuning_spec_exits_2_naming_the_key(tmp_path, capsys, change, named):
    import yaml

    path = tmp_path / "tune.yaml"
    path.write_text(yaml.safe_dump({**BASE, **change}))
    assert tune.main([str(path), "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_the_objective_is_the_weighted_mean_over_runs():
    runs = [{"status": "ok", "metrics": {"peak_sensor": 1.0, "error_end": 4.0}},
            {"status": "ok", "metrics": {"peak_sensor": 2.0, "error_end": 6.0}}]
    # (1 + 0.1 * 4 + 2 + 0.1 * 6) / 2 = 2.0
    assert tuning.objective_value(runs, {"peak_sensor": 1.0, "error_end": 0.1}) == \
        pytest.approx(2.0)
    failed = [*runs, {"status": "failed", "metrics": None}]
    assert tuning.objective_value(failed, {"peak_sensor": 1.0}) is None
