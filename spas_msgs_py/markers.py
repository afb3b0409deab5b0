"""`/spas/markers` (visualization_msgs/MarkerArray, frame `world`) ↔ plain `Primitive`s: what the
visualizer publishes and what a reader of a bag (an offline renderer, the tests) gets back, the
same values both ways (docs/visualization.md lists the markers).

A `Primitive` is one Marker: `kind` (the keys of `KINDS`), `ns` and `id` (stable, so viewers
update a marker instead of adding one), `position` (m, world), `orientation` (quaternion x, y,
z, w), `scale` (the Marker's: full extents, diameters and lengths, m; an arrow: shaft diameter,
head diameter, head length; a line strip: line width; a text: its height), `rgba` (0..1),
`points` ((n, 3) m, world: an arrow's start and end, a strip's or a sphere list's points),
`text`, and `stamp_ns`, the stamp of the input sample it was drawn from.

`marker_array_to_cdr(primitives, stamp_ns, lifetime_s)`: the CDR bytes of one MarkerArray, a
DELETEALL marker first (stamped with the scene's sample, so every message is the whole scene:
a marker that is gone is gone), then each primitive as ADD with `lifetime_s`. Serialised by
rosbags' CDR serialiser (ROS2_JAZZY type store), ~0.5 ms for 40 markers, a third of building
rclpy messages. `markers_from_msg(msg)` reads a MarkerArray (an rclpy message or a rosbags-decoded
one) back into a `MarkerScene`; `marker_array_from_cdr(data)` the same from bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from spas_msgs_py.frames import WORLD
from spas_msgs_py.topics import MARKER_ARRAY_TYPE

NS_PER_S = 1_000_000_000  # as spas_msgs_py.stamps, which imports ROS message packages
KINDS = {"arrow": 0, "cube": 1, "sphere": 2, "cylinder": 3, "line_strip": 4, "sphere_list": 7,
         "text": 9}
"""Primitive kind → visualization_msgs/Marker type."""
_KIND_OF = {v: k for k, v in KINDS.items()}
ADD, DELETEALL = 0, 3  # Marker actions


@dataclass(frozen=True)
class Primitive:
    """One marker of the scene (module docstring)."""

    kind: str
    ns: str
    id: int
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    rgba: np.ndarray = field(default_factory=lambda: np.ones(4))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    text: str = ""
    stamp_ns: int = 0


class MarkerScene(NamedTuple):
    """One MarkerArray read back: the DELETEALL's stamp (the scene's sample; None without one),
    the primitives in message order, and their lifetime (ns, of the first; 0 = forever)."""

    stamp_ns: int | None
    primitives: list[Primitive]
    lifetime_ns: int


@lru_cache(maxsize=1)
def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@lru_cache(maxsize=1)
def _types():
    t = _store().types
    header, time = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]
    empty = np.zeros(0, np.uint8)
    return (t["visualization_msgs/msg/Marker"], t["visualization_msgs/msg/MarkerArray"], header,
            time, t["builtin_interfaces/msg/Duration"], t["geometry_msgs/msg/Pose"],
            t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"],
            t["geometry_msgs/msg/Vector3"], t["std_msgs/msg/ColorRGBA"],
            t["sensor_msgs/msg/CompressedImage"](header=header(stamp=time(sec=0, nanosec=0),
                                                               frame_id=""),
                                                 format="", data=empty),
            t["visualization_msgs/msg/MeshFile"](filename="", data=empty))


def _check(p: Primitive) -> None:
    """ValueError naming the marker and its field that is not finite (or its unknown kind)."""
    if p.kind not in KINDS:
        raise ValueError(f"marker {p.ns}/{p.id}: kind {p.kind!r} is not one of {list(KINDS)}")
    for name in ("position", "orientation", "scale", "rgba", "points"):
        if not np.all(np.isfinite(getattr(p, name))):
            raise ValueError(f"marker {p.ns}/{p.id}: {name} is not finite")


def marker_array_to_cdr(primitives, stamp_ns: int, lifetime_s: float) -> bytes:
    """CDR bytes of the MarkerArray: DELETEALL, then every primitive (module docstring)."""
    (Marker, MarkerArray, Header, Time, Duration, Pose, Point, Quaternion, Vector3, Color,
     image, mesh) = _types()
    life = Duration(*divmod(round(lifetime_s * NS_PER_S), NS_PER_S))
    zero_pose = Pose(position=Point(x=0.0, y=0.0, z=0.0),
                     orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))

    def marker(kind, ns, id_, action, stamp, pose, scale, rgba, points, text):
        return Marker(header=Header(stamp=Time(*divmod(int(stamp), NS_PER_S)), frame_id=WORLD),
                      ns=ns, id=id_, type=kind, action=action, pose=pose,
                      scale=Vector3(x=scale[0], y=scale[1], z=scale[2]),
                      color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
                      lifetime=life, frame_locked=False, points=points, colors=[],
                      texture_resource="", texture=image, uv_coordinates=[], text=text,
                      mesh_resource="", mesh_file=mesh, mesh_use_embedded_materials=False)

    out = [marker(0, "", 0, DELETEALL, stamp_ns, zero_pose, (0.0, 0.0, 0.0),
                  (0.0, 0.0, 0.0, 0.0), [], "")]
    total = 0.0  # one finiteness test of every number (inf and nan propagate through sums)
    for p in primitives:
        if p.kind not in KINDS:
            _check(p)
        x, y, z = position = p.position.tolist()
        qx, qy, qz, qw = orientation = p.orientation.tolist()
        scale, rgba, xyz = p.scale.tolist(), p.rgba.tolist(), p.points.tolist()
        total += sum(position) + sum(orientation) + sum(scale) + sum(rgba) + sum(map(sum, xyz))
        pose = Pose(position=Point(x=x, y=y, z=z),
                    orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))
        points = [Point(x=a, y=b, z=c) for a, b, c in xyz]
        out.append(marker(KINDS[p.kind], p.ns, int(p.id), ADD, p.stamp_ns, pose, scale, rgba,
                          points, p.text))
    if not math.isfinite(total):
        for p in primitives:
            _check(p)
    return bytes(_store().serialize_cdr(MarkerArray(markers=out), MARKER_ARRAY_TYPE))


def markers_from_msg(msg) -> MarkerScene:
    """The scene of a MarkerArray (rclpy or rosbags message): its primitives, in order."""
    stamp, prims, life = None, [], 0
    for m in msg.markers:
        ns = m.header.stamp.sec * NS_PER_S + m.header.stamp.nanosec
        if m.action == DELETEALL:
            stamp = ns
            continue
        if m.type not in _KIND_OF:
            raise ValueError(f"marker {m.ns}/{m.id}: type {m.type} is not one spas draws")
        if not prims:
            life = m.lifetime.sec * NS_PER_S + m.lifetime.nanosec
        o, s, c = m.pose.orientation, m.scale, m.color
        prims.append(Primitive(
            _KIND_OF[m.type], m.ns, int(m.id),
            np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]),
            np.array([o.x, o.y, o.z, o.w]), np.array([s.x, s.y, s.z]),
            np.array([c.r, c.g, c.b, c.a]),
            np.array([[q.x, q.y, q.z] for q in m.points]).reshape(-1, 3), m.text, ns))
    return MarkerScene(stamp, prims, life)


def marker_array_from_cdr(data: bytes) -> MarkerScene:
    """`markers_from_msg` of CDR bytes (a bag's raw record)."""
    return markers_from_msg(_store().deserialize_cdr(bytes(data), MARKER_ARRAY_TYPE))


__all__ = ["KINDS", "MARKER_ARRAY_TYPE", "MarkerScene", "Primitive", "marker_array_from_cdr",
           "marker_array_to_cdr", "markers_from_msg"]
