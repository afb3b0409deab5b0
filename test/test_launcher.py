"""spas-launch as `ros2 launch` users expect it: a short scenario with every node in its own
process runs to its end and exits 0; Ctrl-C (SIGINT) mid-run stops every node on the first
signal (no SIGTERM needed) and leaves a finalised, readable bag; `kill -9` of one node makes the
launcher stop the others and exit non-zero naming it and its exit code; the composed run (one
process, `run_scenario`) completes the same scenario.

The launcher runs as a subprocess on the test session's ROS_DOMAIN_ID (test/conftest.py). Waits
are bounded guards against a hang, not timing assertions; the measured times are printed."""

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest


class Launcher:
    """`spas-launch ARGS` as a subprocess, its output collected line by line."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "spas_control.launch.cli", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.pump = threading.Thread(target=self._read, daemon=True)
        self.pump.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def text(self) -> str:
        return "\n".join(self.lines)

    def pids(self) -> dict[str, int]:
        return {m[1]: int(m[2]) for m in re.finditer(r"\[launch\] started (\S+) \(pid (\d+)\)",
                                                     self.text)}

    def wait_for(self, pattern: str, limit_s: float = 90.0) -> bool:
        end = time.monotonic() + limit_s  # a guard against a hang
        while time.monotonic() < end and self.proc.poll() is None:
            if re.search(pattern, self.text):
                return True
            time.sleep(0.05)
        return re.search(pattern, self.text) is not None

    def wait(self, limit_s: float = 90.0) -> int:
        code = self.proc.wait(timeout=limit_s)
        self.pump.join(timeout=5.0)
        return code

    def cleanup(self):
        """Leave no process behind, whatever the test did."""
        pids = self.pids()
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for pid in pids.values():
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def alive(self) -> list[str]:
        alive = []
        for label, pid in self.pids().items():
            try:
                os.kill(pid, 0)
                with open(f"/proc/{pid}/stat") as f:
                    if f.read().split(")")[-1].split()[0] != "Z":
                        alive.append(label)
            except (ProcessLookupError, FileNotFoundError):
                pass
        return alive


@pytest.fixture
def launcher():
    started = []

    def start(*args):
        started.append(Launcher(*args))
        return started[-1]

    yield start
    for run in started:
        run.cleanup()


def test_a_short_scenario_runs_every_node_in_its_own_process_and_exits_0(launcher, tmp_path):
    run_dir = tmp_path / "run"
    t0 = time.monotonic()
    run = launcher("exp4", "--layout", "isolated", "--duration", "1.0", "--run-dir", str(run_dir))
    code = run.wait(limit_s=120.0)
    wall = time.monotonic() - t0
    print("\n".join(line for line in run.lines if line.startswith("[launch]")))
    print(f"exit {code} after {wall:.1f} s wall")
    assert code == 0, run.text
    labels = set(run.pids())
    assert labels == {"sim_bridge", "fulcrum_estimator", "experiment", "safety_monitor"} | {
        f"arm{a}/{k}" for a in (1, 2) for k in ("wrench_compensator", "trajectory_generator",
                                                "force_position_controller")}
    # lockstep: the bridge ends the run once its last sample is answered
    assert "[launch] scenario complete: sim_bridge exited 0 at the end of the scenario" in run.text
    assert re.search(r"\[experiment\] .*scenario complete at t = 1\.0\d\d s", run.text)
    assert re.search(r"\[arm1/force_position_controller\] ", run.text)  # prefixed output
    assert run.alive() == []
    for label in labels:
        assert (run_dir / "params" / f"{label}.yaml").is_file()
        assert (run_dir / "logs" / f"{label}.log").is_file()
    assert (run_dir / "scenario.yaml").is_file()


def test_the_default_stack_layout_runs_the_bridge_apart_and_every_other_node_in_one_process(
        launcher, tmp_path):
    run_dir = tmp_path / "run"
    run = launcher("exp4", "--duration", "1.0", "--run-dir", str(run_dir), "--bag",
                   str(tmp_path / "bag"))
    code = run.wait(limit_s=120.0)
    print("\n".join(line for line in run.lines if line.startswith("[launch]")))
    assert code == 0, run.text
    assert set(run.pids()) == {"sim_bridge", "stack"}  # the recorder is in the stack
    assert "\r" not in run.text  # a pipe: no live line (test_launch_progress: a TTY)
    assert "[launch] scenario complete: sim_bridge exited 0 at the end of the scenario" \
        in run.text
    assert re.search(r"\[stack\] .*\[experiment\]: .*scenario complete at t = 1\.0\d\d s",
                     run.text)
    assert run.alive() == []
    for label in ("sim_bridge", "stack"):
        assert (run_dir / "logs" / f"{label}.log").is_file()
    assert len(list((run_dir / "params").rglob("*.yaml"))) == 11  # every node's, recorder's too
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


@pytest.mark.parametrize("layout", ["stack", "composed"])
def test_composing_layouts_refuse_kill_faults_with_exit_2(launcher, tmp_path, layout):
    run = launcher("exp4", "--layout", layout, "--set",
                   "faults=[{time: 1.0, kind: kill, node: arm1/force_position_controller}]",
                   "--run-dir", str(tmp_path / "run"))
    assert run.wait(limit_s=60.0) == 2
    assert ("kill and signal faults need one process per node (--layout isolated, not "
            f"--layout {layout})") in run.text
    assert "Traceback" not in run.text


def test_ctrl_c_mid_run_stops_every_node_and_finalises_the_bag(launcher, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"  # lockstep without controllers: the bridge re-sends sample 0
    run = launcher("exp4", "--layout", "isolated", "--nodes", "sim_bridge,recorder", "--duration",
                   "60", "--set", "sim.arm_count=1", "--bag", str(bag), "--run-dir",
                   str(tmp_path / "run"))
    assert run.wait_for(r"all \d+ nodes up and matched"), run.text
    assert run.wait_for(r"\[recorder\] .*recording"), run.text
    time.sleep(2.0)  # let it record two seconds: ~10 re-sent samples
    t0 = time.monotonic()
    run.proc.send_signal(signal.SIGINT)
    code = run.wait(limit_s=30.0)
    stop_s = time.monotonic() - t0
    print("\n".join(line for line in run.lines if line.startswith("[launch]")))
    print(f"SIGINT -> launcher exit {code} in {stop_s:.2f} s")
    assert code == 130
    assert "SIGTERM" not in run.text  # every node ended on the first signal, within its 5 s
    assert run.alive() == []
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections if c.msgcount}
        clock = [c for c in reader.connections if c.topic == "/clock"]
        stamps = [t for _, t, _ in reader.messages(connections=clock)]
    print(f"bag {bag}: {counts}; /clock stamps {sorted(set(stamps))}")
    assert len(stamps) >= 2 and set(stamps) == {0}  # sample 0, re-sent every 0.2 s
    assert counts["/arm1/joint_states"] == counts["/arm1/ft_sensor/wrench_raw"] == len(stamps)
    assert (bag / "scenario.yaml").is_file()


def test_kill_9_of_one_node_stops_the_others_and_names_it(launcher, tmp_path):
    run = launcher("exp4", "--layout", "isolated", "--nodes", "sim_bridge,wrench_compensator",
                   "--realtime",
                   "--duration", "60", "--set", "sim.arm_count=1", "--run-dir",
                   str(tmp_path / "run"))
    assert run.wait_for(r"all \d+ nodes up and matched"), run.text
    victim = run.pids()["arm1/wrench_compensator"]
    os.kill(victim, signal.SIGKILL)
    code = run.wait(limit_s=30.0)
    print("\n".join(line for line in run.lines if line.startswith("[launch]")))
    assert code == 1
    assert ("[launch] run ended: required node arm1/wrench_compensator exited with code -9 "
            "(SIGKILL)") in run.text
    assert run.alive() == []


def test_the_composed_run_completes_the_scenario_in_one_process(tmp_path):
    from spas_control.launch import run_scenario

    result = run_scenario("exp4", ["scenario.seed=2"], duration=1.0, run_dir=tmp_path / "run",
                          quiet=True)
    print(f"composed exp4 (1 s): exit {result.exit_code}, {result.reason}; {result.timings()}")
    assert (result.exit_code, result.completed) == (0, True)
    assert 1.0 <= result.sim_time_s < 1.0 + 3 * 0.015  # ends at the first sample >= 1 s
    assert set(result.nodes) >= {"sim_bridge", "experiment", "arm2/force_position_controller"}
    assert (tmp_path / "run" / "params" / "arm2" / "force_position_controller.yaml").is_file()


def test_four_arms_of_a_platform_file_of_ones_own_run_the_whole_graph(tmp_path, monkeypatch):
    """The nodes take the arm count as a parameter: with SPAS_PLATFORM naming a
    platform of four arms (spas_description.platform.write_turned_copies) and sim.arm_count 4, exp4
    starts every per-arm node four times and each arm follows its goal to the end."""
    from spas_control.analysis.bag import read_bag
    from spas_control.launch import run_scenario
    from spas_description.platform import PLATFORM_ENV, write_turned_copies

    monkeypatch.setenv(PLATFORM_ENV, str(write_turned_copies(tmp_path / "platform")))
    bag = tmp_path / "bag"
    result = run_scenario("exp4", ["sim.arm_count=4", "scenario.motion.start=0.1",
                                   "scenario.motion.angle=0.2",
                                   "scenario.motion.duration=0.6"], duration=1.0, bag=bag,
                          run_dir=tmp_path / "run", quiet=True)
    print(f"4 arms (1 s): exit {result.exit_code}, {result.reason}; {result.timings()}")
    assert (result.exit_code, result.completed) == (0, True)
    assert {f"arm{a}/{k}" for a in (1, 2, 3, 4) for k in (
        "wrench_compensator", "trajectory_generator", "force_position_controller")} \
        <= set(result.nodes)
    recorded = read_bag(bag)
    for arm in (1, 2, 3, 4):  # every arm turned about F: its joints moved
        q = recorded.get(f"/arm{arm}/joint_states").values["position"]
        print(f"arm{arm}: {len(q)} joint states, largest joint travel "
              f"{abs(q[-1] - q[0]).max():.3f} rad")
        assert abs(q[-1] - q[0]).max() > 0.05, arm


def test_a_node_that_ignores_sigint_gets_sigterm_then_one_that_ignores_both_sigkill(
        monkeypatch, tmp_path):
    """The launch escalation SIGINT -> (grace) SIGTERM -> (grace) SIGKILL, with the 5 s graces
    shortened to 0.3 s for the test."""
    import io

    from spas_control.launch import supervisor
    from spas_control.launch.node_params import NodeInstance

    monkeypatch.setattr(supervisor, "SIGINT_GRACE_S", 0.3)
    monkeypatch.setattr(supervisor, "SIGTERM_GRACE_S", 0.3)
    stubborn = ("import signal, sys, time\n"
                "for s in sys.argv[1:]: signal.signal(getattr(signal, s), signal.SIG_IGN)\n"
                "print('ready', flush=True)\ntime.sleep(60)\n")
    out = io.StringIO()
    printer = supervisor.Printer(out, colour=False)
    sup = supervisor.Supervisor.__new__(supervisor.Supervisor)
    sup.printer, sup.interrupts, sup.children = printer, 0, []
    for name, ignores in (("polite", []), ("deaf_to_sigint", ["SIGINT"]),
                          ("deaf", ["SIGINT", "SIGTERM"])):
        node = NodeInstance(name, "", None, {})
        sup.children.append(supervisor.Child(node.label, [node],
                                             [sys.executable, "-c", stubborn, *ignores],
                                             dict(os.environ), tmp_path / f"{name}.log",
                                             printer))
    end = time.monotonic() + 30.0  # a guard
    while out.getvalue().count("ready") < 3 and time.monotonic() < end:
        time.sleep(0.02)
    sup._stop_all()
    codes = {c.label: c.poll() for c in sup.children}
    print(out.getvalue(), codes)
    assert codes == {"polite": -signal.SIGINT, "deaf_to_sigint": -signal.SIGTERM,
                     "deaf": -signal.SIGKILL}
    assert "[launch] SIGTERM to deaf_to_sigint, deaf" in out.getvalue()
    assert "[launch] SIGKILL to deaf" in out.getvalue()


def test_bag_dir_is_the_given_dir_or_a_bag_named_after_the_run_inside_it(tmp_path):
    from spas_control.launch.schema import ScenarioError
    from spas_control.launch.supervisor import resolve_bag_dir

    runs = tmp_path / "runs"
    run_dir = runs / "exp4-20260101-120000"
    assert resolve_bag_dir(None, run_dir) is None
    assert resolve_bag_dir(tmp_path / "new_bag", run_dir) == tmp_path / "new_bag"
    runs.mkdir()
    assert resolve_bag_dir(runs, run_dir) == run_dir / "bag"  # --bag runs, default run dir
    assert resolve_bag_dir(tmp_path, run_dir) == tmp_path / "exp4-20260101-120000"
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(ScenarioError, match="is an existing bag"):
        resolve_bag_dir(tmp_path / "old", run_dir)


@pytest.mark.parametrize("layout", ["stack", "composed"])
def test_a_run_that_ends_in_a_protective_stop_says_so_last_and_exits_3(launcher, tmp_path,
                                                                       layout):
    # exp4's abdominal force passes 0.3 N during the rotation (0.825 s), long before the end
    run = launcher("exp4", "--layout", layout, "--duration", "1.2", "--set",
                   "safety.force_limit_n=0.3", "--run-dir", str(tmp_path / "run"))
    code = run.wait(limit_s=120.0)
    launch = [line for line in run.lines if line.startswith("[launch]")]
    print("\n".join(launch))
    assert code == 3, run.text
    assert re.match(r"\[launch\] run ended: the scenario ran to its end, but: PROTECTIVE STOP "
                    r"at 0\.\d{3} s: force_limit \(/arm\d/ft_sensor/wrench\)", launch[-1])
    assert re.match(r"\[launch\] loop: 80 cycles \(lockstep", launch[-2])  # 1.2 s / 15 ms


def test_ctrl_c_in_the_stack_layout_records_the_arms_brought_to_zero(launcher, tmp_path):
    """The recorder shares the stack's process: on a signal the stack stops its safety monitor
    and controllers first (their last zero commands), and the recorder, still running, gets the
    zeros the bridge applies before it closes the bag."""
    from spas_control.analysis.bag import read_bag

    run = launcher("exp4", "--realtime", "--duration", "10", "--set", "scenario.motion.start=0.5",
                   "--bag", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"))
    assert run.wait_for(r"all \d+ nodes up and matched"), run.text
    # the arms are rotating: wait for the generators to take the rotation goal (t = 0.5 s),
    # not a wall time (on a loaded machine the first samples come late), then let them turn
    assert run.wait_for(r"arm2.*accepted goal", limit_s=30.0), run.text
    time.sleep(1.0)
    run.proc.send_signal(signal.SIGINT)
    assert run.wait(limit_s=30.0) == 130, run.text
    bag = read_bag(tmp_path / "bag")
    for arm in (1, 2):
        applied = bag.topics[f"/sim/arm{arm}/applied_command"].values["velocity"]
        print(f"arm{arm}: max |qdot| applied {abs(applied).max():.3f} rad/s, last "
              f"{abs(applied[-1]).max():.3f}")
        assert abs(applied).max() > 0.01 and abs(applied[-1]).max() == 0.0


def test_the_run_processes_get_the_loopback_udp_profile_whoever_set_it_first(tmp_path):
    """The CLI puts config/fastdds.xml into its own environment before its first participant;
    the run's processes must still get it with SUBNET (the profile's loopback binding keeps the
    run on this machine), not LOCALHOST, under which rmw_fastrtps adds its shared-memory
    transport (whose port health check held publishes 312-333 ms)."""
    from spas_control.launch.supervisor import dds_environment, ros_environment
    from spas_msgs_py.paths import config_path

    ours = str(config_path("fastdds.xml"))
    for environ in ({}, {"FASTRTPS_DEFAULT_PROFILES_FILE": ours}):
        assert dds_environment(False, environ) == {
            "FASTRTPS_DEFAULT_PROFILES_FILE": ours, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert dds_environment(False, {"FASTRTPS_DEFAULT_PROFILES_FILE": "/x.xml"}) == {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}  # a profile of the user's own
    env = ros_environment(3, tmp_path, False, False)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == ours
