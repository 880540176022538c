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


def test_the_benchs_schur_floor_counts_each_lmis_variables():
    """bench_synthesis.schur_floor_flops reads Clarabel's problem data: one 3 x 3 LMI in the 3 entries of a
    symmetric 2 x 2 matrix and a scalar, one 2 x 2 LMI in the scalar only; 2*(m_j*n^3 + m_j^2*n^2) each,
    plus m^3/3 for the factorisation."""
    import cvxpy as cp

    from bench.bench_synthesis import schur_floor_flops

    S = cp.Variable((2, 2), symmetric=True)
    t = cp.Variable()
    big = cp.bmat([[S, np.zeros((2, 1))], [np.zeros((1, 2)), cp.reshape(t, (1, 1), order="F")]])
    small = t * np.eye(2) + np.array([[0.0, 1.0], [1.0, 0.0]])
    prob = cp.Problem(cp.Minimize(t + cp.trace(S)), [big >> 0, small >> 0])
    m, blocks, flops = schur_floor_flops(prob)
    assert m == 4 and sorted(blocks) == [(2, 1), (3, 4)]
    assert flops == 2.0 * (4 * 27 + 16 * 9) + 2.0 * (1 * 8 + 1 * 4) + 4**3 / 3.0
