"""spas-launch's live line: on a TTY one line below the output, rewritten in place ("\\r" +
erase to the end of the line) with the simulated time of the duration and the real-time
factor; off a TTY nothing of it (a pipe, a file, the tests' own captures see the same lines
as before). The TTY is a pty opened by the test."""

import io
import os
import re
import subprocess
import sys

from spas_control.launch.supervisor import CLEAR_LINE, Printer, progress_text


def _pty():
    """(master fd, the slave as a text stream) of a new pty, 120 columns."""
    import fcntl
    import struct
    import termios

    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    return master, os.fdopen(slave, "w")


def _read_all(master: int) -> str:
    out = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: every slave end is closed
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    return out.decode().replace("\r\n", "\n")  # the pty's own newline translation


def test_the_live_line_text_says_time_of_duration_speed_and_in_realtime_the_misses():
    assert progress_text(1.234, 3.5, 1.5, None, "lockstep") == \
        "t = 1.23 / 3.50 s simulated, 1.50x real time"
    assert progress_text(None, 6.0, None, None, "realtime") == \
        "t = - / 6.00 s simulated, - deadline misses"
    assert progress_text(2.0, 6.0, 0.99, 3, "realtime") == \
        "t = 2.00 / 6.00 s simulated, 0.99x real time, 3 deadline misses"


def test_on_a_tty_the_live_line_stays_below_the_lines_and_is_rewritten_in_place():
    master, slave = _pty()
    printer = Printer(slave, colour=False)
    assert printer.live
    printer.status("t = 1")
    printer.status("t = 1")  # the same text: not written again
    printer.line("sim_bridge", "hello")
    printer.status("t = 2")
    printer.end_status()
    printer.launch("done")
    slave.close()
    assert _read_all(master) == (f"{CLEAR_LINE}[launch] t = 1"
                                 f"{CLEAR_LINE}[sim_bridge] hello\n[launch] t = 1"
                                 f"{CLEAR_LINE}[launch] t = 2"
                                 f"{CLEAR_LINE}[launch] done\n")


def test_off_a_tty_there_is_no_live_line():
    out = io.StringIO()
    printer = Printer(out)
    assert not printer.live and not printer.colour
    printer.status("t = 1")
    printer.line("sim_bridge", "hello")
    printer.end_status()
    with printer.around_status():
        pass
    assert out.getvalue() == "[sim_bridge] hello\n"


def test_a_composed_run_on_a_tty_shows_the_live_line_with_the_node_logs_above_it(tmp_path):
    """In one process the nodes' rcutils log lines are written to fd 2 below Python: they pass
    through the printer (around_status), so none lands on the live line."""
    from spas_control.launch import run_scenario

    master, slave = _pty()
    saved = os.dup(2)
    os.dup2(slave.fileno(), 2)  # the nodes' log output goes to the same terminal, as in a shell
    try:
        result = run_scenario("exp4", duration=0.6, run_dir=tmp_path / "run", out=slave)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        slave.close()
    text = _read_all(master)
    assert result.exit_code == 0
    live = re.findall(r"\r\x1b\[K\x1b\[1m\[launch\]\x1b\[0m (t = [\d.]+ / 0\.60 s simulated"
                      r"[^\r\n\x1b]*)", text)
    assert live, text  # the first at the start of the run, then every PROGRESS_PERIOD_S
    # a node's log line while the live line is on: the live line erased first, redrawn after
    started = next(line for line in text.split("\n") if "[sim_bridge]: start" in line)
    assert CLEAR_LINE + "[INFO]" in started, repr(started)
    last = text.rstrip("\n").split("\n")[-1]
    assert last.endswith("scenario complete: the scenario ran to its end"), repr(last)


def test_the_process_layout_on_a_tty_shows_the_live_line(tmp_path):
    """(Off a TTY: test_launcher's runs, whose output has no carriage return.)"""
    master, slave = _pty()
    args = [sys.executable, "-m", "spas_control.launch.cli", "exp4", "--duration", "0.6"]
    proc = subprocess.Popen([*args, "--run-dir", str(tmp_path / "tty")], stdout=slave,
                            stderr=slave, stdin=subprocess.DEVNULL)
    slave.close()
    text = _read_all(master)
    assert proc.wait(timeout=120) == 0, text
    assert re.search(r"\r\x1b\[K\x1b\[1m\[launch\]\x1b\[0m t = [\d.-]+ / 0\.60 s simulated",
                     text), text
    assert "scenario complete: sim_bridge exited 0" in text.rstrip("\n").split("\n")[-1]
