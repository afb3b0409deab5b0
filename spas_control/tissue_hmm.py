"""Tissue-interaction detector of section III: the Table II quantizer, the circular 4-state HMM
λ = (A, B, π) of Fig. 4 / Table I, its Baum-Welch training and the windowed Viterbi of eq. (5).

Where the paper lives in this module:

- Table II (observations e1..e11) ........ `quantize` (online, scalars), `quantize_array` (offline)
- Table I / Fig. 4 (states, ring) ........ `CircularHMM`, `RING_MASK`, `PI`
- λ estimated with Baum-Welch ............ `contact_labels`, `train_circular_hmm`
- eq. (5), Viterbi over the n previous
  observations, q_k = current state ...... `WindowedViterbi.push`, `decode_windowed`, `viterbi`

Indices are 0-based plain ints (the message enums in spas_msgs_py are not imported here):
symbols e1..e11 → 0..10 in Table II's order, states S1..S4 → 0..3 in Table I's order. The tip
touches tissue ⇔ the state is S3 (TT).

Pure numpy + PyYAML: no rclpy, and hmmlearn is imported only inside the training function and
`DiscreteHMM.to_hmmlearn`, so the online detector does not pay for it.
"""

from __future__ import annotations

import errno
import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

# --- Table I: states (0-based) -------------------------------------------------------------
S1_NT, S2_NTT, S3_TT, S4_NNTT = 0, 1, 2, 3
"""S1 not touching, S2 near to touch, S3 touching, S4 near to not touch (Table I)."""
STATE_NAMES = ("NT", "NTT", "TT", "NNTT")
N_STATES = 4

# --- Table II: observation symbols (0-based, e_i → i - 1) ----------------------------------
E1_V, E2_VF_HIGH, E3_VF_LOW = 0, 1, 2  # vertical movement: without / higher / lower force
E4_H, E5_HF_HIGH, E6_HF_LOW = 3, 4, 5  # horizontal movement
E7_Q, E8_QF_HIGH, E9_QF_LOW = 6, 7, 8  # no movement
E10_O, E11_C = 9, 10  # instrument tip opened / closed
SYMBOL_NAMES = ("V", "Vf+", "Vf-", "H", "Hf+", "Hf-", "Q", "Qf+", "Qf-", "O", "C")
N_SYMBOLS = 11

# Gripper event of one control cycle (input of the quantizer).
GRIPPER_NONE, GRIPPER_OPENED, GRIPPER_CLOSED = 0, 1, 2

PI = (1.0, 0.0, 0.0, 0.0)
"""π of section III: "the initial state is always the first one" (S1)."""

RING_MASK = np.eye(N_STATES, dtype=bool) | np.roll(np.eye(N_STATES, dtype=bool), 1, axis=1)
"""Fig. 4's arrows: A[i, j] may be non-zero only for j = i (self) or j = i + 1 mod 4
(S1→S2→S3→S4→S1)."""
RING_MASK.setflags(write=False)

MODEL_FORMAT = "spas.tissue_hmm"
MODEL_VERSION = 1

STILL_TOTAL, STILL_AXIAL = "total", "axial"
STILL_FORCES = (STILL_TOTAL, STILL_AXIAL)
"""Force of Table II's "no movement" class: F_t (as printed) or F_v (variant)."""

# Movement classes × force classes → symbol = 3·movement + force (Table II's row order).
_VERTICAL, _HORIZONTAL, _STILL = 0, 1, 2
_WITHOUT, _HIGHER, _LOWER = 0, 1, 2


# ============================================================================================
# Table II quantizer
# ============================================================================================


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


# ============================================================================================
# λ = (A, B, π): validated model, YAML file
# ============================================================================================


def _probability_array(value, field: str, shape: tuple, where: str) -> np.ndarray:
    """value → float array of `shape` whose last axis holds distributions; ValueError naming the
    field otherwise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field '{field}': expected a {'x'.join(map(str, shape))} "
                         f"array of numbers, got {value!r}") from None
    if arr.shape != shape:
        raise ValueError(f"{where}: field '{field}': expected shape {'x'.join(map(str, shape))}, "
                         f"got {'x'.join(map(str, arr.shape)) or 'a scalar'}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where}: field '{field}': contains NaN/Inf")
    if np.any(arr < 0.0):
        raise ValueError(f"{where}: field '{field}': probabilities must be >= 0, got "
                         f"{float(arr.min()):g}")
    sums = arr.sum(axis=-1)
    bad = np.flatnonzero(np.abs(np.atleast_1d(sums) - 1.0) > 1e-6)
    if bad.size:
        row = f" row {bad[0]}" if arr.ndim == 2 else ""
        raise ValueError(f"{where}: field '{field}':{row} sums to "
                         f"{float(np.atleast_1d(sums)[bad[0]]):.9g}, expected 1 (not stochastic)")
    return arr


def _plain(value):
    """Provenance → YAML-safe builtins (numpy scalars/arrays, paths, tuples)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


class DiscreteHMM:
    """λ = (A, B, π) over the 11 Table II symbols, with a fixed zero pattern `mask` of A.

    Attributes: A (S×S), B (S×11), pi (S,) — float64, read-only; their logs log_A, log_B, log_pi
    (log 0 = -inf) and log_B_T = log_B.T (contiguous, one row per symbol) precomputed for the
    decoder; thresholds (the quantizer the model was trained with); provenance (free mapping).
    Subclasses fix kind, state_names, mask, touching_state and the default π.
    """

    kind = ""
    state_names: tuple = ()
    symbol_names = SYMBOL_NAMES
    mask: np.ndarray
    touching_state: int
    default_pi: tuple = ()
    n_symbols = N_SYMBOLS

    def __init__(self, A, B, pi=None, *, thresholds: QuantizerThresholds | None = None,
                 provenance: dict | None = None, _where: str | None = None):
        where = _where or type(self).__name__
        S = len(self.state_names)
        self.A = _probability_array(A, "A", (S, S), where)
        outside = np.argwhere((self.A != 0.0) & ~self.mask)
        if outside.size:
            i, j = outside[0]
            raise ValueError(
                f"{where}: field 'A': A[{i}][{j}] ({self.state_names[i]}→{self.state_names[j]}) = "
                f"{float(self.A[i, j]):g}, but the model has no such transition "
                f"({self._mask_text()})")
        self.B = _probability_array(B, "B", (S, N_SYMBOLS), where)
        self.pi = _probability_array(self.default_pi if pi is None else pi, "pi", (S,), where)
        if thresholds is None:
            thresholds = DEFAULT_THRESHOLDS
        if not isinstance(thresholds, QuantizerThresholds):
            raise ValueError(f"{where}: thresholds must be a QuantizerThresholds")
        self.thresholds = thresholds
        self.provenance = dict(provenance or {})
        with np.errstate(divide="ignore"):
            self.log_A = np.log(self.A)
            self.log_B = np.log(self.B)
            self.log_pi = np.log(self.pi)
        self.log_B_T = np.ascontiguousarray(self.log_B.T)
        self.B_T = np.ascontiguousarray(self.B.T)
        for arr in (self.A, self.B, self.pi, self.log_A, self.log_B, self.log_pi, self.log_B_T,
                    self.B_T):
            arr.setflags(write=False)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def _mask_text(self) -> str:
        return "allowed: self-transitions and " + ", ".join(
            f"{self.state_names[i]}→{self.state_names[j]}"
            for i, j in np.argwhere(self.mask) if i != j)

    def is_touching(self, state: int) -> bool:
        """touching ⇔ state == touching_state (S3 for the circular model)."""
        return state == self.touching_state

    # --- file -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "kind": self.kind,
            "states": list(self.state_names),
            "symbols": list(self.symbol_names),
            "pi": self.pi.tolist(),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "quantizer": self.thresholds.to_dict(),
            "provenance": _plain(self.provenance),
        }

    def save(self, path) -> Path:
        """Write λ, the state/symbol names, the quantizer thresholds and the provenance to a
        human-readable YAML file (one matrix row per line). Returns the path."""
        path = Path(path)
        header = (f"# spas tissue-interaction HMM ({self.kind}), section III of the paper.\n"
                  f"# A[i][j] = P(state j at k+1 | state i at k), rows/columns in 'states' order;"
                  f"\n# B[i][m] = P(symbol m | state i), columns in 'symbols' (Table II) order.\n")
        text = yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None,
                              width=1000)
        path.write_text(header + text)
        return path

    @classmethod
    def from_dict(cls, data, where: str = ""):
        where = where or cls.__name__
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a YAML mapping with fields format, version, "
                             f"kind, states, symbols, pi, A, B, quantizer, got "
                             f"{type(data).__name__}")
        for name in ("format", "version", "kind", "states", "symbols", "pi", "A", "B",
                     "quantizer"):
            if name not in data:
                raise ValueError(f"{where}: field '{name}' is missing")
        if data["format"] != MODEL_FORMAT:
            raise ValueError(f"{where}: field 'format': expected {MODEL_FORMAT!r}, got "
                             f"{data['format']!r}")
        if data["version"] != MODEL_VERSION:
            raise ValueError(f"{where}: field 'version': expected {MODEL_VERSION}, got "
                             f"{data['version']!r}")
        if data["kind"] != cls.kind:
            raise ValueError(f"{where}: field 'kind': expected {cls.kind!r} ({cls.__name__}), "
                             f"got {data['kind']!r}")
        if data["states"] != list(cls.state_names):
            raise ValueError(f"{where}: field 'states': expected {list(cls.state_names)}, got "
                             f"{data['states']!r}")
        if data["symbols"] != list(cls.symbol_names):
            raise ValueError(f"{where}: field 'symbols': expected {list(cls.symbol_names)}, got "
                             f"{data['symbols']!r}")
        provenance = data.get("provenance") or {}
        if not isinstance(provenance, dict):
            raise ValueError(f"{where}: field 'provenance': expected a mapping, got "
                             f"{provenance!r}")
        thresholds = QuantizerThresholds.from_dict(data["quantizer"], where)
        return cls(data["A"], data["B"], data["pi"], thresholds=thresholds,
                   provenance=provenance, _where=where)

    @classmethod
    def load(cls, path):
        """Read a model file written by `save`. A missing file raises FileNotFoundError; a file
        that cannot be read, is not YAML, lacks a field or holds a wrong-shape / non-stochastic /
        off-pattern matrix raises ValueError; both messages name the file (and the field)."""
        path = Path(path)
        where = f"tissue HMM model file {path}"
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise FileNotFoundError(errno.ENOENT, "tissue HMM model file not found",
                                    str(path)) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"{where}: cannot be read: {exc}") from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{where}: malformed YAML: {exc}".replace("\n", " ")) from None
        return cls.from_dict(data, where)

    def to_hmmlearn(self, startprob=None):
        """The same λ as an hmmlearn `CategoricalHMM` (imports hmmlearn; for tests/analysis)."""
        from hmmlearn.hmm import CategoricalHMM

        model = CategoricalHMM(n_components=self.n_states, n_features=N_SYMBOLS,
                               init_params="", params="")
        model.startprob_ = np.array(self.pi if startprob is None else startprob, dtype=float)
        model.transmat_ = np.array(self.A)
        model.emissionprob_ = np.array(self.B)
        return model


class CircularHMM(DiscreteHMM):
    """The circular 4-state HMM of Fig. 4 / Table I: states S1 NT, S2 NTT, S3 TT, S4 NNTT (0..3),
    A non-zero only on self-transitions and S1→S2→S3→S4→S1 (`RING_MASK`), B over the 11 Table II
    symbols, π = [1, 0, 0, 0] by default. Touching ⇔ S3.

    `CircularHMM(A, B, pi=None, *, thresholds=None, provenance=None)` validates shapes 4×4, 4×11,
    (4,), stochastic rows and the ring's zeros (ValueError naming the field).
    """

    kind = "circular_4_state"
    state_names = STATE_NAMES
    mask = RING_MASK
    touching_state = S3_TT
    default_pi = PI


# ============================================================================================
# Labels and training (Baum-Welch, hmmlearn)
# ============================================================================================


def contact_labels(contact, k: int) -> np.ndarray:
    """Per-cycle true contact (bool) → Table I state labels (0..3) for supervised training.

    S3 (TT) on every contact cycle; S2 (NTT) on the k cycles before each onset; S4 (NNTT) on the k
    cycles after each release; S1 (NT) elsewhere. k >= 1 cycles.
    A free gap between a release and the next onset that is shorter than 2k + 1 cycles keeps one
    S1 cycle in its middle and shares the rest: S4 on the first ceil((g - 1) / 2) cycles, S2 on
    the last floor((g - 1) / 2) (so gaps of >= 3 cycles give ring-legal labels S3→S4→S1→S2→S3;
    a 1- or 2-cycle gap cannot be legal and its forbidden transition is not counted in training).
    Before the first onset: S1 then up to k S2; after the last release: up to k S4 then S1.
    Example, k = 2: contact 0 0 0 0 1 1 0 0 0 0 0 → labels S1 S1 S2 S2 S3 S3 S4 S4 S1 S1 S1.
    """
    c = np.asarray(contact)
    if c.ndim != 1:
        raise ValueError(f"contact_labels: contact: expected a 1-D array, got shape {c.shape}")
    if c.dtype != bool:
        if not np.all(np.isin(c, (0, 1))):
            raise ValueError("contact_labels: contact: expected booleans (or 0/1)")
        c = c.astype(bool)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"contact_labels: k: expected an int >= 1 (cycles), got {k!r}")
    T = c.size
    labels = np.where(c, S3_TT, S1_NT).astype(np.int64)
    # free runs [start, stop) and whether contact bounds them on the left / right
    edges = np.flatnonzero(np.diff(np.concatenate(([1], c.astype(np.int8), [1]))))
    for start, stop in zip(edges[0::2], edges[1::2]):
        g = stop - start
        after_release, before_onset = start > 0, stop < T
        if after_release and before_onset and g < 2 * k + 1:
            n4, n2 = g // 2, (g - 1) // 2  # ceil((g - 1) / 2), floor((g - 1) / 2)
        else:
            n4 = min(k, g) if after_release else 0
            n2 = min(k, g - n4) if before_onset else 0
        labels[start:start + n4] = S4_NNTT
        labels[stop - n2:stop] = S2_NTT
    return labels


def _check_sequences(sequences, name: str, n_values: int) -> list:
    if isinstance(sequences, np.ndarray) and sequences.ndim == 1:
        sequences = [sequences]
    if not isinstance(sequences, Sequence) and not isinstance(sequences, np.ndarray):
        raise ValueError(f"{name}: expected a list of 1-D integer arrays")
    out = []
    for i, seq in enumerate(sequences):
        arr = np.asarray(seq)
        if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"{name}[{i}]: expected a non-empty 1-D integer array, got dtype "
                             f"{arr.dtype} shape {arr.shape}")
        if arr.min() < 0 or arr.max() >= n_values:
            raise ValueError(f"{name}[{i}]: values must be in 0..{n_values - 1}, got "
                             f"{arr.min()}..{arr.max()}")
        out.append(arr.astype(np.int64))
    if not out:
        raise ValueError(f"{name}: no sequences")
    return out


def label_counts(symbol_sequences, label_sequences, mask):
    """Labelled transition counts (S×S, zero outside `mask`), emission counts (S×11) and the
    number of labelled transitions outside `mask` (not counted)."""
    mask = np.asarray(mask, dtype=bool)
    S = mask.shape[0]
    symbols = _check_sequences(symbol_sequences, "symbol_sequences", N_SYMBOLS)
    labels = _check_sequences(label_sequences, "label_sequences", S)
    if len(symbols) != len(labels):
        raise ValueError(f"label_sequences: {len(labels)} sequences for {len(symbols)} symbol "
                         f"sequences")
    trans = np.zeros((S, S))
    emit = np.zeros((S, N_SYMBOLS))
    for i, (o, q) in enumerate(zip(symbols, labels)):
        if o.size != q.size:
            raise ValueError(f"label_sequences[{i}]: length {q.size} != symbol_sequences[{i}] "
                             f"length {o.size}")
        np.add.at(emit, (q, o), 1.0)
        np.add.at(trans, (q[:-1], q[1:]), 1.0)
    forbidden = int(trans[~mask].sum())
    trans[~mask] = 0.0
    return trans, emit, forbidden


def supervised_estimate(symbol_sequences, label_sequences, mask, smoothing: float = 1.0):
    """Counts of labelled transitions and emissions + `smoothing` pseudo-counts → (A, B, n):
    A = normalised (counts + smoothing) on the allowed entries of `mask` only (its zeros stay
    zero), B = normalised (counts + smoothing); n = labelled transitions outside `mask`
    (not counted)."""
    _check_positive(smoothing, "smoothing")
    mask = np.asarray(mask, dtype=bool)
    trans, emit, forbidden = label_counts(symbol_sequences, label_sequences, mask)
    A = (trans + smoothing) * mask
    A /= A.sum(axis=1, keepdims=True)
    B = (emit + smoothing) / (emit + smoothing).sum(axis=1, keepdims=True)
    return A, B, forbidden


def _check_positive(value, name: str, allow_zero: bool = False) -> None:
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or value < 0 or (value == 0 and not allow_zero)):
        raise ValueError(f"{name}: expected a finite number {'>=' if allow_zero else '>'} 0, "
                         f"got {value!r}")


@dataclass
class TrainingReport:
    """What `train_circular_hmm` did. log_likelihood[i] = log P(all sequences | λ_i) before the
    i-th M-step (hmmlearn's monitor); off_ring_mass = largest |A| entry outside the mask after EM,
    before the zeros were re-imposed (0.0 expected: hmmlearn keeps zero transitions zero);
    agreement_* = fraction of frames where the full-sequence Viterbi path equals the labels, for
    the supervised initial model and the trained one; touching_f1_* = F1 of "state ==
    touching_state" on that path against the labels' touching frames. S1/S2 and S4/S1 differ
    only by context, so the 4-state agreement can drop under EM while touching stays right."""

    n_sequences: int
    n_frames: int
    iterations: int
    converged: bool
    log_likelihood: list
    forbidden_label_transitions: int
    off_ring_mass: float
    agreement_init: float
    agreement_trained: float
    touching_f1_init: float
    touching_f1_trained: float

    def summary(self) -> str:
        ll = (f"{self.log_likelihood[0]:.1f} → {self.log_likelihood[-1]:.1f}"
              if self.log_likelihood else "n/a")
        state = "converged" if self.converged else "not converged"
        return (f"{self.n_sequences} sequences, {self.n_frames} frames; Baum-Welch "
                f"{self.iterations} iterations ({state}), log-likelihood {ll}; full-sequence "
                f"Viterbi vs labels, initial → trained: state agreement "
                f"{self.agreement_init:.3f} → {self.agreement_trained:.3f}, touching F1 "
                f"{self.touching_f1_init:.3f} → {self.touching_f1_trained:.3f}; forbidden label "
                f"transitions {self.forbidden_label_transitions}; off-mask mass after EM "
                f"{self.off_ring_mass:g}")


def train_hmm(model_cls, symbol_sequences, label_sequences, *,
              thresholds: QuantizerThresholds | None = None, smoothing: float = 1.0,
              n_iter: int = 100, tol: float = 1e-3, anchor: float = 0.0,
              progress: Callable[[int, int, float], None] | None = None,
              provenance: dict | None = None):
    """Supervised initialisation from labels, then Baum-Welch (hmmlearn `CategoricalHMM`,
    init_params="", params="te": π fixed, A and B re-estimated; several sequences via `lengths`)
    for any `DiscreteHMM` subclass. Returns (model, TrainingReport).

    The EM uses Dirichlet priors of `smoothing` pseudo-counts (transmat_prior on the allowed
    entries, emissionprob_prior on all of B) so no emission probability collapses to exactly 0
    and an unseen symbol cannot make a window impossible online. hmmlearn's M-step keeps zero
    transitions zero (np.where(transmat_ == 0, 0, ...)); the report records the off-mask mass it
    left (0.0) and the mask is re-imposed anyway. `progress(iteration, n_iter, log_likelihood)`
    is called after each EM iteration; EM stops when the log-likelihood gains less than `tol`.
    n_iter = 0 returns the supervised estimate itself.

    anchor >= 0 adds `anchor` × the labelled counts to those Dirichlet priors (semi-supervised
    MAP-EM): 0 is plain Baum-Welch from the supervised start; larger values hold A and B nearer
    the labelled estimate, against EM re-purposing a state (e.g. S2 as "moving in").
    """
    from hmmlearn.hmm import CategoricalHMM

    if isinstance(n_iter, bool) or not isinstance(n_iter, int) or n_iter < 0:
        raise ValueError(f"n_iter: expected an int >= 0, got {n_iter!r}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol: expected a finite number >= 0, got {tol!r}")
    thresholds = thresholds or DEFAULT_THRESHOLDS
    mask = model_cls.mask
    _check_positive(anchor, "anchor", allow_zero=True)
    A0, B0, forbidden = supervised_estimate(symbol_sequences, label_sequences, mask, smoothing)
    trans, emit, _ = label_counts(symbol_sequences, label_sequences, mask)
    symbols = _check_sequences(symbol_sequences, "symbol_sequences", N_SYMBOLS)
    labels = _check_sequences(label_sequences, "label_sequences", len(model_cls.state_names))
    init = model_cls(A0, B0, thresholds=thresholds)

    hmm = CategoricalHMM(n_components=init.n_states, n_features=N_SYMBOLS, init_params="",
                         params="te", n_iter=1, startprob_prior=1.0,
                         transmat_prior=np.where(mask, 1.0 + smoothing + anchor * trans, 1.0),
                         emissionprob_prior=1.0 + smoothing + anchor * emit,
                         implementation="log")
    hmm.startprob_ = np.array(init.pi)
    hmm.transmat_ = A0.copy()
    hmm.emissionprob_ = B0.copy()
    X = np.concatenate(symbols).reshape(-1, 1)
    lengths = [s.size for s in symbols]
    log_likelihood: list = []
    converged = False
    for iteration in range(1, n_iter + 1):
        hmm.fit(X, lengths)  # one EM iteration from the current λ (init_params="")
        log_likelihood.append(float(hmm.monitor_.history[-1]))
        if progress is not None:
            progress(iteration, n_iter, log_likelihood[-1])
        if len(log_likelihood) > 1 and log_likelihood[-1] - log_likelihood[-2] < tol:
            converged = True
            break
    A = np.array(hmm.transmat_)
    off_ring = float(np.abs(A[~mask]).max()) if np.any(~mask) else 0.0
    A = A * mask
    A /= A.sum(axis=1, keepdims=True)
    B = np.array(hmm.emissionprob_)
    B /= B.sum(axis=1, keepdims=True)

    info = {"n_sequences": len(symbols), "n_frames": int(X.shape[0]),
            "baum_welch_iterations": len(log_likelihood), "converged": converged,
            "final_log_likelihood": log_likelihood[-1] if log_likelihood else None,
            "smoothing": float(smoothing), "tol": float(tol)}
    model = model_cls(A, B, thresholds=thresholds,
                      provenance={**(provenance or {}), "training": info})

    def agreement(m) -> tuple:
        paths = np.concatenate([viterbi(m, o)[1] for o in symbols])
        truth = np.concatenate(labels)
        touching, touched = paths == m.touching_state, truth == m.touching_state
        denominator = touching.sum() + touched.sum()
        f1 = 2.0 * np.sum(touching & touched) / denominator if denominator else 1.0
        return float(np.mean(paths == truth)), float(f1)

    (agree_init, f1_init), (agree_trained, f1_trained) = agreement(init), agreement(model)
    report = TrainingReport(len(symbols), int(X.shape[0]), len(log_likelihood), converged,
                            log_likelihood, forbidden, off_ring, agree_init, agree_trained,
                            f1_init, f1_trained)
    return model, report


def train_circular_hmm(symbol_sequences, label_sequences, *,
                       thresholds: QuantizerThresholds | None = None, smoothing: float = 1.0,
                       n_iter: int = 100, tol: float = 1e-3, anchor: float = 0.0,
                       progress: Callable[[int, int, float], None] | None = None,
                       provenance: dict | None = None) -> tuple[CircularHMM, TrainingReport]:
    """Train the circular HMM (section III: "A and B can be estimated using a sequence of
    observations with known states ... using the Baum-Welch method"): symbol sequences (0..10)
    with their 4-state labels (`contact_labels`) → (CircularHMM, TrainingReport); see `train_hmm`.
    """
    return train_hmm(CircularHMM, symbol_sequences, label_sequences, thresholds=thresholds,
                     smoothing=smoothing, n_iter=n_iter, tol=tol, anchor=anchor, progress=progress,
                     provenance=provenance)


# ============================================================================================
# Decoding: Viterbi (eq. 5)
# ============================================================================================


def viterbi(model: DiscreteHMM, symbols, log_prior=None) -> tuple[float, np.ndarray]:
    """Full-sequence log-space Viterbi: symbols (1-D, 0..10) → (log max_Q P(Q, O | λ), best path).
    The first state is drawn from π, or from exp(log_prior) if given (log probabilities, (S,))."""
    o = _check_sequences([symbols], "symbols", N_SYMBOLS)[0]
    log_start = model.log_pi if log_prior is None else np.asarray(log_prior, dtype=float)
    log_delta = log_start + model.log_B_T[o[0]]
    psi = np.zeros((o.size, model.n_states), dtype=np.intp)
    for t in range(1, o.size):
        scores = log_delta[:, None] + model.log_A
        psi[t] = scores.argmax(axis=0)
        log_delta = scores.max(axis=0) + model.log_B_T[o[t]]
    path = np.empty(o.size, dtype=np.int64)
    path[-1] = int(log_delta.argmax())
    for t in range(o.size - 1, 0, -1):
        path[t - 1] = psi[t, path[t]]
    return float(log_delta.max()), path


def _symbol_index(symbol, who: str) -> int:
    """A Table II symbol index 0..10 (any int-like), or ValueError naming the caller."""
    try:
        value = operator.index(symbol)
    except TypeError:
        value = -1
    if not 0 <= value < N_SYMBOLS:
        raise ValueError(f"{who}: symbol must be an int in 0..10, got {symbol!r}")
    return value


class WindowedViterbi:
    """Online detector of eq. (5): at cycle k, Viterbi over O = o_{k-n} … o_{k-1} o_k (the n
    previous observations and the current one, n + 1 symbols; fewer at start-up) and return
    q_k = argmax_i δ_k(i), the last state of the best path. Touching ⇔ q_k == S3.

    prior: distribution of q_{k-n}, the window's first state.
      "pi"        π of λ for every window — eq. (5) literally (λ includes π = S1).
      "filtered"  the forward-filtered prediction P(q_{k-n} | o_0 … o_{k-n-1}, λ), carried along
                  as observations leave the window (π until the window first fills), so a long
                  contact without force or gripper symbols is not forgotten after n cycles.
    `posteriors` (after each push): P(q_k | window, prior), forward-filtered over the same window
    (scaled forward algorithm) — the state posteriors the node publishes.

    Per push: O(n·S²) with log A, log B and every buffer precomputed; no array allocation in the
    recursion. `state`, `touching`, `posteriors`, `log_delta`, `window_prior` describe the last
    push; the arrays are internal buffers, overwritten by the next push (copy to keep).
    """

    def __init__(self, model: DiscreteHMM, n: int, prior: str = "pi"):
        if not isinstance(model, DiscreteHMM):
            raise ValueError(f"WindowedViterbi: model: expected a DiscreteHMM, got "
                             f"{type(model).__name__}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"WindowedViterbi: n: expected an int >= 1 (previous observations "
                             f"in the window), got {n!r}")
        if prior not in ("pi", "filtered"):
            raise ValueError(f"WindowedViterbi: prior: expected 'pi' or 'filtered', got "
                             f"{prior!r}")
        self.model = model
        self.n = int(n)
        self.prior = prior
        S = model.n_states
        self._L = self.n + 1
        self._log_A = model.log_A
        self._A = model.A
        # one row view per symbol: log B[:, o] and B[:, o] without indexing in the loop
        self._log_B_rows = [model.log_B_T[o] for o in range(N_SYMBOLS)]
        self._B_rows = [model.B_T[o] for o in range(N_SYMBOLS)]
        self._scores = np.empty((S, S))
        self._tmp = np.empty(S)
        self.log_delta = np.empty(S)
        self._log_delta_column = self.log_delta[:, None]
        self.posteriors = np.empty(S)
        self.window_prior = np.empty(S)
        self._log_window_prior = np.empty(S)
        self._uniform = np.full(S, 1.0 / S)
        self.reset()

    def reset(self) -> None:
        """Forget the window (start of a run): the next push is o_0, drawn from π."""
        self._buf = [0] * (2 * self._L)  # each symbol stored twice: window = contiguous slice
        self._count = 0
        self._head = 0
        self.window_prior[:] = self.model.pi
        self._log_window_prior[:] = self.model.log_pi
        self.state = S1_NT
        self.log_delta.fill(-np.inf)
        self.posteriors[:] = self.model.pi

    @property
    def touching(self) -> bool:
        return self.state == self.model.touching_state

    def window(self) -> np.ndarray:
        """The symbols of the current window, oldest first (allocates; for tests/inspection)."""
        return np.array(self._buf[self._head:self._head + self._count], dtype=np.int64)

    def push(self, symbol: int) -> int:
        """Append this cycle's symbol (0..10) and return q_k (0..S-1) of eq. (5)."""
        symbol = _symbol_index(symbol, "WindowedViterbi.push")
        L, buf = self._L, self._buf
        if self._count < L:
            buf[self._count] = buf[self._count + L] = symbol
            self._count += 1
        else:
            if self.prior == "filtered":
                self._absorb(buf[self._head])
            buf[self._head] = buf[self._head + L] = symbol
            self._head = (self._head + 1) % L
        start, stop = self._head, self._head + self._count
        log_delta, column, scores = self.log_delta, self._log_delta_column, self._scores
        alpha, tmp, log_A, A = self.posteriors, self._tmp, self._log_A, self._A
        log_B_rows, B_rows = self._log_B_rows, self._B_rows
        o = buf[start]
        np.add(self._log_window_prior, log_B_rows[o], out=log_delta)
        np.multiply(self.window_prior, B_rows[o], out=alpha)
        for t in range(start + 1, stop):
            o = buf[t]
            # δ_t(j) = max_i [δ_{t-1}(i) + log a_ij] + log b_j(o_t)
            np.add(column, log_A, out=scores)
            scores.max(axis=0, out=log_delta)
            np.add(log_delta, log_B_rows[o], out=log_delta)
            # α_t(j) = [Σ_i α_{t-1}(i) a_ij] b_j(o_t), rescaled every 8 steps against underflow
            np.dot(alpha, A, out=tmp)
            np.multiply(tmp, B_rows[o], out=alpha)
            if not (t - start) & 7:
                self._normalise(alpha)
        self._normalise(alpha)
        self.state = int(log_delta.argmax())
        return self.state

    def _normalise(self, p: np.ndarray) -> None:
        total = p.sum()
        if total > 0.0:
            np.divide(p, total, out=p)
        else:  # the window is impossible under λ (only with zeros in B): no information
            p[:] = self._uniform

    def _absorb(self, leaving: int) -> None:
        """Window prior for q_{k-n}: P(q_{k-n-1} | …) ⊙ B[:, o_{k-n-1}], normalised, then · A."""
        p = self.window_prior
        np.multiply(p, self._B_rows[leaving], out=self._tmp)
        self._normalise(self._tmp)
        np.dot(self._tmp, self._A, out=p)
        with np.errstate(divide="ignore"):
            np.log(p, out=self._log_window_prior)


class IncrementalWindowedViterbi(WindowedViterbi):
    """The windowed Viterbi of eq. (5) without re-decoding the window at every push: the same
    decoder as `WindowedViterbi` (same arguments, `push`, `state`, `posteriors`, `log_delta`,
    `window_prior`), amortised O(S³) per push instead of O(n·S²).

    The window's recursion is a product of per-symbol matrices: with the window o_{k-n} … o_k,
    δ_k = v ⊗ M(o_{k-n+1}) ⊗ … ⊗ M(o_k) in the (max, +) algebra, v(i) = log prior(i) +
    log b_i(o_{k-n}), M(o)[i, j] = log a_ij + log b_j(o); and the forward filter α_k ∝
    w · N(o_{k-n+1}) ⋯ N(o_k), w(i) = prior(i) b_i(o_{k-n}), N(o)[i, j] = a_ij b_j(o) — the same
    recursions as `WindowedViterbi.push`, grouped differently (both products are associative).
    The n matrices of the window are a sliding queue kept as two stacks: new symbols go on the
    back stack, whose product is updated with one matrix product per push; the front stack
    holds the suffix products of the older symbols, so dropping the oldest symbol is a pointer
    step. When the front runs empty, the back stack's n symbols become the front and their
    suffix products are computed once (n matrix products): amortised one product of each kind
    per push, but that push costs O(n). Each push then multiplies v by (at most) two matrices.
    The N-products are rescaled by their largest entry (α is normalised; the scale cancels).

    Equal to `WindowedViterbi` up to floating-point rounding (the products are associated
    differently): the same states wherever the best final scores are not tied within rounding,
    log_delta and posteriors to ~1e-12 relative (test_tissue_hmm: random models and inputs).
    """

    def __init__(self, model: DiscreteHMM, n: int, prior: str = "pi"):
        super().__init__(model, n, prior)
        S, m = model.n_states, self.n
        # per symbol: M(o) = log A + log B[:, o] (columns), N(o) = A · diag(B[:, o])
        self._M = np.stack([self._log_A + model.log_B_T[o][None, :] for o in range(N_SYMBOLS)])
        self._N = np.stack([self._A * model.B_T[o][None, :] for o in range(N_SYMBOLS)])
        self._front_log = np.empty((m, S, S))
        self._front_lin = np.empty((m, S, S))
        self._front_syms = [0] * m
        self._back_syms = [0] * m
        self._back_log = np.empty((S, S))
        self._back_lin = np.empty((S, S))
        self._cube = np.empty((S, S, S))
        self._mat = np.empty((S, S))
        self._vec = np.empty(S)

    def reset(self) -> None:
        super().reset()
        self._head_sym = -1  # o_{k-n}: the window's first symbol (the vector v)
        self._front_lo = self._front_hi = 0  # front stack: suffix products [lo, hi)
        self._back_len = 0

    # -- (max, +) and (+, ×) products into preallocated buffers ---------------------------
    def _maxplus(self, X: np.ndarray, Y: np.ndarray, out: np.ndarray) -> None:
        """out = X ⊗ Y: out[i, j] = max_k X[i, k] + Y[k, j] (out may be X or Y)."""
        np.add(X[:, :, None], Y[None, :, :], out=self._cube)
        self._cube.max(axis=1, out=out)

    def _lin(self, X: np.ndarray, Y: np.ndarray, out: np.ndarray) -> None:
        """out = X · Y rescaled by its largest entry (out may not be X or Y)."""
        np.dot(X, Y, out=out)
        top = out.max()
        if top > 0.0:
            np.divide(out, top, out=out)

    def _push_back(self, o: int) -> None:
        if self._back_len == 0:
            self._back_log[:] = self._M[o]
            self._back_lin[:] = self._N[o]
        else:
            self._maxplus(self._back_log, self._M[o], self._back_log)
            self._lin(self._back_lin, self._N[o], self._mat)
            self._back_lin[:] = self._mat
        self._back_syms[self._back_len] = o
        self._back_len += 1

    def _pop_front(self) -> int:
        """Drop the oldest matrix of the window; its symbol."""
        if self._front_lo == self._front_hi:  # front empty: the back stack becomes the front
            k = self._back_len
            syms, F_log, F_lin = self._back_syms, self._front_log, self._front_lin
            F_log[k - 1] = self._M[syms[k - 1]]
            F_lin[k - 1] = self._N[syms[k - 1]]
            for i in range(k - 2, -1, -1):
                self._maxplus(self._M[syms[i]], F_log[i + 1], F_log[i])
                self._lin(self._N[syms[i]], F_lin[i + 1], F_lin[i])
            self._front_syms[:k] = syms[:k]
            self._front_lo, self._front_hi, self._back_len = 0, k, 0
        o = self._front_syms[self._front_lo]
        self._front_lo += 1
        return o

    def push(self, symbol: int) -> int:
        """Append this cycle's symbol (0..10) and return q_k (0..S-1) of eq. (5)."""
        value = _symbol_index(symbol, "IncrementalWindowedViterbi.push")
        if self._count == 0:
            self._head_sym = value
        elif self._count < self._L:
            self._push_back(value)
        else:  # full: o_{k-n-1} leaves, o_{k-n} becomes the first symbol, o_k joins
            if self.prior == "filtered":
                self._absorb(self._head_sym)
            self._head_sym = self._pop_front()
            self._push_back(value)
        if self._count < self._L:
            self._count += 1
        log_delta, alpha, vec = self.log_delta, self.posteriors, self._vec
        h = self._head_sym
        np.add(self._log_window_prior, self._log_B_rows[h], out=log_delta)
        np.multiply(self.window_prior, self._B_rows[h], out=alpha)
        if self._front_lo < self._front_hi:
            F = self._front_lo
            self._vecmaxplus(log_delta, self._front_log[F])
            np.dot(alpha, self._front_lin[F], out=vec)
            self._normalise(vec)
            alpha[:] = vec
        if self._back_len:
            self._vecmaxplus(log_delta, self._back_log)
            np.dot(alpha, self._back_lin, out=vec)
            alpha[:] = vec
        self._normalise(alpha)
        self.state = int(log_delta.argmax())
        return self.state

    def _vecmaxplus(self, v: np.ndarray, X: np.ndarray) -> None:
        """v = v ⊗ X in place: v[j] = max_i v[i] + X[i, j]."""
        np.add(self._log_delta_column, X, out=self._scores)
        self._scores.max(axis=0, out=v)

    def window(self) -> np.ndarray:
        """The symbols of the current window, oldest first (allocates; for tests/inspection)."""
        if self._count == 0:
            return np.zeros(0, dtype=np.int64)
        front = self._front_syms[self._front_lo:self._front_hi]
        return np.array([self._head_sym] + front + self._back_syms[:self._back_len],
                        dtype=np.int64)


DECODERS = {"redecode": WindowedViterbi, "incremental": IncrementalWindowedViterbi}
"""The windowed Viterbi of eq. (5) by name (the tissue detector's `decoder` parameter):
`redecode` decodes the window anew at each push, O(n·S²); `incremental` keeps its products,
amortised O(S³) whatever n, equal up to rounding."""


def decode_windowed(model: DiscreteHMM, symbols, n: int, prior: str = "pi", *,
                    incremental: bool = False):
    """Offline replay of `WindowedViterbi` over a symbol array → (states (T,), posteriors (T, S)),
    identical to pushing the symbols one by one online. incremental: replay
    `IncrementalWindowedViterbi` instead (equal up to rounding; faster for a large n)."""
    o = _check_sequences([symbols], "symbols", N_SYMBOLS)[0]
    decoder = (IncrementalWindowedViterbi if incremental else WindowedViterbi)(model, n, prior)
    states = np.empty(o.size, dtype=np.int64)
    posteriors = np.empty((o.size, model.n_states))
    for k, symbol in enumerate(o.tolist()):
        states[k] = decoder.push(symbol)
        posteriors[k] = decoder.posteriors
    return states, posteriors
