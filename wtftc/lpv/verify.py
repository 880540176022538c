"""Independent certificate checks of a synthesised LPV controller file.

Nothing here imports :mod:`wtftc.lpv.synthesis` for the checks: the file is read
through :func:`wtftc.cache.load_controller` (matrices only), the closed loop is
formed by its own lower LFT, and every check is recomputed from scratch on a dense
grid (``n_grid`` points per parameter, vertices included; default 15 x 15 over
theta_op x theta_f). Two kinds of checks:

*Certificate* (``report["passed"]``; the synthesis cache accepts a file only when
these hold):

1. ``stability``: every mode of the frozen closed loop is stable,
   max Re(eig(A_cl)) < 0. The value is the slowest mode of the *loop's own*
   dynamics: the plant states reachable from u and observable from y
   (:func:`loop_states`) together with the controller. The weight states outside
   the loop (W_S x_S, W_M x_M, W_D x_D) keep their own poles (-eps_S, ...)
   whatever the controller; they are checked too, and named in the detail.
2. ``hinf``: the H-infinity norm by Hamiltonian bisection (Boyd-Balakrishnan) is at
   most gamma (gamma(Delta) for the PFTC); ``hinf_sweep``: a 2000-point frequency
   sweep (1e-4..1e4 rad/s) is a lower bound within 2 % of it.
3. ``lmi19a`` / ``lmi19b``: (19a) at every grid point and every rate vertex, and
   (19b), rebuilt in numpy (:func:`lmi_19a`, :func:`lmi_19b`) from the stored X,
   Y_i, A^_i, B^_i, C^_i, D^_i. Absolute limits (see :func:`lmi_tolerances`)::

       lambda_max(19a) <= min(-m + tol_feas*S, -eps_rnd)
       lambda_min(19b) >= max( m - tol_feas*S,  eps_rnd)

   m is the synthesis margin (HDF5 attr ``margin``); tol_feas the solver's stated
   feasibility tolerance (from ``solver_options``, else the solver's default:
   Clarabel ``tol_feas`` = 1e-8, CVXOPT ``feastol`` = 1e-7); S =
   max(1, ||b||_inf + ||x||_inf + ||s||_inf) the normalisation of Clarabel's primal
   residual test (constants b, variables x and slacks s of the problem, recomputed
   from the file), so tol_feas*S bounds each residual entry the solver may leave at
   status ``optimal``; eps_rnd = N*u*max||(19a)||_2 (u the unit round-off, N the
   LMI size) bounds the rounding of this check. The first term asks that the solver
   delivered the margin it was asked for, to its tolerance; the second that the
   stored numbers satisfy the strict LMI beyond rounding, which is what makes them a
   certificate. Neither is a relative tolerance that grows with the matrix norm.
4. ``tightness``: gamma_opt*(1 - 1e-3) is infeasible. This check *re-solves*, with
   its own formulation (the same :func:`lmi_19a` builder, with ``cp.bmat``): maximise
   t subject to the vertex LMIs <= -t*I (with the same multi-convexity relaxation,
   the theta_i^2 coefficient written out block by block as in (19c),
   :func:`lmi_19c`), (19b) >= t*I and the norm bound; infeasible means t* < m.
   The value checked is the solver's *dual* objective, an upper bound on t* by weak
   duality (:class:`TightnessSolve`), not the t of its primal point, which only bounds
   t* from below: a solve that stops early (``optimal_inaccurate``) at a primal t
   below m proves nothing about t*. Clarabel reports it; with a solver that does not,
   the primal t is checked and the detail says so.
   Each relaxation matrix lives on the rows where its coefficient can be non-zero
   (:func:`relaxation_support`, :func:`_relax`: the same optimum as the full N x N
   matrices, which ``_tightness(..., reduce=False)`` keeps as the reference).
   It includes the pole disk's LMIs when the synthesis' gamma solves did
   (``solver.pole_region_solves: all``); with ``final`` gamma_opt is the optimum
   without the disk, and the re-solve checks that problem (:func:`gamma_solve_has_disk`).

*Implementability* (``report["implementable"]``; ``wtftc verify`` fails on these too):

5. ``cond_IXY``: max cond(I - X*Y) over the grid <= 1e6 (issue 11).
6. ``ctrl_poles``: the fastest pole max|eig(A_c)| of the realised continuous
   controller (24) over the grid is at most half the Nyquist rate of the run-time
   sample time h, pi/(2*h) (157 rad/s at h = 0.01 s).
7. ``discrete_poles``: the run-time discretisation (``tustin`` or ``zoh``,
   :func:`wtftc.lpv.realize.discretize`) of that controller at h has all poles in
   |z| < 1 and none on the negative real axis (a real z < 0 flips sign every
   sample: what Tustin makes of a pole far beyond the Nyquist rate).

h and the discretisation come from the arguments, else the file's attrs
``sample_time`` / ``discretization`` if stored, else the controller config of the
file's name (``runtime.discretization``) and the default study's turbine
(``measurement.sample_rate_hz``); the detail column says which.

References
----------
.. [1] S. Boyd, V. Balakrishnan, "A regularity result for the singular values of
   a transfer matrix and a quadratically convergent algorithm for computing its
   L-infinity norm", Systems & Control Letters 15, 1990.
.. [2] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, Theorem 2, (19a)-(19c), (24).
.. [3] P. J. Goulart, Y. Chen, "Clarabel: an interior-point solver for conic
   programs with quadratic objectives", arXiv:2405.12762, 2024 (termination
   criteria: primal residual ||Ax + s - b||_inf / max(1, ||b|| + ||x|| + ||s||)).
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wtftc.lpv.settings import IPM_DEFAULTS

__all__ = [
    "closed_loop",
    "loop_states",
    "hinf_norm",
    "sweep_peak",
    "lmi_19a",
    "lmi_19b",
    "lmi_19c",
    "lmi_tolerances",
    "solve_with_dual_bound",
    "TightnessSolve",
    "verify_file",
    "format_report",
    "COND_LIMIT",
]

#: Limit on cond(I - X*Y) over the grid [-] (issue 11).
COND_LIMIT = 1e6
#: The solvers' documented default feasibility tolerances, used when ``solver_options`` sets
#: none (Clarabel ``tol_feas``, CVXOPT ``feastol``); Clarabel's is read from the installed
#: package when it is importable.
_DEFAULT_TOL_FEAS = {"clarabel": ("tol_feas", 1e-8), "cvxopt": ("feastol", 1e-7),
                     "ipm": ("tol_feas", IPM_DEFAULTS["tol_feas"])}

#: First upper candidate of :func:`hinf_norm` above a sweep lower bound [-, relative].
_SWEEP_BRACKET = 1e-4
#: ``progress(stage, done, total)``: stage ``"grid"`` (grid points) or ``"tightness"`` (0/1).
Progress = Callable[[str, int, int], None]


def closed_loop(P, K):
    """Lower LFT of P = (A, B1, B2, C1, C2, D11, D12, D21), D22 = 0, with u = K y, K = (Ac, Bc, Cc, Dc)."""
    A, B1, B2, C1, C2, D11, D12, D21 = P
    Ac, Bc, Cc, Dc = K
    Acl = np.block([[A + B2 @ Dc @ C2, B2 @ Cc], [Bc @ C2, Ac]])
    Bcl = np.vstack([B1 + B2 @ Dc @ D21, Bc @ D21])
    Ccl = np.hstack([C1 + D12 @ Dc @ C2, D12 @ Cc])
    Dcl = D11 + D12 @ Dc @ D21
    return Acl, Bcl, Ccl, Dcl


def _has_imag_eig(A, B, C, D, g, tol=1e-2) -> bool:
    """True when ||G||_inf >= g: the Hamiltonian has an eigenvalue on the imaginary axis.

    Candidates are eigenvalues with |Re| < tol*max(1, |lambda|) (loose, so rounding
    cannot hide a true crossing); each is confirmed by sigma_max(G(j*Im(lambda))) >= g
    (so a slow stable pole cannot fake one).
    """
    R = g * g * np.eye(D.shape[1]) - D.T @ D
    Ri = np.linalg.inv(R)
    Ah = A + B @ Ri @ D.T @ C
    H = np.block([[Ah, B @ Ri @ B.T], [-C.T @ (np.eye(D.shape[0]) + D @ Ri @ D.T) @ C, -Ah.T]])
    ev = np.linalg.eigvals(H)
    cand = ev[(np.abs(ev.real) < tol * np.maximum(1.0, np.abs(ev))) & (ev.imag >= 0)]
    n = A.shape[0]
    freqs = np.unique(np.round(cand.imag, 12))
    tests = list(freqs) + [0.5 * (a + b) for a, b in zip(freqs[:-1], freqs[1:], strict=True)]
    tests += [np.sqrt(a * b) for a, b in zip(freqs[:-1], freqs[1:], strict=True) if a > 0]
    # Boyd-Balakrishnan: the peak lies between consecutive crossing frequencies; confirming at the
    # crossings and the midpoints tolerates inaccurate Hamiltonian eigenvalues (||H|| can be ~1e8 here)
    for w in tests:
        G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
        if np.linalg.svd(G, compute_uv=False)[0] >= g * (1 - 1e-6):
            return True
    return False


def balance(A, B, C):
    """Diagonal similarity (scipy.linalg.matrix_balance) applied to (A, B, C); the norm is invariant."""
    import scipy.linalg

    _, (sc, _perm) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * sc[None, :] / sc[:, None], B / sc[:, None], C * sc[None, :]


def hinf_norm(A, B, C, D, rtol: float = 1e-6, lower: float = 0.0) -> tuple[float, float]:
    """(lower, upper) bounds on ||C(sI - A)^-1 B + D||_inf by Hamiltonian bisection (A stable).

    The realisation is balanced first: the LPV controller's coordinates (M^-T) can be
    badly scaled, which spoils the Hamiltonian's eigenvalues otherwise.

    With a ``lower`` bound from a dense frequency sweep (within a few 1e-5 of the norm
    on the verified loops), the first upper candidate is lower*(1 + 1e-4): when the
    Hamiltonian has no imaginary-axis eigenvalue there, the bisection starts from that
    bracket (about 7 Hamiltonian tests instead of 20); otherwise from 2*lower as without
    it. Either way ``upper`` is a level with no crossing and upper - lower <= rtol*upper.
    """
    A, B, C = balance(A, B, C)
    lo = float(np.linalg.svd(D, compute_uv=False).max()) if D.size else 0.0
    lo = max(lo, lower)  # e.g. a frequency-sweep peak: a valid lower bound
    # lower bound from a few frequencies
    for w in (0.0, 1e-2, 1e-1, 1.0, 10.0, 100.0):
        G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        lo = max(lo, float(np.linalg.svd(G, compute_uv=False).max()))
    if lower > 0.0 and lo > 0.0 and not _has_imag_eig(A, B, C, D, lo * (1.0 + _SWEEP_BRACKET)):
        return _bisect(A, B, C, D, lo, lo * (1.0 + _SWEEP_BRACKET), rtol)
    hi = max(2.0 * lo, 1e-12)
    for _ in range(200):
        if not _has_imag_eig(A, B, C, D, hi):
            break
        hi *= 2.0
    else:
        return lo, float("inf")
    return _bisect(A, B, C, D, max(lo, 1e-300), hi, rtol)


def _bisect(A, B, C, D, lo: float, hi: float, rtol: float) -> tuple[float, float]:
    """Bisection on the level between ``lo`` (a crossing, or a lower bound) and ``hi`` (no
    crossing) until hi - lo <= rtol*hi; :func:`hinf_norm`'s two brackets share it."""
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _has_imag_eig(A, B, C, D, mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def sweep_peak(A, B, C, D, w=None) -> float:
    """max over a log frequency grid of sigma_max(G(jw)), all frequencies at once.

    G(jw) = C*V*diag(1/(jw - lambda))*V^-1*B + D (modal form; A diagonalisable), so the
    whole grid is one batched product and one batched SVD; the default grid is 2000 log
    points over 1e-4..1e4 rad/s. Same numbers as the frequency-by-frequency loop
    (``tests/test_verify_sweep.py``).
    """
    if w is None:
        w = np.logspace(-4, 4, 2000)
    w = np.asarray(w, float)
    ev, V = np.linalg.eig(A)
    Bm = np.linalg.inv(V) @ B
    Cm = C @ V
    peak = 0.0
    for chunk in np.array_split(w, max(1, w.size // 500)):  # bounded memory for large systems
        G = (Cm[None, :, :] / (1j * chunk[:, None, None] - ev[None, None, :])) @ Bm + D
        peak = max(peak, float(np.linalg.svd(G, compute_uv=False)[:, 0].max()))
    return peak


# --------------------------------------------------------------------------- loop structure


def loop_states(plant) -> np.ndarray:
    """Mask of the plant states inside the feedback loop: reachable from u and observable from y.

    Structural, from the sparsity of A0, A^theta_i, A^Delta_j (every parameter value),
    B2 and C2: state j reaches state i when A[i, j] != 0; a state is reachable when u
    (B2) reaches it through such a path, and observable when a path leads from it to a
    measured state (C2). A state outside that set cannot be moved by u or cannot be seen
    in y, so with the states ordered (reachable-unobservable, loop, unreachable) the
    closed loop is block upper-triangular and its spectrum is
    eig(A_cl over loop states + controller) together with eig(A restricted to the rest),
    which does not depend on the controller. On the Fig. 4 plant this keeps the six
    turbine states and leaves out x_D (W_D: driven by w only), x_S (W_S: feeds z only)
    and x_M (W_M: feeds z only).
    """
    pattern = plant.A0 != 0
    for M in tuple(plant.A_theta) + tuple(plant.A_delta):
        pattern = pattern | (np.asarray(M) != 0)
    reach = np.any(plant.B2 != 0, axis=1)
    while True:
        new = reach | np.any(pattern[:, reach], axis=1)
        if np.array_equal(new, reach):
            break
        reach = new
    obs = np.any(plant.C2 != 0, axis=0)
    while True:
        new = obs | np.any(pattern[obs, :], axis=0)
        if np.array_equal(new, obs):
            break
        obs = new
    return reach & obs


def _loop_closed_loop(P, K, mask):
    """A_cl of the loop states (``mask``) and the controller: the modes the controller shapes."""
    A, _B1, B2, _C1, C2, _D11, _D12, _D21 = P
    Ac, Bc, Cc, Dc = K
    Al, B2l, C2l = A[np.ix_(mask, mask)], B2[mask], C2[:, mask]
    return np.block([[Al + B2l @ Dc @ C2l, B2l @ Cc], [Bc @ C2l, Ac]])


# --------------------------------------------------------------------------- LMIs (one builder)


def _sym(F):
    return 0.5 * (F + F.T)


def lmi_19a(P, X, Y, Xd, Yd, Ah, Bh, Ch, Dh, gamma, A_lin=None, *, bmat=np.block):
    """The matrix of (19a) from evaluated blocks; numpy (``bmat=np.block``) or cvxpy (``cp.bmat``).

    ``P = (A, B1, B2, C1, C2, D11, D12, D21)`` at (theta, Delta); X, Y, A^, B^, C^, D^ at
    theta; ``Xd``, ``Yd`` = X_dot, Y_dot at theta_dot; ``A_lin`` = sum_j Delta_j*A^Delta_j
    (PFTC), which adds Y*(A^Delta)'*X to phi21. Written here from the paper, independently
    of :func:`wtftc.lpv.synthesis.lmi_19a` (``tests/test_verify_lmi.py`` pins the two
    together). Layout, "(*)" = transpose of the term before it::

        [ phi11   *      *        *    ]
        [ phi21   phi22  *        *    ]
        [ phi31   phi32  -gamma*I *    ]
        [ phi41   phi42  phi43  -gamma*I]

        phi11 = X_dot + X*A + B^*C2 + (*)      (X_dot once, outside the (*))
        phi21 = A^' + Y*(A^Delta)'*X + A + B2*D^*C2
        phi22 = -Y_dot + A*Y + B2*C^ + (*)     (Y_dot once, outside the (*))
        phi31 = (X*B1 + B^*D21)'        phi32 = (B1 + B2*D^*D21)'
        phi41 = C1 + D12*D^*C2          phi42 = C1*Y + D12*C^
        phi43 = D11 + D12*D^*D21
    """
    A, B1, B2, C1, C2, D11, D12, D21 = P
    nw, nz = B1.shape[1], C1.shape[0]
    t11 = X @ A + Bh @ C2
    phi11 = Xd + t11 + t11.T  # (19a)
    phi21 = Ah.T + A + B2 @ Dh @ C2  # (19a)
    if A_lin is not None:
        phi21 = phi21 + Y @ A_lin.T @ X  # (19a), PFTC
    t22 = A @ Y + B2 @ Ch
    phi22 = -Yd + t22 + t22.T  # (19a)
    phi31 = (X @ B1 + Bh @ D21).T  # (19a)
    phi32 = (B1 + B2 @ Dh @ D21).T
    phi41 = C1 + D12 @ Dh @ C2
    phi42 = C1 @ Y + D12 @ Ch
    phi43 = D11 + D12 @ Dh @ D21
    return bmat([
        [phi11, phi21.T, phi31.T, phi41.T],
        [phi21, phi22, phi32.T, phi42.T],
        [phi31, phi32, -gamma * np.eye(nw), phi43.T],
        [phi41, phi42, phi43, -gamma * np.eye(nz)],
    ])  # (19a)


def lmi_19b(X, Y, *, bmat=np.block):
    """The matrix of (19b), [[X, I], [I, Y]]; numpy or cvxpy (``bmat``)."""
    eye = np.eye(X.shape[0])
    return bmat([[X, eye], [eye, Y]])  # (19b)


def lmi_disk(P, X, Y, Ah, Bh, Ch, Dh, radius, centre=0.0, A_lin=None, *, bmat=np.block):
    """Closed-loop pole disk |s + q| < r in the change of variables (Chilali & Gahinet 1996), over r.

    ``[[-Pi, (q/r)*Pi + A_/r], [(q/r)*Pi + A_'/r, -Pi]] < 0`` with Pi = [[X, I], [I, Y]] and
    ``A_ = [[X*A + B^*C2, A^ + X*A_lin*Y], [A + B2*D^*C2, A*Y + B2*C^]]`` at (theta, Delta);
    written here from Scherer, Gahinet & Chilali (1997), independently of
    :func:`wtftc.lpv.synthesis.lmi_pole_disk`. numpy or cvxpy (``bmat``).
    """
    A, B1, B2, C1, C2, D11, D12, D21 = P
    eye = np.eye(A.shape[0])
    a12 = Ah if A_lin is None else Ah + X @ A_lin @ Y
    Acl = bmat([[X @ A + Bh @ C2, a12], [A + B2 @ Dh @ C2, A @ Y + B2 @ Ch]])
    Pi = bmat([[X, eye], [eye, Y]])
    c = centre / radius
    return bmat([[-Pi, c * Pi + Acl / radius], [c * Pi + Acl.T / radius, -Pi]])


def lmi_disk_theta2(Xi, Yi, Ai, radius, A_lin=None, *, bmat=np.block):
    """The theta_i^2 coefficient of :func:`lmi_disk`: A_ is quadratic in theta through X*A, A*Y
    (and X*A_lin*Y for the PFTC); Pi is affine, so the coefficient is [[0, Q], [Q', 0]]/r with
    ``Q = [[X_i*A_i, X_i*A_lin*Y_i], [0, A_i*Y_i]]``."""
    n = Ai.shape[0]
    Z = np.zeros((n, n))
    q12 = Z if A_lin is None else Xi @ A_lin @ Yi
    Q = bmat([[Xi @ Ai, q12], [Z, Ai @ Yi]])
    Z2 = np.zeros((2 * n, 2 * n))
    return bmat([[Z2, Q / radius], [Q.T / radius, Z2]])


def lmi_19c(Xi, Yi, Ai, B1i, C1i, nw, nz, A_lin=None, *, bmat=np.block):
    """F_ii, the theta_i^2 coefficient of (19a), block by block as in (19c).

    (19a) is quadratic in theta only through X(theta)*A(theta), A(theta)*Y(theta),
    X(theta)*B1(theta), C1(theta)*Y(theta) and (PFTC) Y(theta)*(A^Delta)'*X(theta), so::

        F_ii = [[X_i*A_i + (*),  *,              *,  *],
                [Y_i*(A^Delta)'*X_i, A_i*Y_i + (*), *,  *],
                [(X_i*B1_i)',    0,              0,  *],
                [0,              C1_i*Y_i,       0,  0]]
    """
    n = Ai.shape[0]
    Zn = np.zeros((n, n))
    q11 = Xi @ Ai
    q22 = Ai @ Yi
    q21 = Yi @ A_lin.T @ Xi if A_lin is not None else Zn
    q31 = (Xi @ B1i).T
    q42 = C1i @ Yi
    return bmat([
        [q11 + q11.T, q21.T, q31.T, np.zeros((n, nz))],
        [q21, q22 + q22.T, np.zeros((n, nw)), q42.T],
        [q31, np.zeros((nw, n)), np.zeros((nw, nw)), np.zeros((nw, nz))],
        [np.zeros((nz, n)), q42, np.zeros((nz, nw)), np.zeros((nz, nz))],
    ])  # (19c)


def _aff(sol, key, th):
    out = np.array(sol[key + "0"], float)
    for t, c in zip(th, sol[key], strict=False):
        out = out + t * c
    return out


def _lin(cs, ts, like):
    out = np.zeros_like(like)
    for t, c in zip(ts, cs, strict=False):
        out = out + t * c
    return out


def _lmi19a_numpy(P, sol, th, thd, gamma, A_lin=None):
    """(19a) in numpy from the stored solution at theta, theta_dot (``A_lin``: the PFTC's Delta term)."""
    X = _aff(sol, "X", th)
    Y = _aff(sol, "Y", th)
    Xd = _lin(sol["X"], thd, X)
    Yd = _lin(sol["Y"], thd, Y)
    Ah, Bh, Ch, Dh = (_aff(sol, k, th) for k in ("Ah", "Bh", "Ch", "Dh"))
    return _sym(lmi_19a(P, X, Y, Xd, Yd, Ah, Bh, Ch, Dh, gamma, A_lin))


def _lmi19b_numpy(sol, th):
    return _sym(lmi_19b(_aff(sol, "X", th), _aff(sol, "Y", th)))


def _stated_tol_feas(solver: str, options: dict) -> tuple[float, str]:
    """The solver's stated feasibility tolerance and where it comes from."""
    key, fallback = _DEFAULT_TOL_FEAS.get(solver, ("tol_feas", 1e-8))
    if key in options:
        return float(options[key]), f"{solver} {key} = {float(options[key]):.0e} (solver_options)"
    if solver == "clarabel":
        try:
            import clarabel

            return float(clarabel.DefaultSettings().tol_feas), f"clarabel default tol_feas = " \
                f"{float(clarabel.DefaultSettings().tol_feas):.0e}"
        except (ImportError, AttributeError):
            pass
    return fallback, f"{solver} default {key} = {fallback:.0e}"


def lmi_tolerances(ctrl, max_norm_19a: float, max_entry_19a: float) -> dict:
    """Absolute LMI limits for a loaded controller (see the module docstring, check 3).

    Parameters
    ----------
    ctrl : wtftc.cache.LoadedController
    max_norm_19a : float
        max ||(19a)||_2 over the checked points [-], for the rounding bound.
    max_entry_19a : float
        max |(19a)_ij| over the checked points [-]: the size of the LMI slacks s.

    Returns
    -------
    dict
        ``tol_feas``, ``source``, ``scale`` S, ``tol_abs`` = tol_feas*S, ``eps_rnd``,
        ``limit_19a``, ``limit_19b``, ``margin``.
    """
    a = ctrl.attrs
    m = float(a["margin"])
    tol_feas, source = _stated_tol_feas(str(a["solver"]), json.loads(a.get("solver_options", "{}")))
    sol = ctrl.solution
    x_inf = max([float(np.abs(v).max()) for v in sol.values() if np.size(v)] + [float(a["gamma"])])
    pl = ctrl.plant
    consts = [pl.A0, pl.B1_0, pl.C1_0, pl.D11_0, *pl.A_theta, *pl.B1_theta, *pl.C1_theta, *pl.D11_theta,
              *pl.A_delta]
    b_inf = max([float(np.abs(c).max()) for c in consts if np.size(c)] + [float(a["norm_bound"]), m])
    scale = max(1.0, b_inf + x_inf + max_entry_19a + m)  # ||s|| <= ||(19a)|| entrywise + m
    n19a = 2 * pl.n + pl.nw + pl.nz
    tol_abs = tol_feas * scale
    eps_rnd = n19a * np.finfo(float).eps * max_norm_19a
    return {
        "margin": m, "tol_feas": tol_feas, "source": source, "scale": scale, "tol_abs": tol_abs,
        "eps_rnd": eps_rnd, "limit_19a": min(-m + tol_abs, -eps_rnd), "limit_19b": max(m - tol_abs, eps_rnd),
    }


# --------------------------------------------------------------------------- tightness


def pole_region(ctrl) -> tuple[float | None, float]:
    """(r [rad/s] or None, q [rad/s]) of the synthesis' closed-loop pole disk, from the file's solver settings."""
    settings = json.loads(ctrl.attrs.get("solver_settings", "{}"))
    r = settings.get("pole_radius_rad_s")
    return (None if r is None else float(r)), float(settings.get("pole_centre_rad_s", 0.0) or 0.0)


def gamma_solve_has_disk(ctrl) -> bool:
    """Whether the synthesis' gamma-minimising solves imposed the pole disk: not with the file's
    ``pole_region_solves`` = ``final`` (only its conditioning re-solve did), so gamma_opt is the
    optimum without the disk, and the tightness re-solve checks that problem."""
    settings = json.loads(ctrl.attrs.get("solver_settings", "{}"))
    return settings.get("pole_region_solves", "all") != "final" or not settings.get("conditioning_resolve", True)


def relaxation_support(F) -> np.ndarray:
    """Indices of the rows (= columns) of a symmetric matrix with a non-zero entry.

    Used on the theta_i^2 coefficients :func:`lmi_19c` / :func:`lmi_disk_theta2`
    evaluated in numpy at random values of the decision variables (:func:`_probe`):
    the closed forms put exact zeros (``np.zeros`` blocks, products with zero plant
    blocks) where the coefficient vanishes for every value of the variables, and a
    non-zero polynomial entry is non-zero at random values with probability one.
    """
    F = np.asarray(F, dtype=float)
    return np.flatnonzero(np.any(F != 0.0, axis=1) | np.any(F != 0.0, axis=0))


def _probe(v, rng):
    """A random value of a symmetric decision variable; a fixed (numpy) matrix is itself."""
    if isinstance(v, np.ndarray):
        return v
    r = rng.standard_normal(v.shape)
    return r + r.T


def _relax(cp, G, mode: str, G_probes: list, cons: list):
    """The multi-convexity treatment of one theta_i^2 coefficient G (a cvxpy expression).

    ``"strict"``: G >= 0. ``"relaxed"``: M >= 0 and G + M >= 0, with M on the rows S where
    G can be non-zero (:func:`relaxation_support` of the numeric ``G_probes``), returned
    embedded as E_S*M*E_S' (N x N) for the vertex LMIs; ``S`` = every row when
    ``G_probes`` is None (the full N x N relaxation). Restricting M to S loses nothing:
    for any feasible full M, the Schur complement of its rows outside S,
    M' = E_S*(M_SS - M_SR*M_RR^+*M_RS)*E_S', is again feasible (M' >= 0; G + M' >= 0 is the
    Schur complement of G + M, G being zero outside S) and M' <= M, so every vertex LMI
    F + w_i*M + t*I <= 0 still holds with M' (w_i > 0): the same optimum t*.
    Returns None when nothing is added to the vertex LMIs.
    """
    N = G.shape[0]
    if G_probes is None:
        S = np.arange(N)
    else:
        S = np.unique(np.concatenate([relaxation_support(g) for g in G_probes]))
    if mode not in ("strict", "relaxed") or S.size == 0:
        return None  # "none": vertices only; S empty: G = 0, nothing to relax
    Gs = G[S, :][:, S] if S.size < N else G
    if mode == "strict":
        cons.append(Gs >> 0)
        return None
    M = cp.Variable((S.size, S.size), symmetric=True)
    cons += [M >> 0, Gs + M >> 0]
    if S.size == N:
        return M
    E = np.eye(N)[:, S]
    return E @ M @ E.T


class TightnessSolve(NamedTuple):
    """The tightness re-solve's outcome: max t with the LMIs at margin t."""

    t: float  #: the t of the solver's primal point [-] (a lower bound on t* where that point is feasible)
    bound: float  #: the dual objective [-]: an upper bound on t* (weak duality); NaN if the solver gives none
    status: str  #: the cvxpy status, or ``"solver_error"``


def solve_with_dual_bound(prob, solver: str, options: dict) -> float:
    """Solve ``prob`` (cvxpy, a maximisation) and return the solver's dual objective in the problem's
    terms: an upper bound on its optimum [same unit as the objective]; NaN when the solver has none.

    ``solver``: ``"clarabel"``, ``"ipm"`` (:mod:`wtftc.lpv.ipm`, the same data and result fields as
    Clarabel), or any other name for CVXOPT (verify's second solver, as before), which gives no bound.
    Clarabel solves min q'x; cvxpy hands it the negated objective, so the bound is
    ``-obj_val_dual`` plus the objective's constant (recovered as ``prob.value + obj_val``).
    Raises ``cp.error.SolverError`` as :meth:`cvxpy.Problem.solve` does.
    """
    import cvxpy as cp

    if solver not in ("clarabel", "ipm"):
        prob.solve(solver=cp.CVXOPT, **options)
        return float("nan")
    if solver == "ipm":
        from wtftc.lpv.ipm import cvxpy_solver

        chosen = cvxpy_solver()
    else:
        chosen = cp.CLARABEL
    data, chain, inv = prob.get_problem_data(chosen, solver_opts=options)
    raw = chain.solve_via_data(prob, data, False, False, options)
    prob.unpack_results(raw, chain, inv)
    if prob.value is None or not np.isfinite(prob.value) or raw.obj_val_dual is None:
        return float("nan")
    offset = float(prob.value) + float(raw.obj_val)  # prob.value = -obj_val + offset
    return -float(raw.obj_val_dual) + offset


def _tightness(ctrl, gamma: float, solver: str, options: dict, *, reduce: bool = True) -> TightnessSolve:
    """max t with the LMIs at margin t for a fixed gamma (own formulation, the :func:`lmi_19a` builder).

    ``reduce`` (default): each multi-convexity relaxation matrix lives on the rows where its
    theta_i^2 coefficient can be non-zero (:func:`_relax`; the same optimum); ``False`` keeps
    the full N x N matrices, the reference (``tests/test_verify_pftc.py`` pins the two together).
    """
    import cvxpy as cp

    pl = ctrl.plant
    a = ctrl.attrs
    n, nw, nz, nu, ny = pl.n, pl.nw, pl.nz, pl.nu, pl.ny
    k = pl.n_theta
    R = float(a["norm_bound"])
    zero = np.zeros((n, n))
    X0 = cp.Variable((n, n), symmetric=True)
    Xs = [cp.Variable((n, n), symmetric=True) if a["lyapunov_X"] == "affine" else zero for _ in range(k)]
    Y0 = cp.Variable((n, n), symmetric=True)
    Ys = [cp.Variable((n, n), symmetric=True) if a["lyapunov_Y"] == "affine" else zero for _ in range(k)]
    Ahs = [cp.Variable((n, n)) for _ in range(k + 1)]
    Bhs = [cp.Variable((n, ny)) for _ in range(k + 1)]
    Chs = [cp.Variable((nu, n)) for _ in range(k + 1)]
    Dhs = [cp.Variable((nu, ny)) for _ in range(k + 1)]
    t = cp.Variable()
    # PFTC (unmeasured Delta): the BMI's tightness is checked with X fixed to the stored X (its step-2
    # problem), at each Delta vertex with gamma there: gamma_n*(1 - 1e-3) at the fault-free vertex and
    # gamma_f at the faulty one (the same gamma at both if robust); phi21 gets Y*(A^Delta)'*X.
    passive = pl.n_delta > 0
    if passive:
        X0 = np.asarray(ctrl.solution["X0"], float)
        Xs = [np.asarray(c, float) for c in ctrl.solution["X"]] if len(ctrl.solution["X"]) else [zero] * k
    d_corners = list(itertools.product(*[sorted(set(b)) for b in pl.delta_box])) if passive else [()]
    unmeasured = [q for q in ctrl.parameters if not q.measured]

    def gamma_vertex(dv):
        if not passive or "gamma_f" not in a or bool(a.get("pftc_robust", False)):
            return gamma
        q = unmeasured[0]
        nom = (float(a["delta_nominal"]) - 0.5 * sum(q.range)) / (0.5 * (q.range[1] - q.range[0]))
        return gamma if abs(dv[0] - nom) < 1e-9 else float(a["gamma_f"])

    def aff(c0, cs, th):
        e = c0
        for ti, c in zip(th, cs, strict=True):
            e = e + ti * c
        return e

    def a_lin(dv):
        return sum((d * Aj for d, Aj in zip(dv, pl.A_delta, strict=True)), np.zeros((n, n)))

    corners = list(itertools.product(*[sorted(set(b)) for b in pl.theta_box]))
    rates = list(itertools.product(*[sorted(set(b)) for b in pl.theta_rate]))
    N = 2 * n + nw + nz
    cons = [t <= 1.0]
    mode = a["multiconvexity"]
    rng = np.random.default_rng(0)  # the support probes (two random points of the variables)
    probes = [([_probe(v, rng) for v in Xs], [_probe(v, rng) for v in Ys]) for _ in range(2)]
    Ms_by = {}
    for dv in d_corners:
        Ms = Ms_by[dv] = []  # one relaxation per Delta vertex, as in synthesis
        for i in range(k):
            Fii = _sym(lmi_19c(Xs[i], Ys[i], pl.A_theta[i], pl.B1_theta[i], pl.C1_theta[i], nw, nz,
                               a_lin(dv) if passive else None, bmat=cp.bmat))
            Fp = [lmi_19c(px[i], py[i], pl.A_theta[i], pl.B1_theta[i], pl.C1_theta[i], nw, nz,
                          a_lin(dv) if passive else None) for px, py in probes] if reduce else None
            Ms.append(_relax(cp, Fii, mode, Fp, cons))
    wts = [(hi - lo) ** 2 / 4 for lo, hi in pl.theta_box]
    radius, centre = pole_region(ctrl) if gamma_solve_has_disk(ctrl) else (None, 0.0)  # the gamma solve's problem
    Ns_by = {}
    if radius is not None:  # the synthesis' pole disk, with the same kind of multi-convexity treatment
        for dv in d_corners:
            Ns = Ns_by[dv] = []
            for i in range(k):
                G = _sym(lmi_disk_theta2(Xs[i], Ys[i], pl.A_theta[i], radius, a_lin(dv) if passive else None,
                                         bmat=cp.bmat))
                Gp = [lmi_disk_theta2(px[i], py[i], pl.A_theta[i], radius, a_lin(dv) if passive else None)
                      for px, py in probes] if reduce else None
                Ns.append(_relax(cp, G, mode, Gp, cons))
    for th, dv in itertools.product(corners, d_corners):
        P = pl.matrices(th, dv)
        g_v = gamma_vertex(dv)
        Ms = Ms_by[dv]
        X = aff(X0, Xs, th)
        Y = aff(Y0, Ys, th)
        Ah, Bh, Ch, Dh = (aff(v[0], v[1:], th) for v in (Ahs, Bhs, Chs, Dhs))
        for rd in rates:
            Xd = sum((r * c for r, c in zip(rd, Xs, strict=True)), zero)
            Yd = sum((r * c for r, c in zip(rd, Ys, strict=True)), zero)
            F = _sym(lmi_19a(P, X, Y, Xd, Yd, Ah, Bh, Ch, Dh, g_v, a_lin(dv) if passive else None, bmat=cp.bmat))
            for i, M in enumerate(Ms):
                if M is not None:
                    F = F + wts[i] * M
            cons.append(F + t * np.eye(N) << 0)
        if radius is not None:
            D = _sym(lmi_disk(P, X, Y, Ah, Bh, Ch, Dh, radius, centre, a_lin(dv) if passive else None,
                              bmat=cp.bmat))
            for i, Nv in enumerate(Ns_by[dv]):
                if Nv is not None:
                    D = D + wts[i] * Nv
            cons.append(D + t * np.eye(4 * n) << 0)
        cons.append(_sym(lmi_19b(X, Y, bmat=cp.bmat)) - t * np.eye(2 * n) >> 0)
        cons += [Y << R * np.eye(n)] if passive else [X << R * np.eye(n), Y << R * np.eye(n)]
    prob = cp.Problem(cp.Maximize(t), cons)
    opts = dict(options)
    if solver == "clarabel":
        opts.setdefault("equilibrate_enable", False)
    if solver == "ipm":  # the check reads the dual bound, which a point within the reduced tolerances has
        opts.setdefault("second_run", False)
    try:
        bound = solve_with_dual_bound(prob, solver, opts)
    except cp.error.SolverError:
        return TightnessSolve(float("nan"), float("nan"), "solver_error")
    return TightnessSolve(float(t.value) if t.value is not None else float("nan"), bound, str(prob.status))


# --------------------------------------------------------------------------- run-time sampling


def runtime_sampling(ctrl, sample_time: float | None = None, discretization: str | None = None
                     ) -> tuple[float, str, str]:
    """(h [s], method, where they come from) for the implementability checks.

    Order: the arguments; the file's attrs ``sample_time`` [s] / ``discretization``
    (written by :func:`wtftc.cache.ensure_controller` from the turbine's
    ``measurement.sample_rate_hz`` and the config's ``runtime.discretization``).
    A file without them needs both arguments (a ConfigError says so).
    """
    src_h = src_m = "argument"
    h, method = sample_time, discretization
    if h is None and "sample_time" in ctrl.attrs:
        h, src_h = float(ctrl.attrs["sample_time"]), "file attr sample_time"
    if method is None and "discretization" in ctrl.attrs:
        method, src_m = str(ctrl.attrs["discretization"]), "file attr discretization"
    if method is None or h is None:
        from wtftc.errors import ConfigError

        missing = [k for k, v in (("--sample-time", h), ("--discretization tustin|zoh", method)) if v is None]
        raise ConfigError([f"verify: the file '{ctrl.name}' stores no run-time "
                           f"{' and no '.join(m.split()[0].lstrip('-').replace('-', ' ') for m in missing)}: "
                           f"pass {' and '.join(missing)}"])
    if method not in ("tustin", "zoh"):
        raise ValueError(f"discretization must be 'tustin' or 'zoh' (got {method!r})")
    if not h > 0:
        raise ValueError(f"sample time must be > 0 s (got {h!r})")
    return float(h), method, f"h from {src_h}, {method} from {src_m}"


# --------------------------------------------------------------------------- driver


def verify_file(
    path,
    *,
    n_grid: int = 15,
    tightness: bool = True,
    solver: str | None = None,
    sample_time: float | None = None,
    discretization: str | None = None,
    gamma_scale: float = 1.0,
    progress: Progress | None = None,
) -> dict:
    """Run all checks on a controller file; returns a report dict.

    Parameters
    ----------
    path : path-like
        A controller file (``results/controllers/NAME.h5``).
    n_grid : int
        Grid points per parameter (vertices included) [-].
    tightness : bool
        Run the tightness re-solve (several seconds).
    solver : str, optional
        Solver of the tightness re-solve (default: the file's).
    sample_time : float, optional
        Run-time sample time h [s] (default: see :func:`runtime_sampling`).
    discretization : {"tustin", "zoh"}, optional
        Run-time discretisation (default: see :func:`runtime_sampling`).
    gamma_scale : float
        Check the LMIs and the H-infinity bound against ``gamma_scale*gamma`` [-]
        (1 = the stored bound; below 1 the certificate must fail).
    progress : callable, optional
        ``progress(stage, done, total)`` after each grid point (stage ``"grid"``) and
        around the tightness solve (``"tightness"``, 0 then 1 of 1). The library never prints.

    Returns
    -------
    dict
        ``passed`` (the certificate checks), ``implementable`` (the implementability
        checks), ``all_passed``, ``checks`` (rows with ``kind``), ``points`` (per grid
        point), ``tolerances``, ``sampling``, ``grid``, ``time_s``.
    """
    from wtftc.lpv.controller import load_controller
    from wtftc.lpv.realize import discretize

    t0 = time.perf_counter()
    ctrl = load_controller(Path(path))
    gamma = ctrl.gamma * gamma_scale
    gamma_opt = float(ctrl.attrs.get("gamma_opt", ctrl.gamma))
    margin = float(ctrl.attrs["margin"])
    h, method, sampling_src = runtime_sampling(ctrl, sample_time, discretization)
    pole_limit = np.pi / h / 2.0  # half the Nyquist rate pi/h [rad/s]
    params = ctrl.parameters
    axes = [np.linspace(q.range[0], q.range[1], n_grid) for q in params]
    rate_corners = list(itertools.product(*[sorted(set(b)) for b in ctrl.plant.theta_rate]))
    mask = loop_states(ctrl.plant)
    state_names = list(ctrl.scaling.get("state_names", [f"x{i}" for i in range(ctrl.plant.n)]))
    outside = [nm for nm, m_ in zip(state_names, mask, strict=False) if not m_]
    n_pts = int(np.prod([len(ax) for ax in axes]))
    rows = []
    worst = {"re_all": -np.inf, "re_loop": -np.inf, "re_out": -np.inf, "norm": 0.0, "ratio": 0.0,
             "sweep_gap": 0.0, "a": -np.inf, "b": np.inf, "F_norm": 0.0, "F_entry": 0.0, "cond": 0.0,
             "fast": 0.0, "zmax": 0.0, "zneg": 0, "zneg_min": np.inf, "disk": 0.0}
    at = {}
    radius, centre = pole_region(ctrl)

    def note(key, value, p, larger=True):
        if (value > worst[key]) if larger else (value < worst[key]):
            worst[key] = value
            at[key] = p

    for i_pt, pt in enumerate(itertools.product(*axes)):
        p = {q.name: float(x) for q, x in zip(params, pt, strict=True)}
        P = ctrl.generalized_plant(p)
        K = ctrl.controller(p)
        Acl, Bcl, Ccl, Dcl = closed_loop(P, K)
        ev = np.linalg.eigvals(Acl)
        re = float(ev.real.max())
        re_loop = float(np.linalg.eigvals(_loop_closed_loop(P, K, mask)).real.max())
        A_out = P[0][np.ix_(~mask, ~mask)]
        re_out = float(np.linalg.eigvals(A_out).real.max()) if A_out.size else -np.inf
        note("re_all", re, p)
        note("disk", float(np.abs(ev + centre).max()), p)  # the frozen closed loop's poles in |s + q| < r
        note("re_loop", re_loop, p)
        note("re_out", re_out, p)
        g_p = ctrl.gamma_at(p) * gamma_scale  # constant (AFTC) or gamma(Delta) (PFTC)
        if re < 0:
            sw = sweep_peak(Acl, Bcl, Ccl, Dcl)
            _lo, hi = hinf_norm(Acl, Bcl, Ccl, Dcl, lower=sw)
        else:
            hi = sw = float("inf")
        th, de = ctrl._split(p)
        A_lin = sum((d * Aj for d, Aj in zip(de, ctrl.plant.A_delta, strict=True)), np.zeros_like(ctrl.plant.A0)) \
            if de else None
        amax = -np.inf
        for rd in rate_corners:
            F = _lmi19a_numpy(P, ctrl.solution, th, rd, g_p, A_lin)
            evF = np.linalg.eigvalsh(F)
            amax = max(amax, float(evF[-1]))
            worst["F_norm"] = max(worst["F_norm"], float(np.abs(evF).max()))
            worst["F_entry"] = max(worst["F_entry"], float(np.abs(F).max()))
        bmin = float(np.linalg.eigvalsh(_lmi19b_numpy(ctrl.solution, th)).min())
        note("a", amax, p)
        note("b", bmin, p, larger=False)
        note("norm", hi, p)
        note("ratio", hi / g_p, p)
        if np.isfinite(hi):
            worst["sweep_gap"] = max(worst["sweep_gap"], (hi - sw) / hi)
        # implementability: I - X*Y, the realised controller's poles, its run-time discretisation
        X, Y = _aff(ctrl.solution, "X", th), _aff(ctrl.solution, "Y", th)
        cond = float(np.linalg.cond(np.eye(ctrl.plant.n) - X @ Y))
        note("cond", cond, p)
        evc = np.linalg.eigvals(K[0])
        fast = float(np.abs(evc).max())
        note("fast", fast, p)
        z = np.linalg.eigvals(discretize(*K, h, method)[0])
        zmax = float(np.abs(z).max())
        neg = z[(z.imag == 0.0) & (z.real < 0.0)].real
        note("zmax", zmax, p)
        worst["zneg"] += int(neg.size > 0)
        if neg.size:
            note("zneg_min", float(neg.min()), p, larger=False)
        rows.append({**p, "max_re": re, "max_re_loop": re_loop, "hinf": hi, "sweep": sw, "lmi19a_max": amax,
                     "lmi19b_min": bmin, "gamma_at": g_p, "cond_IXY": cond, "ctrl_fastest_pole": fast,
                     "z_max": zmax, "z_negative_real": int(neg.size)})
        if progress is not None:
            progress("grid", i_pt + 1, n_pts)

    def where(key):
        p = at.get(key)
        return "" if p is None else " at " + ", ".join(f"{k} = {v:.4g}" for k, v in p.items())

    tol = lmi_tolerances(ctrl, worst["F_norm"], worst["F_entry"])
    la, lb = tol["limit_19a"], tol["limit_19b"]
    binding_a = "-m + tol_feas*S" if la == -margin + tol["tol_abs"] else "-eps_rnd (strict LMI)"
    binding_b = "m - tol_feas*S" if lb == margin - tol["tol_abs"] else "eps_rnd (strict LMI)"
    rule = (f"m = {margin:.3g}, tol_feas*S = {tol['tol_feas']:.0e}*{tol['scale']:.3g} = {tol['tol_abs']:.3g} "
            f"({tol['source']}), eps_rnd = {tol['eps_rnd']:.2g}")
    g_txt = f"{gamma_scale:g}*gamma" if gamma_scale != 1.0 else "gamma"
    checks = [
        {"check": "stability", "kind": "certificate",
         "passed": bool(worst["re_all"] < 0 and worst["re_loop"] < 0), "value": worst["re_loop"],
         "limit": "< 0 (all modes < 0 too)",
         "detail": f"slowest closed-loop mode of the loop's own states{where('re_loop')}; all modes "
                   f"{worst['re_all']:.3g} (outside the loop: {', '.join(outside) or 'none'})"},
        {"check": "hinf", "kind": "certificate", "passed": worst["ratio"] <= 1 + 1e-6, "value": worst["norm"],
         "limit": f"<= {g_txt} = {gamma:.6g}" if "gamma_f" not in ctrl.attrs else
         f"<= {g_txt}(Delta) in [{gamma:.4g}, {float(ctrl.attrs['gamma_f']) * gamma_scale:.4g}]",
         "detail": f"max ||T_zw||_inf (Hamiltonian); max ratio to the bound {worst['ratio']:.4f}{where('ratio')}"},
        {"check": "hinf_sweep", "kind": "certificate",
         "passed": bool(all(r["sweep"] <= r["hinf"] * (1 + 1e-4) for r in rows)) and worst["sweep_gap"] < 0.02,
         "value": worst["sweep_gap"], "limit": "sweep <= bisection, gap < 2 %",
         "detail": "frequency sweep vs Hamiltonian bisection"},
        {"check": "lmi19a", "kind": "certificate", "passed": bool(worst["a"] <= la), "value": worst["a"],
         "limit": f"<= {la:.3g} = min(-m + tol_feas*S, -eps_rnd)",
         "detail": f"max lambda_max(19a) at {g_txt}, grid x rate vertices{where('a')}; binding: {binding_a}"},
        {"check": "lmi19b", "kind": "certificate", "passed": bool(worst["b"] >= lb), "value": worst["b"],
         "limit": f">= {lb:.3g} = max(m - tol_feas*S, eps_rnd)",
         "detail": f"min eig of (19b) over the grid{where('b')}; binding: {binding_b}"},
    ]
    if radius is not None:
        checks.append({"check": "pole_region", "kind": "certificate", "passed": bool(worst["disk"] < radius),
                       "value": worst["disk"], "limit": f"< r = {radius:g} rad/s",
                       "detail": f"max |s + q| over the frozen closed loop's poles (q = {centre:g} rad/s), "
                       f"the synthesis' pole disk{where('disk')}"})
    if tightness:
        if progress is not None:
            progress("tightness", 0, 1)
        g_t = gamma_opt * (1 - 1e-3)
        used = solver or str(ctrl.attrs["solver"])
        ts = _tightness(ctrl, g_t, used, json.loads(ctrl.attrs.get("solver_options", "{}")))
        if (ts.status == "solver_error" and used != "clarabel") or (used == "ipm" and not np.isfinite(ts.bound)):
            # CVXOPT fails on this max-margin form; a solve wtftc's IPM ends without a dual point goes to
            # Clarabel. The IPM's optimal_inaccurate bound is kept: on the shipped AFTC its primal point
            # (t = -2.73e-4, every LMI met) lies above Clarabel's optimal_inaccurate "bound" -1.40e-3,
            # which is therefore no bound at all (docs/lpv.md, Solver)
            used = "clarabel"
            ts = _tightness(ctrl, g_t, used, {})
        if progress is not None:
            progress("tightness", 1, 1)
        dual = bool(np.isfinite(ts.bound))
        value = ts.bound if dual else ts.t  # the upper bound on t* where the solver gives one
        what = (f"the dual bound on t* (primal t {ts.t:.4g})" if dual else
                "the primal t (this solver gives no dual bound: a lower bound on t* only)")
        checks.append({"check": "tightness", "kind": "certificate",
                       "passed": bool(np.isfinite(value) and value < margin), "value": value,
                       "limit": f"t* < m = {margin:.3g}",
                       "detail": f"max LMI margin at gamma_opt*(1-1e-3) = {g_t:.6g}: {what} ({used}: {ts.status}; "
                                 "own formulation)"})
    zneg_txt = (f"{worst['zneg']} of {len(rows)} grid points have a pole on the negative real axis "
                f"(most negative z = {worst['zneg_min']:.6g}{where('zneg_min')})" if worst["zneg"] else
                "no pole on the negative real axis")
    checks += [
        {"check": "cond_IXY", "kind": "implementability", "passed": bool(worst["cond"] <= COND_LIMIT),
         "value": worst["cond"], "limit": f"<= {COND_LIMIT:.0e}",
         "detail": f"max cond(I - X*Y) over the grid{where('cond')}"},
        {"check": "ctrl_poles", "kind": "implementability", "passed": bool(worst["fast"] <= pole_limit),
         "value": worst["fast"], "limit": f"<= pi/(2h) = {pole_limit:.4g} rad/s",
         "detail": f"fastest pole max|eig(A_c)| [rad/s] of the controller (24){where('fast')}; h = {h:g} s"},
        {"check": "discrete_poles", "kind": "implementability",
         "passed": bool(worst["zneg"] == 0), "value": worst["zmax"],
         "limit": "none on the negative real axis (largest |z| shown)",
         "detail": f"{method} at h = {h:g} s: largest |z|{where('zmax')}"
         f"{' (> 1: the controller alone has a slow unstable mode; the closed loop is what is certified)' if worst['zmax'] > 1 else ''}"
         f"; {zneg_txt}"},
    ]
    certified = all(c["passed"] for c in checks if c["kind"] == "certificate")
    implementable = all(c["passed"] for c in checks if c["kind"] == "implementability")
    return {
        "file": str(path),
        "name": ctrl.name,
        "gamma": gamma,
        "gamma_scale": gamma_scale,
        "gamma_opt": gamma_opt,
        "status": str(ctrl.attrs["status"]),
        "grid": [n_grid] * len(params),
        "passed": certified,
        "implementable": implementable,
        "all_passed": certified and implementable,
        "checks": checks,
        "points": rows,
        "tolerances": tol,
        "sampling": {"sample_time": h, "discretization": method, "source": sampling_src},
        "loop_states": [nm for nm, m_ in zip(state_names, mask, strict=False) if m_],
        "notes": [
            f"stability: loop = {int(mask.sum())} plant states reachable from u and observable from y "
            f"({', '.join(n_ for n_, m_ in zip(state_names, mask, strict=False) if m_)}) + {ctrl.plant.n} "
            f"controller states; " + (f"the states outside the loop ({', '.join(outside)}) keep their own "
                                      f"poles, slowest {worst['re_out']:.3g} rad/s" if outside else
                                      "no plant state is outside the loop"),
            f"LMI limits: {rule}; tol_feas*S is what the solver may leave per residual entry at status "
            f"optimal (S = max(1, |b| + |x| + |s|), Clarabel's normalisation), eps_rnd = N*u*max||(19a)||",
            f"implementability: {sampling_src}",
        ],
        "time_s": time.perf_counter() - t0,
    }


def format_report(report: dict) -> list[list[str]]:
    """Table rows (check, result, value, limit, detail) for the CLI."""
    out = []
    for c in report["checks"]:
        v = c["value"]
        digits = 7 if c["check"] == "discrete_poles" else 4  # |z| next to 1: 0.9999997 is not 1
        out.append([c["check"], "PASS" if c["passed"] else "FAIL",
                    f"{v:.{digits}g}" if isinstance(v, float) else str(v), c["limit"], c["detail"]])
    return out
