"""No traceback for any bad input to any spas-* tool: each console script of setup.py, run as a
user runs it, with a corpus of bad inputs (a path that does not exist, a directory that is not
a bag, an empty file, a garbage file named .mcap, bad flag values) exits 1 or 2 with a short
message on stderr and no "Traceback". Nodes get bad `--ros-args` (a parameters file that does
not exist, an empty one, garbage, a value of the wrong type).

A known failure would be listed in `NOT_OURS` (marked xfail with what happens); it is empty.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

GUARD_S = 60.0  # a hang is a failure; not a timing claim
BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parent.parent


def _console_scripts() -> dict[str, str]:
    """name -> target of setup.py's console_scripts (NODES and TOOLS), read from its source."""
    import ast

    tree = ast.parse((ROOT / "setup.py").read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") in ("NODES",
                                                                                   "TOOLS"):
            out.update(ast.literal_eval(node.value))
    return out


SCRIPTS = _console_scripts()
TOOLS = sorted(n for n in SCRIPTS if n.startswith("spas-"))
NODES = sorted(n for n in SCRIPTS if not n.startswith("spas-"))
NODE_SAMPLE = [n for n in ("sim_bridge", "wrench_compensator", "recorder") if n in NODES]
"""Every node's main is `spas_node.runtime.run_node` (the bridge's too), which turns
rcl's and rclpy's refusals into one line and exit 2: a node from each package, and the recorder
(it opens a bag), stand for the rest."""


def _tiny_bag(path: Path) -> Path:
    """A valid bag of three /clock messages and no scenario: for bad flags beside a good bag."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    clock_type = "rosgraph_msgs/msg/Clock"
    Clock, Time = store.types[clock_type], store.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/clock", clock_type, typestore=store)
        for k in range(3):
            t = k * 15_000_000
            writer.write(conn, t, store.serialize_cdr(Clock(clock=Time(sec=0, nanosec=t)),
                                                      clock_type))
    return path


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("bad")
    not_a_bag = base / "not_a_bag"
    not_a_bag.mkdir()
    (not_a_bag / "notes.txt").write_text("no bag here\n")
    (base / "empty").write_bytes(b"")
    (base / "empty.mcap").write_bytes(b"")
    (base / "garbage.mcap").write_bytes(os.urandom(4096))
    (base / "garbage.yaml").write_text("{[: not yaml\n\t- x: ]\n")
    garbage_dir = base / "garbage_bag"
    garbage_dir.mkdir()
    (garbage_dir / "metadata.yaml").write_text("{[: not yaml\n")
    (garbage_dir / "garbage_bag.mcap").write_bytes(os.urandom(4096))
    return {"missing": base / "does" / "not" / "exist", "dir": not_a_bag,
            "bag": _tiny_bag(base / "tiny_bag"),
            "empty": base / "empty", "empty_mcap": base / "empty.mcap",
            "garbage_mcap": base / "garbage.mcap", "garbage_yaml": base / "garbage.yaml",
            "garbage_bag": garbage_dir, "out": base / "out"}


# (tool, case id, argv with {name} for corpus paths). Bag paths: every kind of bad path.
BAG_PATHS = ("missing", "dir", "empty", "empty_mcap", "garbage_mcap", "garbage_bag")
CASES = [
    *[("spas-analyze", p, ["{" + p + "}"]) for p in BAG_PATHS],
    ("spas-analyze", "verify_garbage", ["--verify-mcap", "{garbage_mcap}"]),
    ("spas-analyze", "scenario_garbage", ["{bag}", "--scenario", "{garbage_yaml}"]),
    ("spas-analyze", "scenario_dir", ["{bag}", "--scenario", "{dir}"]),
    ("spas-analyze", "scenario_missing", ["{bag}", "--scenario", "{missing}"]),
    ("spas-analyze", "scenario_empty", ["{bag}", "--scenario", "{empty}"]),
    ("spas-analyze", "hold_start_word", ["{bag}", "--hold-start", "soon"]),
    ("spas-analyze", "plots_onto_a_file", ["{bag}", "--plots", "{garbage_yaml}"]),
    ("spas-analyze", "out_onto_a_file", ["{bag}", "--out", "{garbage_yaml}"]),
    ("spas-analyze", "unknown_flag", ["{dir}", "--nope"]),
    *[("spas-replay", p, ["{" + p + "}", "--offline"]) for p in BAG_PATHS],
    *[("spas-replay", f"play_{p}", ["{" + p + "}", "--delay", "0"]) for p in BAG_PATHS],
    ("spas-replay", "rate_zero", ["{garbage_mcap}", "--rate", "0"]),
    ("spas-replay", "rate_word", ["{garbage_mcap}", "--rate", "fast"]),
    ("spas-replay", "set_no_equals", ["{bag}", "--offline", "--set", "estimator"]),
    ("spas-replay", "offline_no_scenario", ["{bag}", "--offline"]),
    ("spas-replay", "play_unknown_topic", ["{bag}", "--topics", "/nope", "--delay", "0"]),
    ("spas-replay", "set_without_offline", ["{bag}", "--set", "estimator.Q_m2=1"]),
    ("spas-topic", "no_verb", []),
    ("spas-topic", "bad_name", ["echo", "not a name!"]),
    ("spas-topic", "timeout_negative", ["echo", "/clock", "--timeout", "-1"]),
    ("spas-topic", "window_zero", ["hz", "/clock", "--window", "0"]),
    ("spas-topic", "unknown_type", ["pub", "--once", "/x", "no_pkg/msg/Nope", "{{}}"]),
    ("spas-topic", "values_not_yaml", ["pub", "--once", "/x", "std_msgs/msg/Float64",
                                       "{{data: [}}"]),
    ("spas-topic", "values_wrong_field", ["pub", "--once", "/x", "std_msgs/msg/Float64",
                                          "{{nope: 1}}"]),
    ("spas-topic", "spin_time_word", ["list", "--spin-time", "long"]),
    ("spas-tune-kalman", "rounds_word", ["--rounds", "many"]),
    ("spas-tune-kalman", "seeds_garbage", ["--train-seeds", "1-x"]),
    ("spas-tune-kalman", "output_dir", ["-o", "{dir}"]),
    ("spas-tune-kalman", "output_under_file", ["-o", "{garbage_yaml}/x.yaml"]),
    *[("spas-train-hmm", p, ["{" + p + "}", "-o", "{out}/model.yaml"]) for p in BAG_PATHS],
    ("spas-train-hmm", "no_output", ["{dir}"]),
    ("spas-launch", "missing", ["{missing}"]),
    ("spas-launch", "dir", ["{dir}"]),
    ("spas-launch", "empty", ["{empty}", "--check"]),
    ("spas-launch", "garbage_yaml", ["{garbage_yaml}", "--check"]),
    ("spas-launch", "duration_word", ["exp4", "--check", "--duration", "long"]),
    ("spas-launch", "set_no_equals", ["exp4", "--check", "--set", "scenario.seed"]),
    ("spas-launch", "set_unknown_key", ["exp4", "--check", "--set", "nope.key=1"]),
    ("spas-calibrate-ft", "from_samples_missing", ["--from-samples", "{missing}"]),
    ("spas-calibrate-ft", "from_samples_empty", ["--from-samples", "{empty}"]),
    ("spas-calibrate-ft", "from_samples_garbage", ["--from-samples", "{garbage_mcap}"]),
    ("spas-calibrate-ft", "arm_word", ["--arm", "left"]),
    ("spas-fault-matrix", "duration_word", ["--duration", "long"]),
    ("spas-fault-matrix", "output_file", ["-o", "{garbage_yaml}", "--only", "no_such_fault"]),
    ("spas-sweep", "missing", ["{missing}"]),
    ("spas-sweep", "garbage_yaml", ["{garbage_yaml}"]),
    ("spas-sweep", "empty", ["{empty}"]),
    ("spas-sweep", "workers_word", ["config/sweeps/exp4_seeds.yaml", "--workers", "many"]),
    ("spas-tune", "missing", ["{missing}"]),
    ("spas-tune", "garbage_yaml", ["{garbage_yaml}"]),
    ("spas-tune", "empty", ["{empty}"]),
    ("spas-estop", "no_verb", []),
    ("spas-estop", "bad_verb", ["explode"]),
    ("spas-estop", "timeout_word", ["status", "--timeout", "soon"]),
    ("spas-tissue-dataset", "no_verb", []),
    ("spas-tissue-dataset", "train_missing", ["train", "{missing}"]),
    ("spas-tissue-dataset", "evaluate_dir", ["evaluate", "{dir}"]),
    ("spas-tissue-dataset", "cv_empty", ["cv", "{empty}"]),
    ("spas-teleop", "no_source", []),
    *[("spas-teleop", f"script_{p}", ["--script", "{" + p + "}"])
      for p in ("missing", "dir", "empty", "garbage_yaml")],
    ("spas-teleop", "keyboard_without_a_terminal", ["--keyboard"]),
    ("spas-teleop", "rate_word", ["--keyboard", "--clock", "wall", "--rate-hz", "fast"]),
]
NODE_CASES = [  # (an empty parameters file is no error: most nodes then run on defaults)
    ("params_missing", ["--ros-args", "--params-file", "{missing}"]),
    ("params_garbage", ["--ros-args", "--params-file", "{garbage_yaml}"]),
    ("use_sim_time_word", ["--ros-args", "-p", "use_sim_time:=sometimes"]),
]
#: Known failures in tools not maintained with this test: (script, case) -> what happens.
NOT_OURS: dict[tuple[str, str], str] = {}


def _run(script: str, argv: list[str], corpus: dict[str, Path],
         guard_s: float = GUARD_S) -> subprocess.CompletedProcess:
    args = [a.format(**{k: str(v) for k, v in corpus.items()}) for a in argv]
    exe = BIN / script
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-c",
                                          f"import sys; from {SCRIPTS[script].split(':')[0]} "
                                          f"import {SCRIPTS[script].split(':')[1]} as m; "
                                          "sys.exit(m())"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        return subprocess.run(cmd + args, capture_output=True, text=True, timeout=guard_s,
                              env=env, cwd=corpus["dir"].parent)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{script} {' '.join(args)}: still running after {guard_s:g} s "
                    f"(stderr so far: {exc.stderr!r:.300})")


def _message_lines(stderr: str) -> list[str]:
    """stderr without argparse's usage block (its `usage:` line and their indented
    continuations): what the user has to read."""
    lines, in_usage = [], False
    for line in stderr.splitlines():
        if line.startswith("usage:"):
            in_usage = True
            continue
        if in_usage and (line.startswith(" ") or not line.strip()):
            continue
        in_usage = False
        if line.strip():
            lines.append(line)
    return lines


def _check(script: str, case: str, out: subprocess.CompletedProcess) -> None:
    text = out.stdout + out.stderr
    shown = f"{script} [{case}] exit {out.returncode}; stderr:\n{out.stderr[-1500:]}"
    assert "Traceback" not in text, shown
    assert out.returncode in (1, 2), shown
    lines = _message_lines(out.stderr)
    assert 1 <= len(lines) <= 3, shown


def _params(cases, scripts):
    out = []
    for script, case, argv in cases:
        if script not in scripts:
            continue
        marks = ()
        if (script, case) in NOT_OURS:
            marks = pytest.mark.xfail(reason=NOT_OURS[(script, case)], strict=False)
        out.append(pytest.param(script, case, argv, id=f"{script}-{case}", marks=marks))
    return out


def test_every_tool_of_setup_py_has_cases():
    assert set(TOOLS) <= {c[0] for c in CASES}, set(TOOLS) - {c[0] for c in CASES}


@pytest.fixture(scope="module")
def tool_runs(corpus) -> dict:
    """Every tool case run once, three at a time: each is a fresh interpreter that mostly
    imports, so on two cores they overlap well (the module took ~45 s one at a time)."""
    from concurrent.futures import ThreadPoolExecutor

    cases = [(script, case, argv) for script, case, argv in CASES if script in TOOLS]
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {(script, case): pool.submit(_run, script, argv, corpus)
                   for script, case, argv in cases}
    return {key: f.result() for key, f in futures.items()}


@pytest.mark.parametrize(("script", "case", "argv"), _params(CASES, TOOLS))
def test_a_bad_input_is_one_short_message_and_exit_1_or_2(script, case, argv, tool_runs):
    _check(script, case, tool_runs[(script, case)])


@pytest.mark.parametrize(("script", "case", "argv"), [
    pytest.param(n, c, a, id=f"{n}-{c}") for n in NODE_SAMPLE for c, a in NODE_CASES])
def test_a_node_given_bad_ros_args_exits_without_a_traceback(script, case, argv, corpus):
    _check(script, case, _run(script, argv, corpus, guard_s=20.0))


def test_spas_tune_kalman_never_writes_a_tracked_file_by_default(tmp_path):
    from spas_control.tools import tune_kalman

    assert tune_kalman.build_parser().parse_args([]).output is None
    default = tune_kalman.default_output(0.0)
    assert default.parts[0] == "runs" and default.name.startswith("kalman_tuning-")
    assert tune_kalman.check_output(tmp_path / "new" / "t.yaml") is None
    assert "is a directory" in tune_kalman.check_output(tmp_path)
