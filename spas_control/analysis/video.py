"""A recorded run as a video (`spas-analyze BAG --video OUT.gif|OUT.mp4`), on the CPU.

The scene is the visualizer's: the bag's `/spas/markers` (each message a whole scene, read back
by spas_msgs_py.markers) drawn with matplotlib's 3D axes (Agg) from a fixed orthographic camera,
the whole scene and, beside it, the port close up; with an overlay per frame: simulated
time, per arm |F| true (`/sim/armN/abdominal_force`) and sensed (|F_H| of
`/armN/ft_sensor/wrench`), the tissue state (`/armN/tissue/state`, with the truth of
`/sim/armN/tip_contact`), and the fused fulcrum estimate's error |`/fulcrum/estimate` −
`/sim/fulcrum`| in mm (metrics.estimate_error_series: the value held between samples).

Frame k shows simulated time t_0 + k·speed/fps (real-time playback at speed 1): the latest
scene recorded at or before it, each overlay value the latest sample at or before it.
GIF: Pillow, one palette for the whole video, frame delays on the GIF's 10 ms grid with the
rounding carried so that the total is exact; mp4: matplotlib's FFMpegWriter (needs ffmpeg).
Docs: docs/tools.md "spas-analyze --video".
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spas_control.analysis import metrics
from spas_msgs_py import topics
from spas_msgs_py.enums import STATE_ABBREVS
from spas_msgs_py.rotations import quaternion_to_rotation

DEFAULT_FPS = 15.0
DEFAULT_SIZE_PX = (640, 360)
DPI = 80
GIF_COLOURS = 64
LEGEND = (("fulcrum/true", "true fulcrum"), ("fulcrum/estimate", "estimate (3 sigma)"),
          ("arm1/abdominal_force", "F_H, sensed (arrow, N)"), ("arm1/tip", "tip: tissue state"))
"""Namespaces named in the legend, each in its marker's own colour (when the scene has it)."""
BACKGROUND = (0.19, 0.19, 0.19)  # RViz's: the visualizer's labels are white
FOREGROUND = "0.85"
PORT_HALF_M = 0.05
FORMATS = (".gif", ".mp4")
NS_PER_S = 1_000_000_000


class VideoError(ValueError):
    """A video that cannot be made (one line naming the cause and the fix)."""


@dataclass
class VideoSummary:
    path: Path
    frames: int
    fps: float
    speed: float
    sim_s: float
    wall_s: float
    bytes: int


def check_output(out, fps: float = DEFAULT_FPS, speed: float = 1.0, size=DEFAULT_SIZE_PX):
    """Refuse an unusable request before any work: the extension, the encoder, the numbers."""
    suffix = Path(out).suffix.lower()
    if suffix not in FORMATS:
        raise VideoError(f"--video {out}: the name must end in .gif or .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise VideoError(f"--video {out}: mp4 needs ffmpeg on PATH, which is not installed "
                         "(apt-get install ffmpeg), or write a .gif")
    if not 1.0 <= fps <= 60.0:
        raise VideoError(f"--fps {fps:g}: expected 1 to 60 frames per second")
    if not 0.05 <= speed <= 20.0:
        raise VideoError(f"--speed {speed:g}: expected 0.05 to 20 (x real time)")
    w, h = size
    if not (64 <= w <= 1920 and 64 <= h <= 1080):
        raise VideoError(f"--video-size {w}x{h}: expected 64x64 to 1920x1080 pixels")


def frame_times_ns(t_start_ns: int, t_end_ns: int, fps: float, speed: float) -> np.ndarray:
    """Simulated time of each frame: t_0 + k·speed/fps for every k with t ≤ t_end."""
    step = speed / fps * NS_PER_S
    n = int(np.floor((t_end_ns - t_start_ns) / step + 1e-9)) + 1
    return t_start_ns + np.round(np.arange(n) * step).astype(np.int64)


def gif_delays_ms(n: int, fps: float) -> list[int]:
    """Per-frame delays on the GIF's 10 ms grid whose running sum stays within 5 ms of k/fps."""
    edges = np.round(np.arange(n + 1) * 100.0 / fps).astype(int)  # centiseconds
    return [int(10 * d) for d in np.maximum(np.diff(edges), 2)]  # >= 20 ms: browsers' floor


# ---------------------------------------------------------------------------- the overlay


def _held(data, field_values, t_ns):
    """Latest value at or before t (None before the first)."""
    if data is None:
        return None
    i = int(np.searchsorted(data.stamp_ns, t_ns, side="right")) - 1
    return None if i < 0 else field_values[i]


class Overlay:
    """The text of each frame, from a bag.Bag (module docstring)."""

    def __init__(self, bag):
        self.bag = bag
        self.arms = bag.arms or [1]
        self.series = {}
        for a in self.arms:
            true = bag.get(topics.sim_abdominal_force(a))
            sensed = bag.get(topics.wrench(a))
            self.series[a] = {
                "true": (true, None if true is None else metrics.magnitudes(
                    true.values["vector"])),
                "sensed": (sensed, None if sensed is None else metrics.magnitudes(
                    sensed.values["wrench"])),
                "state": bag.get(topics.tissue_state(a)),
                "contact": bag.get(topics.sim_tip_contact(a)),
            }
        err = metrics.estimate_error_series(bag, None)
        self.error = None if err is None else err

    def lines(self, t_ns: int, t0_ns: int, t_end_ns: int, speed: float) -> list[str]:
        head = f"t = {(t_ns - t0_ns) / 1e9:5.2f} s / {(t_end_ns - t0_ns) / 1e9:.2f} s"
        name = self.bag.scenario_name
        out = [(f"{name}  " if name else "") + head + (f"  (x{speed:g})" if speed != 1 else "")]
        for a in self.arms:
            s = self.series[a]
            true, sensed = (_held(d, v, t_ns) for d, v in (s["true"], s["sensed"]))
            text = (f"arm{a} |F| true {_n(true)}  sensed {_n(sensed)}")
            out.append(text + "  " + self._tissue(s, t_ns))
        if self.error is not None:
            t, e = self.error
            i = int(np.searchsorted(t, t_ns, side="right")) - 1
            out.append("fulcrum error " + ("-" if i < 0 else f"{1e3 * e[i]:.1f} mm")
                       + " (fused estimate)")
        return out

    @staticmethod
    def _tissue(s, t_ns) -> str:
        state = s["state"]
        v = None if state is None else _held(state, state.values["velocity"], t_ns)
        said = "no detector" if state is None else (
            "-" if v is None else STATE_ABBREVS[int(np.argmax(v))])
        contact = s["contact"]
        c = None if contact is None else _held(contact, contact.values["position"], t_ns)
        truth = "" if c is None else (" (true: contact)" if c[0] > 0.5 else " (true: free)")
        return f"tissue {said}{truth}"


def _n(value) -> str:
    return "  -   " if value is None else f"{value:4.2f} N"


# ---------------------------------------------------------------------------- the scene


def scene_bounds(scenes) -> tuple[np.ndarray, float]:
    """(centre, half side) of a cube holding every marker's position and points over the run."""
    pts = [p.points for _t, prims in scenes for p in prims if len(p.points)]
    pts += [p.position[None] for _t, prims in scenes for p in prims if not len(p.points)]
    if not pts:
        return np.zeros(3), 0.5
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.05, 0.05)


@dataclass
class View:
    """A camera: the part of the figure it fills (left, bottom, width, height as fractions),
    the cube it looks at (centre, half side, m) and the viewing angles (deg, matplotlib's)."""

    rect: tuple[float, float, float, float]
    centre: np.ndarray
    half_m: float
    elev: float = 20.0
    azim: float = -160.0  # from beside the port: the arms either side, the shafts crossing
    title: str = ""


def default_views(scenes, port_m=None) -> list[View]:
    """The whole scene on the left, and on the right the port: a cube of 2·PORT_HALF_M about
    `port_m` (the true fulcrum at the start) when it is known."""
    centre, half = scene_bounds(scenes)
    if port_m is None:
        return [View((0.0, 0.0, 1.0, 1.0), centre, half)]
    return [View((0.0, 0.0, 0.58, 1.0), centre, half),
            View((0.58, 0.0, 0.42, 1.0), np.asarray(port_m, float), PORT_HALF_M,
                 title=f"the port, {2e3 * PORT_HALF_M:.0f} mm across")]


class SceneDrawer:
    """A matplotlib figure with a 3D axes per View (orthographic, fixed camera, everything
    outside the view's rectangle clipped); `draw(items)` replaces the previous frame's artists
    with the markers' (one artist per marker and view)."""

    def __init__(self, views, size_px=DEFAULT_SIZE_PX):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        w, h = size_px
        self.fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI, facecolor=BACKGROUND)
        FigureCanvasAgg(self.fig)
        self.axes, self.px_per_m = [], []
        for v in views:
            ax = self.fig.add_axes(v.rect, projection="3d", facecolor=BACKGROUND)
            ax.set_proj_type("ortho")
            ax.set_box_aspect((1, 1, 1), zoom=1.3)
            for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), v.centre):
                set_lim(c - v.half_m, c + v.half_m)
            ax.view_init(elev=v.elev, azim=v.azim)
            ax.set_axis_off()
            if v.title:
                self.fig.text(v.rect[0] + v.rect[2] / 2, 0.02, v.title, ha="center",
                              va="bottom", fontsize=8, color="0.6")
            self.axes.append(ax)
            # pixels per metre: the cube's side spans about the smaller side of the rectangle
            side_px = min(v.rect[2] * w, v.rect[3] * h)
            self.px_per_m.append(side_px * 1.3 / (2 * v.half_m * np.sqrt(2)))
        if len(views) > 1:
            for v in views[1:]:
                self.fig.add_artist(_separator(v.rect[0]))
        self.ax, self.scale = self.axes[0], self.px_per_m[0]
        self.views, self.legend = list(views), None
        self.artists: list = []
        self.text = self.fig.text(0.01, 0.99, "", ha="left", va="top", family="monospace",
                                  fontsize=8, zorder=10, color=FOREGROUND)
        self.skipped: set[int] = set()

    def _pt(self, width_m: float, lo=0.8, hi=14.0) -> float:
        """A width in m as a matplotlib line width (points) in the current view."""
        return float(np.clip(width_m * self.scale * 72.0 / DPI, lo, hi))

    def draw(self, items, overlay_lines=()) -> None:
        for a in self.artists:
            a.remove()
        self.artists = []
        items = list(items)
        for ax, scale in zip(self.axes, self.px_per_m):
            self.ax, self.scale = ax, scale
            for p in items:
                for artist in self._primitive(p):
                    artist.set_clip_box(ax.bbox)
                    artist.set_clip_on(True)
                    self.artists.append(artist)
        self.text.set_text("\n".join(overlay_lines))
        if self.legend is None:
            self._add_legend(items)

    def _add_legend(self, items) -> None:
        colours = {}
        for p in items:  # a namespace's first marker (an arrow's, not its label's)
            colours.setdefault(p.ns, np.clip(p.rgba[:3], 0, 1))
        x = self.views[-1].rect[0] + 0.01
        self.legend = [self.fig.text(x, 0.97 - 0.045 * i, f"\u25cf {label}", color=colours[ns],
                                     fontsize=8, va="top")
                       for i, (ns, label) in enumerate((ns, label) for ns, label in LEGEND
                                                       if ns in colours)]

    def _primitive(self, p) -> list:
        """Artists of one spas_msgs_py.markers.Primitive in the current view."""
        ax, c = self.ax, np.clip(p.rgba, 0, 1)
        if p.kind == "line_strip" and len(p.points) >= 2:
            return ax.plot(*p.points.T, color=c, lw=self._pt(p.scale[0]), solid_capstyle="round")
        if p.kind == "sphere_list" and len(p.points):
            d_pt = float(np.clip(p.scale[0] * self.scale, 2.0, 40.0)) * 72.0 / DPI
            return [ax.scatter(*p.points.T, s=d_pt ** 2, color=c[:3], alpha=c[3],
                               depthshade=False, edgecolors="none")]
        if p.kind == "cylinder":
            return self._cylinder(p, c)
        if p.kind == "sphere":
            return self._sphere(p, c)
        if p.kind == "cube":
            return self._cube(p, c)
        if p.kind == "arrow" and len(p.points) >= 2:
            return self._arrow(p, c)
        if p.kind == "text" and p.text:
            size = float(np.clip(p.scale[2] * self.scale * 72.0 / DPI, 7.0, 12.0))
            return [ax.text(*p.position, p.text, color=c[:3], fontsize=size, ha="left",
                            va="bottom")]
        self.skipped.add(p.kind)
        return []

    @staticmethod
    def _rotation(p) -> np.ndarray:
        return quaternion_to_rotation(*p.orientation)

    def _cylinder(self, p, c) -> list:
        R = self._rotation(p)
        axis = R[:, 2]
        d, length = max(p.scale[0], p.scale[1]), p.scale[2]
        if length < 0.5 * d:  # a disc (the port): its rim as a filled polygon
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            a = np.linspace(0, 2 * np.pi, 25)
            ring = (p.position + 0.5 * np.outer(np.cos(a), R[:, 0] * p.scale[0])
                    + 0.5 * np.outer(np.sin(a), R[:, 1] * p.scale[1]))
            return [self.ax.add_collection3d(Poly3DCollection(
                [ring], facecolors=[c], edgecolors=[np.r_[c[:3] * 0.6, 1.0]], linewidths=0.8))]
        ends = np.array([p.position - 0.5 * length * axis, p.position + 0.5 * length * axis])
        return self.ax.plot(*ends.T, color=c, lw=self._pt(d, lo=1.5), solid_capstyle="butt")

    def _sphere(self, p, c) -> list:
        r = 0.5 * p.scale
        if r.max() <= 1.25 * r.min():  # a sphere: a disc of its diameter
            d_pt = float(np.clip(2 * r.max() * self.scale, 3.0, 120.0)) * 72.0 / DPI
            return [self.ax.scatter(*p.position, s=d_pt ** 2, color=c[:3], alpha=c[3],
                                    depthshade=False, edgecolors="none")]
        # an ellipsoid (an estimate's uncertainty): its three principal ellipses
        a = np.linspace(0, 2 * np.pi, 33)
        out = []
        R = self._rotation(p)
        for i, j in ((0, 1), (1, 2), (0, 2)):
            ring = (p.position + np.outer(np.cos(a), R[:, i] * r[i])
                    + np.outer(np.sin(a), R[:, j] * r[j]))
            out += self.ax.plot(*ring.T, color=c[:3], alpha=max(c[3], 0.5), lw=0.9)
        return out

    def _cube(self, p, c) -> list:
        """A box (the tissue plate): its six faces."""
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        R, h = self._rotation(p), 0.5 * p.scale
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        corners = p.position + (signs * h) @ R.T
        faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4],
                 [1, 3, 7, 5]]
        return [self.ax.add_collection3d(Poly3DCollection(
            [corners[f] for f in faces], facecolors=[c], edgecolors="none"))]

    def _arrow(self, p, c) -> list:
        """points = start, end; scale = shaft diameter, head diameter, head length."""
        start, end = p.points[0], p.points[1]
        v = end - start
        length = float(np.linalg.norm(v))
        if not length > 0:
            return []
        ratio = float(np.clip(p.scale[2] / length, 0.1, 0.5))
        return [self.ax.quiver(*start, *v, color=c[:3], lw=self._pt(p.scale[0], lo=1.2, hi=4.0),
                               arrow_length_ratio=ratio)]

    def rgb(self) -> np.ndarray:
        """The rendered frame as (h, w, 3) uint8."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def _separator(x: float):
    from matplotlib.lines import Line2D

    return Line2D([x, x], [0.04, 0.96], color="0.4", lw=0.8)


# ---------------------------------------------------------------------------- the video


def marker_scenes(bag_path) -> list:
    """[(bag timestamp ns, [Primitive, ...])] of every `/spas/markers` message of the bag, in
    time order (each one the whole scene); VideoError if it has none."""
    from spas_control.analysis.bag import read_raw_messages
    from spas_msgs_py.markers import marker_array_from_cdr

    raw = read_raw_messages(bag_path, [topics.MARKERS])
    scenes = sorted(((t, marker_array_from_cdr(data).primitives)
                     for _topic, t, data in raw.messages), key=lambda item: item[0])
    if not scenes:
        raise VideoError(f"bag {bag_path}: no {topics.MARKERS} messages to draw: record the "
                         "run with the visualizer on (spas-launch SCENARIO --set "
                         "visualizer.enabled=true --bag DIR)")
    return scenes


def render_video(bag_path, out, *, fps: float = DEFAULT_FPS, speed: float = 1.0,
                 size_px=DEFAULT_SIZE_PX, scenario=None, progress=None,
                 scenes=None) -> VideoSummary:
    """Render the bag at `bag_path` to `out` (.gif or .mp4); module docstring. progress(k, n)
    is called after each frame; scenes: the bag's marker_scenes when already read. VideoError
    when it cannot (no markers, no encoder)."""
    from spas_control.analysis.bag import read_bag

    t_wall = time.monotonic()
    out = Path(out)
    check_output(out, fps, speed, size_px)
    scenes = marker_scenes(bag_path) if scenes is None else scenes
    wanted = [topics.CLOCK, topics.SIM_FULCRUM, topics.FULCRUM_ESTIMATE]
    for a in range(1, 9):
        wanted += [topics.sim_abdominal_force(a), topics.wrench(a), topics.tissue_state(a),
                   topics.sim_tip_contact(a)]
    bag = read_bag(bag_path, wanted, scenario=scenario)
    clock = bag.get(topics.CLOCK)
    t0, t1 = ((int(clock.stamp_ns[0]), int(clock.stamp_ns[-1])) if clock is not None
              else (scenes[0][0], scenes[-1][0]))
    times = frame_times_ns(t0, t1, fps, speed)
    overlay = Overlay(bag)
    fulcrum = bag.get(topics.SIM_FULCRUM)
    drawer = SceneDrawer(default_views(scenes, None if fulcrum is None
                                       else fulcrum.values["point"][0]), size_px)
    k = 0
    sink = _GifSink(out, fps) if out.suffix.lower() == ".gif" else _Mp4Sink(out, fps, drawer)
    for i, t in enumerate(times):
        while k + 1 < len(scenes) and scenes[k + 1][0] <= t:
            k += 1
        shown = scenes[k][1] if scenes[k][0] <= t else []
        drawer.draw(shown, overlay.lines(int(t), t0, t1, speed))
        sink.add(drawer)
        if progress is not None:
            progress(i + 1, len(times))
    sink.close()
    return VideoSummary(out, len(times), fps, speed, (t1 - t0) / 1e9,
                        time.monotonic() - t_wall, out.stat().st_size)


class _GifSink:
    def __init__(self, out: Path, fps: float):
        self.out, self.fps, self.frames = out, fps, []

    def add(self, drawer: SceneDrawer) -> None:
        self.frames.append(drawer.rgb())

    def close(self) -> None:
        from PIL import Image

        frames = [Image.fromarray(f) for f in self.frames]
        # one palette for every frame (no flicker, smaller deltas), from first, middle and last
        probe = np.concatenate([self.frames[0], self.frames[len(self.frames) // 2],
                                self.frames[-1]], axis=0)
        palette = Image.fromarray(probe).quantize(GIF_COLOURS, method=Image.Quantize.MEDIANCUT)
        quantized = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
        self.out.parent.mkdir(parents=True, exist_ok=True)
        quantized[0].save(self.out, save_all=True, append_images=quantized[1:], loop=0,
                          duration=gif_delays_ms(len(quantized), self.fps), optimize=False)


class _Mp4Sink:
    def __init__(self, out: Path, fps: float, drawer: SceneDrawer):
        from matplotlib.animation import FFMpegWriter

        out.parent.mkdir(parents=True, exist_ok=True)
        self.writer = FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        self.writer.setup(drawer.fig, str(out), dpi=DPI)

    def add(self, drawer: SceneDrawer) -> None:
        self.writer.grab_frame()

    def close(self) -> None:
        self.writer.finish()


__all__ = ["render_video", "marker_scenes", "check_output", "frame_times_ns", "gif_delays_ms",
           "scene_bounds", "Overlay", "SceneDrawer", "View", "default_views", "VideoError",
           "VideoSummary", "DEFAULT_FPS", "DEFAULT_SIZE_PX"]
