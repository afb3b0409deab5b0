"""The incremental windowed Viterbi is the windowed Viterbi of eq. (5): on random
ring models and random symbols it gives the same state at every push as re-decoding the window
(`WindowedViterbi`), and the same log δ and posteriors up to rounding (the matrix products of
the window are associated differently)."""

import numpy as np
import pytest

from spas_control import tissue_viterbi as tv
from spas_control.tissue_hmm import CircularHMM
from spas_control.tissue_viterbi import IncrementalWindowedViterbi, WindowedViterbi


def random_ring_model(rng):
    A = np.zeros((4, 4))
    for i in range(4):
        A[i, i] = rng.uniform(0.5, 0.95)
        A[i, (i + 1) % 4] = 1.0 - A[i, i]
    return CircularHMM(A, rng.dirichlet(np.full(11, 0.7), 4))


def _same_log_delta(a, b):
    finite = np.isfinite(a)
    assert (finite == np.isfinite(b)).all()
    np.testing.assert_allclose(a[finite], b[finite], rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("prior", ["pi", "filtered"])
def test_incremental_decoder_equals_the_full_window_decode_on_random_input(prior):
    rng = np.random.default_rng(7)
    pushes = 0
    for _ in range(3):
        model = random_ring_model(rng)
        symbols = rng.integers(0, 11, 320).tolist()
        for n in (1, 2, 3, 7, 10, 33, 200):
            full = WindowedViterbi(model, n, prior=prior)
            fast = IncrementalWindowedViterbi(model, n, prior=prior)
            for o in symbols:
                assert fast.push(o) == full.push(o)
                assert fast.window().tolist() == full.window().tolist()
                _same_log_delta(fast.log_delta, full.log_delta)
                np.testing.assert_allclose(fast.posteriors, full.posteriors, atol=1e-11)
                np.testing.assert_allclose(fast.window_prior, full.window_prior, atol=1e-12)
                pushes += 1
    print(f"\n{pushes} pushes: incremental state, log δ and posteriors equal the full decode")


def test_incremental_reset_and_offline_replay_and_bad_symbol():
    rng = np.random.default_rng(3)
    model = random_ring_model(rng)
    symbols = rng.integers(0, 11, 120)
    states, posteriors = tv.decode_windowed(model, symbols, 9, "filtered", incremental=True)
    ref_states, ref_posteriors = tv.decode_windowed(model, symbols, 9, "filtered")
    assert states.tolist() == ref_states.tolist()
    np.testing.assert_allclose(posteriors, ref_posteriors, atol=1e-11)
    fast = IncrementalWindowedViterbi(model, 9, "filtered")
    first = [fast.push(o) for o in symbols.tolist()]
    fast.reset()
    assert fast.window().tolist() == []
    assert [fast.push(o) for o in symbols.tolist()] == first
    with pytest.raises(ValueError, match="symbol"):
        fast.push(11)
    with pytest.raises(ValueError, match="n"):
        IncrementalWindowedViterbi(model, 0)
