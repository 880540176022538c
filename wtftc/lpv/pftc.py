"""Passive fault-tolerant LPV control (PFTC): the BMI of Theorem 2 with an unmeasured Delta.

For the PFTC the fault theta_f = omega_n^2 is an *unmeasured* parameter Delta
(paper (9b)); the controller is scheduled on the measured theta_op only. Then
A(theta, Delta) = A(theta) + Delta*A^Delta and (19a) contains the bilinear term
Y*(A^Delta)'*X in phi21: the synthesis is a BMI. This module solves it by the
paper's two-step procedure (Sec. III-C) and, beyond the paper, by alternating
refinement, and it designs either a *reliable* controller (gamma_n at the
fault-free vertex, gamma_f at the faulty one) or a *robust* one (one gamma over
the whole fault range).

Problems solved
---------------
Step 1, necessary condition for X (20), the default (``init="X"``)::

    minimise gamma_n
    s.t. (20a)(theta, theta_dot, Delta; gamma(Delta)) <= -m*I
             for theta in vex(Theta), theta_dot in vex(V), Delta in vex(D)
         (20b): coefficient of theta_i^2 in (20a) >= 0     (only if X is affine)
         m*I <= X(theta) <= R*I                            at vex(Theta)

in the unknowns X, B^, D^ (and gamma_n). (20a) is the principal sub-matrix of
(19a) without its second block row and column, so it holds for every solution
of (19a): its optimum is a *lower bound* on the BMI's gamma_n (same structure
of X). The necessary condition for Y (21) (``init="Y"``) is the sub-matrix
without the first block row and column, in Y, C^, D^, with (21b) and
m*I <= Y(theta) <= R*I.

Step 2: fix X (or Y) to the step-1 value and solve (19a)-(19c), which is then
an LMI problem (:func:`wtftc.lpv.synthesis.build_problem` with ``fixed_X`` or
``fixed_Y``). Its gamma_n is an *upper bound* on the BMI's optimum.

Step 1 from the relaxation (``step1="relaxation"``): replace X*A^Delta*Y by a
free matrix H; convex, a lower bound on the BMI (H = X*A^Delta*Y is feasible),
with Delta-independent X, Y, B^, C^, D^ (:func:`solve_relaxation`).

After step 2 (``method``, ``refine_iterations`` solves at most; each stops
when the relative improvement is below ``refine_tol``):

- ``two_step``: nothing more (the paper).
- ``alternating``: fix Y from the last solution and solve (19) for X and the
  rest; fix the new X, solve for Y and the rest; and so on. The previous
  solution is feasible for the next problem, so gamma_n is non-increasing.
- ``sequential``: convex-concave steps (:class:`wtftc.lpv.synthesis.Linearisation`):
  X*A^Delta*Y is replaced by its linearisation at the last solution plus a
  Young bound on the remainder, which makes every step an SDP whose solutions
  satisfy the BMI itself (certified as they stand) and for which the last
  solution is feasible (gamma_n non-increasing). Both X and Y move. When
  step 2 has no solution at the asked gamma_f, the method starts from the
  *robust* two-step design instead and takes robust steps (one gamma at
  both Delta ends) until that gamma is at most gamma_f, then reliable ones.

Numerical failures (a status that is neither ``optimal`` nor a certificate of
infeasibility) are retried with the other solver and then with Clarabel's
equilibration (``retry``, :func:`with_retries`); a solver that worked on a
retry starts the next solves. :func:`bracket_gamma_f` brackets the smallest
certifiable gamma_f by bisection with each point classified (:func:`verdict`).

Reliable gamma between the vertices
-----------------------------------
With X and Y fixed, (19a) is affine in (Delta, gamma) *jointly*: Delta enters
only through A(theta, Delta) = A(theta) + Delta*A^Delta, which appears linearly
in phi11, phi21 (including Y*(A^Delta)'*X, which is linear in Delta because Y
and X do not depend on the unmeasured Delta) and phi22, and gamma enters only
as -gamma*I. So if F(theta, theta_dot, D_n, gamma_n) < 0 and
F(theta, theta_dot, D_f, gamma_f) < 0, then for s in [0, 1]

    F(theta, theta_dot, (1-s)*D_n + s*D_f, (1-s)*gamma_n + s*gamma_f)
        = (1-s)*F(.., D_n, gamma_n) + s*F(.., D_f, gamma_f) < 0.

(19b) and the Lyapunov function do not depend on Delta. Multi-convexity in
Delta is not needed: F is affine in Delta. The theta-vertex reduction (19c) is
applied at each Delta vertex and carries over to intermediate Delta by the same
convex combination. Hence, for a frozen fault,

    gamma(Delta) = gamma_n + (gamma_f - gamma_n)*(Delta - D_n)/(D_f - D_n)   (:func:`gamma_at`)

affine in Delta = omega_n^2 (any affine normalisation of Delta keeps this).
It is *not* affine in 1/gamma (the paper's graceful-degradation formula has
1/gamma affine in alpha), and not affine in alpha: omega_n is affine in alpha,
so omega_n^2 is quadratic in alpha. See ``docs/pftc.md``.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Sec. III-B/C, (19)-(21).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np

from wtftc.lpv.settings import LPVPassive
from wtftc.lpv.synthesis import (
    AffinePlant,
    Linearisation,
    LyapunovStructure,
    SolveInfo,
    SynthesisResult,
    SynthesisSettings,
    SynthesisVariables,
    disk_in_every_solve,
    make_variables,
    recondition,
    second_difference,
    solve_problem,
    synthesize,
    vertices,
)

__all__ = [
    "PassiveSettings",
    "PFTCStep",
    "PFTCResult",
    "ReliableGamma",
    "passive_plant",
    "lmi_20a",
    "lmi_21a",
    "build_necessary_problem",
    "solve_necessary",
    "solve_fixed",
    "solve_relaxation",
    "synthesize_pftc",
    "solve_sequential",
    "with_retries",
    "pick",
    "verdict",
    "bracket_gamma_f",
    "GammaFBracket",
]

Init = Literal["X", "Y"]

#: Solver statuses that come with numbers.
HAS_SOLUTION = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
#: Statuses that are answers: a solution the solver calls optimal, or its certificate of infeasibility.
DECISIVE = (cp.OPTIMAL, cp.INFEASIBLE)


# --------------------------------------------------------------------------- settings


#: Settings of the PFTC design: the config's ``passive`` block itself,
#: :class:`wtftc.lpv.settings.LPVPassive` (gamma_f, init, refine_iterations,
#: robust, step1, centre, centre_slack, centre_bound, refine_tol; each field
#: documented there). ``synthesize_pftc`` reads every field.
PassiveSettings = LPVPassive


# --------------------------------------------------------------------------- reliable gamma


@dataclass(frozen=True)
class ReliableGamma:
    """The guaranteed bound gamma(Delta) of a reliable (or robust) design, affine in Delta.

    Parameters
    ----------
    delta_nominal, delta_fault : float
        The fault-free and the faulty Delta vertex, in the units ``gamma_at`` is called with.
    gamma_n, gamma_f : float
        Bounds at those vertices [-] (equal for a robust design).
    """

    delta_nominal: float
    delta_fault: float
    gamma_n: float
    gamma_f: float

    def __call__(self, delta: float | np.ndarray) -> float | np.ndarray:
        return self.gamma_at(delta)

    def gamma_at(self, delta: float | np.ndarray) -> float | np.ndarray:
        """gamma(Delta) = gamma_n + (gamma_f - gamma_n)*s, s = (Delta - D_n)/(D_f - D_n) in [0, 1].

        Raises ValueError outside the designed fault range (no guarantee there).
        """
        d = np.asarray(delta, dtype=float)
        span = self.delta_fault - self.delta_nominal
        s = (d - self.delta_nominal) / span if span != 0 else np.zeros_like(d)
        tol = 1e-9
        if np.any(s < -tol) or np.any(s > 1 + tol):
            lo, hi = sorted((self.delta_nominal, self.delta_fault))
            raise ValueError(f"Delta outside the designed fault range [{lo:g}, {hi:g}] (got {delta!r})")
        s = np.clip(s, 0.0, 1.0)
        out = (1.0 - s) * self.gamma_n + s * self.gamma_f
        return float(out) if out.ndim == 0 else out

    def paper_gamma_at(self, alpha: float | np.ndarray) -> float | np.ndarray:
        """The paper's graceful-degradation formula, 1/gamma affine in alpha (0 nominal, 1 faulty).

        gamma = gamma_n*gamma_f/((1-alpha)*gamma_f + alpha*gamma_n): gamma_n at alpha = 0 and
        gamma_f at alpha = 1 (the paper's printed formula swaps the two ends; this is
        the reading consistent with its text). For comparison only: our LMI certifies
        :meth:`gamma_at`, not this.
        """
        a = np.asarray(alpha, dtype=float)
        out = self.gamma_n * self.gamma_f / ((1.0 - a) * self.gamma_f + a * self.gamma_n)
        return float(out) if out.ndim == 0 else out


def passive_plant(plant: AffinePlant, index: int) -> AffinePlant:
    """Turn measured parameter ``index`` of ``plant`` into the unmeasured Delta of the PFTC (9b).

    The parameter must enter A only (B1, C1, D11 independent of it) and have a
    zero rate bound (a frozen fault). Its normalisation is kept (the model's
    [-1, 1], so the cache's physical <-> normalised map is the same for
    measured and unmeasured parameters): A(theta, Delta) = A(theta) + Delta*A^Delta
    with A(theta) the model at the centre of the fault range.

    Which Delta the controller's own model (24) uses does not matter: moving it
    by c changes A^ by c*X*A^Delta*Y in the solution of (19) and leaves the
    realised controller (24) unchanged.
    """
    k = plant.n_theta
    if not 0 <= index < k:
        raise ValueError(f"parameter index {index} out of range (plant has {k} measured parameters)")
    for name in ("B1_theta", "C1_theta", "D11_theta"):
        if np.any(getattr(plant, name)[index]):
            raise ValueError(f"the unmeasured parameter may enter A only ({name}[{index}] is non-zero), form (11)")
    if any(r != 0.0 for r in plant.theta_rate[index]):
        raise ValueError(f"the unmeasured parameter must be frozen (rate bound {plant.theta_rate[index]}, expected (0, 0))")
    keep = [i for i in range(k) if i != index]
    return AffinePlant(
        A0=plant.A0,
        B1_0=plant.B1_0,
        B2=plant.B2,
        C1_0=plant.C1_0,
        C2=plant.C2,
        D11_0=plant.D11_0,
        D12=plant.D12,
        D21=plant.D21,
        A_theta=tuple(plant.A_theta[i] for i in keep),
        B1_theta=tuple(plant.B1_theta[i] for i in keep),
        C1_theta=tuple(plant.C1_theta[i] for i in keep),
        D11_theta=tuple(plant.D11_theta[i] for i in keep),
        A_delta=plant.A_delta + (plant.A_theta[index],),
        theta_box=tuple(plant.theta_box[i] for i in keep),
        theta_rate=tuple(plant.theta_rate[i] for i in keep),
        delta_box=plant.delta_box + (plant.theta_box[index],),
    )


def _nominal_fault_vertices(plant: AffinePlant, delta_nominal: float | None) -> tuple[float, float]:
    if plant.n_delta != 1:
        raise ValueError(f"the PFTC needs exactly one unmeasured parameter Delta (plant has {plant.n_delta})")
    lo, hi = plant.delta_box[0]
    if delta_nominal is None:
        if abs(lo) == abs(hi):
            raise ValueError(f"delta_nominal is needed: the ends of delta_box {plant.delta_box[0]} are symmetric")
        delta_nominal = lo if abs(lo) < abs(hi) else hi  # the end nearer Delta = 0 (docs/design-notes.md, section 5)
    if not (np.isclose(delta_nominal, lo) or np.isclose(delta_nominal, hi)):
        raise ValueError(f"delta_nominal must be one end of delta_box {plant.delta_box[0]} (got {delta_nominal!r})")
    d_n = lo if np.isclose(delta_nominal, lo) else hi
    d_f = hi if d_n == lo else lo
    return float(d_n), float(d_f)


def _gamma_rule(d_n: float, d_f: float, passive: PassiveSettings):
    """The callable ``gamma(delta_vertex, g)`` of :func:`wtftc.lpv.synthesis.build_problem`."""
    if passive.robust:
        return lambda dv, g: g

    def rule(dv, g):
        return g if np.isclose(dv[0], d_n) else passive.gamma_f

    return rule


# --------------------------------------------------------------------------- necessary conditions


def lmi_20a(
    plant: AffinePlant,
    V: SynthesisVariables,
    theta: Sequence[float],
    theta_dot: Sequence[float],
    delta: Sequence[float],
    gamma,
) -> cp.Expression:
    """The matrix of the necessary condition for X, (20a); must be < 0.

    Layout (paper (20a))::

        [ phi11                 *           *       ]
        [ (X*B1 + B^*D21)'     -gamma*I     *       ]
        [ C1 + D12*D^*C2       phi43       -gamma*I ]

        phi11 = X_dot + X*A(theta, Delta) + B^*C2 + (*),  phi43 = D11 + D12*D^*D21

    It is (19a) with its second block row and column deleted (projection
    lemma on A^), so it is necessary for (19a).
    """
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta)
    X = V.Xt(theta)
    Xd = V.Xdot(theta_dot)
    _, Bh, _, Dh = V.hat(theta)
    t11 = X @ A + Bh @ C2
    phi11 = Xd + t11 + t11.T  # (20a)
    phi31 = (X @ B1 + Bh @ D21).T  # (20a)
    phi41 = C1 + D12 @ Dh @ C2  # (20a)
    phi43 = D11 + D12 @ Dh @ D21  # (20a)
    g_w = gamma * np.eye(plant.nw)
    g_z = gamma * np.eye(plant.nz)
    return cp.bmat(
        [
            [phi11, phi31.T, phi41.T],
            [phi31, -g_w, phi43.T],
            [phi41, phi43, -g_z],
        ]
    )  # (20a)


def lmi_21a(
    plant: AffinePlant,
    V: SynthesisVariables,
    theta: Sequence[float],
    theta_dot: Sequence[float],
    delta: Sequence[float],
    gamma,
) -> cp.Expression:
    """The matrix of the necessary condition for Y, (21a); must be < 0.

    Layout (paper (21a))::

        [ phi22                    *           *       ]
        [ (B1 + B2*D^*D21)'       -gamma*I     *       ]
        [ C1*Y + D12*C^           phi43       -gamma*I ]

        phi22 = -Y_dot + A(theta, Delta)*Y + B2*C^ + (*),  phi43 = D11 + D12*D^*D21

    It is (19a) with its first block row and column deleted.
    """
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta)
    Y = V.Yt(theta)
    Yd = V.Ydot(theta_dot)
    _, _, Ch, Dh = V.hat(theta)
    t22 = A @ Y + B2 @ Ch
    phi22 = -Yd + t22 + t22.T  # (21a)
    phi32 = (B1 + B2 @ Dh @ D21).T  # (21a)
    phi42 = C1 @ Y + D12 @ Ch  # (21a)
    phi43 = D11 + D12 @ Dh @ D21  # (21a)
    g_w = gamma * np.eye(plant.nw)
    g_z = gamma * np.eye(plant.nz)
    return cp.bmat(
        [
            [phi22, phi32.T, phi42.T],
            [phi32, -g_w, phi43.T],
            [phi42, phi43, -g_z],
        ]
    )  # (21a)


def _sym(F):
    return 0.5 * (F + F.T)


def _second_difference(fn, plant: AffinePlant, V, i: int, delta) -> cp.Expression:
    """Coefficient of theta_i^2 of a matrix function quadratic in theta (gamma cancels);
    :func:`wtftc.lpv.synthesis.second_difference` of ``fn(plant, V, theta, theta_dot, delta, 0)``."""
    zero = [0.0] * plant.n_theta
    return second_difference(lambda tv, rv: fn(plant, V, tv, rv, delta, 0.0), plant.n_theta, i, zero)[0]


@dataclass
class BuiltNecessary:
    """A cvxpy problem of (20) or (21) with its variables."""

    problem: cp.Problem
    variables: SynthesisVariables
    gamma: Any
    lmi_sizes: list[int]
    which: Init


def build_necessary_problem(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    which: Init = "X",
    gamma=None,
    centre_bound: float | None = None,
) -> BuiltNecessary:
    """Assemble step 1: (20a)-(20b) in X, B^, D^ (``which="X"``) or (21a)-(21b) in Y, C^, D^.

    ``gamma`` is None (minimise a scalar), a float (feasibility) or a callable
    ``gamma(delta_vertex, g)`` as in :func:`wtftc.lpv.synthesis.build_problem`.
    The second-order conditions (20b)/(21b) are imposed as in the paper (the
    theta_i^2 coefficient >= 0), and only when the matrix is affine in theta
    (for a constant X, (20a) is affine in theta and (20b) reads 0 >= 0).

    With ``centre_bound`` set, gamma must be fixed (a float, or a callable
    evaluated with ``g`` = that float by the caller) and the problem is the
    centring one: maximise t subject to (20a) <= -t*I at every vertex and
    t*I <= X(theta) <= centre_bound*I.
    """
    V = make_variables(plant, structure)
    fn = lmi_20a if which == "X" else lmi_21a
    affine = (structure.X if which == "X" else structure.Y) == "affine"
    m, R = settings.margin, settings.norm_bound
    centring = centre_bound is not None
    if centring:
        g = None
        t = cp.Variable(name="t")
        lo, R = t, float(centre_bound)
    else:
        g = cp.Variable(name="gamma") if (gamma is None or callable(gamma)) else float(gamma)
        t, lo = m, m
    d_vertices = vertices(plant.delta_box) if plant.n_delta else [()]
    size = plant.n + plant.nw + plant.nz
    cons, sizes = [], []
    if affine:
        for dv in d_vertices:
            for i in range(plant.n_theta):
                cons.append(_sym(_second_difference(fn, plant, V, i, dv)) >> 0)  # (20b) / (21b)
                sizes.append(size)
    eye = np.eye(size)
    for dv in d_vertices:
        gv = gamma(dv, g) if callable(gamma) else (gamma if centring else g)
        for tv in vertices(plant.theta_box):
            for rv in vertices(plant.theta_rate):
                cons.append(_sym(fn(plant, V, tv, rv, dv, gv)) << -t * eye)  # (20a) / (21a)
                sizes.append(size)
    eye_n = np.eye(plant.n)
    for tv in vertices(plant.theta_box):
        P = V.Xt(tv) if which == "X" else V.Yt(tv)
        cons += [P >> lo * eye_n, P << R * eye_n]  # X > 0 (part of (19b)), norm bound
        sizes += [plant.n, plant.n]
    if centring:
        prob = cp.Problem(cp.Maximize(t), cons)
        g = t
    elif isinstance(g, cp.Variable):
        cons.append(g >= 0)
        prob = cp.Problem(cp.Minimize(g), cons)
    else:
        prob = cp.Problem(cp.Minimize(0), cons)
    return BuiltNecessary(prob, V, g, sizes, which)


# --------------------------------------------------------------------------- steps


@dataclass
class PFTCStep:
    """One solve of the PFTC procedure, as data.

    ``kind`` is ``"necessary-X"`` / ``"necessary-Y"`` (step 1) or ``"fixed-X"`` /
    ``"fixed-Y"`` (a linear (19) with that matrix fixed). ``gamma`` is the
    optimum of that problem (for step 1 a lower bound on the BMI's gamma_n).
    """

    kind: str
    status: str
    gamma: float
    info: SolveInfo | None = None
    result: SynthesisResult | None = None
    values: dict[str, np.ndarray] | None = None

    @property
    def has_solution(self) -> bool:
        """True when the solver returned numbers (optimal or optimal_inaccurate)."""
        return self.values is not None


def _lyap_values(V: SynthesisVariables, name: str, plant: AffinePlant) -> tuple[np.ndarray, list[np.ndarray]]:
    P0 = getattr(V, name + "0")
    Ps = getattr(V, name)

    def v(x):
        return np.array(x.value if isinstance(x, cp.Expression) else x, dtype=float)

    P0v = v(P0)
    P0v = 0.5 * (P0v + P0v.T)
    Psv = [0.5 * (v(c) + v(c).T) for c in Ps] if Ps else [np.zeros((plant.n, plant.n))] * plant.n_theta
    return P0v, Psv


def solve_necessary(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    which: Init = "X",
    gamma=None,
    centre_bound: float | None = None,
) -> PFTCStep:
    """Step 1: solve (20) for X (or (21) for Y). Never raises on a solver failure.

    With ``centre_bound``, the centring problem of :func:`build_necessary_problem`
    (``gamma`` fixed); the step's ``gamma`` field then holds the margin t.
    """
    built = build_necessary_problem(plant, structure, settings, which=which, gamma=gamma, centre_bound=centre_bound)
    info = solve_problem(built, settings)  # type: ignore[arg-type]  (duck-typed: .problem)
    kind = f"necessary-{which}" if centre_bound is None else f"centre-{which}"
    if info.status not in HAS_SOLUTION:
        return PFTCStep(kind, info.status, float("nan"), info)
    P0, Ps = _lyap_values(built.variables, which, plant)
    vals = {f"{which}0": P0, which: np.array(Ps)}
    for key in ("Bh", "Dh") if which == "X" else ("Ch", "Dh"):
        vals[key + "0"] = np.array(getattr(built.variables, key + "0").value, dtype=float)
        vals[key] = np.array([np.array(c.value, dtype=float) for c in getattr(built.variables, key)])
    g = float(built.gamma.value) if isinstance(built.gamma, cp.Variable) else float(built.gamma)
    return PFTCStep(kind, info.status, g, info, values=vals)


def solve_relaxation(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    gamma,
    pole_region: bool = True,
) -> PFTCStep:
    """Convex relaxation of the PFTC's (19): X*A^Delta*Y replaced by a free matrix H.

    Every solution of the BMI gives a solution of the relaxation (H = X*A^Delta*Y),
    so its optimum is a lower bound on the BMI's gamma_n (same Lyapunov
    structure), and it contains (20) and (21) as principal sub-matrices, so the
    bound is at least max(gamma_lower_X, gamma_lower_Y). Its X and Y are
    Delta-independent and come with Delta-independent B^, C^, D^: a start for
    step 2 that is compatible with a Delta-independent controller. Never raises.
    ``pole_region`` False: without the pole disk (still a lower bound, of a looser problem).
    """
    from wtftc.lpv.synthesis import _values, build_problem

    built = build_problem(plant, structure, settings, gamma=gamma, relax_delta=True, pole_region=pole_region)
    info = solve_problem(built, settings)
    if info.status not in HAS_SOLUTION:
        return PFTCStep("relaxation", info.status, float("nan"), info)
    return PFTCStep("relaxation", info.status, float(built.gamma.value), info,
                    values=_values(built.variables, plant))


def solve_fixed(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    fixed: Init,
    value: tuple[np.ndarray, Sequence[np.ndarray]],
    gamma,
    pole_region: bool = True,
) -> PFTCStep:
    """Solve (19a)-(19c) with X (``fixed="X"``) or Y fixed to ``value = (P0, [P_i])``: an LMI problem.

    The conditioning re-solve of :func:`wtftc.lpv.synthesis.synthesize` is
    switched off here: it trades up to ``conditioning_slack`` of gamma for a
    better cond(I - X*Y), and the PFTC reports a *tight* gamma_n (the one
    certified by the returned matrices). cond(I - X*Y) is still recorded.
    ``pole_region`` False: without the pole disk.
    """
    kw = {"fixed_X": value} if fixed == "X" else {"fixed_Y": value}
    settings = settings.model_copy(update={"conditioning_resolve": False})
    res = synthesize(plant, structure, settings, gamma=gamma, pole_region=pole_region, **kw)
    return PFTCStep(
        f"fixed-{fixed}", res.status, res.gamma, res.solves[0] if res.solves else None, res, res.values
    )


def solve_sequential(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    *,
    point: dict[str, np.ndarray],
    gamma,
    tau_scale: float = 1.0,
    kind: str = "sequential",
    pole_region: bool = True,
) -> PFTCStep:
    """One convex-concave step: (19) with X*A^Delta*Y bounded around ``point`` (:class:`Linearisation`).

    ``point`` is a feasible solution of the BMI (values of a previous step).
    The step's solution satisfies the BMI itself (so it is certified as it
    stands), and ``point`` is feasible for it, so its gamma_n is at most the
    point's. No conditioning re-solve here (the procedure runs it at the end).
    ``pole_region`` False: without the pole disk.
    """
    lin = Linearisation.at_point(plant, _pair(point, "X"), _pair(point, "Y"), tau_scale)
    settings = settings.model_copy(update={"conditioning_resolve": False})
    res = synthesize(plant, structure, settings, gamma=gamma, linearisation=lin, pole_region=pole_region)
    return PFTCStep(kind, res.status, res.gamma, res.solves[0] if res.solves else None, res, res.values)


def retry_settings(settings: SynthesisSettings) -> list[tuple[str, SynthesisSettings]]:
    """The retries of a numerical failure, in order: the other solver with its defaults (CVXOPT after
    Clarabel, Clarabel after CVXOPT or ipm), then Clarabel with its own equilibration (a diagonal
    rescaling of the problem data) on. :func:`with_retries` skips the Clarabel retry of an ipm solve
    that ipm already handed to Clarabel."""
    other = "cvxopt" if settings.name == "clarabel" else "clarabel"
    own = dict(settings.options) if settings.name == "clarabel" else {}
    return [
        (other, settings.model_copy(update={"name": other, "options": {}})),
        ("rescaled", settings.model_copy(update={"name": "clarabel", "options": {**own, "equilibrate_enable": True}})),
    ]


def with_retries(run, settings: SynthesisSettings, retry: bool = True, *,
                 accept_inaccurate: bool = False, lower_bound: bool = False) -> list[PFTCStep]:
    """Run ``run(settings) -> PFTCStep``; when its status is not decisive (optimal, or a certificate of
    infeasibility), retry with :func:`retry_settings` until one is. Returns every attempt, first
    one first; :func:`pick` chooses the one that counts.

    ``accept_inaccurate``: an ``optimal_inaccurate`` solution is not retried (for a step whose
    solution is only a start for the next one, and is not a bound or the final design). An
    ``optimal_inaccurate`` point that is feasible to half the margin is never retried (:func:`decisive`),
    unless ``lower_bound``: a solve whose optimum is used as a lower bound (the relaxation in the
    bracket) needs ``optimal``, since feasibility says nothing of a lower bound."""
    attempts = [run(settings)]
    done_ = decisive(attempts[0], lower_bound) or (accept_inaccurate and attempts[0].has_solution)
    if not retry or done_:
        return attempts
    for tag, s in retry_settings(settings):
        if tag == "clarabel" and attempts[0].info is not None and attempts[0].info.solver == "clarabel":
            continue  # wtftc's IPM already handed this solve to Clarabel (synthesis.solve_problem)
        st = run(s)
        st.kind = f"{st.kind} (retry: {tag})"
        attempts.append(st)
        if decisive(st, lower_bound):
            break
    return attempts


def decisive(st: PFTCStep, lower_bound: bool = False) -> bool:
    """A step that needs no retry: ``optimal``, a certificate of infeasibility, or an
    ``optimal_inaccurate`` point that satisfies every constraint to half the margin
    (:attr:`wtftc.lpv.synthesis.SolveInfo.certified_point`): an upper bound holds on feasibility
    alone. A *lower* bound (``lower_bound``) needs ``optimal``: the relaxation's is only recorded then."""
    if st.status in DECISIVE:
        return True
    return not lower_bound and st.info is not None and st.info.certified_point


def pick(attempts: Sequence[PFTCStep], lower_bound: bool = False) -> PFTCStep:
    """The attempt that counts: the first decisive one, else the first with numbers, else the last."""
    for st in attempts:
        if decisive(st, lower_bound):
            return st
    return next((st for st in attempts if st.has_solution), attempts[-1])


# --------------------------------------------------------------------------- procedure


@dataclass
class PFTCResult:
    """Outcome of :func:`synthesize_pftc`.

    Attributes
    ----------
    status : str
        Status of the solve that produced ``values`` ("optimal" is success).
    gamma_n : float
        Certified bound at the fault-free vertex [-] (the robust gamma if robust).
    gamma_f : float
        Bound at the faulty vertex [-] (= gamma_n if robust).
    gamma_lower : float
        max of the optima of the necessary conditions (20) and (21): a lower
        bound on the BMI's gamma_n for this Lyapunov structure (nan if neither ended
        ``optimal``: an inaccurate optimum is no bound).
    gamma_lower_X, gamma_lower_Y : float
        The optima of (20) and (21) separately (the paper's step 1 for each init).
    two_step_gamma_n : float
        gamma_n after step 2, before any refinement.
    values : dict or None
        The final solution of (19) (keys as :class:`wtftc.lpv.synthesis.SynthesisResult`).
    steps : list of PFTCStep
        Every solve, in order.
    delta_nominal, delta_fault : float
        The fault-free and faulty Delta vertices (normalised units of the plant).
    """

    passive: PassiveSettings
    structure: LyapunovStructure
    settings: SynthesisSettings
    status: str
    gamma_n: float
    gamma_f: float
    gamma_lower: float
    gamma_lower_X: float
    gamma_lower_Y: float
    delta_nominal: float
    delta_fault: float
    values: dict[str, np.ndarray] | None
    steps: list[PFTCStep] = field(default_factory=list)
    two_step_gamma_n: float = float("nan")
    wall_time: float = 0.0
    message: str = ""
    gamma_lower_relaxation: float = float("nan")

    @property
    def ok(self) -> bool:
        """True when the final solve is ``optimal``, or ``optimal_inaccurate`` with a point feasible to
        half the margin (:func:`decisive`: the bound holds on feasibility). Anything else needs the
        independent check."""
        if self.values is None:
            return False
        if self.status == cp.OPTIMAL:
            return True
        return any(st.values is self.values and decisive(st) for st in self.steps)

    @property
    def has_solution(self) -> bool:
        """True when numbers exist."""
        return self.values is not None

    @property
    def reliable_gamma(self) -> ReliableGamma:
        """gamma(Delta) in the plant's normalised Delta units."""
        return ReliableGamma(self.delta_nominal, self.delta_fault, self.gamma_n, self.gamma_f)

    def gamma_at(self, delta: float | np.ndarray) -> float | np.ndarray:
        """Guaranteed bound at a frozen normalised Delta, affine between the vertices (module docstring)."""
        return self.reliable_gamma.gamma_at(delta)

    @property
    def solve_time(self) -> float:
        """Sum of the solver times of all steps [s]."""
        return float(sum(s.info.solve_time for s in self.steps if s.info is not None))

    @property
    def compile_time(self) -> float:
        """Sum of the cvxpy compile times of all steps [s]."""
        return float(sum(s.info.compile_time for s in self.steps if s.info is not None))

    @property
    def final_result(self) -> SynthesisResult | None:
        """The :class:`wtftc.lpv.synthesis.SynthesisResult` of the solve that produced ``values``."""
        return next((s.result for s in self.steps if s.values is not None and s.values is self.values), None)

    def summary(self) -> dict:
        """JSON-ready record of the procedure (stored in the cache file)."""
        return {
            "status": self.status, "message": self.message,
            "gamma_n": self.gamma_n, "gamma_f": self.gamma_f, "robust": self.passive.robust,
            "init": self.passive.init, "centre": self.passive.centre, "centre_slack": self.passive.centre_slack,
            "centre_bound": self.passive.centre_bound, "refine_iterations": self.passive.refine_iterations,
            "gamma_lower": self.gamma_lower, "gamma_lower_X": self.gamma_lower_X,
            "gamma_lower_Y": self.gamma_lower_Y, "gamma_lower_relaxation": self.gamma_lower_relaxation,
            "step1": self.passive.step1, "two_step_gamma_n": self.two_step_gamma_n,
            "method": self.passive.method, "retry": self.passive.retry,
            "steps": [{"kind": s.kind, "status": s.status, "gamma": s.gamma, "solver": s.info.solver if s.info else None,
                       "solve_time": s.info.solve_time if s.info else None,
                       "compile_time": s.info.compile_time if s.info else None,
                       "wall_time": s.info.wall_time if s.info else None,
                       "pole_region": s.info.pole_region if s.info else None} for s in self.steps],
            "wall_time": self.wall_time,
        }

    @property
    def refinement(self) -> list[tuple[str, str, float]]:
        """(kind, status, gamma_n) of every (19) solve: step 2 then the refinements (retries included)."""
        return [(s.kind, s.status, s.gamma) for s in self.steps if s.kind.startswith(("fixed", "sequential"))]


def _pair(values: dict[str, np.ndarray], name: str) -> tuple[np.ndarray, list[np.ndarray]]:
    return values[name + "0"], list(values[name])


def synthesize_pftc(
    plant: AffinePlant,
    structure: LyapunovStructure | None = None,
    settings: SynthesisSettings | None = None,
    passive: PassiveSettings | None = None,
    *,
    delta_nominal: float | None = None,
    progress=None,
) -> PFTCResult:
    """The PFTC design: two-step BMI procedure (paper Sec. III-C), optional refinement.

    1. Solve both necessary conditions, (20) and (21), minimising gamma_n: the
       larger optimum is a lower bound ``gamma_lower`` on the BMI.
    2. Take the matrix of the chosen one (``passive.init``): its gamma-optimal
       value (``centre=False``, the paper literally), or the centred one,
       the maximum-margin solution of the same condition at
       gamma_n = (1 + centre_slack)*gamma_lower (default; see the module docstring).
    3. Fix it and solve (19) (an SDP): gamma_n of the two-step method.
    4. Optionally alternate (refinement).

    Parameters
    ----------
    plant : AffinePlant
        Generalised plant with one unmeasured parameter (``A_delta``, ``delta_box``),
        e.g. from :func:`passive_plant`.
    structure, settings : optional
        Lyapunov structure (default X constant, Y affine) and SDP settings.
    passive : PassiveSettings
        gamma_f, initialisation, refinement, robust, centring.
    delta_nominal : float, optional
        The fault-free end of ``plant.delta_box`` (default: the end nearer 0;
        docs/design-notes.md section 5 puts the fault-free plant at Delta = 0).
    progress : callable, optional
        ``progress(step)`` with each :class:`PFTCStep` as it is solved (the CLI
        shows it; the library never prints).

    Returns
    -------
    PFTCResult
        Status is data: an infeasible step returns a result without ``values``
        and a ``message`` naming the step.
    """
    t0 = time.perf_counter()
    structure = structure or LyapunovStructure()
    settings = settings or SynthesisSettings()
    passive = passive or PassiveSettings()
    disk = disk_in_every_solve(settings)  # False: the descent runs without the pole disk, the last solve has it

    def start(s: SynthesisSettings) -> SynthesisSettings:
        """The robust start's solve settings: the gap tolerance passive.start_gap_tol (options given win)."""
        if passive.start_gap_tol is None:
            return s
        keys = ("tol_gap_abs", "tol_gap_rel") if s.name in ("clarabel", "ipm") else ("abstol", "reltol")
        return s.model_copy(update={"options": {**{k: passive.start_gap_tol for k in keys}, **s.options}})
    d_n, d_f = _nominal_fault_vertices(plant, delta_nominal)
    rule = _gamma_rule(d_n, d_f, passive)
    gf = (lambda g: g) if passive.robust else (lambda g: passive.gamma_f)
    steps: list[PFTCStep] = []
    lower: dict[str, float] = {}

    def done(status, gamma_n, values, two_step=float("nan"), msg=""):
        lows = [v for v in lower.values() if np.isfinite(v)]
        return PFTCResult(
            passive, structure, settings, status, gamma_n, gf(gamma_n), max(lows) if lows else float("nan"),
            lower.get("X", float("nan")), lower.get("Y", float("nan")), d_n, d_f, values, steps, two_step,
            time.perf_counter() - t0, msg, lower.get("relaxation", float("nan")),
        )

    first = passive.init
    eq = {"X": "(20)", "Y": "(21)"}
    retry = passive.retry

    preferred = [settings]  # a retry that worked starts the next solves (the same solver keeps working)

    def run(fn, start_only: bool = False, rename: tuple[str, str] | None = None) -> PFTCStep:
        attempts = with_retries(fn, preferred[0], retry, accept_inaccurate=start_only)
        if rename is not None:  # the robust start's steps carry their role in their kind
            for a in attempts:
                a.kind = a.kind.replace(rename[0], rename[1], 1)
        steps.extend(attempts)
        if progress is not None:
            for a in attempts:
                progress(a)
        chosen = pick(attempts)
        if chosen.has_solution and decisive(chosen) and "(retry: " in chosen.kind:
            tag = chosen.kind.split("(retry: ")[1].rstrip(")")
            preferred[0] = dict(retry_settings(preferred[0]))[tag]
        return chosen

    picked = None
    for which in (first, "Y" if first == "X" else "X"):
        st = solve_necessary(plant, structure, settings, which=which, gamma=rule)
        steps.append(st)
        lower[which] = st.gamma if st.status == cp.OPTIMAL else float("nan")
        if which == first:
            picked = st
    # sequential_start robust: straight to the robust two-step start below (the path the reliable start
    # takes when its step 2 fails), without the reliable relaxation and step 2
    direct_robust = passive.method == "sequential" and not passive.robust and passive.sequential_start == "robust"
    if direct_robust:
        pass
    elif passive.step1 == "relaxation":
        st = run(lambda s: solve_relaxation(plant, structure, s, gamma=rule, pole_region=disk), start_only=True)
        lower["relaxation"] = st.gamma if st.status == cp.OPTIMAL else float("nan")
        if not st.has_solution:
            return done(st.status, float("nan"), None, msg=f"step 1 relaxation returned {st.status}")
        picked = st
    elif not picked.has_solution:
        return done(picked.status, float("nan"), None, msg=f"step 1 {eq[first]} returned {picked.status}")
    if passive.centre and passive.step1 == "necessary" and not direct_robust:
        lows = [v for v in lower.values() if np.isfinite(v)] or [picked.gamma]  # optimal ones, else the picked
        g_c = (1.0 + passive.centre_slack) * max(lows)
        if not passive.robust and g_c >= passive.gamma_f:
            return done("infeasible", float("nan"), None, msg=(
                f"the necessary conditions need gamma_n >= {g_c / (1 + passive.centre_slack):.4g}, "
                f"not below gamma_f = {passive.gamma_f:g}: raise passive.gamma_f or change the weights"))
        centre_rule = (lambda dv, g: g_c) if passive.robust else (lambda dv, g: rule(dv, g_c))
        st = solve_necessary(plant, structure, settings, which=first, gamma=centre_rule,
                             centre_bound=passive.centre_bound)
        steps.append(st)
        if not st.has_solution:
            return done(st.status, float("nan"), None, msg=f"step 1 centring of {eq[first]} returned {st.status}")
        picked = st
    fixed = first
    more = passive.method != "two_step" and passive.refine_iterations > 0  # step 2 is then only a start
    step = None  # sequential_start robust: no reliable step 2
    if not direct_robust:
        value = _pair(picked.values, fixed)
        step = run(lambda s: solve_fixed(plant, structure, s, fixed=fixed, value=value, gamma=rule,
                                         pole_region=disk), start_only=more)
    phase_rule = rule
    robust_start = False
    if (step is None or not step.has_solution) and passive.method == "sequential" and not passive.robust:
        # no reliable start: the robust two-step, then robust convex-concave steps down to gamma <= gamma_f
        robust_start = True
        phase_rule = _gamma_rule(d_n, d_f, passive.model_copy(update={"robust": True}))
        rel = run(lambda s: solve_relaxation(plant, structure, start(s), gamma=phase_rule, pole_region=disk),
                  start_only=True,
                  rename=("relaxation", "relaxation-robust"))
        if rel.has_solution:
            value = _pair(rel.values, fixed)
            step = run(lambda s: solve_fixed(plant, structure, start(s), fixed=fixed, value=value,
                                             gamma=phase_rule, pole_region=disk),
                       start_only=True, rename=(f"fixed-{fixed}", f"fixed-{fixed}-robust"))
        else:
            return done(rel.status, float("nan"), None, msg=f"the robust start's relaxation returned {rel.status}")
    if not step.has_solution:
        return done(step.status, float("nan"), None, msg=f"step 2 ((19) with {fixed} fixed) returned {step.status}")
    best = step
    two_step = float("nan") if robust_start else step.gamma
    tau = passive.sequential_tau
    for _ in range(passive.refine_iterations):
        if robust_start and phase_rule is not rule and best.gamma <= passive.gamma_f:
            phase_rule = rule  # the robust point meets gamma_f at both ends: a reliable start
        if passive.method == "alternating":
            fixed = "Y" if fixed == "X" else "X"
            value = _pair(best.values, fixed)
            nxt = run(lambda s, f=fixed, v=value: solve_fixed(plant, structure, s, fixed=f, value=v, gamma=rule,
                                                               pole_region=disk))
        else:  # sequential; a failed step is retried with 10x tau, twice
            kind = "sequential" if phase_rule is rule else "sequential-robust"
            for _attempt in range(3):
                nxt = run(lambda s, p=best.values, t=tau, r=phase_rule, k=kind: solve_sequential(
                    plant, structure, start(s) if k == "sequential-robust" else s, point=p, gamma=r,
                    tau_scale=t, kind=k, pole_region=disk))
                if nxt.status == cp.OPTIMAL or (nxt.info is not None and nxt.info.certified_point):
                    break
                tau *= 10.0
        if not nxt.has_solution or not nxt.gamma < best.gamma:
            break
        improvement = (best.gamma - nxt.gamma) / best.gamma
        switching = phase_rule is not rule and nxt.gamma <= passive.gamma_f
        best = nxt
        if improvement < passive.refine_tol and not switching:
            break
    if phase_rule is not rule and best.gamma <= passive.gamma_f:
        phase_rule = rule  # the last robust step met gamma_f: a reliable design with gamma_n = its gamma
    if phase_rule is not rule:
        return done("infeasible", float("nan"), None, msg=(
            f"no reliable start at gamma_f = {passive.gamma_f:g}: step 2 failed and the robust descent "
            f"stopped at gamma = {best.gamma:.4g} > gamma_f after {passive.refine_iterations} solves; raise "
            "passive.gamma_f or passive.refine_iterations"))
    if settings.conditioning_resolve:
        # at the backed-off gamma, with the last fixed matrix fixed and then the other one (both LMIs):
        # each is kept only if cond(I - X*Y) drops. pole_region_solves final: the first without the disk,
        # the second with it, and that one is kept whenever it has a solution (the disk's only solve)
        order = (fixed, "Y" if fixed == "X" else "X")
        for which in order:
            last = which == order[-1]
            kw = {"fixed_X": _pair(best.values, "X")} if which == "X" else {"fixed_Y": _pair(best.values, "Y")}
            res = recondition(plant, structure, settings, best.result, gamma=rule, pole_region=disk or last,
                              require=last and not disk, **kw)
            info = res.solves[-1]
            used = res.conditioning_used and res.values is not best.values
            steps.append(PFTCStep(f"conditioning-{which}", info.status, res.gamma if used else float("nan"),
                                  info, res, res.values if used else None))
            if progress is not None:
                progress(steps[-1])
            if used:
                best = steps[-1]
            elif last and not disk:  # no design with the disk from this descent: the disk in every solve
                every = settings.model_copy(update={"pole_region_solves": "all"})
                again = synthesize_pftc(plant, structure, every, passive, delta_nominal=delta_nominal,
                                        progress=progress)
                return dataclasses.replace(again, settings=settings, steps=[*steps, *again.steps],
                                           wall_time=time.perf_counter() - t0)
    return done(best.status, best.gamma, best.values, two_step)


# --------------------------------------------------------------------------- gamma_f bracket


#: The verdicts of :func:`verdict`.
VERDICTS = ("certified", "infeasible", "inconclusive", "numerical")


def verdict(res: PFTCResult, gamma_f: float) -> str:
    """Classify one reliable design at ``gamma_f`` against the spec gamma(D_f) = gamma_f, gamma_n <= gamma_f.

    - ``certified``: the final solve is ``optimal`` (or its point is feasible to half the
      margin, :attr:`PFTCResult.ok`) and gamma_n <= gamma_f (the
      fault-free end at least as good as the faulty one, as in the paper);
    - ``infeasible``: proven: a lower bound on gamma_n (the convex relaxation, or
      a necessary condition (20)/(21), solved ``optimal``) is above gamma_f, or
      the relaxation has a certificate of infeasibility;
    - ``numerical``: the step that decides ended in a numerical failure after
      the retries (or only an inaccurate solution meets the spec);
    - ``inconclusive``: the method found no design meeting the spec but nothing
      proves there is none (e.g. step 2 infeasible for the step-1 matrix).
    """
    if res.ok and res.gamma_n <= gamma_f * (1.0 + 1e-9):
        return "certified"
    for st in res.steps:
        base = st.kind.split(" (retry")[0]
        if base in ("relaxation", "necessary-X", "necessary-Y"):
            if st.status == cp.INFEASIBLE and base == "relaxation":
                return "infeasible"
            if st.status == cp.OPTIMAL and st.gamma > gamma_f * (1.0 + 1e-6):
                return "infeasible"
    if res.values is not None and res.gamma_n <= gamma_f * (1.0 + 1e-9):
        return "numerical"  # meets the spec, but not with an optimal final solve
    if res.values is None and res.status not in DECISIVE:
        return "numerical"
    return "inconclusive"


@dataclass
class BracketPoint:
    """One gamma_f of :func:`bracket_gamma_f`: the design there and its :func:`verdict`."""

    gamma_f: float
    verdict: str
    gamma_n: float
    status: str
    gamma_lower: float
    steps: list[tuple[str, str, float]]
    wall_time: float
    method: str

    def row(self) -> dict:
        """A flat record for a table."""
        return {"gamma_f": self.gamma_f, "verdict": self.verdict, "gamma_n": self.gamma_n, "status": self.status,
                "gamma_lower_relaxation": self.gamma_lower, "method": self.method, "wall_time_s": self.wall_time,
                "steps": "; ".join(f"{k}: {s}" + (f" {g:.4g}" if np.isfinite(g) else "") for k, s, g in self.steps)}


@dataclass
class GammaFBracket:
    """The smallest certifiable gamma_f, bracketed (:func:`bracket_gamma_f`).

    ``robust_lower`` is the optimum of the robust convex relaxation (one gamma
    at both Delta vertices): a design meeting the spec at gamma_f is a robust
    design at gamma = gamma_f, so every gamma_f below ``robust_lower`` is
    proven infeasible (when its status is ``optimal``).
    """

    robust_lower: float
    robust_lower_status: str
    points: list[BracketPoint]
    wall_time: float = 0.0

    @property
    def smallest_certified(self) -> float:
        """Smallest gamma_f certified [-] (nan if none)."""
        c = [p.gamma_f for p in self.points if p.verdict == "certified"]
        return min(c) if c else float("nan")

    @property
    def largest_infeasible(self) -> float:
        """Largest gamma_f proven infeasible [-]: the robust relaxation's optimum (a supremum) or a point."""
        c = [p.gamma_f for p in self.points if p.verdict == "infeasible"]
        if self.robust_lower_status == cp.OPTIMAL:
            c.append(self.robust_lower)
        return max(c) if c else float("nan")


def bracket_gamma_f(
    plant: AffinePlant,
    structure: LyapunovStructure,
    settings: SynthesisSettings,
    passive: PassiveSettings,
    *,
    hi: float,
    tol: float = 0.02,
    max_points: int = 6,
    delta_nominal: float | None = None,
    progress=None,
) -> GammaFBracket:
    """Bisection on gamma_f between the proven-infeasible and the certified side.

    1. The robust relaxation: every gamma_f below its optimum is infeasible.
    2. The design at ``hi`` (must be certified to start), and one at 0.97 times
       the robust bound, which must come out infeasible (the check can fail).
    3. Bisection: the midpoint's :func:`verdict` moves the certified end down
       (certified) or the other end up (anything else); it stops when the ends
       are within ``tol`` (relative) or after ``max_points`` midpoints.

    Each design is :func:`synthesize_pftc` with ``passive`` at that gamma_f
    (its ``method``, its retries, and the settings' conditioning re-solve,
    whose status is then the final one: it often turns an ``optimal_inaccurate``
    step 2 into an ``optimal`` design at 1.03 times its gamma_n), plus the
    relaxation at that gamma_f (the lower bound of the verdict) when
    ``passive.step1`` does not already solve it. A point below the robust
    relaxation's optimum that is not certified is ``infeasible`` by that bound
    (a certified one there would contradict it, and shows as ``certified``).
    ``progress(point)`` is called after each.
    """
    t0 = time.perf_counter()
    tight = settings.model_copy(update={"conditioning_resolve": False})  # for the relaxations (bounds)
    d_n, d_f = _nominal_fault_vertices(plant, delta_nominal)
    robust = passive.model_copy(update={"robust": True})
    rob = pick(with_retries(lambda s: solve_relaxation(plant, structure, s, gamma=_gamma_rule(d_n, d_f, robust)),
                            tight, passive.retry, lower_bound=True), lower_bound=True)
    points: list[BracketPoint] = []

    def evaluate(g: float) -> BracketPoint:
        p = passive.model_copy(update={"gamma_f": float(g), "robust": False})
        res = synthesize_pftc(plant, structure, settings, p, delta_nominal=d_n)
        if p.step1 != "relaxation":  # the lower bound at this gamma_f, for the verdict
            rel = with_retries(lambda s: solve_relaxation(plant, structure, s, gamma=_gamma_rule(d_n, d_f, p)),
                               tight, p.retry, lower_bound=True)
            res.steps[:0] = rel
            low = pick(rel, lower_bound=True)
            res.gamma_lower_relaxation = low.gamma if low.status == cp.OPTIMAL else float("nan")
        v = verdict(res, g)
        if v != "certified" and rob.status == cp.OPTIMAL and g < rob.gamma:
            v = "infeasible"  # by the robust relaxation's bound (docstring)
        pt = BracketPoint(float(g), v, res.gamma_n, res.status, res.gamma_lower_relaxation,
                          [(s.kind, s.status, s.gamma) for s in res.steps], res.wall_time, p.method)
        points.append(pt)
        if progress is not None:
            progress(pt)
        return pt

    lo = rob.gamma if rob.status == cp.OPTIMAL else 0.0
    if rob.status == cp.OPTIMAL:
        evaluate(0.97 * rob.gamma)
    top = evaluate(hi)
    if top.verdict == "certified":
        for _ in range(max_points):
            if hi - lo <= tol * hi:
                break
            mid = 0.5 * (lo + hi)
            if evaluate(mid).verdict == "certified":
                hi = mid
            else:
                lo = mid
    return GammaFBracket(rob.gamma, rob.status, sorted(points, key=lambda q: q.gamma_f), time.perf_counter() - t0)
