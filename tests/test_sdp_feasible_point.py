"""An ``optimal_inaccurate`` point counts as a bound only when it is feasible (synthesis.max_violation).

The PFTC procedure takes such a point without a retry (pftc.decisive); these
tests pin what "feasible" means: every constraint of the SDP violated by at
most half the margin m at the returned values, measured on the constraints
themselves (cvxpy's ``violation()``), so an infeasible point is refused.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from wtftc.lpv import pftc
from wtftc.lpv.pftc import PFTCStep, pick, with_retries
from wtftc.lpv.synthesis import (
    FEASIBLE_SHARE,
    SolveInfo,
    SynthesisSettings,
    _solver_args,
    max_violation,
)


def _lmi_problem(m: float = 1e-6):
    X = cp.Variable((2, 2), symmetric=True)
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    cons = [A.T @ X + X @ A << -m * np.eye(2), X >> np.eye(2)]
    return cp.Problem(cp.Minimize(cp.trace(X)), cons), X


def test_max_violation_is_the_worst_eigenvalue_excess():
    prob, X = _lmi_problem()
    prob.solve(solver=cp.CLARABEL)
    assert max_violation(prob) <= 1e-8
    X.value = np.eye(2) * 0.5  # X >> I violated by 0.5
    assert abs(max_violation(prob) - 0.5) < 1e-9
    X.value = np.array([[1.0, 0.0], [0.0, 1.0]])  # Lyapunov LMI: A'X + XA = [[-2, 2], [2, -6]], feasible
    lam = np.linalg.eigvalsh(np.array([[-2.0, 2.0], [2.0, -6.0]])).max()
    assert max_violation(prob) == 0.0 and lam < -1e-6


def _info(status, feasible, viol, solver="clarabel"):
    return SolveInfo(status, solver, 30, 1.0, 0.1, 1.1, 10, "", viol, feasible)


def test_a_feasible_inaccurate_point_is_not_retried_an_infeasible_one_is():
    calls = []

    def run_ok(s):
        calls.append(s.name)
        return PFTCStep("sequential", cp.OPTIMAL_INACCURATE, 0.9,
                        _info(cp.OPTIMAL_INACCURATE, True, 0.1 * FEASIBLE_SHARE * 1e-6), values={})

    attempts = with_retries(run_ok, SynthesisSettings(), retry=True)
    assert len(attempts) == 1 and calls == [SynthesisSettings().name] and pftc.decisive(attempts[0])

    calls.clear()

    def run_bad(s):
        calls.append(s.name)
        ok = len(calls) > 1
        st = cp.OPTIMAL if ok else cp.OPTIMAL_INACCURATE
        return PFTCStep("sequential", st, 0.9, _info(st, ok, 0.0 if ok else 1e-3, s.name), values={})

    attempts = with_retries(run_bad, SynthesisSettings(), retry=True)
    other = pftc.retry_settings(SynthesisSettings())[0][0]  # the default solver's first retry
    assert [a.kind for a in attempts] == ["sequential", f"sequential (retry: {other})"]
    assert not pftc.decisive(attempts[0]) and pick(attempts) is attempts[1]


def test_solve_problem_marks_feasibility_against_half_the_margin():
    from wtftc.lpv.synthesis import BuiltProblem, solve_problem

    prob, X = _lmi_problem()
    built = BuiltProblem(prob, None, None, [], 0)
    info = solve_problem(built, SynthesisSettings())
    assert info.status == cp.OPTIMAL and info.feasible and info.certified_point
    assert info.violation <= FEASIBLE_SHARE * SynthesisSettings().margin


def test_clarabel_defaults_and_override():
    from wtftc.lpv.synthesis import CONDITIONING_GAP_TOL, GAMMA_GAP_TOL

    clarabel = SynthesisSettings(name="clarabel")
    _, opts = _solver_args(clarabel)
    assert opts["chordal_decomposition_enable"] is False and opts["equilibrate_enable"] is False
    assert opts["tol_gap_abs"] == opts["tol_gap_rel"] == GAMMA_GAP_TOL and "tol_feas" not in opts
    _, opts = _solver_args(clarabel, objective="conditioning")
    assert opts["tol_gap_rel"] == CONDITIONING_GAP_TOL
    _, opts = _solver_args(SynthesisSettings(name="clarabel", options={"chordal_decomposition_enable": True}))
    assert opts["chordal_decomposition_enable"] is True


def test_ipm_gets_the_same_gap_tolerances_and_only_its_own_options():
    from wtftc.lpv.ipm import cvxpy_solver
    from wtftc.lpv.settings import IPM_DEFAULTS
    from wtftc.lpv.synthesis import CONDITIONING_GAP_TOL, GAMMA_GAP_TOL

    solver, opts = _solver_args(SynthesisSettings())
    assert solver is cvxpy_solver() and opts == {"tol_gap_abs": GAMMA_GAP_TOL, "tol_gap_rel": GAMMA_GAP_TOL}
    _, opts = _solver_args(SynthesisSettings(), objective="conditioning")
    assert opts["tol_gap_abs"] == opts["tol_gap_rel"] == CONDITIONING_GAP_TOL
    _, opts = _solver_args(SynthesisSettings(options={"tol_gap_abs": 1e-9}))
    assert opts["tol_gap_abs"] == 1e-9 and set(opts) <= set(IPM_DEFAULTS)


def test_a_lower_bound_needs_optimal_even_from_a_feasible_point():
    calls = []

    def run(s):
        calls.append(s.name)
        st = cp.OPTIMAL if len(calls) > 1 else cp.OPTIMAL_INACCURATE
        return PFTCStep("relaxation", st, 0.8, _info(st, True, 0.0), values={})

    attempts = with_retries(run, SynthesisSettings(), retry=True, lower_bound=True)
    assert [a.status for a in attempts] == [cp.OPTIMAL_INACCURATE, cp.OPTIMAL]
    assert pick(attempts, lower_bound=True) is attempts[1] and pick(attempts) is attempts[0]
