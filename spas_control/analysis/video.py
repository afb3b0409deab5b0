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
FOREGROUND_RGB = (217, 217, 217)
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
        tissue = []
        for a in self.arms:
            s = self.series[a]
            true, sensed = (_held(d, v, t_ns) for d, v in (s["true"], s["sensed"]))
            out.append(f"arm{a} |F| true {_n(true)}  sensed {_n(sensed)}")
            tissue.append(f"arm{a} {self._tissue(s, t_ns)}")
        out.append("tissue (said/true) " + ", ".join(tissue))
        if self.error is not None:
            t, e = self.error
            i = int(np.searchsorted(t, t_ns, side="right")) - 1
            out.append("fulcrum error " + ("-" if i < 0 else f"{1e3 * e[i]:.1f} mm")
                       + " (fused estimate)")
        return out

    @staticmethod
    def _tissue(s, t_ns) -> str:
        """"NT/free": the detector's Table I state (- before its first, "off" without one) and
        the simulator's truth (contact/free; omitted without it)."""
        state = s["state"]
        v = None if state is None else _held(state, state.values["velocity"], t_ns)
        said = "off" if state is None else ("-" if v is None else STATE_ABBREVS[int(np.argmax(v))])
        contact = s["contact"]
        c = None if contact is None else _held(contact, contact.values["position"], t_ns)
        return said + ("" if c is None else "/contact" if c[0] > 0.5 else "/free")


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
            self.axes.append(ax)
            # pixels per metre: the cube's side spans about the smaller side of the rectangle
            side_px = min(v.rect[2] * w, v.rect[3] * h)
            self.px_per_m.append(side_px * 1.3 / (2 * v.half_m * np.sqrt(2)))
        if len(views) > 1:
            for v in views[1:]:
                self.fig.add_artist(_separator(v.rect[0]))
        self.ax, self.scale = self.axes[0], self.px_per_m[0]
        self.views, self.size_px = list(views), (w, h)
        self.legend: list = []  # [(text, rgb)] of the port panel
        self.artists: list = []
        self.labels: list = []  # (axes, xyz, text, rgb, height px) of this frame's text markers
        self.overlay: list[str] = []
        self.fonts = _fonts()
        self.skipped: set[str] = set()

    def _pt(self, width_m: float, lo=0.8, hi=14.0) -> float:
        """A width in m as a matplotlib line width (points) in the current view."""
        return float(np.clip(width_m * self.scale * 72.0 / DPI, lo, hi))

    def draw(self, items, overlay_lines=()) -> None:
        for a in self.artists:
            a.remove()
        self.artists, self.labels = [], []
        items = list(items)
        for ax, scale in zip(self.axes, self.px_per_m):
            self.ax, self.scale = ax, scale
            for p in items:
                for artist in self._primitive(p):
                    artist.set_clip_box(ax.bbox)
                    artist.set_clip_on(True)
                    self.artists.append(artist)
        self.overlay = list(overlay_lines)
        colours = {}
        for p in items:  # a namespace's first marker (an arrow's, not its label's)
            colours.setdefault(p.ns, tuple(int(255 * v) for v in np.clip(p.rgba[:3], 0, 1)))
        self.legend = [(f"\u25cf {label}", colours[ns]) for ns, label in LEGEND if ns in colours]

    def _primitive(self, p) -> list:
        """Artists of one spas_msgs_py.markers.Primitive in the current view."""
        ax, c = self.ax, np.clip(p.rgba, 0, 1)
        if p.kind == "line_strip" and len(p.points) >= 2:
            return ax.plot(*p.points.T, color=c, lw=self._pt(p.scale[0]), solid_capstyle="round")
        if p.kind == "sphere_list" and len(p.points):
            return self._dots(p.points, p.scale[0], c)
        if p.kind == "cylinder":
            return self._cylinder(p, c)
        if p.kind == "sphere":
            return self._sphere(p, c)
        if p.kind == "cube":
            return self._cube(p, c)
        if p.kind == "arrow" and len(p.points) >= 2:
            return self._arrow(p, c)
        if p.kind == "text" and p.text:  # drawn on the frame by Pillow (rgb)
            height = float(np.clip(p.scale[2] * self.scale, 9.0, 14.0))
            self.labels.append((ax, p.position, p.text, tuple(int(255 * v) for v in c[:3]),
                                height))
            return []
        self.skipped.add(p.kind)
        return []

    def _dots(self, points, diameter_m: float, c, lo: float = 2.0) -> list:
        """Discs of a diameter (a line of markers: a tenth of a scatter's cost to draw)."""
        d_pt = float(np.clip(diameter_m * self.scale, lo, 120.0)) * 72.0 / DPI
        return self.ax.plot(*np.asarray(points).T, ls="none", marker="o", ms=d_pt,
                            mfc=c[:3], mec="none", alpha=c[3])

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
            return self._dots(p.position[None], 2 * r.max(), c, lo=3.0)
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
        """The rendered frame as (h, w, 3) uint8: the 3D scene by matplotlib, then the text
        by Pillow (a tenth of what matplotlib's text costs per frame)."""
        from mpl_toolkits.mplot3d import proj3d
        from PIL import Image, ImageDraw

        self.fig.canvas.draw()
        image = Image.fromarray(np.asarray(self.fig.canvas.buffer_rgba())[..., :3])
        pen = ImageDraw.Draw(image)
        w, h = self.size_px
        small, mono = self.fonts
        for ax, xyz, text, rgb, height in self.labels:
            x, y, _ = proj3d.proj_transform(*xyz, ax.get_proj())
            px, py = ax.transData.transform((x, y))
            if ax.bbox.contains(px, py):
                pen.text((px + 2, h - py), text, fill=rgb, font=small.font_variant(
                    size=round(height)), anchor="ls")
        pen.multiline_text((5, 4), "\n".join(self.overlay), fill=FOREGROUND_RGB, font=mono,
                           spacing=2)
        if len(self.views) > 1:
            v = self.views[-1]
            x0 = round(v.rect[0] * w)
            for i, (text, rgb) in enumerate(self.legend):
                pen.text((x0 + 6, 4 + 14 * i), text, fill=rgb, font=small)
            if v.title:
                pen.text((x0 + round(v.rect[2] * w / 2), h - 4), v.title, fill=(150, 150, 150),
                         font=small, anchor="ms")
        return np.asarray(image)


def _fonts():
    """(DejaVu Sans 11 px, DejaVu Sans Mono 11 px) as Pillow fonts, from matplotlib's own."""
    from matplotlib import font_manager
    from PIL import ImageFont

    sans = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
    mono = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans Mono"))
    return ImageFont.truetype(sans, 11), ImageFont.truetype(mono, 11)


def _separator(x: float):
    from matplotlib.lines import Line2D

    return Line2D([x, x], [0.04, 0.96], color="0.4", lw=0.8)


# ---------------------------------------------------------------------------- the video


OVERLAY_TOPICS = (topics.CLOCK, topics.SIM_FULCRUM, topics.FULCRUM_ESTIMATE)
OVERLAY_ARM_TOPICS = (topics.sim_abdominal_force, topics.wrench, topics.tissue_state,
                      topics.sim_tip_contact)


def read_video_bag(path, scenario=None):
    """The bag at `path` read for a video: the markers and the overlay's topics (bag.Bag)."""
    from spas_control.analysis.bag import read_bag

    wanted = [topics.MARKERS, *OVERLAY_TOPICS]
    wanted += [f(a) for a in range(1, 65) for f in OVERLAY_ARM_TOPICS]
    return read_bag(path, wanted, scenario=scenario)


def marker_scenes(bag) -> list:
    """[(bag timestamp ns, [Primitive, ...])] of every `/spas/markers` message of a bag.Bag, in
    time order (each one the whole scene); VideoError if it has none."""
    from spas_msgs_py.markers import markers_from_msg

    data = bag.topics.get(topics.MARKERS)
    scenes = ([] if data is None or not data.messages else
              [(int(t), markers_from_msg(m).primitives)
               for t, m in zip(data.log_ns.tolist(), data.messages)])
    if not scenes:
        raise VideoError(f"bag {bag.path}: no {topics.MARKERS} messages to draw: record the "
                         "run with the visualizer on (spas-launch SCENARIO --set "
                         "visualizer.enabled=true --bag DIR)")
    return sorted(scenes, key=lambda item: item[0])


def render_video(bag, out, *, fps: float = DEFAULT_FPS, speed: float = 1.0,
                 size_px=DEFAULT_SIZE_PX, scenario=None, progress=None) -> VideoSummary:
    """Render a bag (a bag.Bag, or the path of one: read_video_bag) to `out` (.gif or .mp4);
    module docstring. progress(k, n) is called after each frame. VideoError when it cannot
    (no markers, no encoder)."""
    t_wall = time.monotonic()
    out = Path(out)
    check_output(out, fps, speed, size_px)
    if not hasattr(bag, "topics"):
        bag = read_video_bag(bag, scenario)
    scenes = marker_scenes(bag)
    clock = bag.get(topics.CLOCK)
    t0, t1 = ((int(clock.stamp_ns[0]), int(clock.stamp_ns[-1])) if clock is not None
              else (scenes[0][0], scenes[-1][0]))
    times = frame_times_ns(t0, t1, fps, speed)
    overlay = Overlay(bag)
    fulcrum = bag.get(topics.SIM_FULCRUM)
    drawer = SceneDrawer(default_views(scenes, None if fulcrum is None
                                       else fulcrum.values["point"][0]), size_px)
    k = 0
    sink = _GifSink(out, fps) if out.suffix.lower() == ".gif" else _Mp4Sink(out, fps, size_px)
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
    """Frames piped to ffmpeg as raw RGB (H.264, yuv420p: plays everywhere)."""

    def __init__(self, out: Path, fps: float, size_px):
        import subprocess

        out.parent.mkdir(parents=True, exist_ok=True)
        w, h = size_px
        self.proc = subprocess.Popen(
            [shutil.which("ffmpeg") or "ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo",
             "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
             "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
             str(out)], stdin=subprocess.PIPE)

    def add(self, drawer: SceneDrawer) -> None:
        self.proc.stdin.write(np.ascontiguousarray(drawer.rgb()).tobytes())

    def close(self) -> None:
        self.proc.stdin.close()
        if self.proc.wait() != 0:
            raise VideoError(f"ffmpeg exited with code {self.proc.returncode} (its message is "
                             "above)")


__all__ = ["render_video", "read_video_bag", "marker_scenes", "check_output",
           "frame_times_ns", "gif_delays_ms", "scene_bounds", "Overlay", "SceneDrawer", "View",
           "default_views", "VideoError", "VideoSummary", "DEFAULT_FPS", "DEFAULT_SIZE_PX"]
