"""The checks both codecs (`convert`: messages, `cdr`: bytes) apply to the contract's values, each
raising ValueError naming the field ("wrench.force.x is NaN", "pose: expected 4x4, got (3, 4)"):
finite numbers of the right shape, proper rotations (max |R R^T - I| <= 1e-9, det R > 0),
frame ids without a leading slash (REP-105), names without duplicates, symmetric covariances,
one-hot layouts, flags, enums and posteriors that sum to 1.
"""

from collections.abc import Sequence
from math import isfinite, isnan
from numbers import Integral

import numpy as np

ORTHONORMAL_TOLERANCE = 1e-9  # max |R R^T - I| accepted on the way out

XYZ_FIELDS = (".x", ".y", ".z")
WRENCH_FIELDS = (".force.x", ".force.y", ".force.z", ".torque.x", ".torque.y", ".torque.z")
POSE_FIELDS = (".position.x", ".position.y", ".position.z",
                ".orientation.x", ".orientation.y", ".orientation.z", ".orientation.w")
TRANSFORM_FIELDS = (".translation.x", ".translation.y", ".translation.z",
                     ".rotation.x", ".rotation.y", ".rotation.z", ".rotation.w")



SYMMETRY_TOLERANCE = 1e-9  # max |C - C^T| relative to the largest |C_ij|
POSTERIOR_SUM_TOLERANCE = 1e-6


POSITION_BLOCK = np.array([0, 1, 2, 6, 7, 8, 12, 13, 14])  # 3x3 position block, 6x6 row-major


def nonfinite_name(value: float) -> str:
    return "NaN" if isnan(value) else ("Inf" if value > 0 else "-Inf")


def require_finite(values: Sequence[float], field: str, parts: Sequence[str],
                    bracket: bool = False) -> None:
    """Raise "<field><part> is NaN" (or "<field>[<part>]") for the first non-finite value."""
    if all(map(isfinite, values)):
        return
    for value, part in zip(values, parts):
        if not isfinite(value):
            where = f"[{part}]" if bracket else part
            raise ValueError(f"{field}{where} is {nonfinite_name(value)}")


def shape_text(shape: tuple[int, ...]) -> str:
    if len(shape) == 1:
        return f"a {shape[0]}-vector"
    return "x".join(map(str, shape))


def finite_array(value, shape: tuple[int, ...], field: str) -> np.ndarray:
    """`value` as a float64 array of `shape`, finite, or ValueError naming the field."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected numbers, got {type(value).__name__}") from None
    if a.shape != shape:
        raise ValueError(f"{field}: expected {shape_text(shape)}, got {a.shape}")
    if not np.isfinite(a).all():
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        where = f"[{index[0]}]" if len(index) == 1 else f"[{index[0]}, {index[1]}]"
        raise ValueError(f"{field}{where} is {nonfinite_name(float(a[index]))}")
    return a


def finite_vector(value, n: int, field: str, parts: Sequence[str],
                  bracket: bool = False) -> list[float]:
    """A finite n-vector as Python floats; non-finite entries named by `parts`."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected numbers, got {type(value).__name__}") from None
    if a.shape != (n,):
        raise ValueError(f"{field}: expected {shape_text((n,))}, got {a.shape}")
    values = a.tolist()
    require_finite(values, field, parts, bracket)
    return values


def check_rotation(R: np.ndarray, field: str) -> None:
    """Raise unless R (3x3, finite) is a proper rotation: rows orthonormal, det R = +1."""
    a, b, c = R.tolist()  # plain floats: ~5x cheaper than numpy on a 3x3
    error = max(abs(_dot(a, a) - 1.0), abs(_dot(b, b) - 1.0), abs(_dot(c, c) - 1.0),
                abs(_dot(a, b)), abs(_dot(a, c)), abs(_dot(b, c)))
    if error > ORTHONORMAL_TOLERANCE:
        raise ValueError(f"{field}: rotation not orthonormal (max |R R^T - I| = {error:.3g})")
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    if det < 0:
        raise ValueError(f"{field}: rotation is a reflection (det R = {det:.3g})")


def _dot(u: list[float], v: list[float]) -> float:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def check_transform(T, field: str) -> np.ndarray:
    """A finite 4x4 homogeneous transform with a proper rotation."""
    a = finite_array(T, (4, 4), field)
    if a[3].tolist() != [0.0, 0.0, 0.0, 1.0]:
        raise ValueError(f"{field}: last row must be [0, 0, 0, 1], got {a[3].tolist()}")
    check_rotation(a[:3, :3], field)
    return a


def check_frame_id(frame_id, field: str) -> str:
    if not isinstance(frame_id, str):
        raise ValueError(f"{field}.header.frame_id: expected str, got {type(frame_id).__name__}")
    if frame_id.startswith("/"):
        raise ValueError(f"{field}.header.frame_id: no leading slash (REP-105), got {frame_id!r}")
    return frame_id


def check_names(names, field: str) -> list[str]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ValueError(f"{field}.name: expected a sequence of str, got {type(names).__name__}")
    names = list(names)
    if not all(isinstance(name, str) for name in names):
        raise ValueError(f"{field}.name: every name must be a str")
    if len(set(names)) != len(names):
        raise ValueError(f"{field}.name: duplicate names in {names}")
    return names


def name_order(names: tuple[str, ...], expected: Sequence[str], field: str) -> list[int]:
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise ValueError(f"{field}.name: {name!r} appears twice")
        index[name] = i
    known = set(expected)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"{field}.name: unexpected {unknown} (expected {list(expected)})")
    missing = [name for name in expected if name not in index]
    if missing:
        raise ValueError(f"{field}.name: missing {missing}")
    return [index[name] for name in expected]


def check_covariance(C: np.ndarray, field: str) -> np.ndarray:
    """C (3x3, finite) if symmetric (within 1e-9 of its largest entry) with a diagonal >= 0."""
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = C.tolist()
    scale = max(abs(c00), abs(c11), abs(c22), abs(c01), abs(c02), abs(c12))
    if max(abs(c01 - c10), abs(c02 - c20), abs(c12 - c21)) > SYMMETRY_TOLERANCE * scale:
        raise ValueError(f"{field}: position block is not symmetric")
    if c00 < 0 or c11 < 0 or c22 < 0:
        raise ValueError(f"{field}: negative variance on the diagonal {[c00, c11, c22]}")
    return C.copy()


def one_hot_index(values: np.ndarray, field: str) -> int:
    hot = np.flatnonzero(values)
    if len(hot) != 1 or values[hot[0]] != 1.0:
        raise ValueError(f"{field}: expected one-hot (a single 1.0), got {values.tolist()}")
    return int(hot[0])


def check_flag(value: float, field: str) -> bool:
    if value not in (0.0, 1.0):
        raise ValueError(f"{field}: expected 0.0 or 1.0, got {value}")
    return value == 1.0


def check_enum(enum_type, value, field: str):
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{field}: expected a {enum_type.__name__}, got {value!r}")
    try:
        return enum_type(int(value))
    except ValueError:
        raise ValueError(f"{field}: {int(value)} is not a valid {enum_type.__name__} "
                         f"(0..{len(enum_type) - 1})") from None


def check_bool(value, field: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{field}: expected a bool, got {value!r}")
    return bool(value)


def check_posteriors(p: list[float], field: str) -> None:
    if min(p) < 0.0 or max(p) > 1.0:
        raise ValueError(f"{field}: posteriors must lie in [0, 1], got {p}")
    if abs(sum(p) - 1.0) > POSTERIOR_SUM_TOLERANCE:
        raise ValueError(f"{field}: posteriors must sum to 1, got {sum(p):.9g}")


def check_closure(value) -> float:
    """A gripper command: a finite number in [0, 1] (0 open, 1 closed)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"gripper_command.data: expected a number, got {value!r}") from None
    if not isfinite(value):
        raise ValueError(f"gripper_command.data is {nonfinite_name(value)}")
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"gripper_command.data: {value} is outside [0, 1] (0 open, 1 closed)")
    return value
