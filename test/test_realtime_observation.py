"""Observing a realtime run never stops it.

`spas-topic hz`, `echo` and `info` started in another shell (same ROS_DOMAIN_ID,
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, no Fast DDS profile: a user's shell) beside
`spas-launch exp4 --realtime` in the default layout: the run ends without a protective stop
(exit 0), and hz reports the rate (printed: 66.7 Hz at 15 ms when the machine keeps up; a
figure, not an assertion). Before the launcher kept
its processes off Fast DDS's shared-memory transport, each tool starting or exiting could hold
every publish of the bridge for ~330 ms and latch "silent (/clock)".
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

CYCLE_HZ = 1.0 / 0.015
TOPIC = "/arm1/ft_sensor/wrench"


class _Lines:
    """A subprocess whose stdout+stderr lines are collected by a thread."""

    def __init__(self, cmd: list[str], env: dict[str, str]):
        self.lines: list[str] = []
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pattern: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(re.search(pattern, line) for line in self.lines):
                return True
            if self.proc.poll() is not None:
                time.sleep(0.2)  # the pump's last lines
                return any(re.search(pattern, line) for line in self.lines)
            time.sleep(0.05)
        return False

    def finish(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                code = self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                code = self.proc.wait()
        self._thread.join(timeout=2)
        return code

    def text(self) -> str:
        return "\n".join(self.lines)


def _tool(*args: str) -> list[str]:
    return [sys.executable, "-m", "spas_control.tools.topic", *args]


@pytest.mark.slow
def test_hz_echo_info_beside_a_realtime_run(tmp_path: Path):
    domain_coordinator = pytest.importorskip("domain_coordinator")
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ)
        env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
        env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   PYTHONUNBUFFERED="1", ROS_LOG_DIR=str(tmp_path / "ros_log"))
        launch = _Lines([sys.executable, "-m", "spas_control.launch.cli", "exp4", "--realtime",
                         "--duration", "10", "--run-dir", str(tmp_path / "run")], env)
        tools: list[_Lines] = []
        try:
            assert launch.wait_for(r"all \d+ nodes up", timeout=90), launch.text()
            echo = _Lines(_tool("echo", TOPIC), env)
            info = _Lines(_tool("info", "--spin-time", "5", TOPIC), env)
            tools = [echo, info]
            assert info.finish(timeout=20) == 0, info.text()
            # one more participant come and gone
            info2 = _Lines(_tool("info", "--spin-time", "5", TOPIC), env)
            tools.append(info2)
            info2.finish(timeout=20)
            # the rate while observed (echo runs all along): hz starts once the tools that
            # come and go have gone; a participant's arrival costs the 2-core graph a sample or
            # two of a depth-1 realtime stream (the run must not stop for it: checked below)
            hz = _Lines(_tool("hz", TOPIC, "--duration", "4"), env)
            tools.append(hz)
            hz.finish(timeout=30)
            code = launch.finish(timeout=120)
        finally:
            for t in tools:
                if t.proc.poll() is None:
                    os.killpg(t.proc.pid, signal.SIGINT)
                t.finish(timeout=10)
            if launch.proc.poll() is None:
                launch.finish(timeout=1)
        out = launch.text()
        assert "PROTECTIVE STOP" not in out, out
        assert code == 0, out
        rates = [float(m) for m in re.findall(r"average rate: ([0-9.]+)", hz.text())]
        assert rates, hz.text()
        loop = [line for line in out.splitlines() if "[launch] loop:" in line]
        # The rate is a figure, not an assertion (performance lives in bench/): on these two
        # shared cores it is 66.1-66.8 Hz in most runs and lower when the machine is slow.
        print(f"\nhz {rates} (cycle rate {CYCLE_HZ:.2f} Hz); {loop}")
        # (the counts are the tool's graph at the moment it answered, whoever it had discovered)
        assert "Type: geometry_msgs/msg/WrenchStamped" in info.text(), info.text()
        assert re.search(r"force:", echo.text()), echo.text()[-2000:]
