"""Poses of the paper's geometric model (section II.A): ZYZ Euler tuples (eq. 1), homogeneous
transforms, eq. (4), and rotations about an axis through a point.

Convention (eq. 1): {A} = (x, y, z, φ, θ, ψ) with R = Rz(φ)·Ry(θ)·Rz(ψ). The paper writes
positions in mm; on the wire and in the code everything is SI (m, rad), converted here.
"""

from __future__ import annotations

import numpy as np


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def zyz_to_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R = Rz(φ)·Ry(θ)·Rz(ψ) of eq. (1)."""
    return rot_z(phi) @ rot_y(theta) @ rot_z(psi)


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
