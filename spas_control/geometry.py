"""Poses of the paper's geometric model (section II.A): ZYZ Euler tuples (eq. 1), homogeneous
transforms, eq. (4), and rotations about an axis through a point.

Convention (eq. 1): {A} = (x, y, z, φ, θ, ψ) with R = Rz(φ)·Ry(θ)·Rz(ψ). The paper writes
positions in mm; on the wire and in the code everything is SI (m, rad), converted here.

All transforms are 4x4 homogeneous float64 arrays ^B0 T_A (columns of the rotation block are
{A}'s axes expressed in {B0}); points are 3-vectors in metres. Every function checks its input
(shape, finiteness) and raises ValueError naming the argument.
"""

from __future__ import annotations

import math

import numpy as np

_ORTHONORMAL_TOL = 1e-6
_I3 = np.eye(3)
_I3.flags.writeable = False


def as_vector3(value, name: str) -> np.ndarray:
    """`value` as a finite float 3-vector, else ValueError naming `name`."""
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return v


def as_scalar(value, name: str, finite: bool = True) -> float:
    """`value` as a float (finite unless `finite` is False), else ValueError naming `name`."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a {'finite ' if finite else ''}number, got "
                         f"{value!r}") from None
    if finite and not math.isfinite(x):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return x


def det3(R) -> float:
    """det R of a 3x3 matrix (the triple product of its rows, plain floats)."""
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def is_proper_rotation(R) -> bool:
    """A finite 3x3 array R is orthonormal to 1e-6 and has det R ≥ 0."""
    return bool(np.abs(R.T @ R - _I3).max() <= _ORTHONORMAL_TOL) and det3(R) >= 0.0


def as_rotation(value, name: str) -> np.ndarray:
    """`value` as a 3x3 proper rotation (orthonormal to 1e-6, det +1), else ValueError."""
    R = np.asarray(value, dtype=float)
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise ValueError(f"{name}: expected a finite 3x3 rotation matrix, got shape {R.shape}")
    if not is_proper_rotation(R):
        raise ValueError(f"{name}: not a proper rotation (RᵀR ≠ I or det R < 0)")
    return R


def as_transform(value, name: str) -> np.ndarray:
    """`value` as a finite 4x4 homogeneous transform with a proper rotation, else ValueError."""
    T = np.asarray(value, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"{name}: expected a finite 4x4 homogeneous transform, shape {T.shape}")
    if T[3].tolist() != [0.0, 0.0, 0.0, 1.0]:
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1], got {T[3]}")
    as_rotation(T[:3, :3], f"{name} (rotation block)")
    return T


def cross3(a, b) -> np.ndarray:
    """a × b of two float 3-vectors: the same products and differences, in the same order, as
    `np.cross` (so the same bits), without its per-call set-up (~15 µs against ~2 µs here)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def as_unit(value, name: str) -> np.ndarray:
    """`value` (a non-zero 3-vector) normalised to unit length, else ValueError."""
    v = as_vector3(value, name)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError(f"{name}: zero-length axis")
    return v / n


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def zyz_to_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R = Rz(φ)·Ry(θ)·Rz(ψ) of eq. (1)."""
    return rot_z(phi) @ rot_y(theta) @ rot_z(psi)


def matrix_to_zyz(R) -> tuple[float, float, float]:
    """ZYZ angles (φ, θ, ψ) in rad of eq. (1), with R = Rz(φ)·Ry(θ)·Rz(ψ), θ ∈ [0, π].

    θ = atan2(√(R02² + R12²), R22) and φ = atan2(R12, R02) (R02 = cos φ·sin θ, R12 = sin φ·sin θ);
    ψ comes from the sum or difference angle, whichever is well conditioned:
    R00 + R11 = (1 + cos θ)·cos(φ + ψ), R10 − R01 = (1 + cos θ)·sin(φ + ψ),
    R11 − R00 = (1 − cos θ)·cos(φ − ψ), −(R10 + R01) = (1 − cos θ)·sin(φ − ψ).
    At θ = 0 only φ + ψ is defined and at θ = π only φ − ψ; the split is then arbitrary (the
    angles are not unique there), and the returned angles reproduce R to rounding, also near
    the singular cases. φ, ψ are wrapped to (−π, π].
    """
    R = as_rotation(R, "R")
    theta = float(np.arctan2(np.hypot(R[0, 2], R[1, 2]), R[2, 2]))
    phi = float(np.arctan2(R[1, 2], R[0, 2]))
    if R[2, 2] >= 0.0:
        psi = float(np.arctan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])) - phi  # (φ + ψ) − φ
    else:
        psi = phi - float(np.arctan2(-(R[1, 0] + R[0, 1]), R[1, 1] - R[0, 0]))  # φ − (φ − ψ)

    def wrap(a: float) -> float:
        w = (a + np.pi) % (2.0 * np.pi) - np.pi
        return float(np.pi if w == -np.pi else w)

    return wrap(phi), theta, wrap(psi)


def transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a 3-vector translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def pose_mm_zyz_to_transform(pose) -> np.ndarray:
    """The paper's location tuple (x, y, z in mm; φ, θ, ψ in rad; eq. 1) → SI 4x4 ^B0 T_A."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (6,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose: expected 6 finite numbers (mm, mm, mm, rad, rad, rad), got {pose}")
    return transform(zyz_to_matrix(*pose[3:]), pose[:3] / 1000.0)


def transform_to_pose_mm_zyz(T) -> np.ndarray:
    """SI 4x4 ^B0 T_A → the paper's tuple (x, y, z in mm; φ, θ, ψ in rad; eq. 1).

    Inverse of `pose_mm_zyz_to_transform` (angles as `matrix_to_zyz`, θ ∈ [0, π]).
    """
    T = as_transform(T, "T")
    return np.concatenate([T[:3, 3] * 1000.0, matrix_to_zyz(T[:3, :3])])


def point_along_z(T, distance_m: float) -> np.ndarray:
    """Eq. (4): the point at `distance_m` along the z axis of frame T, i.e. T·[0, 0, d, 1] (m)."""
    return along_z(as_transform(T, "T"), as_scalar(distance_m, "distance_m"))


def along_z(T: np.ndarray, distance_m: float) -> np.ndarray:
    """`point_along_z` of a transform and a distance already checked (the per-sample path)."""
    return T[:3, 3] + distance_m * T[:3, 2]


def rotation_about_axis(axis, angle_rad: float) -> np.ndarray:
    """3x3 rotation by `angle_rad` (right hand) about `axis` (any non-zero 3-vector; Rodrigues):
    R = I + sin α·[k]× + (1 − cos α)·[k]×²."""
    k = as_unit(axis, "axis")
    a = as_scalar(angle_rad, "angle_rad")
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def rotate_about_axis_through_point(T, axis, angle_rad: float, point_m) -> np.ndarray:
    """Frame T moved rigidly by a rotation of `angle_rad` about the line through `point_m` (m)
    with direction `axis`, both in T's reference frame — e.g. a rotation about the fulcrum."""
    T = as_transform(T, "T")
    c = as_vector3(point_m, "point_m")
    R = rotation_about_axis(axis, angle_rad)
    return transform(R, c - R @ c) @ T


def axis_point_distance(T, point_m) -> tuple[float, float]:
    """(distance of `point_m` from the z axis of frame T, signed distance along that axis from
    T's origin to the foot of the perpendicular), both in m."""
    T = as_transform(T, "T")
    v = as_vector3(point_m, "point_m") - T[:3, 3]
    z = T[:3, 2]
    along = float(v @ z)
    return float(np.linalg.norm(v - along * z)), along


def aim_z_at(T, point_m) -> np.ndarray:
    """Keep T's position and re-aim its z axis at `point_m` (m) by the minimal rotation (about
    z_old × z_new, through T's origin) — "keep H2's position and roll and re-aim its shaft at F".

    If the point is straight behind (z antiparallel to the direction), the half turn is taken
    about T's own x axis. Raises ValueError if the point is at T's origin.
    """
    T = as_transform(T, "T")
    v = as_vector3(point_m, "point_m") - T[:3, 3]
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError("point_m: coincides with T's origin, no direction to aim at")
    z_new = v / n
    z_old = T[:3, 2]
    cross = np.cross(z_old, z_new)
    angle = np.arctan2(np.linalg.norm(cross), float(z_old @ z_new))
    if angle < 1e-15 or (np.linalg.norm(cross) < 1e-12 and float(z_old @ z_new) > 0.0):
        R_min = np.eye(3)  # already aimed (a turn below 1e-12 rad is no turn, never a half)
    elif np.linalg.norm(cross) < 1e-12:
        R_min = rotation_about_axis(T[:3, 0], np.pi)
    else:
        R_min = rotation_about_axis(cross, angle)
    out = T.copy()
    out[:3, :3] = R_min @ T[:3, :3]
    return out
