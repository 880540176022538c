"""A primal-dual interior-point method for this package's LMI problems (solver name ``ipm``).

The problem is cvxpy's conic form in Clarabel's layout::

    minimise c'x  subject to  A x + s = b,  s in K = {0}^nz x R+^nl x S+^n1 x ... x S+^np,

with each PSD block stored as Clarabel's scaled upper triangle (columns of the upper
triangle, off-diagonal entries times sqrt 2). Its dual is max -b'z, A'z + c = 0, z in K*.
cvxpy hands :func:`cvxpy_solver` the full matrices, and :func:`_svec_rows` maps them to that
layout (the same numbers as cvxpy's own reduction for Clarabel, at less compile time).

The method is the infeasible-start path-following method of CVXOPT's ``coneqp`` [1]_:
Nesterov-Todd scaling, Mehrotra's predictor-corrector, the scaling updated in the scaled
coordinates (a Cholesky factor and an SVD of matrices near diag(lambda), never of the ill-conditioned
s and z themselves) [1]_ section 6, and a Schur complement H = G'(W'W)^-1 G whose Cholesky factor
preconditions conjugate gradients on the operator G'(W'W)^-1 G itself (:func:`_pcg`; iterative
refinement when there are equalities).

What makes it fast here is H. Each LMI of (19) touches almost every variable (the AFTC's 28 x 28
LMIs all touch its 901), so a solver that forms H from dense blocks pays about 2*m^2*n_svec flops
per block and iteration (``bench_synthesis.floor_rows``). But each variable enters an LMI in a few
entries only (about 20 non-zeros per variable over all blocks), so this module forms
H_k = G_k' K_k G_k from the sparse G_k, with K_k = svec(M (.) M) and M = (r r')^-1 the block's
scaling (:func:`_schur_block`): about nnz_k*(n_svec + m_k) flops per block.

Termination is Clarabel's [2]_: primal and dual residuals relative to
max(1, |b| + |x| + |s|) and max(1, |c| + |x| + |z|) below ``tol_feas``, and the duality gap below
``tol_gap_abs`` or ``tol_gap_rel`` times min(|p*|, |d*|); ``AlmostSolved`` with Clarabel's
reduced tolerances (``reduced_tol_*``). A primal infeasibility certificate (z in K*, A'z = 0,
b'z < 0, to ``tol_infeas``) ends it ``PrimalInfeasible``. The statuses are Clarabel's names, so
cvxpy's Clarabel interface maps them (:func:`cvxpy_solver`).

What it does not do: quadratic objectives, exponential or power cones (cvxpy refuses the problem),
and dual infeasibility (these problems are bounded by their norm bounds). A second-order cone reaches
it as an LMI (cvxpy's reformulation for a solver without SOC).

References
----------
.. [1] L. Vandenberghe, "The CVXOPT linear and quadratic cone program solvers", 2010,
   https://www.seas.ucla.edu/~vandenbe/publications/coneprog.pdf (sections 5-6, NT scaling
   of the semidefinite cone and its update).
.. [2] P. J. Goulart, Y. Chen, "Clarabel: an interior-point solver for conic programs with
   quadratic objectives", arXiv:2405.12762, 2024 (section 4: termination criteria).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from wtftc._jit import configure_numba_cache
from wtftc.lpv.settings import IPM_DEFAULTS

configure_numba_cache()
from numba import njit  # noqa: E402

_SQ2 = np.sqrt(2.0)

#: The options :func:`solve` takes, and their defaults (one list, in the settings layer).
DEFAULTS = IPM_DEFAULTS


@dataclass
class IPMResult:
    """What :func:`solve` returns; the attribute names of Clarabel's result, which cvxpy reads."""

    x: np.ndarray
    z: np.ndarray  #: dual, one entry per row of A [-]
    s: np.ndarray  #: primal slack, one entry per row of A [-]
    status: str  #: ``Solved``, ``AlmostSolved``, ``PrimalInfeasible``, ``MaxIterations``, ``NumericalError``
    obj_val: float  #: c'x [objective unit]
    obj_val_dual: float  #: -b'z [objective unit]
    iterations: int
    solve_time: float  #: [s]
    r_prim: float = float("nan")  #: relative primal residual at the end [-]
    r_dual: float = float("nan")  #: relative dual residual at the end [-]
    history: list[tuple[float, float, float, float]] = field(default_factory=list)  #: (pobj, dobj, r_prim, r_dual)
    message: str = ""  #: why it stopped, when not ``Solved``
    #: which point comes back: ``optimum`` (Solved), ``certificate`` (PrimalInfeasible), ``reduced`` (within
    #: the reduced tolerances), ``primal`` (feasible to tol_feas, the gap not certified) or ``last`` (the last iterate)
    point: str = "last"


class _Block:
    """One PSD block: its rows, and the maps between svec and the symmetric matrix."""

    def __init__(self, n: int, offset: int):
        self.n = n
        col, row = np.tril_indices(n)  # Clarabel's order: the upper triangle column by column
        self.I, self.J = row, col  # row <= column of each svec entry
        self.ns = n * (n + 1) // 2
        self.sc = np.where(self.I == self.J, 1.0, _SQ2)
        self.rows = slice(offset, offset + self.ns)

    def mat(self, v: np.ndarray) -> np.ndarray:
        U = np.empty((self.n, self.n))
        w = v / self.sc
        U[self.I, self.J] = w
        U[self.J, self.I] = w
        return U

    def svec(self, U: np.ndarray) -> np.ndarray:
        return U[self.I, self.J] * self.sc


@njit(cache=True)
def _schur_block(H, cols, indptr, rows, vals, M, I, J, sc, work):  # pragma: no cover - compiled
    """H[cols, cols] += G_k' K G_k on the upper triangle, K = svec(M (.) M): K svec(U) = svec(M U M).

    G_k is given by columns (CSC, restricted to the columns ``cols`` it touches, sorted).
    K[q, p] = sc_q sc_p (M[I_q, I_p] M[J_q, J_p] + M[I_q, J_p] M[J_q, I_p]) / 2.
    """
    ns = I.size
    mk = cols.size
    K = work[:ns * ns].reshape((ns, ns))  # the work area (:func:`work_len`): no fresh pages per call
    for q in range(ns):
        a = I[q]
        b = J[q]
        for p in range(q, ns):
            c = I[p]
            d = J[p]
            v = 0.5 * sc[q] * sc[p] * (M[a, c] * M[b, d] + M[a, d] * M[b, c])
            K[q, p] = v
            K[p, q] = v
    T = work[ns * ns:ns * ns + mk * ns].reshape((mk, ns))  # row jj: (K G_k[:, jj])'; first term assigned
    for jj in range(mk):
        t0 = indptr[jj]
        t1 = indptr[jj + 1]
        if t0 == t1:
            T[jj, :] = 0.0
            continue
        p = rows[t0]
        g = vals[t0]
        for q in range(ns):
            T[jj, q] = g * K[p, q]
        for t in range(t0 + 1, t1):
            p = rows[t]
            g = vals[t]
            for q in range(ns):
                T[jj, q] += g * K[p, q]
    # T' in 32 x 32 tiles: a plain transposed copy of this m_k x n_svec array cost 8x the products above
    Tt = work[ns * ns + mk * ns:ns * ns + 2 * mk * ns].reshape((ns, mk))
    for i0 in range(0, mk, 32):
        i1 = min(i0 + 32, mk)
        for j0 in range(0, ns, 32):
            j1 = min(j0 + 32, ns)
            for i in range(i0, i1):
                for j in range(j0, j1):
                    Tt[j, i] = T[i, j]
    for ii in range(mk):
        ci = cols[ii]
        for t in range(indptr[ii], indptr[ii + 1]):
            p = rows[t]
            g = vals[t]
            for jj in range(ii, mk):
                H[ci, cols[jj]] += g * Tt[p, jj]


def work_len(ns: int, mk: int) -> int:
    """Length of :func:`_schur_block`'s work area for a block of n_svec = ns touching mk variables."""
    return ns * ns + 2 * mk * ns


def _nt_scaling(S: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, r^-1, lambda) with r' Z r = r^-1 S r^-T = diag(lambda) [1]_ (section 5, (6.11)).

    With Lz' Ls = U diag(lambda) V': r = Ls V lambda^-1/2 and r^-1 = lambda^-1/2 U' Lz', both
    without an inverse (CVXOPT's ``update_scaling`` keeps r^-T the same way): an inverted Ls of a
    nearly singular S made r^-1 drift from the inverse of r, and the dual residual grew by
    orders of magnitude per iteration near the optimum."""
    Ls = np.linalg.cholesky(S)
    Lz = np.linalg.cholesky(Z)
    U, lam, Vt = np.linalg.svd(Lz.T @ Ls)
    isq = 1.0 / np.sqrt(lam)
    r = (Ls @ Vt.T) * isq
    ri = (isq[:, None] * U.T) @ Lz.T
    return r, ri, lam


def _pcg(op, precond, rhs: np.ndarray, x: np.ndarray, max_steps: int) -> np.ndarray:
    """Preconditioned conjugate gradients on op(x) = rhs from x, the Cholesky solve as preconditioner.

    Iterative refinement stalls once the explicitly formed H has lost the accuracy the step needs
    (its Cholesky then only preconditions); CG on the operator itself keeps converging. Returns the
    iterate with the smallest residual (at most ``max_steps`` steps; stops at 1e-14 relative).
    """
    r = rhs - op(x)
    best, best_r = x, float(np.linalg.norm(r))
    stop = 1e-14 * max(float(np.linalg.norm(rhs)), 1e-300)
    z = precond(r)
    p = z
    rz = float(r @ z)
    for _ in range(max_steps):
        if best_r <= stop or rz <= 0:
            break
        Ap = op(p)
        pAp = float(p @ Ap)
        if pAp <= 0:
            break
        a = rz / pAp
        x = x + a * p
        r = r - a * Ap
        nr = float(np.linalg.norm(r))
        if nr < best_r:
            best, best_r = x, nr
        z = precond(r)
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return best


class _Problem:
    """The data of one solve: G = A's cone rows, Az its zero rows, the PSD blocks and their sparse G_k."""

    def __init__(self, A: sp.csr_matrix, nz: int, nl: int, psd: list[int]):
        self.nz, self.nl, self.n = nz, nl, A.shape[1]
        self.Az, self.G = A[:nz], A[nz:]
        self.blocks: list[_Block] = []
        off = nl
        for k in psd:
            self.blocks.append(_Block(int(k), off))
            off += self.blocks[-1].ns
        if off != self.G.shape[0]:
            raise ValueError(f"cone sizes cover {nz + off} rows, A has {A.shape[0]}")
        self.parts = []  # per block: its columns, G_k by columns (CSC), its svec index arrays
        for B in self.blocks:
            Gk = self.G[B.rows].tocsr()
            cols = np.unique(Gk.indices).astype(np.int64)
            Gc = Gk[:, cols].tocsc()
            Gc.sort_indices()
            self.parts.append((cols, Gc.indptr.astype(np.int64), Gc.indices.astype(np.int64), Gc.data.astype(float),
                               B.I.astype(np.int64), B.J.astype(np.int64)))
        self.work = np.empty(max([work_len(B.ns, part[0].size) for B, part in zip(self.blocks, self.parts,
                                                                             strict=True)], default=0))
        self.Gl = self.G[:nl].tocsr()
        self.GT = self.G.T.tocsr()
        self.AzT = self.Az.T.tocsr()
        self.AzTd = self.AzT.toarray()
        self.AtA = (self.AzT @ self.Az).toarray() if nz else None
        self.ng = self.G.shape[0]
        self.nu = nl + sum(psd)  # the cone's degree
        self.e = np.zeros(self.ng)  # its identity
        self.e[:nl] = 1.0
        for B in self.blocks:
            self.e[B.rows] = B.svec(np.eye(B.n))

    def min_eig(self, v: np.ndarray) -> float:
        lo = v[:self.nl].min() if self.nl else np.inf
        for B in self.blocks:
            lo = min(lo, np.linalg.eigvalsh(B.mat(v[B.rows]))[0])
        return float(lo)

    def factor(self, H: np.ndarray):
        """Cholesky of H (+ Az'Az) and, with equalities, the LU of their Schur complement."""
        Hr = H + self.AtA if self.nz else H
        cf = sla.cho_factor(Hr, lower=False, check_finite=False)
        Szf = sla.lu_factor(self.Az @ sla.cho_solve(cf, self.AzTd)) if self.nz else None
        return cf, Szf

    def ksolve(self, fac, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[H Az'; Az 0] [x; y] = [r1; r2] with H + Az'Az factored (Az x = r2 makes it the same)."""
        cf, Szf = fac
        if self.nz:
            rxx = r1 + self.AzT @ r2
            y = sla.lu_solve(Szf, self.Az @ sla.cho_solve(cf, rxx) - r2)
            return sla.cho_solve(cf, rxx - self.AzT @ y), y
        return sla.cho_solve(cf, r1), np.zeros(0)


class _Scaling:
    """The NT scaling W at the current iterate: per PSD block r, r^-1 and lambda (r' Z r = r^-1 S r^-T =
    diag lambda), for the nonnegative part w and lambda (s = w lambda, z = lambda / w)."""

    def __init__(self, pb: _Problem, s: np.ndarray, z: np.ndarray):
        self.pb = pb
        scal = [_nt_scaling(B.mat(s[B.rows]), B.mat(z[B.rows])) for B in pb.blocks]
        self.rs = [t[0] for t in scal]
        self.ris = [t[1] for t in scal]
        self.lams = [t[2] for t in scal]
        nl = pb.nl
        self.wl = np.sqrt(s[:nl] / z[:nl])
        self.laml = np.sqrt(s[:nl] * z[:nl])

    def iterate(self) -> tuple[np.ndarray, np.ndarray]:
        """(s, z) = (W' lambda, W^-1 lambda)."""
        pb = self.pb
        s = np.empty(pb.ng)
        z = np.empty(pb.ng)
        s[:pb.nl] = self.wl * self.laml
        z[:pb.nl] = self.laml / self.wl
        for B, r, ri, lam in zip(pb.blocks, self.rs, self.ris, self.lams, strict=True):
            s[B.rows] = B.svec((r * lam) @ r.T)
            z[B.rows] = B.svec((ri.T * lam) @ ri)
        return s, z

    def schur(self) -> np.ndarray:
        """H = G' (W'W)^-1 G, upper triangle (:func:`_schur_block`)."""
        pb = self.pb
        H = np.zeros((pb.n, pb.n))
        if pb.nl:
            H += (pb.Gl.T @ sp.diags(1.0 / self.wl**2) @ pb.Gl).toarray()
        for ri, (cols, indptr, rows, vals, I, J), B in zip(self.ris, pb.parts, pb.blocks, strict=True):
            _schur_block(H, cols, indptr, rows, vals, ri.T @ ri, I, J, B.sc, pb.work)  # M = (r r')^-1
        return H

    def wtw_inv(self, u: np.ndarray) -> np.ndarray:
        """(W'W)^-1 u: per block M U M with M = (r r')^-1."""
        pb = self.pb
        w = np.empty_like(u)
        w[:pb.nl] = u[:pb.nl] / self.wl**2
        for B, ri in zip(pb.blocks, self.ris, strict=True):
            T = ri @ B.mat(u[B.rows]) @ ri.T
            w[B.rows] = B.svec(ri.T @ T @ ri)
        return w

    def newton(self, fac, rc_b, rc_l, rx, ry, rz, refine_steps: int):
        """The Newton direction for A'dz = -rx, Az dx = -ry, G dx + ds = -rz and
        lambda o (ds~ + dz~) = rc in the scaled coordinates ds~ = W^-T ds, dz~ = W dz ([1] (5.5)).
        Returns (dx, dy, dz~ and ds~ of the nonnegative part, of each block)."""
        pb = self.pb
        nl = pb.nl
        rhs_z = -rz.copy()
        rhs_z[:nl] -= self.wl * (rc_l / self.laml)
        for B, r, lam, rcb in zip(pb.blocks, self.rs, self.lams, rc_b, strict=True):
            Q = 2.0 * rcb / (lam[:, None] + lam[None, :])
            rhs_z[B.rows] -= B.svec(r @ Q @ r.T)
        rhs_x = -rx + pb.GT @ self.wtw_inv(rhs_z)
        dx, dy = pb.ksolve(fac, rhs_x, -ry)
        if pb.nz:  # iterative refinement of the saddle-point system
            prev = None
            for _ in range(refine_steps):
                r1 = rhs_x - pb.GT @ self.wtw_inv(pb.G @ dx) - pb.AzT @ dy
                r2 = -ry - pb.Az @ dx
                nr = max(np.abs(r1).max(initial=0.0), np.abs(r2).max(initial=0.0))
                if prev is not None and nr > 0.5 * prev:
                    break
                prev = nr
                ex, ey = pb.ksolve(fac, r1, r2)
                dx, dy = dx + ex, dy + ey
        else:
            dx = _pcg(lambda v: pb.GT @ self.wtw_inv(pb.G @ v), lambda v: pb.ksolve(fac, v, dy)[0], rhs_x, dx,
                      refine_steps)
        u = pb.G @ dx - rhs_z
        dzt_l = u[:nl] / self.wl
        dst_l = rc_l / self.laml - dzt_l
        dzt, dst = [], []
        for B, ri, lam, rcb in zip(pb.blocks, self.ris, self.lams, rc_b, strict=True):
            D = ri @ B.mat(u[B.rows]) @ ri.T
            D = 0.5 * (D + D.T)
            dzt.append(D)
            dst.append(2.0 * rcb / (lam[:, None] + lam[None, :]) - D)
        return dx, dy, dzt_l, dst_l, dzt, dst

    def max_step(self, dzt_l, dst_l, dzt, dst) -> float:
        """The largest alpha with lambda + alpha*ds~ and lambda + alpha*dz~ in the cone."""
        a = np.inf
        for d in (dzt_l, dst_l):
            if d.size:
                mn = (d / self.laml).min()
                if mn < 0:
                    a = min(a, -1.0 / mn)
        for lam, Dz, Ds in zip(self.lams, dzt, dst, strict=True):
            il = 1.0 / np.sqrt(lam)
            for D in (Dz, Ds):
                mn = np.linalg.eigvalsh(il[:, None] * D * il[None, :])[0]
                if mn < 0:
                    a = min(a, -1.0 / mn)
        return a

    def centred_gap(self, a, dzt_l, dst_l, dzt, dst) -> float:
        """(s + a ds)'(z + a dz), in the scaled coordinates."""
        g = float(((self.laml + a * dst_l) * (self.laml + a * dzt_l)).sum())
        for lam, Dz, Ds in zip(self.lams, dzt, dst, strict=True):
            g += float(np.sum((np.diag(lam) + a * Ds) * (np.diag(lam) + a * Dz)))
        return g

    def unscaled(self, dzt_l, dst_l, dzt, dst) -> tuple[np.ndarray, np.ndarray]:
        """(ds, dz) = (W' ds~, W^-1 dz~)."""
        pb = self.pb
        ds = np.empty(pb.ng)
        dz = np.empty(pb.ng)
        ds[:pb.nl] = self.wl * dst_l
        dz[:pb.nl] = dzt_l / self.wl
        for B, r, ri, Dz, Ds in zip(pb.blocks, self.rs, self.ris, dzt, dst, strict=True):
            ds[B.rows] = B.svec(r @ Ds @ r.T)
            dz[B.rows] = B.svec(ri.T @ Dz @ ri)
        return ds, dz

    def update(self, a, dzt_l, dst_l, dzt, dst) -> None:
        """The scaling at the new iterate, from lambda + a*ds~ and lambda + a*dz~ ([1] section 6).
        Raises ``LinAlgError`` when a scaled iterate is not positive definite."""
        st_l = self.laml + a * dst_l
        zt_l = self.laml + a * dzt_l
        self.wl = self.wl * np.sqrt(st_l / zt_l)
        self.laml = np.sqrt(st_l * zt_l)
        for k, (lam, Dz, Ds) in enumerate(zip(self.lams, dzt, dst, strict=True)):
            r2, ri2, lam2 = _nt_scaling(np.diag(lam) + a * Ds, np.diag(lam) + a * Dz)
            self.rs[k] = self.rs[k] @ r2
            self.ris[k] = ri2 @ self.ris[k]
            self.lams[k] = lam2


_RANK = {"optimum": 0, "certificate": 0, "reduced": 1, "primal": 2, "last": 3}  # of IPMResult.point: lower is better


def _initial_point(pb: _Problem, b: np.ndarray, c: np.ndarray):
    """(x, y, s, z) to start from ([1] section 5.3): s = h - Gx of the least-squares x, z of least norm
    with G'z + Az'y + c = 0, each shifted into the cone's interior when it is not there."""
    nz, G, GT = pb.nz, pb.G, pb.GT
    bz, h = b[:nz], b[nz:]
    H0 = (GT @ G).toarray()
    H0 += 1e-10 * max(1.0, np.abs(H0).max()) * np.eye(pb.n)
    fac0 = pb.factor(H0)
    x, y = pb.ksolve(fac0, GT @ h, bz)
    s = h - G @ x
    xd, y = pb.ksolve(fac0, -c, np.zeros(nz))
    z = G @ xd
    for v in (s, z):
        a = -pb.min_eig(v)
        if a >= -1e-8 * max(1.0, np.abs(v).max()):
            v += (1.0 + a) * pb.e
    return x, y, s, z


def solve(c, A, b, nz: int, nl: int, psd: list[int], **options) -> IPMResult:
    """Solve min c'x, A x + s = b, s in {0}^nz x R+^nl x S+^psd[0] x ... (see the module).

    ``options``: keys of :data:`DEFAULTS`. Raises ``ValueError`` for an unknown option.

    Near the optimum the dual residual can grow from one iteration to the next: s and z are
    rebuilt from the scaling (s = W' lambda, z = W^-1 lambda, as CVXOPT does), and an ill-conditioned
    W loses digits in z. A solve that does not end ``Solved`` (or infeasible) is run once more with
    s and z carried forward by their steps instead (s + a ds, z + a dz); the better of the two comes
    back (``Solved``, then a point within the reduced tolerances, then a primal point), with both
    outcomes in its message. Neither way dominates: on the dumped problems of the shipped designs
    and the tests, each finishes some the other does not.
    """
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown ipm option(s) {unknown}; allowed: {sorted(DEFAULTS)}")
    o = {**DEFAULTS, **options}
    t0 = time.perf_counter()
    A = sp.csr_matrix(A)  # a copy in canonical form: the sums of the sparse products in one order
    A.eliminate_zeros()
    A.sort_indices()
    c = np.asarray(c, float)
    b = np.asarray(b, float)
    pb = _Problem(A, nz, nl, psd)
    start = _initial_point(pb, b, c)  # both runs start here (each works on its own copies)
    first = _solve_once(pb, b, c, o, start, additive=False)
    if _RANK[first.point] == 0 or not o["second_run"]:
        first.solve_time = time.perf_counter() - t0
        return first
    second = _solve_once(pb, b, c, o, start, additive=True)
    best = second if _RANK[second.point] < _RANK[first.point] else first
    best.message = (f"{best.message} [s, z rebuilt from the scaling: {first.status} after {first.iterations} "
                    f"iterations; carried by their steps: {second.status} after {second.iterations}]")
    best.iterations = first.iterations + second.iterations
    best.solve_time = time.perf_counter() - t0
    return best


def _solve_once(pb: _Problem, b, c, o: dict, start, *, additive: bool) -> IPMResult:
    """One run of the method from ``start`` (:func:`_initial_point`); ``additive``: s and z by their steps."""
    t0 = time.perf_counter()
    nz = pb.nz
    n, G, GT, Az, AzT = pb.n, pb.G, pb.GT, pb.Az, pb.AzT
    bz, h = b[:nz], b[nz:]
    x, y, s, z = (v.copy() for v in start)
    W = _Scaling(pb, s, z)

    nb = np.abs(b).max() if b.size else 0.0
    nc = np.abs(c).max() if c.size else 0.0
    status, message, point = "MaxIterations", "", "last"
    history: list[tuple[float, float, float, float]] = []
    best = None  # the last point within the reduced tolerances
    primal = None  # the primal point feasible to tol_feas with the lowest objective
    res_best = gap_best = np.inf
    merit_it = 0
    pres = dres = float("nan")
    it = 0
    for it in range(int(o["max_iter"]) + 1):
        if not additive or it == 0:
            s, z = W.iterate()
        rx = AzT @ y + GT @ z + c
        ry = Az @ x - bz
        rz = G @ x + s - h
        pobj = float(c @ x)
        dobj = float(-(bz @ y) - (h @ z))
        gap = float(s @ z)
        pres = max(np.abs(ry).max(initial=0.0), np.abs(rz).max(initial=0.0)) / max(
            1.0, nb + np.abs(x).max(initial=0.0) + np.abs(s).max(initial=0.0))
        dres = np.abs(rx).max(initial=0.0) / max(1.0, nc + np.abs(x).max(initial=0.0) + np.abs(z).max(initial=0.0))
        agap = abs(pobj - dobj)
        history.append((pobj, dobj, pres, dres))

        def met(tf, ta, tr, pres=pres, dres=dres, agap=agap, pobj=pobj, dobj=dobj):
            return pres <= tf and dres <= tf and (agap <= ta or agap <= tr * min(abs(pobj), abs(dobj)))

        if met(o["tol_feas"], o["tol_gap_abs"], o["tol_gap_rel"]):
            status, point = "Solved", "optimum"
            break
        if met(o["reduced_tol_feas"], o["reduced_tol_gap_abs"], o["reduced_tol_gap_rel"]):
            best = (x.copy(), y.copy(), s.copy(), z.copy(), pres, dres)
        if pres <= o["tol_feas"] and (primal is None or pobj < primal[-1]):
            primal = (x.copy(), y.copy(), s.copy(), z.copy(), pres, dres, agap, pobj)
        res_now = max(pres, dres, o["tol_feas"])  # residuals below tol_feas count as met
        if res_now < 0.5 * res_best or agap < 0.5 * gap_best:
            res_best, gap_best, merit_it = min(res_best, res_now), min(gap_best, agap), it
        elif it - merit_it >= int(o["stall_iterations"]):
            status, message = "InsufficientProgress", (
                f"neither the residuals nor the duality gap halved in {it - merit_it} iterations")
            break
        bz_ = float(bz @ y + h @ z)
        if bz_ < 0 and np.abs(AzT @ y + GT @ z).max(initial=0.0) <= o["tol_infeas"] * abs(bz_):
            status, point = "PrimalInfeasible", "certificate"
            break
        if it == int(o["max_iter"]):
            break
        H = W.schur()
        fac = None
        dmax = max(1.0, float(np.abs(np.diag(H)).max()))
        for reg in (0.0, 1e-13, 1e-11, 1e-9):  # the CG steps correct the regularisation's error
            try:
                fac = pb.factor(H + reg * dmax * np.eye(n) if reg else H)
                break
            except (np.linalg.LinAlgError, sla.LinAlgError):
                continue
        if fac is None:
            status, message = "NumericalError", f"the Schur complement is not positive definite at iteration {it}"
            break
        steps = int(o["refine_steps"])
        # predictor (affine) direction, then Mehrotra's sigma and the corrector
        rc_b = [-np.diag(lam**2) for lam in W.lams]
        rc_l = -(W.laml**2)
        _, _, dzt_l, dst_l, dzt, dst = W.newton(fac, rc_b, rc_l, rx, ry, rz, steps)
        aa = min(1.0, W.max_step(dzt_l, dst_l, dzt, dst))
        sigma = min(1.0, max(0.0, W.centred_gap(aa, dzt_l, dst_l, dzt, dst) / gap)) ** 3
        mu = gap / pb.nu
        rc_b = [-np.diag(lam**2) - 0.5 * (Ds @ Dz + Dz @ Ds) + sigma * mu * np.eye(len(lam))
                for lam, Dz, Ds in zip(W.lams, dzt, dst, strict=True)]
        rc_l = -(W.laml**2) - dst_l * dzt_l + sigma * mu
        dx, dy, dzt_l, dst_l, dzt, dst = W.newton(fac, rc_b, rc_l, rx, ry, rz, steps)
        a = min(1.0, o["step_fraction"] * W.max_step(dzt_l, dst_l, dzt, dst))
        if not np.isfinite(a) or a <= 0:
            status, message = "NumericalError", f"no step (alpha {a}) at iteration {it}"
            break
        x = x + a * dx
        y = y + a * dy
        if additive:
            ds, dz = W.unscaled(dzt_l, dst_l, dzt, dst)
            s = s + a * ds
            z = z + a * dz
        try:
            W.update(a, dzt_l, dst_l, dzt, dst)
        except np.linalg.LinAlgError:
            status, message = "NumericalError", f"the scaled iterate left the cone at iteration {it}"
            break
    if status == "MaxIterations":
        message = f"{it} iterations"
    if status not in ("Solved", "PrimalInfeasible"):
        if best is not None:
            message = f"{status}: {message}; the last point within the reduced tolerances is returned"
            status, point = "AlmostSolved", "reduced"
            x, y, s, z, pres, dres = best
        elif primal is not None:
            x, y, s, z, pres, dres, agap, _ = primal
            message = (f"{status}: {message}; the dual did not converge: the primal point with the lowest "
                       f"objective among those feasible to tol_feas is returned (residual {pres:.1e}; gap "
                       f"{agap:.1e} not certified: an upper bound only)")
            status, point = "AlmostSolved", "primal"
    if status == "PrimalInfeasible":  # Clarabel's convention: the certificate in z, no primal point
        xo, so = np.full(n, np.nan), np.full(nz + pb.ng, np.nan)
    else:
        xo, so = x, np.concatenate([np.zeros(nz), s])
    return IPMResult(xo, np.concatenate([y, z]), so, status, float(c @ x), float(-(bz @ y) - (h @ z)),
                     it, time.perf_counter() - t0, float(pres), float(dres), history, message, point)


# --------------------------------------------------------------------------- cvxpy interface

_INSTANCE = None


def _svec_rows(nz: int, nl: int, psd: list[int]) -> sp.csr_matrix:
    """The map from cvxpy's rows for a ``PSD`` constraint (the n x n expression, column-major) to
    Clarabel's scaled upper triangle, the zero and nonnegative rows passed through:
    svec_p = sc_p (S_ij + S_ji) / 2. Its transpose maps an svec back to the full matrix, vec(mat(v))."""
    rows, cols, vals = list(range(nz + nl)), list(range(nz + nl)), [1.0] * (nz + nl)
    r = c = nz + nl
    for n in psd:
        B = _Block(int(n), 0)
        for p in range(B.ns):
            i, j = int(B.I[p]), int(B.J[p])
            if i == j:
                rows.append(r + p)
                cols.append(c + i + j * n)
                vals.append(1.0)
            else:
                rows += [r + p, r + p]
                cols += [c + i + j * n, c + j + i * n]
                vals += [B.sc[p] / 2, B.sc[p] / 2]
        r += B.ns
        c += n * n
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, c))


def cvxpy_solver():
    """The cvxpy solver instance (a custom solver named ``WTFTC_IPM``) that runs :func:`solve`.

    It declares cvxpy's ``PSD`` constraint, so cvxpy hands it each LMI as the full n x n matrix and
    skips the reduction to ``SvecPSD`` that Clarabel needs: on the AFTC's gamma problem that
    reduction was 40 % of cvxpy's compile time (1.96 against 1.08 s, and 1.77 against 1.35 s with
    the disk), and :func:`_svec_rows` gives the same triangle data bit for bit. The solve runs in
    Clarabel's format (``self.last``, an :class:`IPMResult`); cvxpy receives z and s as full matrices
    again, and reads the result as Clarabel's (its ``invert``: the same attribute names and statuses).
    BLAS runs on one thread (threadpoolctl): the blocks are small, and on two cores OpenBLAS's threads
    took twice the time (measured on the AFTC's pole-disk problem: 5.5 s against 2.75 s); one thread
    also makes the result independent of the core count.
    """
    global _INSTANCE
    if _INSTANCE is None:
        import dataclasses

        from cvxpy.constraints import PSD
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL
        from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

        class WtftcIPM(CLARABEL):
            """wtftc's interior-point method behind cvxpy's conic interface (Clarabel's result format)."""

            SUPPORTED_CONSTRAINTS = ConicSolver.SUPPORTED_CONSTRAINTS + [PSD]  # no SOC, exp or power cones

            def name(self):
                return "WTFTC_IPM"

            def import_solver(self) -> None:
                import threadpoolctl  # noqa: F401

            def supports_quad_obj(self) -> bool:
                return False

            def solve_via_data(self, data, warm_start, verbose, solver_opts, solver_cache=None):
                from threadpoolctl import threadpool_limits

                self.last = None  # no stale result when this solve raises
                dims = data[self.DIMS]
                if dims.soc or dims.exp or dims.p3d or dims.pnd:
                    raise ValueError("ipm: only zero, nonnegative and PSD cones")
                opts = {k: v for k, v in solver_opts.items() if k not in ("use_quad_obj",)}
                T = _svec_rows(dims.zero, dims.nonneg, list(dims.psd))
                A = (T @ sp.csr_matrix(data["A"])).tocsr()
                with threadpool_limits(limits=1, user_api="blas"):
                    self.last = solve(data["c"], A, T @ data["b"], dims.zero, dims.nonneg, list(dims.psd), **opts)
                return dataclasses.replace(self.last, z=T.T @ self.last.z, s=T.T @ self.last.s)

        _INSTANCE = WtftcIPM()
    return _INSTANCE
