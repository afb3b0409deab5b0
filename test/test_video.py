"""spas-analyze --video: the frames' times and the GIF's delays (real-time playback, checked by
hand), the refusals (exit 2, one line, before any work), and a GIF of a bag written here: three
scenes of /spas/markers (a red sphere moving along world y) with /clock and the overlay's
streams, whose frames show the sphere where the scene put it (and in the port's close-up only
while it is there), and the overlay's numbers."""

import numpy as np
import pytest
from PIL import Image

from spas_control.analysis import video
from spas_control.tools import analyze
from spas_msgs_py import topics
from spas_msgs_py.markers import Primitive, marker_array_to_cdr

MS = 1_000_000


def test_frames_are_sim_time_at_speed_over_fps_from_the_first_clock_sample():
    t = video.frame_times_ns(0, 3510 * MS, fps=15.0, speed=1.0)
    assert len(t) == 53 and t[1] == 66_666_667 and t[-1] == 3_466_666_667  # 52/15 s
    assert len(video.frame_times_ns(0, 3510 * MS, fps=15.0, speed=2.0)) == 27  # 26·2/15 s
    assert video.frame_times_ns(100 * MS, 100 * MS, 15.0, 1.0).tolist() == [100 * MS]


def test_gif_delays_sit_on_the_10_ms_grid_and_add_up_to_real_time():
    delays = video.gif_delays_ms(15, fps=15.0)  # 15 frames of 1/15 s: one second
    assert set(delays) == {60, 70} and sum(delays) == 1000
    assert video.gif_delays_ms(4, fps=20.0) == [50, 50, 50, 50]


def _bag(path):
    """/clock every 15 ms for 0.3 s; a scene at 0, 0.1 and 0.2 s with a 20 mm red sphere at
    y = 0, 0.2, 0.4 m (and a grey 0.5 m cube that fixes the drawing's extent); arm 1's true
    abdominal force (3, 4, 0) N and sensed (0, 0, 2) N; the true fulcrum at the origin and the
    estimate 5 mm off it along y."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types

    def header(t):
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=0, nanosec=t), frame_id="world")

    def vec(x, y, z):
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    cov = np.zeros(36)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {name: w.add_connection(name, kind, typestore=store) for name, kind in (
            (topics.CLOCK, topics.CLOCK_TYPE), (topics.MARKERS, topics.MARKER_ARRAY_TYPE),
            (topics.sim_abdominal_force(1), topics.VECTOR_TYPE),
            (topics.wrench(1), topics.WRENCH_TYPE), (topics.SIM_FULCRUM, topics.POINT_TYPE),
            (topics.FULCRUM_ESTIMATE, topics.POSE_COVARIANCE_TYPE))}

        def put(name, t, msg):
            kind = conns[name].msgtype
            w.write(conns[name], t, bytes(store.serialize_cdr(msg, kind)))

        for k in range(21):
            t = k * 15 * MS
            put(topics.CLOCK, t, T[topics.CLOCK_TYPE](clock=header(t).stamp))
            put(topics.sim_abdominal_force(1), t, T[topics.VECTOR_TYPE](
                header=header(t), vector=vec(3.0, 4.0, 0.0)))
            put(topics.wrench(1), t, T[topics.WRENCH_TYPE](header=header(t), wrench=T[
                "geometry_msgs/msg/Wrench"](force=vec(0.0, 0.0, 2.0), torque=vec(0, 0, 0))))
            put(topics.SIM_FULCRUM, t, T[topics.POINT_TYPE](
                header=header(t), point=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0)))
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.0, y=0.005, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            put(topics.FULCRUM_ESTIMATE, t, T[topics.POSE_COVARIANCE_TYPE](
                header=header(t), pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=pose, covariance=cov)))
        for k, y in enumerate((0.0, 0.2, 0.4)):
            t = k * 100 * MS
            scene = [Primitive("sphere", "ball", 0, np.array([0.0, y, 0.0]),
                               scale=np.full(3, 0.02), rgba=np.array([1.0, 0.0, 0.0, 1.0])),
                     Primitive("cube", "extent", 0, np.array([0.0, 0.2, 0.0]),
                               scale=np.full(3, 0.5), rgba=np.array([0.5, 0.5, 0.5, 0.2]))]
            w.write(conns[topics.MARKERS], t, marker_array_to_cdr(scene, t, 0.5))
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return _bag(tmp_path_factory.mktemp("video") / "bag")


def test_a_gif_of_the_markers_plays_in_real_time_with_the_overlay(bag, tmp_path):
    out = tmp_path / "run.gif"
    assert analyze.main([str(bag), "--video", str(out), "--fps", "10",
                         "--video-size", "320x180"]) == 0
    gif = Image.open(out)
    assert (gif.n_frames, gif.size) == (4, (320, 180))  # 0, 0.1, 0.2, 0.3 s
    split = int(0.58 * 320)  # the whole scene left of it, the port (50 mm about 0) right
    delays, left, right = [], [], []
    for k in range(gif.n_frames):
        gif.seek(k)
        delays.append(gif.info["duration"])
        rgb = np.asarray(gif.convert("RGB")).astype(int)
        red = (rgb[..., 0] > 200) & (rgb[..., 1] < 60) & (rgb[..., 2] < 60)
        cols = np.nonzero(red)[1]
        left.append(cols[cols < split].mean() if (cols < split).any() else None)
        right.append(int((cols >= split).sum()))
    assert delays == [100, 100, 100, 100]
    # the whole scene: the sphere moves one way as y grows, and stays after the last scene
    assert None not in left
    steps = np.diff(left)
    assert abs(steps[0]) > 5 and abs(steps[1]) > 5 and np.sign(steps[0]) == np.sign(steps[1])
    assert abs(steps[2]) < 1.0
    # the port close up: the sphere at y = 0 only (0.2 and 0.4 m are outside it: clipped)
    assert right[0] > 20 and right[1:] == [0, 0, 0]
    lines = video.Overlay(_read(bag)).lines(150 * MS, 0, 300 * MS, 1.0)
    assert lines[1] == "arm1 |F| true 5.00 N  sensed 2.00 N"
    assert lines[2] == "tissue (said/true) arm1 off"  # no detector, no truth in the bag
    assert lines[3] == "fulcrum error 5.0 mm (fused estimate)"


def _read(path):
    from spas_control.analysis.bag import read_bag

    return read_bag(path)


@pytest.mark.parametrize("args, says", [
    (["--video", "x.avi"], "--video x.avi: the name must end in .gif or .mp4"),
    (["--video", "x.gif", "--speed", "0"], "--speed 0: expected 0.05 to 20"),
    (["--video", "x.gif", "--fps", "100"], "--fps 100: expected 1 to 60"),
])
def test_bad_video_requests_are_refused_with_exit_2_naming_the_value(bag, tmp_path, capsys,
                                                                      args, says, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert analyze.main([str(bag), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and says in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_mp4_without_ffmpeg_names_the_fix_and_a_bag_without_markers_the_flag(
        bag, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(video.shutil, "which", lambda name: None)
    assert analyze.main([str(bag), "--video", str(tmp_path / "x.mp4")]) == 2
    assert "mp4 needs ffmpeg on PATH" in capsys.readouterr().err
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    plain = tmp_path / "plain"
    with Writer(plain, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(topics.CLOCK, topics.CLOCK_TYPE, typestore=store)
        w.write(conn, 0, bytes(store.serialize_cdr(store.types[topics.CLOCK_TYPE](
            clock=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)),
            topics.CLOCK_TYPE)))
    assert analyze.main([str(plain), "--video", str(tmp_path / "x.gif")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # refused before the report
    assert "no /spas/markers messages to draw" in captured.err
    assert "--set visualizer.enabled=true" in captured.err
    assert not (tmp_path / "x.gif").exists()
