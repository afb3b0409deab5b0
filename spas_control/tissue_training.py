"""Training λ of the tissue HMMs (section III: "λ estimated with Baum-Welch").

In: per-run Table II symbol sequences (0..10) and per-cycle true contact. `contact_labels` turns
contact into Table I state labels (S3 in contact, S2/S4 on the k cycles before an onset / after
a release); `supervised_estimate` counts transitions and emissions under the model's zero
pattern (Laplace smoothing); `train_hmm` / `train_circular_hmm` refine that with Baum-Welch
(hmmlearn, imported inside) keeping the ring's zeros, and report how they agree with the labels
(`TrainingReport`). Out: a `DiscreteHMM` (`tissue_hmm`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spas_control.tissue_hmm import (
    S1_NT,
    S2_NTT,
    S3_TT,
    S4_NNTT,
    CircularHMM,
    check_sequences,
)
from spas_control.tissue_quantizer import DEFAULT_THRESHOLDS, N_SYMBOLS, QuantizerThresholds
from spas_control.tissue_viterbi import viterbi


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


def label_counts(symbol_sequences, label_sequences, mask):
    """Labelled transition counts (S×S, zero outside `mask`), emission counts (S×11) and the
    number of labelled transitions outside `mask` (not counted)."""
    mask = np.asarray(mask, dtype=bool)
    S = mask.shape[0]
    symbols = check_sequences(symbol_sequences, "symbol_sequences", N_SYMBOLS)
    labels = check_sequences(label_sequences, "label_sequences", S)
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
    symbols = check_sequences(symbol_sequences, "symbol_sequences", N_SYMBOLS)
    labels = check_sequences(label_sequences, "label_sequences", len(model_cls.state_names))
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
