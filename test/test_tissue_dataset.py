"""spas-tissue-dataset: the run plan is fixed, the held-out split uses other seeds and
other parameter intervals than the training split, every planned run is a valid scenario, and
the detector scores (spas_control.tissue_evaluation) on hand-made contact sequences.

No simulation runs here (the dataset takes minutes); the plan is checked with the launcher's own
scenario validation, in process.
"""

import numpy as np
import pytest

from spas_control.launch.scenario import load_scenario
from spas_control.tissue_evaluation import Tally, edge_latencies
from spas_control.tools import tissue_dataset as ds

# --------------------------------------------------------------------------- scoring


def test_edge_latencies_count_cycles_from_each_true_edge_to_the_detector():
    contact = np.array([0, 0, 1, 1, 1, 1, 0, 0, 0, 1, 1, 0], dtype=bool)
    touching = np.array([0, 0, 0, 0, 1, 1, 1, 0, 0, 1, 1, 1], dtype=bool)
    # onsets at 2 (detected at 4: 2 cycles) and 9 (at once: 0); releases at 6 (seen at 7: 1)
    # and 11 (never before the end: None)
    assert edge_latencies(contact, touching) == ([2, 0], [1, None])


def test_a_contact_from_cycle_0_is_an_onset_at_0_and_a_miss_is_none():
    assert edge_latencies([1, 1, 0, 0], [0, 0, 0, 0]) == ([None], [0])


def test_tally_pools_frames_and_latencies_over_runs():
    t = Tally()
    t.add([0, 1, 1, 1, 0, 0], [0, 0, 1, 1, 1, 0])  # tp 2, fp 1, fn 1, tn 2
    t.add([0, 0, 0, 0], [0, 1, 1, 0])  # a free run touched twice: fp 2, tn 2
    s = t.scores(0.015)
    assert (t.tp, t.fp, t.fn, t.tn) == (2, 3, 1, 4)
    assert s["precision"] == pytest.approx(2 / 5) and s["recall"] == pytest.approx(2 / 3)
    assert s["f1"] == pytest.approx(2 * 2 / (5 + 3))
    assert s["accuracy"] == pytest.approx(6 / 10)
    assert s["onset_latency_ms_median"] == pytest.approx(15.0)  # 1 cycle
    assert s["release_latency_ms_median"] == pytest.approx(15.0)
    assert (s["free_runs"], s["free_runs_touched"], s["false_touching_frames"]) == (1, 1, 3)


def test_scores_refuse_mismatched_or_non_boolean_flags():
    with pytest.raises(ValueError, match="touching: 2 flags for 3"):
        edge_latencies([0, 1, 0], [0, 1])
    with pytest.raises(ValueError, match="contact: expected a 1-D boolean"):
        Tally().add([0, 2], [0, 1])


# --------------------------------------------------------------------------- the plan


def test_the_plan_is_the_same_every_time():
    assert [(r.name, r.sets) for r in ds.plan("train")] == [
        (r.name, r.sets) for r in ds.plan("train")]


def _inside(value, intervals) -> bool:
    return any(lo <= value <= hi for lo, hi in intervals)


DRAWN_KEYS = {"depth_m": "tissue.depth", "stiffness_n_m": "tissue.stiffness",
              "press_force_n": "press_force_n", "speed_m_s": "speed_m_s",
              "noise_force_n": "sensor.noise_force_n",
              "abdomen_stiffness_n_m": "scenario.abdomen_stiffness",
              "prior_error_m": "estimator.prior_error", "angle_rad": "angle_rad"}


def test_held_out_runs_use_other_seeds_and_parameter_intervals_than_training():
    train, held = ds.plan("train"), ds.plan("heldout") + ds.plan("heldout_ff")
    assert {r.seed for r in train}.isdisjoint({r.seed for r in held})
    assert len({r.seed for r in held}) == len(held)
    assert {r.action for r in held} == set(ds.ACTIONS)
    for r in held:
        for field, value in r.drawn.items():
            key = DRAWN_KEYS[field]
            assert not _inside(value, ds.TRAIN[key]), f"{r.name}: {field} = {value}"
            assert _inside(value, ds.HELDOUT[key])
    for r in train:
        for field, value in r.drawn.items():
            assert _inside(value, ds.TRAIN[DRAWN_KEYS[field]]), f"{r.name}: {field}"


def test_every_planned_run_is_a_valid_scenario_without_the_detector_in_the_loop():
    for r in [r for split in ds.SPLITS for r in ds.plan(split)]:
        s = load_scenario(r.action, r.set_args())
        assert not s.warnings, (r.name, s.warnings)
        assert s.data["detector"]["enabled"] is False
        assert s.data["scenario"]["seed"] == r.seed
        if r.action == "free_motion":  # abdominal forces: no force loop but in heldout_ff
            assert s.data["controller"]["force_feedback"] is (r.split == "heldout_ff")
            assert s.data["tissue"]["enabled"] is False
        else:  # a fixed pivot at the true fulcrum: no estimator to gate (FIXED_PIVOT_NODES)
            assert s.data["tissue"]["depth"] == r.drawn["depth_m"]
            assert s.data["estimator"]["prior_error"] == 0.0
            assert s.data["controller"]["wait_for_estimate"] is False
            command = ds.launch_command(r, ds.Path("/d"))
            nodes = command[command.index("--nodes") + 1].split(",")
            assert "fulcrum_estimator" not in nodes and "tissue_detector" not in nodes
            assert command[command.index("--bag") + 1] == f"/d/{r.split}/{r.name}"


def test_list_prints_the_runs_and_help_explains_the_split(capsys):
    assert ds.main(["generate", "/nonexistent-dir", "--list"]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) == sum(len(ds.plan(split)) for split in ds.SPLITS)
    with pytest.raises(SystemExit):
        ds.main(["--help"])
    assert "held-out runs use other seeds AND parameter" in capsys.readouterr().out


def test_evaluate_without_bags_exits_2_naming_the_directory(tmp_path, capsys):
    assert ds.main(["evaluate", str(tmp_path), "--model", "config/tissue_hmm.yaml"]) == 2
    assert f"no bags under {tmp_path / 'heldout'}" in capsys.readouterr().err


def test_train_without_bags_exits_2(tmp_path, capsys):
    assert ds.main(["train", str(tmp_path), "-o", str(tmp_path / "m.yaml"), "--", "--k", "1"]) == 2
    assert f"no bags under {tmp_path / 'train'}" in capsys.readouterr().err


def test_the_gating_runs_differ_only_in_the_detector_and_move_arm_1_during_the_grasp(tmp_path):
    runs = ds.gating_runs(tmp_path, "grasp", [])
    assert list(runs) == ["gating_on", "gating_off"]
    for name, command in runs.items():
        sets = command[command.index("--set") + 1:]
        s = load_scenario("grasp", sets)
        assert s.data["detector"]["enabled"] is (name == "gating_on")
        moves = [a for a in s.data["actions"] if a["arm"] == 1]
        assert [a["label"] for a in moves] == ["arm 1 lateral during the grasp"]
        assert command[command.index("--bag") + 1] == str(tmp_path / name)
