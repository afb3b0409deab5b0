"""The Table II quantizer of section III: per control cycle, the tip's movement class (vertical,
horizontal, none) and force class (without, higher, lower) give one of the observation symbols
e1..e9, a gripper event gives e10 (opened) / e11 (closed).

In: tip velocity split along / across the shaft (m/s, `shaft_components`), the compensated force
split the same way (N, `force_components`), the gripper event (`gripper_events` offline,
`GripperEventDetector` online). Out: symbols 0..10 in Table II's order (`quantize` online, one
cycle of scalars; `quantize_array` offline). Thresholds: `QuantizerThresholds` (F_min, F_max, N;
v_min, m/s). Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# --- Table II: observation symbols (0-based, e_i → i - 1) ----------------------------------
E1_V, E2_VF_HIGH, E3_VF_LOW = 0, 1, 2  # vertical movement: without / higher / lower force
E4_H, E5_HF_HIGH, E6_HF_LOW = 3, 4, 5  # horizontal movement
E7_Q, E8_QF_HIGH, E9_QF_LOW = 6, 7, 8  # no movement
E10_O, E11_C = 9, 10  # instrument tip opened / closed
SYMBOL_NAMES = ("V", "Vf+", "Vf-", "H", "Hf+", "Hf-", "Q", "Qf+", "Qf-", "O", "C")
N_SYMBOLS = 11

# Gripper event of one control cycle (input of the quantizer).
GRIPPER_NONE, GRIPPER_OPENED, GRIPPER_CLOSED = 0, 1, 2


STILL_TOTAL, STILL_AXIAL = "total", "axial"
STILL_FORCES = (STILL_TOTAL, STILL_AXIAL)
"""Force of Table II's "no movement" class: F_t (as printed) or F_v (variant)."""

# Movement classes × force classes → symbol = 3·movement + force (Table II's row order).
_VERTICAL, _HORIZONTAL, _STILL = 0, 1, 2
_WITHOUT, _HIGHER, _LOWER = 0, 1, 2


@dataclass(frozen=True)
class QuantizerThresholds:
    """Thresholds of the Table II quantizer.

    F_min_n, F_max_n: force classes, N (the paper's experiment: 1 N and 2 N).
    v_min_m_s: tip speed below which the movement class is "no movement", m/s (not given by the
    paper; a parameter — it must sit above the velocity noise of the FK tip speed).
    still_force: the force of the "no movement" class: "total" = F_t, Table II as printed;
    "axial" = F_v, a variant (docs/tissue_detection.md): the abdominal wall pushes a still
    instrument sideways (F_h), a tip pressed into tissue also along the shaft, which F_t cannot
    tell apart and F_v can.
    """

    F_min_n: float = 1.0
    F_max_n: float = 2.0
    v_min_m_s: float = 0.005
    still_force: str = STILL_TOTAL

    def __post_init__(self):
        _check_thresholds(self.F_min_n, self.F_max_n, self.v_min_m_s, "QuantizerThresholds")
        _check_still_force(self.still_force, "QuantizerThresholds")

    def to_dict(self) -> dict:
        return {"F_min_n": float(self.F_min_n), "F_max_n": float(self.F_max_n),
                "v_min_m_s": float(self.v_min_m_s), "still_force": self.still_force}

    @classmethod
    def from_dict(cls, data, where: str) -> QuantizerThresholds:
        """The model file's 'quantizer' mapping → thresholds (ValueError naming the field)."""
        if not isinstance(data, dict):
            raise ValueError(f"{where}: field 'quantizer': expected a mapping with F_min_n, "
                             f"F_max_n, v_min_m_s, got {data!r}")
        names = ("F_min_n", "F_max_n", "v_min_m_s")
        for name in names:
            if name not in data:
                raise ValueError(f"{where}: field 'quantizer.{name}' is missing")
        _check_thresholds(*(data[name] for name in names), f"{where}: field 'quantizer'")
        still = data.get("still_force", STILL_TOTAL)  # files before the variant: Table II's
        _check_still_force(still, f"{where}: field 'quantizer.still_force'")
        return cls(*(float(data[name]) for name in names), still)


def _check_still_force(value, where: str) -> None:
    if value not in STILL_FORCES:
        raise ValueError(f"{where}: 'still_force' must be one of {STILL_FORCES}, got {value!r}")


def _check_thresholds(F_min_n, F_max_n, v_min_m_s, where: str) -> None:
    for name, value in (("F_min_n", F_min_n), ("F_max_n", F_max_n), ("v_min_m_s", v_min_m_s)):
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value < 0.0):
            raise ValueError(f"{where}: '{name}' must be a finite number >= 0, got {value!r}")
    if not F_min_n < F_max_n:
        raise ValueError(f"{where}: 'F_min_n' < 'F_max_n' required, got F_min_n={F_min_n!r}, "
                         f"F_max_n={F_max_n!r}")


DEFAULT_THRESHOLDS = QuantizerThresholds()

DETECTOR_THRESHOLDS = QuantizerThresholds(F_min_n=0.5, F_max_n=2.0, v_min_m_s=0.005,
                                          still_force="axial")
"""The quantizer of the shipped model (config/tissue_hmm.yaml) and the tissue_detector node's
defaults, chosen by cross-validation on the simulated training bags (docs/tissue_detection.md):
F_min lowered from the paper's 1 N to 0.5 N (onset 37.5 ms vs 67.5 ms median, touching F1 0.968
vs 0.938); F_max the paper's 2 N; "no movement" classed by F_v (false touching on the free
arms 0 vs 478 frames with Table II's F_t)."""


def quantize(v_axial_m_s: float, v_lateral_m_s: float, F_v_n: float, F_h_n: float,
             F_t_n: float, gripper_event: int = GRIPPER_NONE,
             thresholds: QuantizerThresholds = DEFAULT_THRESHOLDS) -> int:
    """One control cycle → one Table II symbol (0..10). Scalar version for the online detector.

    Inputs (plain numbers, one cycle):
      v_axial_m_s    tip velocity component along the shaft axis, m/s ("vertical": in or out;
                     the sign is ignored).
      v_lateral_m_s  tip speed perpendicular to the shaft, m/s ("horizontal"; sign ignored).
      F_v_n          compensated force, axial component (sensor z), N (sign ignored).
      F_h_n          modulus of the compensated force in the sensor's x-y plane, N (>= 0).
      F_t_n          modulus of the whole compensated force, N (>= 0).
      gripper_event  GRIPPER_NONE, GRIPPER_OPENED or GRIPPER_CLOSED for this cycle.

    Precedence rules (in this order):
      1. Gripper event: GRIPPER_OPENED → e10 (O), GRIPPER_CLOSED → e11 (C), whatever the movement
         and force (they are emitted on the cycle the gripper opens / closes only).
      2. Movement class, from the speed |v| = sqrt(v_axial² + v_lateral²) (compared squared):
         |v| < v_min → no movement (Q); |v| = v_min exactly counts as moving. A moving tip is
         vertical if |v_axial| >= |v_lateral| (a tie is vertical), else horizontal.
      3. Force class, with the force that belongs to the movement (Table II): F_v for vertical,
         F_h for horizontal, F_t for no movement (F_v with thresholds.still_force "axial").
         "without" F < F_min; "higher" F > F_max;
         "lower" F_min <= F <= F_max (Table II prints "F_min > F > F_max"; the meaning is between
         the two). Both boundary values, F = F_min and F = F_max exactly, are "lower": Table II's
         strict inequalities for "without" (F < F_min) and "higher" (F > F_max) exclude them.
      symbol = 3·movement + force, movement V=0, H=1, Q=2; force without=0, higher=1, lower=2.

    Raises ValueError naming the input on NaN/Inf, a negative modulus or an unknown gripper event.
    """
    for name, value in (("v_axial_m_s", v_axial_m_s), ("v_lateral_m_s", v_lateral_m_s),
                        ("F_v_n", F_v_n), ("F_h_n", F_h_n), ("F_t_n", F_t_n)):
        if not math.isfinite(value):
            raise ValueError(f"quantize: {name} must be finite, got {value!r}")
    if F_h_n < 0.0:
        raise ValueError(f"quantize: F_h_n is a modulus and must be >= 0, got {F_h_n!r}")
    if F_t_n < 0.0:
        raise ValueError(f"quantize: F_t_n is a modulus and must be >= 0, got {F_t_n!r}")
    if gripper_event == GRIPPER_OPENED:
        return E10_O
    if gripper_event == GRIPPER_CLOSED:
        return E11_C
    if gripper_event != GRIPPER_NONE:
        raise ValueError(f"quantize: gripper_event must be GRIPPER_NONE (0), GRIPPER_OPENED (1) "
                         f"or GRIPPER_CLOSED (2), got {gripper_event!r}")
    a = abs(v_axial_m_s)
    h = abs(v_lateral_m_s)
    if a * a + h * h < thresholds.v_min_m_s * thresholds.v_min_m_s:
        movement = _STILL
        F = F_t_n if thresholds.still_force == STILL_TOTAL else abs(F_v_n)
    elif a >= h:
        movement, F = _VERTICAL, abs(F_v_n)
    else:
        movement, F = _HORIZONTAL, F_h_n
    if F < thresholds.F_min_n:
        force = _WITHOUT
    elif F > thresholds.F_max_n:
        force = _HIGHER
    else:
        force = _LOWER
    return 3 * movement + force


def quantize_array(v_axial_m_s, v_lateral_m_s, F_v_n, F_h_n, F_t_n, gripper_event=None,
                   thresholds: QuantizerThresholds = DEFAULT_THRESHOLDS) -> np.ndarray:
    """Vectorised `quantize` (same rules, same results) for offline training and replay.

    Inputs are array-likes broadcast together (one entry per control cycle); gripper_event may be
    None (no events). Returns an int64 array of symbols 0..10 of the broadcast shape.
    """
    names = ("v_axial_m_s", "v_lateral_m_s", "F_v_n", "F_h_n", "F_t_n")
    arrays = []
    for name, value in zip(names, (v_axial_m_s, v_lateral_m_s, F_v_n, F_h_n, F_t_n)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"quantize_array: {name}: expected numbers ({exc})") from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"quantize_array: {name} must be finite, got a NaN/Inf at index "
                             f"{np.argwhere(~np.isfinite(arr))[0].tolist()}")
        arrays.append(arr)
    if gripper_event is not None:
        event = np.asarray(gripper_event)
        if not np.issubdtype(event.dtype, np.integer) or np.any((event < 0) | (event > 2)):
            raise ValueError("quantize_array: gripper_event must hold GRIPPER_NONE (0), "
                             "GRIPPER_OPENED (1) or GRIPPER_CLOSED (2)")
        arrays.append(event)
    try:
        arrays = np.broadcast_arrays(*arrays)
    except ValueError as exc:
        raise ValueError(f"quantize_array: inputs do not broadcast together: {exc}") from None
    a, h, F_v, F_h, F_t = (np.abs(arrays[0]), np.abs(arrays[1]), np.abs(arrays[2]), arrays[3],
                           arrays[4])
    for name, arr in (("F_h_n", F_h), ("F_t_n", F_t)):
        if np.any(arr < 0.0):
            raise ValueError(f"quantize_array: {name} is a modulus and must be >= 0")
    still = a * a + h * h < thresholds.v_min_m_s * thresholds.v_min_m_s
    vertical = ~still & (a >= h)
    movement = np.where(still, _STILL, np.where(vertical, _VERTICAL, _HORIZONTAL))
    F_still = F_t if thresholds.still_force == STILL_TOTAL else F_v
    F = np.where(still, F_still, np.where(vertical, F_v, F_h))
    force = np.where(F < thresholds.F_min_n, _WITHOUT,
                     np.where(F > thresholds.F_max_n, _HIGHER, _LOWER))
    symbols = (3 * movement + force).astype(np.int64)
    if gripper_event is not None:
        event = arrays[5]
        symbols = np.where(event == GRIPPER_OPENED, E10_O,
                           np.where(event == GRIPPER_CLOSED, E11_C, symbols)).astype(np.int64)
    return symbols


def force_components(force_n) -> tuple:
    """Compensated sensor force [Fx, Fy, Fz] (N, `armN_ft_sensor`, z = shaft axis; shape (..., 3)
    or a 6-vector wrench, only the force is used) → (F_v, F_h, F_t) of Table II, N:
    F_v = |Fz|, F_h = sqrt(Fx² + Fy²), F_t = |F|."""
    f = np.asarray(force_n, dtype=float)
    if f.ndim == 0 or f.shape[-1] not in (3, 6) or not np.all(np.isfinite(f)):
        raise ValueError(f"force_components: force_n: expected finite (..., 3) or (..., 6), got "
                         f"shape {f.shape}")
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    F_h = np.hypot(fx, fy)
    return np.abs(fz), F_h, np.hypot(F_h, fz)


def shaft_components(velocity_m_s, shaft_axis) -> tuple:
    """Tip velocity (m/s, shape (..., 3)) split w.r.t. the shaft axis (same frame, any length) →
    (v_axial, v_lateral): signed component along the axis and modulus of the perpendicular rest,
    m/s — the "vertical" and "horizontal" movements of Table II."""
    v = np.asarray(velocity_m_s, dtype=float)
    u = np.asarray(shaft_axis, dtype=float)
    if v.ndim == 0 or v.shape[-1] != 3 or not np.all(np.isfinite(v)):
        raise ValueError(f"shaft_components: velocity_m_s: expected finite (..., 3), got shape "
                         f"{v.shape}")
    if u.ndim == 0 or u.shape[-1] != 3 or not np.all(np.isfinite(u)):
        raise ValueError(f"shaft_components: shaft_axis: expected finite (..., 3), got shape "
                         f"{u.shape}")
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError("shaft_components: shaft_axis has zero length")
    u = u / norm
    v_axial = np.sum(v * u, axis=-1)
    v_lateral = np.linalg.norm(v - v_axial[..., None] * u, axis=-1)
    return v_axial, v_lateral


def gripper_events(closure, threshold: float = 0.5, initially_closed: bool = False) -> np.ndarray:
    """Per-cycle gripper closure (0 open … 1 closed, command or normalised jaw) → per-cycle events
    for `quantize_array`: GRIPPER_CLOSED on the cycle closure first reaches >= threshold,
    GRIPPER_OPENED on the cycle it first falls below, GRIPPER_NONE otherwise."""
    c = np.asarray(closure, dtype=float)
    if c.ndim != 1 or not np.all(np.isfinite(c)):
        raise ValueError(f"gripper_events: closure: expected a finite 1-D array, got shape "
                         f"{c.shape}")
    closed = c >= threshold
    before = np.concatenate(([bool(initially_closed)], closed[:-1]))
    return np.where(closed & ~before, GRIPPER_CLOSED,
                    np.where(~closed & before, GRIPPER_OPENED, GRIPPER_NONE)).astype(np.int64)


class GripperEventDetector:
    """Online `gripper_events`: `update(closure) -> event`, one call per control cycle."""

    def __init__(self, threshold: float = 0.5, initially_closed: bool = False):
        if not math.isfinite(threshold):
            raise ValueError(f"GripperEventDetector: threshold must be finite, got {threshold!r}")
        self.threshold = float(threshold)
        self.closed = bool(initially_closed)

    def update(self, closure: float) -> int:
        if not math.isfinite(closure):
            raise ValueError(f"GripperEventDetector: closure must be finite, got {closure!r}")
        closed = closure >= self.threshold
        event = GRIPPER_NONE
        if closed and not self.closed:
            event = GRIPPER_CLOSED
        elif self.closed and not closed:
            event = GRIPPER_OPENED
        self.closed = closed
        return event
