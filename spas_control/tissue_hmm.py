"""The circular 4-state HMM λ = (A, B, π) of section III (Fig. 4, Table I) and its model file.

States S1 NT, S2 NTT, S3 TT, S4 NNTT → 0..3 in Table I's order; the tip touches tissue ⇔ S3.
A is non-zero only on self-transitions and S1→S2→S3→S4→S1 (`RING_MASK`), B is over the 11 Table II
symbols (`tissue_quantizer`), π = [1, 0, 0, 0]. `DiscreteHMM` validates λ (shapes, stochastic
rows, the zero pattern; ValueError naming the field) and reads/writes the YAML model file with
the quantizer thresholds it was trained with and its provenance; `CircularHMM` is the paper's.
Training: `tissue_training`; decoding (eq. (5)): `tissue_viterbi`. Pure numpy + PyYAML
(hmmlearn only inside `to_hmmlearn`).
"""

from __future__ import annotations

import errno
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from spas_control.tissue_quantizer import (
    DEFAULT_THRESHOLDS,
    N_SYMBOLS,
    SYMBOL_NAMES,
    QuantizerThresholds,
)

# --- Table I: states (0-based) -------------------------------------------------------------
S1_NT, S2_NTT, S3_TT, S4_NNTT = 0, 1, 2, 3
"""S1 not touching, S2 near to touch, S3 touching, S4 near to not touch (Table I)."""
STATE_NAMES = ("NT", "NTT", "TT", "NNTT")
N_STATES = 4


PI = (1.0, 0.0, 0.0, 0.0)
"""π of section III: "the initial state is always the first one" (S1)."""

RING_MASK = np.eye(N_STATES, dtype=bool) | np.roll(np.eye(N_STATES, dtype=bool), 1, axis=1)
"""Fig. 4's arrows: A[i, j] may be non-zero only for j = i (self) or j = i + 1 mod 4
(S1→S2→S3→S4→S1)."""
RING_MASK.setflags(write=False)

MODEL_FORMAT = "spas.tissue_hmm"
MODEL_VERSION = 1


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


def check_sequences(sequences, name: str, n_values: int) -> list:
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
