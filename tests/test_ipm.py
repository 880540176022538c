"""wtftc's interior-point method (:mod:`wtftc.lpv.ipm`), tested by certificate.

Each solve is checked on its own terms: the primal point in the cone and satisfying A x + s = b,
the dual point in the dual cone with A'z + c = 0, and the duality gap c'x + b'z, each to the stated
tolerance, against an answer computed another way (an eigenvalue, a Riccati gamma, Clarabel).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

cp = pytest.importorskip("cvxpy")

from wtftc.lpv import ipm  # noqa: E402
from wtftc.lpv.settings import IPM_DEFAULTS, LPVSolver  # noqa: E402


def _cone_min_eig(v, nz, nl, psd):
    """Smallest eigenvalue over the nonnegative and PSD parts of a cone vector in cvxpy's format for
    the solver (each PSD block the full n x n matrix, column-major; the zero part skipped)."""
    lo = np.inf
    off = nz
    if nl:
        lo = min(lo, float(v[off:off + nl].min()))
        off += nl
    for n in psd:
        S = v[off:off + n * n].reshape((n, n), order="F")
        assert np.allclose(S, S.T, rtol=0, atol=1e-12 * max(1.0, np.abs(S).max()))
        lo = min(lo, float(np.linalg.eigvalsh(S)[0]))
        off += n * n
    return lo


def _certificate(prob, tol=1e-7):
    """Solve ``prob`` with the IPM through cvxpy's data and check every certificate condition."""
    data, chain, inv = prob.get_problem_data(ipm.cvxpy_solver(), solver_opts={})
    dims = data["dims"]
    res = chain.solve_via_data(prob, data, False, False, {})
    prob.unpack_results(res, chain, inv)
    A, b, c = sp.csr_matrix(data["A"]), data["b"], data["c"]
    psd = list(dims.psd)
    assert res.status == "Solved" and res.point == "optimum", res.message
    scale = 1 + max(np.abs(b).max(), np.abs(c).max(), np.abs(res.x).max(), np.abs(res.z).max())
    assert np.abs(A @ res.x + res.s - b).max() <= tol * scale  # primal residual
    assert np.abs(A.T @ res.z + c).max() <= tol * scale  # dual residual
    assert _cone_min_eig(res.s, dims.zero, dims.nonneg, psd) >= -1e-12  # s in K
    assert _cone_min_eig(res.z, dims.zero, dims.nonneg, psd) >= -1e-12  # z in K* = K
    assert abs(res.obj_val - res.obj_val_dual) <= 1e-6 * max(1.0, abs(res.obj_val))  # gap
    return res


def test_largest_eigenvalue_is_the_optimum_of_min_t_with_tI_minus_S_psd():
    rng = np.random.default_rng(3)
    for n in (3, 7, 12):
        S = rng.standard_normal((n, n))
        S = S + S.T
        t = cp.Variable()
        prob = cp.Problem(cp.Minimize(t), [t * np.eye(n) - S >> 0])
        res = _certificate(prob)
        assert t.value == pytest.approx(np.linalg.eigvalsh(S)[-1], abs=1e-7)
        assert res.iterations < 40


def test_equalities_nonnegatives_and_several_blocks_match_clarabel():
    rng = np.random.default_rng(5)
    n = 6
    C = rng.standard_normal((n, n))
    C = C @ C.T
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((4, 4), symmetric=True)
    w = cp.Variable(3)
    cons = [X >> 0, Y >> 0.1 * np.eye(4), cp.trace(X) == 1, w >= 0, cp.sum(w) == 2, X[0, 1] + Y[0, 0] == 0.3,
            cp.trace(Y) <= 3]
    obj = cp.Minimize(cp.trace(C @ X) + cp.sum(cp.multiply([1.0, 2.0, 3.0], w)) + cp.trace(Y))
    prob = cp.Problem(obj, cons)
    _certificate(prob)
    mine = prob.value
    prob.solve(solver=cp.CLARABEL)
    assert mine == pytest.approx(prob.value, abs=1e-6)


def test_infeasible_lmis_end_with_a_certificate():
    X = cp.Variable((3, 3), symmetric=True)
    prob = cp.Problem(cp.Minimize(cp.trace(X)), [X >> np.eye(3), X << 0.5 * np.eye(3)])
    prob.solve(solver=ipm.cvxpy_solver())
    assert prob.status == cp.INFEASIBLE
    res = ipm.cvxpy_solver().last
    assert res.status == "PrimalInfeasible" and res.point == "certificate"
    # the certificate: b'z < 0 with A'z = 0 (z in K*), in the triangle format the solve ran in
    data, _, _ = prob.get_problem_data(ipm.cvxpy_solver())
    dims = data["dims"]
    T = ipm._svec_rows(dims.zero, dims.nonneg, list(dims.psd))
    A, b = T @ sp.csr_matrix(data["A"]), T @ data["b"]
    assert _cone_min_eig(T.T @ res.z, dims.zero, dims.nonneg, list(dims.psd)) >= 0
    assert b @ res.z < 0
    assert np.abs(A.T @ res.z).max() <= IPM_DEFAULTS["tol_infeas"] * abs(b @ res.z)


def test_schur_block_kernel_equals_the_dense_formula():
    """The compiled H_k = G_k' K G_k (upper triangle) against K built entry by entry from its definition."""
    rng = np.random.default_rng(11)
    n, m = 5, 9
    B = ipm._Block(n, 0)
    G = sp.random(B.ns, m, density=0.3, random_state=4, format="csc")
    cols = np.unique(G.tocsr().indices).astype(np.int64)
    Gc = G[:, cols].tocsc()
    Gc.sort_indices()
    R = rng.standard_normal((n, n))
    M = R @ R.T + n * np.eye(n)
    H = np.zeros((m, m))
    ipm._schur_block(H, cols, Gc.indptr.astype(np.int64), Gc.indices.astype(np.int64), Gc.data,
                     M, B.I.astype(np.int64), B.J.astype(np.int64), B.sc, np.empty(ipm.work_len(B.ns, cols.size)))
    # K from its definition: K svec(U) = svec(M U M), column by column on the svec unit vectors
    K = np.column_stack([B.svec(M @ B.mat(e) @ M) for e in np.eye(B.ns)])
    ref = G.T.toarray() @ K @ G.toarray()
    assert np.allclose(np.triu(H), np.triu(ref), rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.all(np.tril(H, -1) == 0)  # only the upper triangle is written (what the Cholesky reads)


def test_one_vertex_synthesis_matches_the_riccati_gamma():
    from tests.test_synthesis_textbook import B1, B2, C1, C2, D12, D21, A, riccati_gamma
    from wtftc.lpv.synthesis import AffinePlant, LyapunovStructure, SynthesisSettings, synthesize

    plant = AffinePlant(A, B1, B2, C1, C2, np.zeros((2, 2)), D12, D21)
    res = synthesize(plant, LyapunovStructure(X="constant", Y="constant"),
                     SynthesisSettings(name="ipm", margin=1e-9, conditioning_resolve=False))
    assert res.status == "optimal"
    assert res.solves[0].solver == "ipm"
    assert res.gamma == pytest.approx(riccati_gamma(), rel=1e-5)


def test_unfinished_solve_is_handed_to_clarabel_and_says_so():
    from tests.test_synthesis_textbook import B1, B2, C1, C2, D12, D21, A
    from wtftc.lpv.synthesis import AffinePlant, LyapunovStructure, SynthesisSettings, synthesize

    plant = AffinePlant(A, B1, B2, C1, C2, np.zeros((2, 2)), D12, D21)
    res = synthesize(plant, LyapunovStructure(X="constant", Y="constant"),
                     SynthesisSettings(name="ipm", options={"max_iter": 2}, margin=1e-9, conditioning_resolve=False))
    info = res.solves[0]
    assert info.solver == "clarabel" and info.status == "optimal"
    assert info.message.startswith("ipm ended ") and "re-solved with Clarabel" in info.message


def test_unknown_options_are_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match="'tol_fes' not an option of solver ipm; expected one of: max_iter"):
        LPVSolver(name="ipm", options={"tol_fes": 1e-9})
    LPVSolver(name="clarabel", options={"tol_fes": 1e-9})  # Clarabel's options are Clarabel's to check
    with pytest.raises(ValueError, match="unknown ipm option"):
        ipm.solve(np.ones(1), sp.csr_matrix(-np.eye(1)), np.zeros(1), 0, 1, [], bogus=1)


def test_second_order_cone_as_cvxpy_gives_it_an_lmi():
    """cvxpy hands a norm bound to a solver without SOC as an arrow-matrix LMI, whose optimum has rank-1
    S and Z: the case where an inverted Cholesky factor made r^-1 drift from the inverse of r."""
    x = cp.Variable(3)
    prob = cp.Problem(cp.Minimize(cp.sum(x)), [cp.norm(x) <= 1])
    res = _certificate(prob)
    assert prob.value == pytest.approx(-np.sqrt(3), abs=1e-7)
    assert res.iterations < 20


def test_exponential_cones_are_refused():
    x = cp.Variable()
    prob = cp.Problem(cp.Maximize(cp.log(x)), [x <= 2])
    with pytest.raises(cp.error.SolverError):
        prob.solve(solver=ipm.cvxpy_solver())


def test_the_full_matrix_rows_map_to_clarabels_triangle_bit_for_bit():
    """ipm takes cvxpy's PSD rows (the full matrix) and maps them with _svec_rows; the result must be the
    data cvxpy's own reduction to SvecPSD gives Clarabel, exactly (twin pinned)."""
    rng = np.random.default_rng(2)
    X = cp.Variable((4, 4), symmetric=True)
    Y = cp.Variable((3, 3), symmetric=True)
    w = cp.Variable()
    F = rng.standard_normal((4, 4))
    lmi = cp.bmat([[X @ F + F.T @ X, X[:, :3]], [X[:3, :], Y - w * np.eye(3)]])
    prob = cp.Problem(cp.Minimize(w + cp.trace(Y)), [0.5 * (lmi + lmi.T) << 0, X >> np.eye(4), w >= -3, cp.trace(X) == 9])
    mine, _, _ = prob.get_problem_data(ipm.cvxpy_solver(), solver_opts={})
    theirs, _, _ = prob.get_problem_data(cp.CLARABEL, solver_opts={})
    d = mine["dims"]
    assert (d.zero, d.nonneg, list(d.psd)) == (theirs["dims"].zero, theirs["dims"].nonneg, list(theirs["dims"].psd))
    T = ipm._svec_rows(d.zero, d.nonneg, list(d.psd))
    assert abs(T @ sp.csr_matrix(mine["A"]) - sp.csr_matrix(theirs["A"])).max() == 0
    assert np.array_equal(T @ mine["b"], theirs["b"]) and np.array_equal(mine["c"], theirs["c"])


def test_every_lpv_module_the_synthesis_imports_is_in_the_controller_cache_key():
    """A stored controller must be rebuilt when the code that made it changes: every ``wtftc.lpv`` module
    that the synthesis entry points import (at module level or in a function, transitively) is one of
    the cache key's sources. ipm.py was missing at first, and a changed solver reused old designs."""
    import ast
    from pathlib import Path

    from wtftc.lpv.store import _SOURCES

    pkg = Path(ipm.__file__).resolve().parents[1]
    covered = set()
    for s in _SOURCES:
        p = pkg / s
        covered |= {f.relative_to(pkg).as_posix() for f in (p.rglob("*.py") if p.is_dir() else [p])}
    todo, seen = ["lpv/synthesis.py", "lpv/pftc.py", "lpv/design.py"], set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for node in ast.walk(ast.parse((pkg / f).read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wtftc.lpv."):
                rel = node.module.removeprefix("wtftc.").replace(".", "/") + ".py"
                if (pkg / rel).exists():
                    todo.append(rel)
    assert "lpv/ipm.py" in seen
    assert not seen - covered, f"synthesis modules outside the cache key: {sorted(seen - covered)}"
