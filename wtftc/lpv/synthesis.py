"""LPV output-feedback H-infinity synthesis: Theorem 2, LMIs (19a)-(19c).

The generalised plant is the affine form (11) in *normalised* parameters:

    A(theta, Delta) = A0 + sum_i theta_i*A^theta_i + sum_j Delta_j*A^Delta_j
    B1(theta) = B1,0 + sum_i theta_i*B1,i      C1(theta), D11(theta) likewise
    B2, C2, D12, D21 constant, D22 = 0

theta (measured) lies in a box and theta_dot in a rate box; Delta (unmeasured)
lies in a box and only enters A. The unknowns are the Lyapunov pair
X(theta) = X0 + sum theta_i*X_i, Y(theta) = Y0 + sum theta_i*Y_i (each either
constant or affine) and the affine change of variables A^, B^, C^, D^ (17)-(18).

Problem solved (minimise gamma)::

    minimise gamma
    s.t.  (19a)(theta, theta_dot, Delta) <= -m*I   at every vertex of
                                                  box(theta) x box(theta_dot) x box(Delta)
          (19b)(theta) >= m*I                      at every vertex of box(theta)
          X(theta) <= R*I, Y(theta) <= R*I         at every vertex (norm bound R)
          multi-convexity in theta                 (19c), see ``multiconvexity``

with the margin ``m`` and the bound ``R`` from the settings. (19a) is quadratic in
theta through A(theta)*Y(theta), X(theta)*A(theta), C1(theta)*Y(theta) and
X(theta)*B1(theta), so vertex checks alone do not cover the box. Three modes:

- ``"strict"``: (19c) as in the paper, the coefficient F_ii of theta_i^2 in (19a)
  is positive semidefinite, so (19a) is convex along every axis and its maximum
  eigenvalue over the box is attained at a vertex;
- ``"relaxed"`` (default): matrices M_i >= 0 with F_ii + M_i >= 0 and the vertex
  LMIs tightened to F(v) + sum_i w_i*M_i <= -m*I, w_i = (hi_i - lo_i)^2/4. Since
  F(theta) = multilinear interpolation of F(v) - sum_i F_ii*(theta_i - lo)(hi - theta_i)
  exactly (F is quadratic), this implies (19a) on the whole box; with M_i = 0 it
  is (19c). (An Apkarian-Adams style relaxation.)
- ``"none"``: vertices only; then the a posteriori grid check of
  :mod:`wtftc.lpv.verify` is the only evidence between vertices.

The AFTC has no Delta (A^Delta = 0): the problem is a convex SDP. The PFTC
(issue 6) has A^Delta != 0, which makes the term Y*(A^Delta)'*X bilinear; with
X or Y fixed to a numpy array (``fixed_X`` / ``fixed_Y``) the same builders give
LMIs again. ``gamma`` may be a callable of the Delta vertex (reliable control).

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Theorem 2, (17)-(19).
.. [2] P. Apkarian, R. J. Adams, "Advanced gain-scheduling techniques for
   uncertain systems", IEEE TCST 6(1), 1998.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from wtftc.lpv.plant import AffinePlant, vertices
from wtftc.lpv.settings import LPVLyapunov, LPVSolver

__all__ = [
    "AffinePlant",
    "LyapunovStructure",
    "SynthesisSettings",
    "SynthesisVariables",
    "SynthesisResult",
    "make_variables",
    "lmi_19a",
    "lmi_19b",
    "theta_squared_coefficient",
    "second_difference",
    "vertices",
    "build_problem",
    "Linearisation",
    "synthesize",
    "solve_problem",
    "needs_theta_dot",
    "lmi_pole_disk",
    "transformed_closed_loop",
    "recondition",
    "disk_in_every_solve",
]

# --------------------------------------------------------------------------- plant


# --------------------------------------------------------------------------- settings


#: Which of X and Y depend (affinely) on theta (paper Sec. III-E tried all four): the
#: config's ``lyapunov`` block itself, :class:`wtftc.lpv.settings.LPVLyapunov`.
LyapunovStructure = LPVLyapunov


def needs_theta_dot(structure: LyapunovStructure) -> bool:
    """True when the realised controller needs theta_dot at run time.

    With X or Y constant, a factorisation of (22) exists that removes theta_dot
    from (23a) (N = I for X constant, M = I for Y constant), giving (24). With
    both affine, (23a) keeps -X_dot*Y and theta_dot must be known.
    """
    return structure.X == "affine" and structure.Y == "affine"


#: Numerical settings of the SDP (solver, options, norm bound R, margin m,
#: multi-convexity mode, conditioning re-solve): the config's ``solver`` block
#: itself, :class:`wtftc.lpv.settings.LPVSolver`, declared once there.
SynthesisSettings = LPVSolver


# --------------------------------------------------------------------------- variables


@dataclass
class SynthesisVariables:
    """Decision variables (cvxpy) or fixed values (numpy) of Theorem 2.

    Each ``*_0`` is the constant part and each tuple the coefficients of the
    measured parameters, (18a)-(18c). A Lyapunov matrix that is constant has
    zero (numpy) coefficients.
    """

    X0: Any
    X: tuple
    Y0: Any
    Y: tuple
    Ah0: Any
    Ah: tuple
    Bh0: Any
    Bh: tuple
    Ch0: Any
    Ch: tuple
    Dh0: Any
    Dh: tuple

    @staticmethod
    def _aff(c0, cs, theta):
        out = c0
        for t, c in zip(theta, cs, strict=True):
            if t != 0.0:
                out = out + t * c
        return out

    def Xt(self, theta):  # noqa: N802 - paper symbol
        """X(theta) (18a)."""
        return self._aff(self.X0, self.X, theta)

    def Yt(self, theta):  # noqa: N802
        """Y(theta) (18a)."""
        return self._aff(self.Y0, self.Y, theta)

    def Xdot(self, theta_dot):  # noqa: N802
        """X_dot = sum theta_dot_i*X_i."""
        return _lin(self.X, theta_dot)

    def Ydot(self, theta_dot):  # noqa: N802
        """Y_dot = sum theta_dot_i*Y_i."""
        return _lin(self.Y, theta_dot)

    def hat(self, theta):
        """(A^, B^, C^, D^)(theta) (18b)-(18c)."""
        return (
            self._aff(self.Ah0, self.Ah, theta),
            self._aff(self.Bh0, self.Bh, theta),
            self._aff(self.Ch0, self.Ch, theta),
            self._aff(self.Dh0, self.Dh, theta),
        )

    def value(self) -> dict[str, np.ndarray]:
        """Numeric values after a solve, as arrays (coefficients stacked on axis 0)."""

        def v(x):
            return np.array(x.value if isinstance(x, cp.Expression) else x, dtype=float)

        out = {}
        for k in ("X", "Y", "Ah", "Bh", "Ch", "Dh"):
            out[k + "0"] = v(getattr(self, k + "0"))
            out[k] = np.array([v(c) for c in getattr(self, k)]) if getattr(self, k) else np.zeros((0,) + out[k + "0"].shape)
        return out


def _lin(cs, ts):
    out = 0.0
    for t, c in zip(ts, cs, strict=True):
        if t != 0.0:
            out = out + t * c
    return out


def make_variables(
    plant: AffinePlant,
    structure: LyapunovStructure,
    *,
    fixed_X: tuple[np.ndarray, Sequence[np.ndarray]] | None = None,
    fixed_Y: tuple[np.ndarray, Sequence[np.ndarray]] | None = None,
) -> SynthesisVariables:
    """Create the unknowns of Theorem 2.

    ``fixed_X = (X0, [X_i])`` (or ``fixed_Y``) replaces a Lyapunov matrix by
    numbers, which makes the PFTC's (19) linear (paper Sec. III-C).
    """
    n, nu, ny, k = plant.n, plant.nu, plant.ny, plant.n_theta
    Z = np.zeros((n, n))

    def lyap(fixed, kind, name):
        if fixed is not None:
            c0, cs = fixed
            return np.asarray(c0, float), tuple(np.asarray(c, float) for c in cs) if len(cs) else (Z,) * k
        c0 = cp.Variable((n, n), symmetric=True, name=f"{name}0")
        if kind == "affine":
            cs = tuple(cp.Variable((n, n), symmetric=True, name=f"{name}{i + 1}") for i in range(k))
        else:
            cs = (Z,) * k
        return c0, cs

    X0, Xs = lyap(fixed_X, structure.X, "X")
    Y0, Ys = lyap(fixed_Y, structure.Y, "Y")

    def aff(shape, name):
        c0 = cp.Variable(shape, name=f"{name}0")
        return c0, tuple(cp.Variable(shape, name=f"{name}{i + 1}") for i in range(k))

    Ah0, Ahs = aff((n, n), "Ah")
    Bh0, Bhs = aff((n, ny), "Bh")
    Ch0, Chs = aff((nu, n), "Ch")
    Dh0, Dhs = aff((nu, ny), "Dh")
    return SynthesisVariables(X0, Xs, Y0, Ys, Ah0, Ahs, Bh0, Bhs, Ch0, Chs, Dh0, Dhs)


# --------------------------------------------------------------------------- LMIs


def transformed_closed_loop(
    plant: AffinePlant,
    V: SynthesisVariables,
    theta: Sequence[float],
    delta: Sequence[float],
    Ah_delta: Sequence | Callable | None = None,
):
    """The closed loop in the change of variables: the blocks of A_ (Scherer et al. 1997).

    With P = [[X, I], [I, Y]] (the matrix of (19b)) and::

        A_ = [[X*A + B^*C2,          A^ + X*A^Delta*Y],
              [A + B2*D^*C2,         A*Y + B2*C^     ]]

    (A = A(theta, Delta)), A_ + A_' is the upper-left 2x2 block of (19a) without
    the rate terms, and the eigenvalues of P^-1*A_ are those of the frozen closed
    loop. For the PFTC the controller is built on Delta = 0, so at Delta != 0 the
    block A^ gets the bilinear X*A^Delta*Y (or, in the convex relaxation,
    free matrices ``Ah_delta``; or a callable of theta giving the affine part
    of X*A^Delta_j*Y around a point, :class:`Linearisation`).

    Returns
    -------
    (blocks, mats)
        ``blocks`` = the four blocks (a11, a12, a21, a22) of A_; ``mats`` =
        (A, B1, B2, C1, C2, D11, D12, D21, X, Y, A^, B^, C^, D^) at the point.
    """
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta if len(delta) else ())
    A_lin_delta = sum((d * Aj for d, Aj in zip(delta, plant.A_delta, strict=True)), np.zeros_like(plant.A0))
    X = V.Xt(theta)
    Y = V.Yt(theta)
    Ah, Bh, Ch, Dh = V.hat(theta)
    a12 = Ah
    if callable(Ah_delta):
        Ah_delta = Ah_delta(theta)  # a linearisation of X*A^Delta_j*Y at this theta (Linearisation)
    if Ah_delta is not None:
        for d, Hj in zip(delta, Ah_delta, strict=True):
            if d != 0.0:
                a12 = a12 + d * Hj  # relaxation of the PFTC's bilinear term
    elif np.any(A_lin_delta):
        a12 = a12 + X @ A_lin_delta @ Y  # PFTC only
    blocks = (X @ A + Bh @ C2, a12, A + B2 @ Dh @ C2, A @ Y + B2 @ Ch)
    return blocks, (A, B1, B2, C1, C2, D11, D12, D21, X, Y, Ah, Bh, Ch, Dh)


def lmi_19a(
    plant: AffinePlant,
    V: SynthesisVariables,
    theta: Sequence[float],
    theta_dot: Sequence[float],
    delta: Sequence[float],
    gamma,
    Ah_delta: Sequence | None = None,
) -> cp.Expression:
    """The matrix of (19a) at one (theta, theta_dot, Delta); must be < 0.

    ``Ah_delta`` (PFTC relaxation, :func:`wtftc.lpv.pftc.solve_relaxation`):
    free matrices that replace the bilinear X*A^Delta_j*Y, so phi21 gets
    sum_j Delta_j*Ah_delta_j' instead of Y*(A^Delta)'*X.

    Block layout (paper (19a), "(*)" = transpose of the term before it)::

        [ phi11   *      *        *    ]
        [ phi21   phi22  *        *    ]
        [ phi31   phi32  -gamma*I *    ]
        [ phi41   phi42  phi43  -gamma*I]

        phi11 = X_dot + X*A(theta,Delta) + B^*C2 + (*)
        phi21 = A^' + Y*(A^Delta)'*X + A(theta,Delta) + B2*D^*C2
        phi22 = -Y_dot + A(theta,Delta)*Y + B2*C^ + (*)
        phi31 = (X*B1 + B^*D21)'        phi32 = (B1 + B2*D^*D21)'
        phi41 = C1 + D12*D^*C2          phi42 = C1*Y + D12*C^
        phi43 = D11 + D12*D^*D21

    The first two block rows and columns are He(A_) + diag(X_dot, -Y_dot) with
    A_ of :func:`transformed_closed_loop` (the same blocks as the pole region).
    """
    (a11, a12, a21, a22), mats = transformed_closed_loop(plant, V, theta, delta, Ah_delta)
    A, B1, B2, C1, C2, D11, D12, D21, X, Y, Ah, Bh, Ch, Dh = mats
    Xd = V.Xdot(theta_dot)
    Yd = V.Ydot(theta_dot)
    nw, nz = plant.nw, plant.nz
    phi11 = Xd + a11 + a11.T  # (19a)
    phi21 = a12.T + a21  # (19a): A^' + Y*(A^Delta)'*X + A + B2*D^*C2
    phi22 = -Yd + a22 + a22.T  # (19a)
    phi31 = (X @ B1 + Bh @ D21).T  # (19a)
    phi32 = (B1 + B2 @ Dh @ D21).T
    phi41 = C1 + D12 @ Dh @ C2
    phi42 = C1 @ Y + D12 @ Ch
    phi43 = D11 + D12 @ Dh @ D21
    g_w = gamma * np.eye(nw)
    g_z = gamma * np.eye(nz)
    F = cp.bmat(
        [
            [phi11, phi21.T, phi31.T, phi41.T],
            [phi21, phi22, phi32.T, phi42.T],
            [phi31, phi32, -g_w, phi43.T],
            [phi41, phi42, phi43, -g_z],
        ]
    )  # (19a)
    return F


def lmi_pole_disk(
    plant: AffinePlant,
    V: SynthesisVariables,
    theta: Sequence[float],
    delta: Sequence[float],
    radius: float,
    centre: float = 0.0,
    Ah_delta: Sequence | None = None,
) -> cp.Expression:
    """Closed-loop poles in the disk |s + q| < r: the matrix below must be < 0.

    The LMI region of Chilali & Gahinet (1996) for the disk of centre -q and
    radius r, written in the change of variables of (19) (Scherer, Gahinet &
    Chilali 1997), with P and A_ of :func:`transformed_closed_loop`::

        [ -r*P          q*P + A_ ]
        [ q*P + A_'     -r*P     ]  < 0

    (built divided by r, which leaves the set unchanged and scales it like P).
    It is quadratic in theta through A(theta)*Y(theta), like (19a), and is
    imposed at the vertices with the same multi-convexity treatment.
    ``radius`` and ``centre`` are in [rad/s] (the time scale of the plant).
    """
    (a11, a12, a21, a22), mats = transformed_closed_loop(plant, V, theta, delta, Ah_delta)
    X, Y = mats[8], mats[9]
    eye = np.eye(plant.n)
    P = cp.bmat([[X, eye], [eye, Y]])  # (19b)
    A_ = cp.bmat([[a11, a12], [a21, a22]])
    # the disk LMI divided by r (same set, entries of the size of P's instead of r times them)
    c = centre / radius
    return cp.bmat([[-P, c * P + A_ / radius], [c * P + A_.T / radius, -P]])  # pole disk


def lmi_19b(V: SynthesisVariables, theta: Sequence[float], n: int, alpha: float = 1.0) -> cp.Expression:
    """The matrix of (19b), [[X, alpha*I], [alpha*I, Y]] at theta; must be > 0 (alpha = 1 in the paper)."""
    eye = alpha * np.eye(n)
    return cp.bmat([[V.Xt(theta), eye], [eye, V.Yt(theta)]])  # (19b)


def second_difference(fn, k: int, i: int, zero_rate, F0=None):
    """The theta_i^2 coefficient of ``fn(theta, theta_dot)``, quadratic in theta: (F(e_i) + F(-e_i))/2 - F(0).

    Exact for a quadratic polynomial whatever its other coefficients (the theta_i
    and cross terms cancel, and so do gamma and the rate terms at theta_dot =
    ``zero_rate``). Returns ``(F_ii, F(e_i), F(-e_i), F(0))``; ``F0`` reuses an
    F(0) built already. The one second difference behind (19c), the pole disk's
    multi-convexity and the PFTC's necessary conditions.
    """
    zero = [0.0] * k
    ep, em = list(zero), list(zero)
    ep[i], em[i] = 1.0, -1.0
    Fp, Fm = fn(ep, zero_rate), fn(em, zero_rate)
    F0 = fn(zero, zero_rate) if F0 is None else F0
    return 0.5 * (Fp + Fm) - F0, Fp, Fm, F0


def theta_squared_coefficient(
    plant: AffinePlant, V: SynthesisVariables, i: int, delta: Sequence[float], Ah_delta: Sequence | None = None
) -> cp.Expression:
    """F_ii: the coefficient of theta_i^2 in (19a), the matrix of (19c).

    (19a) is a quadratic polynomial in theta, so its theta_i^2 coefficient is
    exactly (F(e_i) + F(-e_i) - 2*F(0))/2 at theta_dot = 0 (:func:`second_difference`).
    In the paper's notation this is the block matrix of (19c)
    (X_i*A_i + (*), Y_i*(A^Delta)'*X_i, A_i*Y_i + (*), B1_i'*X_i, C1_i*Y_i);
    computing it from :func:`lmi_19a` keeps the two consistent by construction.
    """
    k = plant.n_theta
    zero = [0.0] * k
    g = 0.0  # gamma cancels in the second difference
    return second_difference(lambda tv, rv: lmi_19a(plant, V, tv, rv, delta, g, Ah_delta), k, i, zero)[0]  # (19c)


def _sym(F):
    return 0.5 * (F + F.T)


def _support(expr, scale=(), seed: int = 0) -> np.ndarray:
    """Indices of the rows (= columns) where a symmetric affine expression can be non-zero.

    Found by evaluating it twice at random values of its variables (an affine
    map that is zero at two random points in general position is zero): the
    theta_i^2 coefficient of (19a) lives only on the phi22 rows when X, B1, C1
    do not depend on theta, so its relaxation matrix can be that small.
    ``expr`` is a second difference, so exact zeros come out as rounding
    residuals of the terms it subtracts: entries below 1e-9 of the largest
    entry of ``scale`` (those terms, evaluated at the same point) count as zero.
    A true coefficient that small at random values has probability zero, and
    ``wtftc verify`` checks the LMIs between the vertices independently.
    """
    rng = np.random.default_rng(seed)
    vs = list({v.id: v for e in (expr, *scale) for v in e.variables()}.values())
    saved = [v.value for v in vs]
    nz = np.zeros(expr.shape[0], dtype=bool)
    for _ in range(2):
        for v in vs:
            r = rng.standard_normal(v.shape)
            v.value = r + r.T if v.attributes.get("symmetric") else r
        M = np.asarray(expr.value, dtype=float)
        ref = max([np.abs(M).max()] + [float(np.abs(np.asarray(e.value, float)).max()) for e in scale])
        big = np.abs(M) > 1e-9 * ref
        nz |= np.any(big, axis=1) | np.any(big, axis=0)
    for v, old in zip(vs, saved, strict=True):
        v.value = old
    return np.flatnonzero(nz)


def _box_lmis(fn, plant: AffinePlant, mode: str, rate_vertices, margin: float, zero_rate):
    """Constraints for ``fn(theta, theta_dot) <= -margin*I`` on the whole theta box.

    ``fn`` is quadratic in theta (like (19a) and the pole disk). With
    ``mode="strict"`` its theta_i^2 coefficient F_ii must be positive
    semidefinite, (19c); with ``"relaxed"`` matrices M_i >= 0 with
    F_ii + M_i >= 0 tighten the vertex LMIs by w_i*M_i, w_i = (hi - lo)^2/4
    (module docstring); M_i lives on the support of F_ii only (:func:`_support`).
    ``"none"``: vertices only. Returns (constraints, LMI sizes).
    """
    cons, sizes = [], []
    F0 = fn(tuple(0.0 for _ in plant.theta_box), zero_rate)
    size = F0.shape[0]
    k = plant.n_theta
    lifts = []
    if mode != "none":
        for i in range(k):
            D, Fp, Fm, _ = second_difference(fn, k, i, zero_rate, F0)
            Fii = _sym(D)  # (19c): theta_i^2 coefficient
            S = _support(Fii, scale=(Fp, Fm, F0))
            if S.size == 0:
                continue
            E = np.eye(size)[S]
            Fs = E @ Fii @ E.T
            if mode == "strict":
                cons.append(Fs >> 0)  # (19c)
                sizes.append(S.size)
            else:
                Mi = cp.Variable((S.size, S.size), symmetric=True, name=f"M{i + 1}")
                cons += [Mi >> 0, Fs + Mi >> 0]  # relaxed (19c)
                sizes += [S.size, S.size]
                w = (plant.theta_box[i][1] - plant.theta_box[i][0]) ** 2 / 4.0
                lifts.append(w * (E.T @ Mi @ E))
    eye = np.eye(size)
    for tv in vertices(plant.theta_box):
        for rv in rate_vertices:
            F = _sym(fn(tv, rv))
            for L in lifts:
                F = F + L
            cons.append(F << -margin * eye)
            sizes.append(size)
    return cons, sizes


# --------------------------------------------------------------------------- PFTC: convex-concave bound


@dataclass(frozen=True)
class Linearisation:
    """An inner convex bound of the PFTC's bilinear X*A^Delta*Y around a feasible point (X_k, Y_k).

    With dX = X - X_k and dY(theta) = Y(theta) - Y_k(theta), exactly::

        X*M*Y = X_k*M*Y + X*M*Y_k - X_k*M*Y_k + dX*M*dY,     M = sum_j Delta_j*A^Delta_j

    The first three terms are affine in the unknowns (they replace the bilinear
    term in :func:`transformed_closed_loop`). The remainder enters (19a) and the
    pole disk as E_a*(dX*M*dY)*E_b' + (*), with E_a, E_b the block rows of A^ in
    that matrix. With U = E_a*dX and W = E_b*(M*dY)', U*W' + W*U' <= tau*U*U' +
    W*W'/tau for every tau > 0 (Young), so by a Schur complement::

        [ F_lin   U         W      ]
        [ U'      -I/tau    0      ]  <= -m*I   implies   F <= -m*I
        [ W'      0         -tau*I ]

    (:meth:`augment`). With M = L*R' of rank r (:func:`low_rank_factors`) the
    same holds with U = E_a*dX*L, W = E_b*dY*R and r x r identities: a bound
    never looser than the one with n x n blocks, and for the rank-1 A^Delta of
    the hydraulic fault a border of 2 rows instead of 2n. This is the convex-concave (sequential LMI) step of
    Tran Dinh, Gumussoy, Michiels and Diehl (2012): every solution satisfies
    the BMI itself, so it is certified as it stands, and (X_k, Y_k) with the
    rest of its solution is feasible (dX = dY = 0), so gamma_n cannot increase
    from one step to the next. The quadratic terms tau*U*U' + W*W'/tau act as
    the proximal term that keeps the step near the point where the bound is
    tight. ``tau`` = ||A^Delta||_2 weighs the X and the Y step alike
    (||U*W'|| <= ||A^Delta||*||dX||*||dY||).

    Parameters
    ----------
    X, Y : (P0, [P_i])
        The Lyapunov pair at the point (scaled units of the plant).
    tau : float
        Young's weight [-].
    """

    X: tuple[np.ndarray, tuple[np.ndarray, ...]]
    Y: tuple[np.ndarray, tuple[np.ndarray, ...]]
    tau: float

    @staticmethod
    def at_point(plant: AffinePlant, X, Y, tau_scale: float = 1.0) -> Linearisation:
        """The bound around (X, Y) = ((X0, [X_i]), (Y0, [Y_i])), tau = tau_scale*||A^Delta||_2."""
        tau = tau_scale * max(float(np.linalg.norm(Aj, 2)) for Aj in plant.A_delta)

        def pair(p):
            c0, cs = p
            cs = tuple(np.asarray(c, float) for c in cs) or tuple(np.zeros_like(c0) for _ in range(plant.n_theta))
            return np.asarray(c0, float), cs

        return Linearisation(pair(X), pair(Y), tau)

    def _at(self, p, theta):
        return p[0] + sum((t * c for t, c in zip(theta, p[1], strict=True) if t != 0.0), np.zeros_like(p[0]))

    def affine_terms(self, plant: AffinePlant, V: SynthesisVariables):
        """The callable of theta for ``Ah_delta``: the affine part of X*A^Delta_j*Y, one per Delta_j."""
        def terms(theta):
            Xk, Yk = self._at(self.X, theta), self._at(self.Y, theta)
            X, Y = V.Xt(theta), V.Yt(theta)
            return [Xk @ Aj @ Y + X @ Aj @ Yk - Xk @ Aj @ Yk for Aj in plant.A_delta]

        return terms

    def augment(self, F, plant: AffinePlant, V: SynthesisVariables, theta, delta, rows_a: int, rows_b: int,
                scale: float = 1.0) -> cp.Expression:
        """F_lin bordered by the remainder's Schur blocks (class docstring); ``rows_a``/``rows_b`` are the
        first rows of the n-row blocks E_a, E_b; ``scale`` multiplies the remainder (1/r in the disk).

        The border has the size r of rank(M) (:func:`low_rank_factors`), not n: with M = L*R',
        U = E_a*dX*L and W = E_b*dY'*R. For the hydraulic fault r = 1 (A^Delta acts on the
        beta_dot row only), so the border is 2 rows instead of 2n. At M = 0 (Delta = 0) there is
        no remainder and F comes back unbordered."""
        n = plant.n
        N = F.shape[0]
        M = sum((d * Aj for d, Aj in zip(delta, plant.A_delta, strict=True)), np.zeros((n, n)))
        L, R = low_rank_factors(scale * M)
        r = L.shape[1]
        if r == 0:
            return F
        dX = V.Xt(theta) - self._at(self.X, theta)
        dY = V.Yt(theta) - self._at(self.Y, theta)
        Ea = np.zeros((N, n))
        Ea[rows_a:rows_a + n] = np.eye(n)
        Eb = np.zeros((N, n))
        Eb[rows_b:rows_b + n] = np.eye(n)
        U = Ea @ (dX @ L)
        W = Eb @ (dY.T @ R)  # dY symmetric: (R'*dY)' = dY*R; U*W' = E_a*dX*M*dY*E_b'
        Z = np.zeros((r, r))
        eye = np.eye(r)
        return cp.bmat([[F, U, W], [U.T, -eye / self.tau, Z], [W.T, Z, -self.tau * eye]])  # Young's bound


def low_rank_factors(M: np.ndarray, rtol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """M = L*R' with L = U_r (orthonormal columns) and R = V_r*S_r from the SVD, r = numerical rank
    (singular values above rtol*sigma_max). Young's bound with these factors,
    tau*dX*L*L'*dX' + dY*R*R'*dY/tau, is the full-rank one, tau*dX*dX' + dY*M'*M*dY/tau, with
    dX*dX' replaced by its part on range(M) (L*L' <= I): never looser, and r x r borders."""
    n = M.shape[0]
    Us, S, Vt = np.linalg.svd(M)
    if S.size == 0 or S[0] == 0.0:
        return np.zeros((n, 0)), np.zeros((n, 0))
    r = int(np.sum(S > rtol * S[0]))
    return Us[:, :r], Vt[:r].T * S[:r]


# --------------------------------------------------------------------------- problem


@dataclass
class BuiltProblem:
    """A cvxpy problem of Theorem 2 with its variables and bookkeeping."""

    problem: cp.Problem
    variables: SynthesisVariables
    gamma: Any
    lmi_sizes: list[int]
    n_lmi: int
    t: Any = None  # the conditioning re-solve's t in [[X, t*I], [t*I, Y]] >= 0
    objective: str = "gamma"
    pole_region: bool = False  # whether the pole disk is among the constraints


def build_problem(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    gamma: float | Callable | None = None,
    fixed_X=None,
    fixed_Y=None,
    objective: str = "gamma",
    relax_delta: bool = False,
    linearisation: Linearisation | None = None,
    pole_region: bool = True,
) -> BuiltProblem:
    """Assemble the SDP of the module docstring.

    Parameters
    ----------
    gamma : None, float or callable
        None: a scalar variable, minimised. A float: fixed (feasibility /
        conditioning problems). A callable ``gamma(delta_vertex, g)`` returns the
        gamma to use at that Delta vertex from the scalar variable ``g`` (the PFTC's
        reliable design).
    objective : {"gamma", "conditioning"}
        ``conditioning``: with gamma fixed (pass the backed-off value as ``gamma``),
        maximise t - c*(tr X0 + tr Y0)/n with [[X, t*I], [t*I, Y]] >= m*I at every
        vertex and X, Y <= R_c*I (``settings.conditioning_norm_bound``,
        ``conditioning_trace_weight``). t > 1 keeps the
        eigenvalues of X*Y at or above t^2, so I - X*Y stays away from singular
        and (24) from its fast, near-singular reconstruction.
    relax_delta : bool
        PFTC relaxation: replace X*A^Delta_j*Y by free matrices (see :func:`lmi_19a`); the
        problem is then convex with X, Y, B^, C^, D^ independent of Delta.
    linearisation : Linearisation, optional
        PFTC convex-concave step: X*A^Delta*Y bounded around a feasible point
        (:class:`Linearisation`); every solution satisfies the BMI itself.
    pole_region : bool
        Impose the pole disk of ``settings`` (when it has a radius). False: this solve
        runs without it (``settings.pole_region_solves = "final"``, :func:`disk_in_every_solve`).
    """
    V = make_variables(plant, structure, fixed_X=fixed_X, fixed_Y=fixed_Y)
    n_ = plant.n
    if relax_delta and linearisation is not None:
        raise ValueError("relax_delta and linearisation exclude each other")
    Ahd = (
        [cp.Variable((n_, n_), name=f"Ah_delta{j + 1}") for j in range(plant.n_delta)] if relax_delta else None
    )
    lin = linearisation
    if lin is not None:
        Ahd = lin.affine_terms(plant, V)
    n = plant.n
    m = settings.margin
    R = settings.norm_bound
    g = cp.Variable(name="gamma") if (gamma is None or callable(gamma)) else float(gamma)
    cons = []
    sizes = []
    th_vertices = vertices(plant.theta_box)
    rate_vertices = vertices(plant.theta_rate)
    d_vertices = vertices(plant.delta_box) if plant.n_delta else [()]

    zero_rate = tuple(0.0 for _ in plant.theta_rate)

    def f19a(dv, gv):
        if lin is not None:  # A^'s block row is the X row (0), its block column the Y one (n)
            return lambda tv, rv: lin.augment(lmi_19a(plant, V, tv, rv, dv, gv, Ahd), plant, V, tv, dv, 0, n)
        return lambda tv, rv: lmi_19a(plant, V, tv, rv, dv, gv, Ahd)

    for dv in d_vertices:
        gv = gamma(dv, g) if callable(gamma) else g
        c, sz = _box_lmis(f19a(dv, gv), plant, settings.multiconvexity, rate_vertices, m, zero_rate)  # (19a), (19c)
        cons += c
        sizes += sz
    if pole_region and settings.pole_radius_rad_s is not None:
        for dv in d_vertices:
            def disk(tv, rv, dv=dv):
                r = settings.pole_radius_rad_s
                D = lmi_pole_disk(plant, V, tv, dv, r, settings.pole_centre_rad_s, Ahd)
                if lin is not None:  # A_/r sits in rows 0:2n, columns 2n:4n; A^ at rows 0:n, columns 3n:4n
                    D = lin.augment(D, plant, V, tv, dv, 0, 3 * n, 1.0 / r)
                return D
            c, sz = _box_lmis(disk, plant, settings.multiconvexity, [zero_rate], m, zero_rate)  # pole disk
            cons += c
            sizes += sz
    eye2 = np.eye(2 * n)
    conditioning = objective == "conditioning"
    t = cp.Variable(name="t") if conditioning else 1.0  # (19b) as in the paper: [[X, I], [I, Y]]
    R_xy = settings.conditioning_norm_bound if conditioning else R
    for tv in th_vertices:
        cons.append(_sym(lmi_19b(V, tv, n, t)) >> m * eye2)  # (19b); t > 1 in the re-solve
        sizes.append(2 * n)
        X = V.Xt(tv)
        Y = V.Yt(tv)
        if isinstance(X, cp.Expression):
            cons.append(X << R_xy * np.eye(n))
            sizes.append(n)
        if isinstance(Y, cp.Expression):
            cons.append(Y << R_xy * np.eye(n))
            sizes.append(n)
    if isinstance(g, cp.Variable):
        cons.append(g >= 0)
    if conditioning:
        cons.append(t <= np.sqrt(R_xy))  # eig(X*Y) >= t^2 with X, Y <= R*I implies t <= R; this is not active
        size = sum(np.trace(np.asarray(c)) if not isinstance(c, cp.Expression) else cp.trace(c)
                   for c in (V.X0, V.Y0))
        prob = cp.Problem(cp.Maximize(t - settings.conditioning_trace_weight * size / n), cons)
    elif isinstance(g, cp.Variable):
        prob = cp.Problem(cp.Minimize(g), cons)
    else:
        prob = cp.Problem(cp.Minimize(0), cons)
    built_t = t if conditioning else None
    disk_on = bool(pole_region and settings.pole_radius_rad_s is not None)
    return BuiltProblem(prob, V, g, sizes, len(sizes), built_t, objective, disk_on)


# --------------------------------------------------------------------------- solve


#: Optimality-gap tolerance of the conditioning re-solve. Its objective (t, see
#: :func:`build_problem`) is a heuristic that is not certified: only feasibility
#: matters, and the feasibility tolerances stay at the solver's defaults (1e-8).
#: Clarabel stalls at a relative gap of ~4e-6 on this problem (no strictly
#: complementary solution), which it reports as "almost solved"; five digits of t
#: are more than the heuristic needs.
CONDITIONING_GAP_TOL = 1e-5

#: Clarabel's duality-gap tolerances (absolute and relative) for the gamma objective [-]; its
#: default is 1e-8. These problems do not determine gamma that finely: two 'optimal' ends of the
#: robust PFTC relaxation differ by 2e-4 relative (with and without chordal decomposition), and
#: the last iterations to 1e-8 cost time and often end 'optimal_inaccurate'. At 1e-6 the paper-ratio
#: PFTC's steps end 'optimal' in 23-30 iterations instead of 27-46 (docs/lpv.md, Solver). The
#: certificate does not rest on the gap: the feasibility tolerance keeps Clarabel's 1e-8 (what
#: verify's LMI limits assume) and verify re-checks every design.
GAMMA_GAP_TOL = 1e-6


def _solver_args(settings: SynthesisSettings, objective: str = "gamma") -> tuple[Any, dict]:
    """(the solver for ``prob.solve``: a cvxpy name or, for ipm, its solver instance; its options)."""
    opts = dict(settings.options)
    gap = CONDITIONING_GAP_TOL if objective == "conditioning" else GAMMA_GAP_TOL
    if settings.name == "clarabel":
        opts.setdefault("equilibrate_enable", False)
        # Clarabel's chordal decomposition (on by default) stopped early on these LMIs: the robust
        # PFTC relaxation ended 'Solved' at gamma 0.78390 in 33 iterations, without it at 0.78352 in
        # 27 (both points primal feasible to 1e-9), in 0.6x the time (docs/lpv.md, Solver)
        opts.setdefault("chordal_decomposition_enable", False)
    if settings.name in ("clarabel", "ipm"):  # the same option names and meaning in both
        opts.setdefault("tol_gap_abs", gap)
        opts.setdefault("tol_gap_rel", gap)
    if settings.name == "clarabel":
        return cp.CLARABEL, opts
    if settings.name == "ipm":
        from wtftc.lpv.ipm import cvxpy_solver

        return cvxpy_solver(), opts
    if objective == "conditioning":
        opts.setdefault("abstol", CONDITIONING_GAP_TOL)
        opts.setdefault("reltol", CONDITIONING_GAP_TOL)
    return cp.CVXOPT, opts


@dataclass
class SolveInfo:
    """Solver status as data."""

    status: str
    solver: str
    iterations: int | None
    solve_time: float
    compile_time: float
    wall_time: float
    n_scalar_variables: int
    message: str = ""
    violation: float = float("nan")
    feasible: bool = False
    pole_region: bool = False  # whether this solve imposed the pole disk

    @property
    def certified_point(self) -> bool:
        """True for a returned point that satisfies every constraint of the SDP to within
        :data:`FEASIBLE_SHARE` of the margin m (:func:`solve_problem`): its gamma is then a bound,
        whatever the solver said of optimality (``optimal_inaccurate`` concerns the gap and the
        dual, not this point's feasibility)."""
        return self.status in ("optimal", "optimal_inaccurate") and self.feasible


#: A returned point is called feasible when no constraint is violated by more than this share of
#: the margin m: each strict LMI F <= -m*I then still holds as F <= -(1 - share)*m*I.
FEASIBLE_SHARE = 0.5


def max_violation(problem: cp.Problem) -> float:
    """The largest violation of any constraint at the current values [-] (scaled units):
    for an LMI ``G >> 0`` the negative part of lambda_min(G) (cvxpy's ``violation()``)."""
    worst = 0.0
    for c in problem.constraints:
        v = c.violation()
        worst = max(worst, float(np.max(v)) if np.size(v) else 0.0)
    return worst


def solve_problem(built: BuiltProblem, settings: SynthesisSettings) -> SolveInfo:
    """Solve, never raise on a solver failure: the status is returned as data."""
    solver, opts = _solver_args(settings, getattr(built, "objective", "gamma"))
    prob = built.problem
    nvar = int(sum(v.size for v in prob.variables()))
    t0 = time.perf_counter()
    msg = ""
    try:
        prob.solve(solver=solver, **opts)
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = "solver_error"
        msg = str(exc)
    wall = time.perf_counter() - t0
    stats = prob.solver_stats
    solve_time = float(stats.solve_time) if stats is not None and stats.solve_time is not None else float("nan")
    iters = int(stats.num_iters) if stats is not None and stats.num_iters is not None else None
    ctime = getattr(prob, "compilation_time", None)
    compile_time = float(ctime) if ctime is not None else float("nan")
    viol = float("nan")
    if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        try:
            viol = max_violation(prob)
        except (ValueError, TypeError, np.linalg.LinAlgError):  # no values (a solver that returned none)
            viol = float("nan")
    feasible = bool(np.isfinite(viol) and viol <= FEASIBLE_SHARE * settings.margin)
    info = SolveInfo(status, settings.name, iters, solve_time, compile_time, wall, nvar, msg, viol, feasible,
                     bool(getattr(built, "pole_region", False)))
    last = getattr(solver, "last", None) if settings.name == "ipm" else None
    if last is not None and last.message:
        info.message = f"ipm: {last.message}"
    if settings.name == "ipm" and status not in (cp.OPTIMAL, cp.INFEASIBLE) and not info.certified_point:
        # wtftc's IPM has no homogeneous embedding: a solve that ends without a point feasible to half
        # the margin is handed to Clarabel, and the returned info says so (docs/lpv.md, Solver)
        why = f"{last.status}: {last.message}" if last is not None else msg
        again = solve_problem(built, settings.model_copy(update={"name": "clarabel", "options": {}}))
        again.message = (f"ipm ended '{status}' ({why}) after {iters} iterations in {wall:.1f} s; re-solved with "
                         f"Clarabel{': ' + again.message if again.message else ''}")
        again.wall_time += wall
        return again
    return info


@dataclass
class SynthesisResult:
    """Outcome of :func:`synthesize`.

    ``values`` holds the numeric solution (keys ``X0, X, Y0, Y, Ah0, Ah, ...``,
    coefficient arrays stacked on axis 0) when a solution exists.
    ``gamma`` is the certified bound of the returned solution; ``gamma_opt`` the
    optimum of the first solve (equal unless the conditioning re-solve ran).
    """

    structure: LyapunovStructure
    settings: SynthesisSettings
    status: str
    gamma: float
    gamma_opt: float
    values: dict[str, np.ndarray] | None
    solves: list[SolveInfo]
    lmi_sizes: list[int]
    cond_IXY: float = float("nan")
    cond_IXY_before: float = float("nan")
    conditioning_used: bool = False
    conditioning_t: float = float("nan")
    needs_theta_dot: bool = False

    @property
    def ok(self) -> bool:
        """True for a solution the solver called optimal (optimal_inaccurate needs verify)."""
        return self.status == cp.OPTIMAL

    @property
    def has_solution(self) -> bool:
        """True when numbers exist (optimal or optimal_inaccurate)."""
        return self.values is not None


def cond_I_minus_XY(values: dict[str, np.ndarray], plant: AffinePlant) -> float:
    """Worst condition number of I - X*Y over the theta vertices."""
    worst = 0.0
    for tv in vertices(plant.theta_box):
        X = values["X0"] + sum((t * Xi for t, Xi in zip(tv, values["X"], strict=False)), 0.0)
        Y = values["Y0"] + sum((t * Yi for t, Yi in zip(tv, values["Y"], strict=False)), 0.0)
        worst = max(worst, float(np.linalg.cond(np.eye(plant.n) - X @ Y)))
    return worst


def _values(V: SynthesisVariables, plant: AffinePlant) -> dict[str, np.ndarray]:
    vals = V.value()
    k = plant.n_theta
    for key in ("X", "Y"):
        if vals[key].shape[0] == 0 and k:
            vals[key] = np.zeros((k, plant.n, plant.n))
    return vals


def disk_in_every_solve(settings: SynthesisSettings) -> bool:
    """True when every solve imposes the pole disk; False when only the final one does.

    ``pole_region_solves = "final"`` (with a pole radius and the conditioning re-solve):
    the gamma-minimising solves run without the disk and the solve whose matrices are
    returned (the conditioning re-solve) imposes it, so the returned design meets it
    over the whole box as before. The disk's LMIs, of size 4n, are the largest of the
    problem: on the tower model they took 70 % of a PFTC relaxation's solve time
    (22.4 s with, 6.6 s without; docs/lpv.md, Implementability). gamma_opt is then
    the optimum without the disk, a lower bound of the one with it.
    """
    return not (settings.pole_region_solves == "final" and settings.pole_radius_rad_s is not None
                and settings.conditioning_resolve)


def synthesize(
    plant: AffinePlant,
    structure: LyapunovStructure | None = None,
    settings: SynthesisSettings | None = None,
    *,
    gamma: Callable | None = None,
    fixed_X=None,
    fixed_Y=None,
    linearisation: Linearisation | None = None,
    pole_region: bool | None = None,
) -> SynthesisResult:
    """Minimise gamma subject to Theorem 2 at all vertices; optionally re-solve for conditioning.

    ``linearisation`` (PFTC, :class:`Linearisation`): the convex-concave step
    around a feasible point; its solution satisfies the BMI itself.

    ``pole_region``: whether the gamma solve imposes the pole disk (None: from the
    settings, :func:`disk_in_every_solve`). With ``pole_region_solves = "final"`` the
    gamma solve runs without it and the conditioning re-solve imposes it; that
    re-solve's solution is then taken even when it does not lower cond(I - X*Y), and
    when it has none, the whole synthesis is repeated with the disk in every solve
    (both attempts stay in ``solves``).

    The conditioning re-solve fixes gamma at (1 + delta)*gamma* (the back-off),
    bounds X, Y <= R_c*I and maximises t in [[X, t*I], [t*I, Y]] >= m*I
    (eigenvalues of X*Y >= t^2, so I - X*Y is far from singular). Its solution
    replaces the first when it has one and lowers cond(I - X*Y); the returned
    ``status`` is then the re-solve's, and ``gamma`` the backed-off bound it
    certifies. Otherwise the first solution is returned unchanged.

    Returns
    -------
    SynthesisResult
        Status is data: nothing here raises on an infeasible problem.
    """
    structure = structure or LyapunovStructure()
    settings = settings or SynthesisSettings()
    resolves = settings.conditioning_resolve and linearisation is None and (fixed_X is None or fixed_Y is None)
    final_only = not disk_in_every_solve(settings) and resolves and pole_region is None
    disk = (not final_only) if pole_region is None else pole_region
    built = build_problem(plant, structure, settings, gamma=gamma, fixed_X=fixed_X, fixed_Y=fixed_Y,
                          linearisation=linearisation, pole_region=disk)
    info = solve_problem(built, settings)
    solves = [info]
    has = info.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    if not has:
        return SynthesisResult(
            structure, settings, info.status, float("nan"), float("nan"), None, solves, built.lmi_sizes,
            needs_theta_dot=needs_theta_dot(structure),
        )
    g_opt = float(built.gamma.value)
    vals = _values(built.variables, plant)
    c0 = cond_I_minus_XY(vals, plant)
    result = SynthesisResult(
        structure, settings, info.status, g_opt, g_opt, vals, solves, built.lmi_sizes,
        cond_IXY=c0, cond_IXY_before=c0, needs_theta_dot=needs_theta_dot(structure),
    )
    if settings.conditioning_resolve and linearisation is None:  # the PFTC reconditions with X or Y fixed
        result = recondition(plant, structure, settings, result, gamma=gamma, fixed_X=fixed_X, fixed_Y=fixed_Y,
                             require=final_only)
        if final_only and not result.conditioning_used:  # no solution with the disk: the disk in every solve
            every = settings.model_copy(update={"pole_region_solves": "all"})
            again = synthesize(plant, structure, every, gamma=gamma, fixed_X=fixed_X, fixed_Y=fixed_Y)
            result = dataclasses.replace(again, settings=settings, solves=[*result.solves, *again.solves])
    return result


def recondition(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    result: SynthesisResult,
    *,
    gamma: Callable | None = None,
    fixed_X=None,
    fixed_Y=None,
    pole_region: bool = True,
    require: bool = False,
) -> SynthesisResult:
    """The conditioning re-solve on top of a gamma-optimal ``result``.

    Fixes gamma at g_back = (1 + delta)*gamma_opt (a callable ``gamma(dv, g)``
    is evaluated at g_back: the PFTC keeps gamma_f at its faulty vertex),
    bounds X, Y <= R_c*I and maximises t - c*(tr X0 + tr Y0)/n with
    [[X, t*I], [t*I, Y]] >= m*I (:func:`build_problem`, ``objective="conditioning"``).
    The new solution is taken when the solver returns one and it lowers
    cond(I - X*Y); ``status`` is then the re-solve's and ``gamma`` = g_back,
    the bound the returned matrices certify, while ``gamma_opt`` keeps the
    optimum. Otherwise ``result`` comes back with the re-solve's record added.
    Nothing is re-solved when both Lyapunov matrices are fixed.

    ``pole_region``: whether this solve imposes the pole disk. ``require``: take the
    new solution whenever there is one (the solve that imposes the disk when the
    gamma solve did not, :func:`disk_in_every_solve`), even if cond(I - X*Y) does not drop.
    """
    if result.values is None or (fixed_X is not None and fixed_Y is not None):
        return result
    g_back = (1.0 + settings.conditioning_slack) * result.gamma_opt
    gamma2 = (lambda dv, _g: gamma(dv, g_back)) if callable(gamma) else g_back
    built = build_problem(
        plant, structure, settings, gamma=gamma2, fixed_X=fixed_X, fixed_Y=fixed_Y, objective="conditioning",
        pole_region=pole_region,
    )
    info = solve_problem(built, settings)
    out = dataclasses.replace(result, solves=[*result.solves, info])
    if info.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        vals = _values(built.variables, plant)
        c = cond_I_minus_XY(vals, plant)
        if c < result.cond_IXY or require:
            out = dataclasses.replace(
                out, values=vals, status=info.status, gamma=g_back, cond_IXY=c, conditioning_used=True,
                conditioning_t=float(built.t.value), lmi_sizes=built.lmi_sizes,
            )
    return out
