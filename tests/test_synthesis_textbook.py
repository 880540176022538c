"""Textbook check of the LMI code: one vertex, LTI, against the Riccati gamma-iteration.

The reference gamma comes from the Doyle-Glover-Khargonekar-Francis (1989)
conditions (X_inf >= 0, Y_inf >= 0, rho(X_inf*Y_inf) < gamma^2), bisected here
in numpy/scipy, independent of cvxpy. The plant satisfies the DGKF
normalisations D12'[C1 D12] = [0 I], D21[B1' D21'] = [0 I], D11 = 0.
"""

import numpy as np
import pytest
import scipy.linalg as sl

from wtftc.lpv.synthesis import AffinePlant, LyapunovStructure, SynthesisSettings, synthesize

A = np.array([[0.0, 1.0, 0.0], [-4.0, -0.4, 1.0], [0.0, 0.0, -2.0]])
B1 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
B2 = np.array([[0.0], [0.0], [1.0]])
C1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
D12 = np.array([[0.0], [1.0]])
C2 = np.array([[1.0, 0.0, 0.0]])
D21 = np.array([[0.0, 1.0]])


def _ric(H):
    n = H.shape[0] // 2
    try:
        _, Z, sdim = sl.schur(H, sort=lambda x: x.real < -1e-9)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if sdim != n or np.linalg.cond(Z[:n, :n]) > 1e12:
        return None
    X = np.linalg.solve(Z[:n, :n].T, Z[n:, :n].T).T
    return 0.5 * (X + X.T)


def _feasible(g):
    X = _ric(np.block([[A, B1 @ B1.T / g**2 - B2 @ B2.T], [-C1.T @ C1, -A.T]]))
    Y = _ric(np.block([[A.T, C1.T @ C1 / g**2 - C2.T @ C2], [-B1 @ B1.T, -A]]))
    if X is None or Y is None or np.linalg.eigvalsh(X).min() < -1e-9 or np.linalg.eigvalsh(Y).min() < -1e-9:
        return False
    return max(abs(np.linalg.eigvals(X @ Y))) < g**2


def riccati_gamma():
    lo, hi = 1e-3, 1e3
    for _ in range(80):
        m = np.sqrt(lo * hi)
        lo, hi = (lo, m) if _feasible(m) else (m, hi)
    return hi


@pytest.mark.parametrize("solver", ["clarabel", "cvxopt"])
def test_one_vertex_lmi_gamma_matches_riccati_gamma_iteration(solver):
    g_ref = riccati_gamma()
    plant = AffinePlant(A, B1, B2, C1, C2, np.zeros((2, 2)), D12, D21)
    res = synthesize(plant, LyapunovStructure(X="constant", Y="constant"),
                     SynthesisSettings(name=solver, margin=1e-9, conditioning_resolve=False))
    assert res.status == "optimal"
    # the Riccati bisection is exact to 1e-12; the SDP to its tolerance (~1e-7 relative)
    assert res.gamma == pytest.approx(g_ref, rel=1e-5)
