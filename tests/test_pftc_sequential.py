"""The PFTC's convex-concave (sequential LMI) method, its retries and the gamma_f bracket (issue 12).

On the small synthetic plant of ``tests/test_pftc.py``: the bound of
:class:`wtftc.lpv.synthesis.Linearisation` is the BMI plus a remainder that is
exact, every sequential iterate satisfies the BMI itself (checked in plain
numpy, written independently), gamma_n never increases, and the bracket's
verdicts follow from the statuses.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import pytest

from tests.test_pftc import (
    STRUCT,
    closed_loop,
    corners,
    hinf_norm,
    max_eig,
    np_19a,
    small_plant,
)
from wtftc.lpv import pftc
from wtftc.lpv.pftc import PassiveSettings, PFTCStep, pick, synthesize_pftc, with_retries
from wtftc.lpv.settings import LPVPassive
from wtftc.lpv.synthesis import Linearisation, SolveInfo, SynthesisSettings, lmi_19a, make_variables

warnings.filterwarnings("ignore", message="Solution may be inaccurate")

TIGHT = SynthesisSettings(conditioning_resolve=False)
GAMMA_F = 3.0


@pytest.fixture(scope="module")
def plant():
    return small_plant()


@pytest.fixture(scope="module")
def sequential(plant):
    return synthesize_pftc(plant, STRUCT, TIGHT, PassiveSettings(gamma_f=GAMMA_F, method="sequential",
                                                                 refine_iterations=4, refine_tol=1e-6))


def _random_values(V, rng):
    for v in {x.id: x for e in (V.X0, V.Y0, *V.Y, V.Ah0, V.Bh0, V.Ch0, V.Dh0, *V.Ah, *V.Bh, *V.Ch, *V.Dh)
              for x in (e.variables() if isinstance(e, cp.Expression) else [])}.values():
        r = rng.standard_normal(v.shape)
        v.value = r + r.T if v.attributes.get("symmetric") else r


def test_linearisation_plus_its_remainder_is_the_bmi(plant):
    """F_lin + U*W' + W*U' equals (19a) with the bilinear term, at random unknowns and points."""
    rng = np.random.default_rng(12)
    V = make_variables(plant, STRUCT)
    _random_values(V, rng)
    n = plant.n
    Xk = rng.standard_normal((n, n))
    Yk = (rng.standard_normal((n, n)), [rng.standard_normal((n, n))])
    lin = Linearisation.at_point(plant, (Xk + Xk.T, []), (Yk[0] + Yk[0].T, [Yk[1][0] + Yk[1][0].T]))
    vals = {k: np.asarray(v) for k, v in V.value().items()}
    vals["X"] = np.zeros((1, n, n))
    for th in ((-1.0,), (0.3,), (1.0,)):
        for d in ((0.0,), (0.6,), (1.0,)):
            G = np.asarray(lin.augment(lmi_19a(plant, V, th, (0.2,), d, 1.5, lin.affine_terms(plant, V)),
                                       plant, V, th, d, 0, n).value)
            M = d[0] * plant.A_delta[0]
            r = np.linalg.matrix_rank(M) if d[0] != 0.0 else 0  # the border is rank(M) wide, not n
            N = G.shape[0] - 2 * r
            assert N == lmi_19a(plant, V, th, (0.2,), d, 1.5).shape[0]
            F_lin, U, W = G[:N, :N], G[:N, N:N + r], G[:N, N + r:]
            assert np.allclose(G[N:N + r, N:N + r], -np.eye(r) / lin.tau)
            assert np.allclose(G[N + r:, N + r:], -lin.tau * np.eye(r))
            F = np_19a(plant, vals, th, (0.2,), d, 1.5)
            assert np.allclose(F_lin + U @ W.T + W @ U.T, F, atol=1e-9 * np.abs(F).max()), (th, d)
            if d[0] != 0.0:
                assert not np.allclose(U @ W.T, 0.0)  # the remainder is really there


def test_low_rank_young_bound_is_never_looser_than_the_full_one():
    """tau*dX*L*L'*dX' + dY*R*R'*dY/tau <= tau*dX*dX' + dY*M'*M*dY/tau, and L*R' = M (rank r)."""
    from wtftc.lpv.synthesis import low_rank_factors

    rng = np.random.default_rng(3)
    n, tau = 6, 0.7
    M = np.outer(rng.standard_normal(n), rng.standard_normal(n))  # rank 1, like A^Delta
    L, R = low_rank_factors(M)
    assert L.shape == (n, 1) and np.allclose(L @ R.T, M)
    for _ in range(20):
        dX = rng.standard_normal((n, n))
        dY = rng.standard_normal((n, n))
        dY = dY + dY.T
        low = tau * dX @ L @ L.T @ dX.T + dY @ R @ R.T @ dY / tau
        full = tau * dX @ dX.T + dY @ M.T @ M @ dY / tau
        assert np.linalg.eigvalsh(full - low).min() >= -1e-9 * np.abs(full).max()
        assert np.allclose((dX @ L) @ (dY @ R).T, dX @ M @ dY)  # U*W' carries the remainder exactly
    L0, R0 = low_rank_factors(np.zeros((n, n)))
    assert L0.shape == (n, 0) and R0.shape == (n, 0)


def test_sequential_iterates_satisfy_the_bmi_and_never_worsen(plant, sequential):
    assert sequential.ok, sequential.message
    seq = [s for s in sequential.steps if s.kind.startswith("sequential") and s.values is not None]
    assert seq, [s.kind for s in sequential.steps]
    gammas = [sequential.two_step_gamma_n] + [s.gamma for s in seq]
    assert all(b <= a * (1 + 1e-6) for a, b in zip(gammas, gammas[1:], strict=False)), gammas
    assert sequential.gamma_n < sequential.two_step_gamma_n * (1 - 1e-3), gammas  # it does improve here
    ths, rates = corners(plant)
    for st in seq:
        v = st.values
        scale = max(1.0, np.abs(v["X0"]).max())
        for th in ths:
            for rd in rates:
                for d in (0.0, 1.0):
                    g = st.gamma if d == 0.0 else GAMMA_F
                    assert max_eig(np_19a(plant, v, th, rd, (d,), g)) < 1e-7 * scale, (st.kind, th, rd, d)


def test_sequential_design_meets_its_bound_between_the_vertices(plant, sequential):
    for th in np.linspace(-1, 1, 5):
        for d in np.linspace(0, 1, 5):
            Acl, Bcl, Ccl, Dcl = closed_loop(plant, sequential.values, (th,), (d,))
            assert hinf_norm(Acl, Bcl, Ccl, Dcl) <= sequential.gamma_at(d) * (1 + 1e-6), (th, d)


def test_a_numerical_failure_is_retried_and_labelled():
    calls = []

    def run(s):
        calls.append((s.name, dict(s.options)))
        status = cp.SOLVER_ERROR if len(calls) == 1 else cp.OPTIMAL
        return PFTCStep("fixed-Y", status, 1.0 if status == cp.OPTIMAL else float("nan"),
                        SolveInfo(status, s.name, 1, 0.0, 0.0, 0.0, 1), values={} if status == cp.OPTIMAL else None)

    attempts = with_retries(run, SynthesisSettings(name="clarabel"), retry=True)
    assert [a.kind for a in attempts] == ["fixed-Y", "fixed-Y (retry: cvxopt)"]
    assert calls[1][0] == "cvxopt"
    assert pick(attempts) is attempts[1]
    calls.clear()
    assert len(with_retries(run, SynthesisSettings(), retry=False)) == 1


def test_retry_order_is_other_solver_then_rescaled():
    (a, s1), (b, s2) = pftc.retry_settings(SynthesisSettings(name="clarabel", options={"max_iter": 300}))
    assert (a, s1.name, s1.options) == ("cvxopt", "cvxopt", {})
    assert (b, s2.name) == ("rescaled", "clarabel") and s2.options == {"max_iter": 300, "equilibrate_enable": True}
    (a, s1), (b, s2) = pftc.retry_settings(SynthesisSettings(name="ipm", options={"max_iter": 50}))
    assert (a, s1.name, s1.options) == ("clarabel", "clarabel", {})
    assert (b, s2.name) == ("rescaled", "clarabel") and s2.options == {"equilibrate_enable": True}


def test_an_ipm_solve_clarabel_already_took_over_skips_the_clarabel_retry():
    calls = []

    def run(s):
        calls.append(s.name)
        first = len(calls) == 1  # ipm, handed to Clarabel by solve_problem, which failed too
        status = cp.SOLVER_ERROR if first else cp.OPTIMAL
        return PFTCStep("fixed-Y", status, float("nan") if first else 1.0,
                        SolveInfo(status, "clarabel", 1, 0.0, 0.0, 0.0, 1), values=None if first else {})

    attempts = with_retries(run, SynthesisSettings(name="ipm"), retry=True)
    assert calls == ["ipm", "clarabel"] and [a.kind for a in attempts] == ["fixed-Y", "fixed-Y (retry: rescaled)"]
    assert attempts[1].info is not None and pick(attempts) is attempts[1]


def test_pick_prefers_a_certificate_over_an_inaccurate_solution():
    inacc = PFTCStep("x", cp.OPTIMAL_INACCURATE, 1.0, values={})
    infeas = PFTCStep("x (retry: cvxopt)", cp.INFEASIBLE, float("nan"))
    assert pick([inacc, infeas]) is infeas
    assert pick([inacc, PFTCStep("y", cp.SOLVER_ERROR, float("nan"))]) is inacc


@pytest.mark.parametrize(("kw", "needle"), [
    ({"refine_iterations": 2}, "needs method: alternating or sequential"),
    ({"method": "sequential"}, "needs refine_iterations >= 1"),
    ({"method": "newton", "refine_iterations": 1}, "two_step"),
    ({"sequential_start": "robust"}, "needs method: sequential"),
    ({"method": "alternating", "refine_iterations": 1, "sequential_start": "robust"}, "allowed sequential_start"),
])
def test_passive_method_and_iterations_must_agree(kw, needle):
    with pytest.raises(ValueError, match=needle):
        LPVPassive(**kw)


def test_robust_start_skips_the_reliable_two_step_and_still_certifies(plant):
    """Clarabel, not the default ipm: the robust start fixes X at the relaxation's optimum, which is not
    unique. On this small plant Clarabel's X (relaxation 0.57028, optimal_inaccurate) gives a step 2 of
    1.057 and the descent reaches 0.873 < gamma_f; ipm's (0.57017, optimal) gives 4.789, and three
    descent steps end at 4.742 > gamma_f. The procedure, not the solver, is what this test is about."""
    res = synthesize_pftc(plant, STRUCT, TIGHT.model_copy(update={"name": "clarabel"}), PassiveSettings(
        gamma_f=GAMMA_F, method="sequential", refine_iterations=3, refine_tol=1e-6, sequential_start="robust"))
    kinds = [s.kind.split(" (retry")[0] for s in res.steps]
    assert not {"relaxation", "fixed-X", "fixed-Y"} & set(kinds), kinds  # no reliable step 1 / step 2
    assert kinds[2:4] == ["relaxation-robust", "fixed-X-robust"], kinds  # PassiveSettings' init: X
    assert res.ok and res.gamma_n <= GAMMA_F
    ths, rates = corners(plant)
    for th in ths:
        for rd in rates:
            for d in (0.0, 1.0):
                g = res.gamma_n if d == 0.0 else GAMMA_F
                assert max_eig(np_19a(plant, res.values, th, rd, (d,), g)) < 1e-7 * max(1.0, np.abs(res.values["X0"]).max())


def test_bracket_classifies_each_gamma_f(plant):
    br = pftc.bracket_gamma_f(plant, STRUCT, TIGHT, PassiveSettings(), hi=GAMMA_F, tol=0.05, max_points=3)
    assert br.robust_lower_status == cp.OPTIMAL
    verdicts = {p.verdict for p in br.points}
    assert verdicts <= {"certified", "infeasible", "inconclusive", "numerical"}
    cert = [p for p in br.points if p.verdict == "certified"]
    assert cert and br.smallest_certified == min(p.gamma_f for p in cert)
    assert br.largest_infeasible < br.smallest_certified
    for p in cert:  # a certified point has its numbers, gamma_n <= gamma_f and an optimal final solve
        assert p.gamma_n <= p.gamma_f * (1 + 1e-9) and p.status == cp.OPTIMAL
    below = [p for p in br.points if p.gamma_f < br.robust_lower]
    assert all(p.verdict == "infeasible" for p in below), below
    # the robust relaxation is a lower bound: any certified gamma_f is above it
    assert br.robust_lower <= br.smallest_certified
