"""The scene of recorded `/spas/markers` (visualization_msgs/MarkerArray), replayed as RViz
keeps it: markers by (ns, id), ADD/MODIFY replace, DELETE removes one, DELETEALL clears the
namespace (or everything when ns is empty); frame `world` (markers are drawn as if every frame
were `world`, which is the visualizer's only frame).

`read_marker_arrays(path)` reads every MarkerArray of a bag (all of them, in bag order: a
second array with the same stamp is an update, not a duplicate sample), as
[(bag timestamp ns, [Primitive, ...])]; `MarkerScene.apply` folds them into the current scene.
A `Primitive` is a marker with its points already in `world` (m): the pose applied to
`points` for list types, or, for the single shapes, the pose itself (`pose`, 4x4).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spas_msgs_py.rotations import quaternion_to_rotation

MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"
MARKERS = "/spas/markers"
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
CUBE_LIST, SPHERE_LIST, POINTS, TEXT, MESH, TRIANGLE_LIST, ARROW_STRIP = 6, 7, 8, 9, 10, 11, 12
ADD, DELETE, DELETEALL = 0, 2, 3
LIST_TYPES = {LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS, TRIANGLE_LIST, ARROW_STRIP}


@dataclass
class Primitive:
    """One marker, in `world`: type (Marker's constants), pose (4x4), scale (3,) m, color (4,)
    RGBA 0-1, points (n, 3) m in world, colors (n, 4) or None, text."""

    ns: str
    id: int
    type: int
    action: int
    pose: np.ndarray
    scale: np.ndarray
    color: np.ndarray
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    colors: np.ndarray | None = None
    text: str = ""

    @property
    def position(self) -> np.ndarray:
        return self.pose[:3, 3]


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def primitive_of(m) -> Primitive:
    """A decoded Marker (rosbags or rclpy message) as a Primitive in world."""
    q = m.pose.orientation
    pose = np.eye(4)
    norm = np.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
    # RViz treats an all-zero quaternion as the identity (with a warning)
    pose[:3, :3] = (quaternion_to_rotation(q.x / norm, q.y / norm, q.z / norm, q.w / norm)
                    if norm > 1e-9 else np.eye(3))
    pose[:3, 3] = _xyz(m.pose.position)
    points = np.array([_xyz(p) for p in m.points], dtype=float).reshape(-1, 3)
    if len(points):
        points = points @ pose[:3, :3].T + pose[:3, 3]
    c = m.color
    colors = (np.array([[k.r, k.g, k.b, k.a] for k in m.colors], dtype=float)
              if len(m.colors) == len(points) and len(points) else None)
    return Primitive(str(m.ns), int(m.id), int(m.type), int(m.action), pose,
                     np.array(_xyz(m.scale), dtype=float), np.array([c.r, c.g, c.b, c.a]),
                     points, colors, str(m.text))


class MarkerScene:
    """The markers shown at a time: `apply(primitives)` in bag order, `items` the scene."""

    def __init__(self):
        self.items: dict[tuple[str, int], Primitive] = {}

    def apply(self, primitives) -> None:
        for p in primitives:
            if p.action == DELETEALL:
                if p.ns:
                    self.items = {k: v for k, v in self.items.items() if k[0] != p.ns}
                else:
                    self.items.clear()
            elif p.action == DELETE:
                self.items.pop((p.ns, p.id), None)
            else:
                self.items[(p.ns, p.id)] = p


def read_marker_arrays(path) -> list[tuple[int, list[Primitive]]]:
    """Every MarkerArray on `/spas/markers` in the bag at `path`, in bag order (empty list: the
    bag has none)."""
    from rosbags.typesys import Stores, get_typestore

    from spas_control.analysis.bag import read_raw_messages

    raw = read_raw_messages(path, [MARKERS])
    store = get_typestore(Stores.ROS2_JAZZY)
    out = []
    for _topic, t_ns, data in raw.messages:
        msg = store.deserialize_cdr(data, MARKER_ARRAY_TYPE)
        out.append((t_ns, [primitive_of(m) for m in msg.markers]))
    out.sort(key=lambda item: item[0])  # stable: same-stamp arrays keep their order
    return out


__all__ = ["Primitive", "MarkerScene", "primitive_of", "read_marker_arrays", "MARKERS",
           "MARKER_ARRAY_TYPE", "LIST_TYPES"]
