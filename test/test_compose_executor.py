"""The composed launcher's executor choice (the lockstep benchmark compares rclpy's
EventsExecutor with the SingleThreadedExecutor): the same scenario completes on either, and an
unknown executor is refused naming the choices."""

import pytest

from spas_control.launch import run_scenario


def test_the_composed_run_completes_on_the_single_threaded_executor(tmp_path):
    result = run_scenario("exp4", ["scenario.seed=2"], duration=0.5, run_dir=tmp_path / "run",
                          quiet=True, executor="single")
    print(f"composed exp4 (0.5 s), SingleThreadedExecutor: {result.reason}; {result.timings()}")
    assert (result.exit_code, result.completed) == (0, True)
    assert 0.5 <= result.sim_time_s < 0.5 + 3 * 0.015


def test_an_unknown_executor_is_refused_naming_the_choices(tmp_path):
    with pytest.raises(ValueError, match="events, single"):
        run_scenario("exp4", duration=0.5, run_dir=tmp_path / "run", quiet=True,
                     executor="multi")
