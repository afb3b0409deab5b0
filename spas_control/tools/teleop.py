"""spas-teleop: a virtual haptic master for the teleoperation node (simulation and tests).

In: a stylus script (`--script FILE.yaml`) or the keyboard (`--keyboard`), /clock (one sample
per simulated cycle), /masterN/force_command and /armN/trajectory/reference (shown live). Out:
what a haptic-device driver publishes — /masterN/pose (PoseStamped, frame masterN_base, m),
/masterN/buttons (Joy, the clutch, stamped) and /masterN/clutch (Bool). The command line, the
script keys, the keys of --keyboard and the frames are in `HELP` (the --help text);
docs/teleoperation.md shows a run.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Joy

from spas_control.geometry import rot_z, transform
from spas_msgs_py import cdr, convert, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_msgs_py.paths import config_path
from spas_node.runtime import ConfigError, ParamSpec, declare_all

HELP = """spas-teleop: a virtual haptic master for the teleoperation node (simulation and tests).

It publishes what a haptic-device driver would: the stylus pose on /masterN/pose
(geometry_msgs/PoseStamped, frame masterN_base), the clutch on /masterN/buttons
(sensor_msgs/Joy, buttons[0] = 1 while closed, stamped) and on /masterN/clutch (std_msgs/Bool),
and it reads /masterN/force_command (the feedback force) and /armN/trajectory/reference (the
tip's depth beyond the fulcrum).

Units and frames: positions in m, roll in rad, time in s. The stylus moves in the device's
base frame masterN_base; the teleoperation node rotates it into the world with its parameter
device_to_world_rpy_rad (identity: device x, y, z = world x, y, z; world z is up) and scales it
by motion_scale (0.3: 10 mm of stylus = 3 mm of tip). Only displacements count: where the
stylus is when the clutch closes is where the tip is.

Timing (--clock sim, the default): one sample per /clock message, stamped with it, so that in
lockstep the node gets the master's sample of every cycle (deterministic: the same script gives
the same bag). --clock wall: a timer at --rate-hz, stamped with the wall clock (a run without a
simulator).

  --script FILE.yaml   play a timed stylus trajectory; keys: master (N, default 2), frame_id,
                       waypoints: [{time: s, position: [x, y, z] m, clutch: bool, roll: rad}]
                       (positions and roll linear between waypoints; the clutch switches at
                       a waypoint's time; before the first and after the last: held). Example:
                       config/teleop/palpate_master.yaml.
  --keyboard           terminal teleop (plain terminal, works over SSH): a/d -x/+x, s/w -y/+y,
                       f/r -z/+z (down/up), q/e roll -/+, space toggles the clutch, [ ] halve
                       or double the step (default 2 mm, 0.05 rad), x or Ctrl-C quits. One line
                       shows the clutch, the stylus, a live bar of the feedback force and the
                       tip depth.

Exit codes: 0 done, 2 a bad script (naming the key) or --keyboard without a terminal.
"""

DEFAULT_MASTER = 2
KEY_AXES = {"a": (0, -1), "d": (0, 1), "s": (1, -1), "w": (1, 1), "f": (2, -1), "r": (2, 1)}
BAR_WIDTH = 30


class ScriptError(ValueError):
    """A script that cannot be played; the message names the key."""


@dataclass(frozen=True)
class Waypoint:
    time_s: float
    position_m: np.ndarray
    clutch: bool
    roll_rad: float


@dataclass(frozen=True)
class MasterScript:
    """A timed stylus trajectory (module docstring)."""

    master: int
    frame_id: str
    waypoints: tuple

    def sample(self, t_s: float) -> tuple[np.ndarray, float, bool]:
        """(stylus position m, roll rad, clutch) at time t_s."""
        wps = self.waypoints
        if t_s <= wps[0].time_s:
            w = wps[0]
            return w.position_m.copy(), w.roll_rad, w.clutch
        for a, b in zip(wps, wps[1:]):
            if t_s < b.time_s:
                s = (t_s - a.time_s) / (b.time_s - a.time_s)
                return (a.position_m + s * (b.position_m - a.position_m),
                        a.roll_rad + s * (b.roll_rad - a.roll_rad), a.clutch)
        w = wps[-1]
        return w.position_m.copy(), w.roll_rad, w.clutch

    @property
    def end_s(self) -> float:
        return self.waypoints[-1].time_s


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScriptError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def parse_script(data, source: str = "script") -> MasterScript:
    """A MasterScript from the YAML's mapping; ScriptError naming the key on any problem."""
    if not isinstance(data, dict):
        raise ScriptError(f"{source}: expected a mapping with keys master, frame_id, waypoints")
    unknown = set(data) - {"master", "frame_id", "waypoints"}
    if unknown:
        raise ScriptError(f"{source}: unknown key(s) {sorted(unknown)} (allowed: master, "
                          f"frame_id, waypoints)")
    master = data.get("master", DEFAULT_MASTER)
    if isinstance(master, bool) or not isinstance(master, int) or not 1 <= master <= 64:
        raise ScriptError(f"{source}: master: expected an integer 1..64, got {master!r}")
    frame_id = data.get("frame_id", f"master{master}_base")
    if not isinstance(frame_id, str) or not frame_id:
        raise ScriptError(f"{source}: frame_id: expected a non-empty string, got {frame_id!r}")
    raw = data.get("waypoints")
    if not isinstance(raw, list) or not raw:
        raise ScriptError(f"{source}: waypoints: expected a non-empty list")
    waypoints, last = [], -math.inf
    for i, w in enumerate(raw):
        where = f"{source}: waypoints[{i}]"
        if not isinstance(w, dict):
            raise ScriptError(f"{where}: expected a mapping {{time, position, clutch, roll}}")
        extra = set(w) - {"time", "position", "clutch", "roll"}
        if extra:
            raise ScriptError(f"{where}: unknown key(s) {sorted(extra)}")
        for key in ("time", "position", "clutch"):
            if key not in w:
                raise ScriptError(f"{where}.{key}: missing")
        t = _number(w["time"], f"{where}.time")
        if t <= last:
            raise ScriptError(f"{where}.time: {t} s is not after the previous waypoint's")
        pos = w["position"]
        if not isinstance(pos, list) or len(pos) != 3:
            raise ScriptError(f"{where}.position: expected [x, y, z] in m, got {pos!r}")
        position = np.array([_number(v, f"{where}.position") for v in pos])
        if not isinstance(w["clutch"], bool):
            raise ScriptError(f"{where}.clutch: expected true or false, got {w['clutch']!r}")
        roll = _number(w.get("roll", 0.0), f"{where}.roll")
        waypoints.append(Waypoint(t, position, w["clutch"], roll))
        last = t
    return MasterScript(master, frame_id, tuple(waypoints))


def load_script(path) -> MasterScript:
    import yaml

    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ScriptError(f"{path}: cannot read ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise ScriptError(f"{path}: malformed YAML ({exc})") from exc
    return parse_script(data, str(path))


class KeyboardState:
    """The stylus of --keyboard: position (m), roll (rad), clutch; `key` applies one key."""

    def __init__(self, step_m: float = 0.002, step_rad: float = 0.05):
        self.position_m = np.zeros(3)
        self.roll_rad = 0.0
        self.clutch = False
        self.step_m, self.step_rad = step_m, step_rad

    def key(self, ch: str) -> bool:
        """Apply one key; False to quit."""
        if ch in ("x", "\x03", "\x04"):
            return False
        if ch in KEY_AXES:
            axis, sign = KEY_AXES[ch]
            self.position_m[axis] += sign * self.step_m
        elif ch in ("q", "e"):
            self.roll_rad += (-1 if ch == "q" else 1) * self.step_rad
        elif ch == " ":
            self.clutch = not self.clutch
        elif ch in ("[", "]"):
            factor = 0.5 if ch == "[" else 2.0
            self.step_m = min(0.008, max(0.00025, self.step_m * factor))  # < the 10 mm jump
            self.step_rad = min(0.2, max(0.005, self.step_rad * factor))
        return True

    def sample(self, t_s: float) -> tuple[np.ndarray, float, bool]:
        return self.position_m.copy(), self.roll_rad, self.clutch


def force_bar(force_n: float, full_n: float = 3.0, width: int = BAR_WIDTH) -> str:
    """`[#########.....]` of |F| against full_n (N)."""
    filled = 0 if not math.isfinite(force_n) else min(width, round(width * force_n / full_n))
    return "[" + "#" * filled + "." * (width - filled) + "]"


def status_line(state: KeyboardState, force_n: float | None, depth_m: float | None,
                full_n: float = 3.0) -> str:
    p = state.position_m * 1e3
    force = "  -- N" if force_n is None else f"{force_n:4.2f} N"
    depth = "--" if depth_m is None else f"{depth_m * 1e3:.1f}"
    return (f"clutch {'ON ' if state.clutch else 'off'} | stylus {p[0]:+6.1f} {p[1]:+6.1f} "
            f"{p[2]:+6.1f} mm roll {state.roll_rad:+.2f} | force "
            f"{force_bar(force_n or 0.0, full_n)} {force} | depth {depth} mm | step "
            f"{state.step_m * 1e3:g} mm")


PARAMS = (
    ParamSpec("script_file", "", "the master's script (YAML, as spas-teleop --script; a "
              "relative path not found from the working directory is taken under config/); "
              "empty: the caller drives it (--keyboard)"),
    ParamSpec("master", DEFAULT_MASTER, "index N of /masterN (a script's own `master` wins)",
              min=1, max=64),
    ParamSpec("arm", 0, "arm whose reference depth is shown; 0: the master's N", min=0, max=64),
    ParamSpec("frame_id", "", "the device's base frame id; empty: the script's, else "
              "masterN_base"),
    ParamSpec("mode", qos.LOCKSTEP_MODE, "QoS of the graph, as the bridge's mode",
              choices=qos.MODES),
    ParamSpec("clock", "sim", "sim: one sample per /clock, stamped with it; wall: a timer at "
              "rate_hz stamped with the node's clock", choices=("sim", "wall")),
    ParamSpec("rate_hz", 66.7, "clock wall: samples per second, Hz", min=1.0, max=2000.0),
)


def _script_path(name: str) -> Path:
    path = Path(name).expanduser()
    return path if path.is_absolute() or path.exists() else config_path(name)


class VirtualMaster(Node):
    """The virtual master's rclpy node (module docstring): publishes `source.sample(t)` per
    /clock (or per timer tick). `source`: a MasterScript or KeyboardState given by the caller;
    None: the script of the parameter `script_file` (so the launcher can compose it)."""

    def __init__(self, source=None, **kwargs):
        super().__init__("virtual_master", **kwargs)
        p = declare_all(self, PARAMS)
        if source is None:
            if not p["script_file"]:
                raise ConfigError("parameter 'script_file': empty, and no source given")
            try:
                source = load_script(_script_path(p["script_file"]))
            except ScriptError as exc:
                raise ConfigError(f"parameter 'script_file': {exc}") from exc
        self.source = source
        master = source.master if isinstance(source, MasterScript) else p["master"]
        self.frame_id = p["frame_id"] or (source.frame_id if isinstance(source, MasterScript)
                                          else f"master{master}_base")
        mode = p["mode"]
        sensor = qos.profile_for(topics.ROLE_SENSOR, mode)
        command = qos.profile_for(topics.ROLE_COMMAND, mode)
        self.pose_pub = self.create_publisher(message_class(topics.POSE_TYPE),
                                              topics.master_pose(master), sensor)
        self.joy_pub = self.create_publisher(Joy, topics.master_buttons(master), command)
        self.bool_pub = self.create_publisher(message_class(topics.BOOL_TYPE),
                                              topics.master_clutch(master), command)
        self.force_n: float | None = None
        self.depth_m: float | None = None
        self.published = 0
        self.last_stamp = -1
        self.create_subscription(message_class(topics.WRENCH_TYPE),
                                 topics.master_force_command(master), self.on_force, command)
        self.create_subscription(message_class(topics.POSE_TYPE),
                                 topics.trajectory_reference(p["arm"] or master),
                                 self.on_reference, sensor, raw=True)
        if p["clock"] == "sim":
            self.create_subscription(message_class(topics.CLOCK_TYPE), topics.CLOCK,
                                     self.on_clock, sensor, raw=True)
        else:
            self.create_timer(1.0 / p["rate_hz"], lambda: self.publish_at(
                self.get_clock().now().nanoseconds))

    def on_force(self, msg) -> None:
        f = msg.wrench.force
        self.force_n = math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)

    def on_reference(self, data) -> None:
        try:
            self.depth_m = float(np.linalg.norm(cdr.pose_stamped_from_cdr(data).pose[:3, 3]))
        except ValueError:
            pass

    def on_clock(self, data) -> None:
        try:
            self.publish_at(cdr.clock_from_cdr(data))
        except ValueError:
            pass

    def publish_at(self, stamp_ns: int) -> None:
        position, roll, clutched = self.source.sample(stamp_ns / 1e9)
        self.pose_pub.publish(cdr.pose_stamped_to_cdr(transform(rot_z(roll), position),
                                                      self.frame_id, stamp_ns))
        joy = Joy()
        joy.header.stamp = convert.stamp_to_msg(stamp_ns)
        joy.header.frame_id = self.frame_id
        joy.buttons = [int(clutched)]
        self.joy_pub.publish(joy)
        self.bool_pub.publish(convert.estop_to_msg(bool(clutched)))
        self.published += 1
        self.last_stamp = stamp_ns


def _start(source, args):
    """rclpy up and the VirtualMaster of `source` (a script or the keyboard); None, with the
    reason on stderr and rclpy down again, for a bad parameter (the caller exits 2)."""
    import rclpy

    rclpy.init()
    try:
        return VirtualMaster(source, parameter_overrides=_overrides(args))
    except ConfigError as exc:
        print(f"spas-teleop: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return None


def _stop(node) -> None:
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()


def _overrides(args) -> list:
    from rclpy.parameter import Parameter

    return [Parameter("master", value=args.master), Parameter("arm", value=args.arm or 0),
            Parameter("frame_id", value=args.frame_id), Parameter("mode", value=args.mode),
            Parameter("clock", value=args.clock), Parameter("rate_hz", value=args.rate_hz)]


def _run(node, stop_when, on_tick=None) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while rclpy.ok() and not stop_when():
        executor.spin_once(timeout_sec=0.02)
        if on_tick is not None and on_tick() is False:
            break


def _keyboard(args) -> int:
    import select
    import termios
    import tty

    if not sys.stdin.isatty():
        print("spas-teleop: --keyboard needs a terminal on stdin", file=sys.stderr)
        return 2
    state = KeyboardState()
    node = _start(state, args)
    if node is None:
        return 2
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    print(HELP.split("  --keyboard")[1].split("Exit codes")[0].strip(), file=sys.stderr)

    def tick():
        while select.select([sys.stdin], [], [], 0.0)[0]:
            if not state.key(sys.stdin.read(1)):
                return False
        sys.stderr.write("\r" + status_line(state, node.force_n, node.depth_m,
                                            args.full_scale_n) + "\x1b[K")
        sys.stderr.flush()
        return True

    try:
        tty.setcbreak(fd)
        _run(node, lambda: False, tick)
    except KeyboardInterrupt:
        pass
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        sys.stderr.write("\n")
        _stop(node)
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--ros-args"]:  # the launcher's /masterN/virtual_master (teleop.scripts):
        # its parameters (script_file, master, mode) from --params-file, run as every node is
        from spas_node.runtime import run_node

        return run_node(VirtualMaster, ["spas-teleop", *argv], name="virtual_master")
    p = argparse.ArgumentParser(prog="spas-teleop", description=HELP,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--script", metavar="FILE.yaml", help="play a timed stylus trajectory")
    what.add_argument("--keyboard", action="store_true", help="drive the stylus from the keys")
    p.add_argument("--master", type=int, default=DEFAULT_MASTER, metavar="N",
                   help="--keyboard: the master /masterN (default 2; a script says its own)")
    p.add_argument("--arm", type=int, default=None, metavar="N",
                   help="the arm whose tip depth is shown (default: the master's N)")
    p.add_argument("--frame-id", default="", help="the device's base frame id (default "
                   "masterN_base)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="QoS of the graph it joins, as the bridge's mode (default lockstep)")
    p.add_argument("--clock", choices=("sim", "wall"), default="sim",
                   help="sim: one sample per /clock, stamped with it (default); wall: a timer")
    p.add_argument("--rate-hz", type=float, default=66.7, help="--clock wall: samples per s")
    p.add_argument("--full-scale-n", type=float, default=3.0,
                   help="--keyboard: force of a full bar, N (default 3, the feedback's limit)")
    p.add_argument("--exit-after-s", type=float, default=None, metavar="S",
                   help="--script: exit once a sample at or after S (simulated) is published "
                   "(default: keep holding the last waypoint until stopped)")
    args = p.parse_args(argv)
    if args.keyboard:
        return _keyboard(args)
    try:
        script = load_script(args.script)
    except ScriptError as exc:
        print(f"spas-teleop: {exc}", file=sys.stderr)
        return 2
    node = _start(script, args)
    if node is None:
        return 2
    end_ns = None if args.exit_after_s is None else round(args.exit_after_s * 1e9)
    try:
        _run(node, lambda: end_ns is not None and node.last_stamp >= end_ns)
    except KeyboardInterrupt:
        pass
    finally:
        _stop(node)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
