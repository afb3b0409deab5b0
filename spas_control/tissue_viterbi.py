"""Decoding the tissue HMM: the full-sequence Viterbi and the windowed Viterbi of eq. (5).

Eq. (5): at cycle k the state q_k is the last state of the most likely path over the n previous
observations (O_{k-n+1} … O_k), its prior the model's π (or the posterior carried in from the
window's left edge). In: a `DiscreteHMM` (`tissue_hmm`), symbols 0..10 one per cycle. Out: a
state 0..3 per cycle and the state posteriors. Two online decoders with the same states:
`WindowedViterbi` decodes the window anew at each push, O(n·S²); `IncrementalWindowedViterbi`
keeps its max-plus products, amortised O(S³) whatever n, equal up to rounding (`DECODERS` by
name). `decode_windowed` replays either offline.
"""

from __future__ import annotations

import operator

import numpy as np

from spas_control.tissue_hmm import S1_NT, DiscreteHMM, check_sequences
from spas_control.tissue_quantizer import N_SYMBOLS


def viterbi(model: DiscreteHMM, symbols, log_prior=None) -> tuple[float, np.ndarray]:
    """Full-sequence log-space Viterbi: symbols (1-D, 0..10) → (log max_Q P(Q, O | λ), best path).
    The first state is drawn from π, or from exp(log_prior) if given (log probabilities, (S,))."""
    o = check_sequences([symbols], "symbols", N_SYMBOLS)[0]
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
    o = check_sequences([symbols], "symbols", N_SYMBOLS)[0]
    decoder = (IncrementalWindowedViterbi if incremental else WindowedViterbi)(model, n, prior)
    states = np.empty(o.size, dtype=np.int64)
    posteriors = np.empty((o.size, model.n_states))
    for k, symbol in enumerate(o.tolist()):
        states[k] = decoder.push(symbol)
        posteriors[k] = decoder.posteriors
    return states, posteriors
