"""Baselines for the comparison the paper asks for in its conclusions ("a comparative between
different HMM types ... with different actions (grasping, pushing, etc.)"), on the same Table II
symbols / compensated forces as the circular 4-state HMM of `tissue_hmm`:

- `TwoStateHMM`: a fully connected 2-state HMM, states NT (0, not touching) and TT (1, touching),
  π = [1, 0]; trained the same way (`train_two_state_hmm`: labels straight from the contact flag,
  counts + smoothing, then Baum-Welch with hmmlearn) and decoded with the same eq. (5) windowed
  Viterbi (`tissue_viterbi.WindowedViterbi`). Touching ⇔ TT.
- `ForceThresholdDetector`: no model at all, touching when the compensated force modulus F_t
  crosses F_on and until it falls below F_off (hysteresis).

Pure numpy, no rclpy; hmmlearn only inside training.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from spas_control.tissue_hmm import DiscreteHMM, check_sequences
from spas_control.tissue_quantizer import QuantizerThresholds
from spas_control.tissue_training import TrainingReport, train_hmm

NT, TT = 0, 1
TWO_STATE_NAMES = ("NT", "TT")


class TwoStateHMM(DiscreteHMM):
    """λ = (A, B, π) with 2 states NT/TT (0/1), A any 2×2 stochastic matrix, B 2×11 over the
    Table II symbols, π = [1, 0] by default. Same validation and YAML file as `CircularHMM`
    (kind 'two_state')."""

    kind = "two_state"
    state_names = TWO_STATE_NAMES
    mask = np.ones((2, 2), dtype=bool)
    mask.setflags(write=False)
    touching_state = TT
    default_pi = (1.0, 0.0)


def two_state_labels(contact) -> np.ndarray:
    """Per-cycle true contact (bool or 0/1) → 2-state labels: TT (1) in contact, NT (0) else."""
    c = np.asarray(contact)
    if c.ndim != 1 or not np.all(np.isin(c, (0, 1))):
        raise ValueError(f"two_state_labels: contact: expected a 1-D boolean array, got dtype "
                         f"{c.dtype} shape {c.shape}")
    return c.astype(np.int64)


def train_two_state_hmm(symbol_sequences, contact_sequences, *,
                        thresholds: QuantizerThresholds | None = None, smoothing: float = 1.0,
                        n_iter: int = 100, tol: float = 1e-3, anchor: float = 0.0,
                        progress: Callable[[int, int, float], None] | None = None,
                        provenance: dict | None = None) -> tuple[TwoStateHMM, TrainingReport]:
    """Symbol sequences (0..10) + per-cycle contact flags → (TwoStateHMM, TrainingReport),
    trained like the circular model (`tissue_training.train_hmm`)."""
    if isinstance(contact_sequences, np.ndarray) and contact_sequences.ndim == 1:
        contact_sequences = [contact_sequences]
    labels = [two_state_labels(c) for c in contact_sequences]
    check_sequences(labels, "contact_sequences", 2)
    return train_hmm(TwoStateHMM, symbol_sequences, labels, thresholds=thresholds,
                     smoothing=smoothing, n_iter=n_iter, tol=tol, anchor=anchor, progress=progress,
                     provenance=provenance)


class ForceThresholdDetector:
    """Touching ⇔ the compensated force modulus F_t (N) rose above F_on_n and has not yet fallen
    below F_off_n (hysteresis; F_off_n <= F_on_n). A value exactly at a threshold changes nothing.
    Defaults F_on = F_max = 2 N, F_off = F_min = 1 N, the paper's thresholds. It cannot tell a
    tissue force from an abdominal-wall force: that is what the HMMs' movement context is for.
    """

    def __init__(self, F_on_n: float = 2.0, F_off_n: float = 1.0):
        for name, value in (("F_on_n", F_on_n), ("F_off_n", F_off_n)):
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value < 0.0):
                raise ValueError(f"ForceThresholdDetector: {name} must be a finite number >= 0, "
                                 f"got {value!r}")
        if F_off_n > F_on_n:
            raise ValueError(f"ForceThresholdDetector: F_off_n ({F_off_n}) must be <= F_on_n "
                             f"({F_on_n})")
        self.F_on_n = float(F_on_n)
        self.F_off_n = float(F_off_n)
        self.touching = False

    def reset(self) -> None:
        self.touching = False

    def update(self, F_t_n: float) -> bool:
        """One control cycle (online) → touching."""
        if not math.isfinite(F_t_n):
            raise ValueError(f"ForceThresholdDetector.update: F_t_n must be finite, got "
                             f"{F_t_n!r}")
        if F_t_n > self.F_on_n:
            self.touching = True
        elif F_t_n < self.F_off_n:
            self.touching = False
        return self.touching

    def detect(self, F_t_n) -> np.ndarray:
        """Offline, vectorised: a force sequence (1-D, N) → touching per cycle, starting from
        not touching (the online state is left alone). Same result as calling `update` in turn:
        each cycle takes the side of the latest threshold crossing."""
        F = np.asarray(F_t_n, dtype=float)
        if F.ndim != 1 or not np.all(np.isfinite(F)):
            raise ValueError(f"ForceThresholdDetector.detect: F_t_n: expected a finite 1-D "
                             f"array, got shape {F.shape}")
        k = np.arange(F.size)
        last_on = np.maximum.accumulate(np.where(F > self.F_on_n, k, -1))
        last_off = np.maximum.accumulate(np.where(F < self.F_off_n, k, -1))
        return last_on > last_off
