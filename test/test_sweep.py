"""spas-sweep (docs/sweeps.md): the spec is refused naming the bad key (exit 2, nothing run),
the runs are the grid x draws x seeds, the cache finds a finished run by its hash, a failed run
is recorded with its reason, and a 2-run sweep runs on a LocalCluster of 2 workers."""

import json
import sys

import pytest

from spas_control.sweep import runs, spec
from spas_control.tools import sweep


def write(tmp_path, text: str):
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("text, named", [
    ("scenario: exp4\nseedz: [1]\n", "seedz: unknown key"),
    ("scenario: exp4\nseeds: [1, two]\n", "seeds: expected an integer, got 'two'"),
    ("scenario: exp4\ngrid: {scenario.abdomen_stiffness: 200.0}\n",
     "grid.scenario.abdomen_stiffness: expected a non-empty list"),
    ("scenario: exp4\nlayout: cluster\n", "layout: expected one of"),
    ("scenario: exp4\nkeep: {bags: yes please}\n", "keep.bags: expected true or false"),
    ("scenario: exp4\ngrid: {scenario.stiffness: [1.0]}\n", "scenario.stiffness: unknown key"),
    ("scenario: exp4\ngrid: {controller.K_J: [10.0, fast]}\n",
     "controller.K_J: expected a number, got 'fast'"),
])
def test_a_bad_spec_exits_2_naming_the_key(tmp_path, capsys, text, named):
    assert sweep.main([write(tmp_path, text), "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_runs_are_grid_cells_times_draws_times_seeds():
    s = spec.parse_spec({"scenario": "exp4", "set": {"scenario.duration": 5.0},
                         "grid": {"scenario.abdomen_stiffness": [200.0, 600.0],
                                  "scenario.motion.axis": {"X": [1.0, 0.0, 0.0],
                                                           "Y": [0.0, 1.0, 0.0]}},
                         "random": {"n": 3, "seed": 7,
                                    "keys": {"estimator.prior_error": {"uniform": [0.0, 0.05]}}},
                         "seeds": {"first": 1, "last": 2}})
    all_runs = spec.expand(s)
    assert len(all_runs) == 2 * 2 * 3 * 2
    first = all_runs[0]
    assert first.group_label.startswith("abdomen_stiffness=200.0, motion.axis=X, "
                                        "estimator.prior_error=0.0")
    assert first.overrides[0] == ("scenario.duration", 5.0)
    assert first.overrides[-1] == ("scenario.seed", 1) and all_runs[1].seed == 2
    draws = [r.group[-1][2] for r in all_runs[::2][:3]]
    assert draws == [r.group[-1][2] for r in spec.expand(s)[::2][:3]]  # same draws every time
    assert all(0.0 <= d <= 0.05 for d in draws) and len(set(draws)) == 3


def test_the_cache_key_and_a_cache_hit(tmp_path):
    s = spec.parse_spec({"scenario": "exp4", "seeds": [1, 2]})
    t1, t2 = runs.make_tasks(s.scenario, spec.expand(s), "composed", tmp_path)
    assert t1["key"] != t2["key"]  # the seed is part of the scenario
    assert runs.run_key(t1["scenario_data"], "composed", "v1") != runs.run_key(
        t1["scenario_data"], "composed", "v2")  # another code version: a miss
    assert runs.cached(tmp_path, t1["key"]) is None
    final = tmp_path / "runs" / t1["key"]
    final.mkdir(parents=True)
    (final / "result.json").write_text(json.dumps({"status": "failed", "key": t1["key"]}))
    assert runs.cached(tmp_path, t1["key"]) is None  # a failed run is run again
    (final / "result.json").write_text(json.dumps({"status": "ok", "key": t1["key"], "x": 1}))
    assert runs.execute(t1) == {"status": "ok", "key": t1["key"], "x": 1}  # nothing launched


def test_a_failed_run_is_recorded_with_its_reason(tmp_path, monkeypatch):
    s = spec.parse_spec({"scenario": "exp4"})
    (task,) = runs.make_tasks(s.scenario, spec.expand(s), "composed", tmp_path)
    monkeypatch.setattr(runs, "launch_command", lambda task, attempt: [
        sys.executable, "-c", "print('node force_position_controller died'); raise SystemExit(1)"])
    result = runs.execute(task)
    assert result["status"] == "failed" and result["exit_code"] == 1
    assert result["reason"] == "spas-launch exit 1: node force_position_controller died"
    kept = json.loads((tmp_path / "runs" / task["key"] / "result.json").read_text())
    assert kept["status"] == "failed" and "died" in kept["log_tail"]
    assert runs.cached(tmp_path, task["key"]) is None
    assert not list((tmp_path / "attempts").iterdir())
    monkeypatch.setattr(runs, "_analyze", lambda attempt, should_stop: {"bag": "bag"})
    monkeypatch.setattr(runs, "launch_command", lambda task, attempt: [sys.executable, "-c", ""])
    monkeypatch.setattr("spas_control.sweep.summary.table_iii", lambda analysis, data: {})
    assert runs.execute(task)["status"] == "ok"  # the rerun succeeds: it replaces the failure
    assert runs.cached(tmp_path, task["key"])["status"] == "ok"


@pytest.mark.graph
def test_a_two_run_sweep_on_a_local_cluster(tmp_path, capsys):
    path = write(tmp_path, "scenario: exp4\nset: {scenario.duration: 0.3}\nseeds: [1, 2]\n"
                           f"output: {tmp_path / 'out'}\n")
    assert sweep.main([path, "--workers", "2"]) == 0, capsys.readouterr()
    out = capsys.readouterr().out
    assert "[2/2] base, seed" in out
    data = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert [r["status"] for r in data["runs"]] == ["ok", "ok"]
    assert [r["seed"] for r in data["runs"]] == [1, 2]
    for r in data["runs"]:
        assert r["metrics"]["peak_sensor"] > 0.0 and r["metrics"]["error_end"] is not None
        assert isinstance(r["domain"], int)  # the ROS domain the run's launcher reserved
    assert "| base | 2/2 |" in (tmp_path / "out" / "sweep.md").read_text()
    assert sweep.main([path]) == 0  # the rerun: both from the cache, no cluster
    assert "2 cached, 0 to run" in capsys.readouterr().out


def _run(peak: float, status: str = "ok") -> dict:
    metrics = {"peak_sensor": peak, "peak_true": peak - 0.1, "steady_sensor": 0.2,
               "steady_true": 0.1, "error_end": 0.5, "error_rms_hold": 0.4}
    return {"group_label": "K_a=1000", "group": [], "seed": 1, "status": status,
            "reason": None if status == "ok" else "spas-launch exit 1",
            "metrics": metrics if status == "ok" else None}


def test_group_statistics_and_the_exp4_goals():
    from spas_control.sweep import summary

    s = summary.stats([_run(1.0), _run(2.0), _run(3.0)])
    assert s["peak_sensor"] == {"n": 3, "mean": 2.0, "worst": 3.0, "std": 1.0}
    assert s["goals"] == {"peak_sensor": True, "steady_sensor": True, "error_end": True}
    assert summary.stats([_run(1.0), _run(3.5)])["goals"]["peak_sensor"] is False  # > 3.18 N
    assert summary.stats([_run(1.0), _run(0.0, "failed")])["goals"]["peak_sensor"] is False
    text = summary.markdown(["# t"], [_run(1.0), _run(3.5)])
    assert "| K_a=1000 | 2/2 | 2.25 / 3.50 / 1.77 |" in text
    assert "- K_a=1000: peak |F_H| worst 3.50 N > 3.18" in text
