"""The batched sweep_peak gives the numbers of the frequency-by-frequency loop it replaced (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

# the reference: the former one-frequency-at-a-time sweep, kept for the benchmark too
from bench._verify_reference import sweep_peak_loop
from wtftc.lpv.verify import hinf_norm, sweep_peak


def random_stable(rng, n, m, p):
    A = rng.standard_normal((n, n))
    A = A - (np.linalg.eigvals(A).real.max() + rng.uniform(0.01, 1.0)) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@pytest.mark.parametrize("seed", range(6))
def test_batched_sweep_equals_the_loop(seed):
    rng = np.random.default_rng(seed)
    A, B, C, D = random_stable(rng, n=int(rng.integers(2, 20)), m=int(rng.integers(1, 5)), p=int(rng.integers(1, 4)))
    for w in (None, np.logspace(-3, 3, 777), np.array([0.5])):
        ref = sweep_peak_loop(A, B, C, D, w)
        assert sweep_peak(A, B, C, D, w) == pytest.approx(ref, rel=1e-12, abs=0.0)


def test_sweep_is_a_lower_bound_on_the_hamiltonian_norm():
    rng = np.random.default_rng(42)
    A, B, C, D = random_stable(rng, 8, 2, 2)
    sw = sweep_peak(A, B, C, D)
    lo, hi = hinf_norm(A, B, C, D, lower=sw)
    assert sw <= hi * (1 + 1e-9) and (hi - sw) / hi < 0.02


@pytest.mark.parametrize("seed", range(4))
def test_sweep_bracket_gives_the_same_certified_bounds(seed):
    """hinf_norm started from the sweep's bracket: a valid (lower, upper) pair, within rtol of the
    bisection from scratch, and its upper level really has no Hamiltonian crossing."""
    from wtftc.lpv.verify import _has_imag_eig, balance

    rng = np.random.default_rng(100 + seed)
    A, B, C, D = random_stable(rng, 9, 3, 2)
    ref_lo, ref_hi = hinf_norm(A, B, C, D)
    sw = sweep_peak(A, B, C, D)
    lo, hi = hinf_norm(A, B, C, D, lower=sw)
    assert lo <= hi and hi - lo <= 1e-6 * hi
    assert max(lo, ref_lo) <= min(hi, ref_hi) * (1 + 1e-9)  # the two brackets overlap
    assert not _has_imag_eig(*balance(A, B, C), D, hi)
    assert hinf_norm(A, B, C, D, lower=0.5 * sw)[1] == pytest.approx(ref_hi, rel=2e-6)  # a poor bound: fallback
