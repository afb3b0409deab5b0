"""Rotation matrix ↔ unit quaternion (x, y, z, w; ROS order, w >= 0), and the 4x4 homogeneous
transform of a position + quaternion.

Hand-written (Shepperd's method and the standard quaternion product form, ~20 lines): they run
on every message, and importing scipy or pinocchio into every node for them would cost more than
it saves. test_contract.py checks them against scipy.spatial.transform.Rotation. Quaternions read
from messages may be off unit norm by up to 1e-3 (values typed by hand) and are normalised;
further off raises ValueError.
"""

from collections.abc import Sequence
from math import isfinite, sqrt

import numpy as np

from spas_msgs_py.checks import check_rotation, finite_array

QUATERNION_NORM_TOLERANCE = 1e-3  # max | |q| - 1 | accepted on the way in


def rotation_to_quaternion(R, field: str = "rotation") -> tuple[float, float, float, float]:
    """(x, y, z, w) of a 3x3 rotation matrix, unit norm, w >= 0 (ROS order)."""
    a = finite_array(R, (3, 3), field)
    check_rotation(a, field)
    return matrix_quaternion(a)


def matrix_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """rotation_to_quaternion of an already checked rotation."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        s = 2.0 * sqrt(1.0 + trace)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    norm = sqrt(x * x + y * y + z * z + w * w)
    if w < 0:
        norm = -norm
    return x / norm, y / norm, z / norm, w / norm


def quaternion_to_rotation(x: float, y: float, z: float, w: float,
                           field: str = "quaternion") -> np.ndarray:
    """3x3 rotation of a quaternion (x, y, z, w) of unit norm within 1e-3 (normalised)."""
    n2 = x * x + y * y + z * z + w * w
    if not isfinite(n2):
        raise ValueError(f"{field}: quaternion ({x}, {y}, {z}, {w}) is not finite")
    if abs(sqrt(n2) - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"{field}: quaternion norm {sqrt(n2):.6g}, expected 1")
    s = 2.0 / n2
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return np.array([
        [1.0 - yy - zz, xy - wz, xz + wy],
        [xy + wz, 1.0 - xx - zz, yz - wx],
        [xz - wy, yz + wx, 1.0 - xx - yy],
    ])


def homogeneous(values: Sequence[float], field: str) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*values[3:], field=field)
    T[:3, 3] = values[:3]
    return T
