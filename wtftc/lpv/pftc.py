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

Refinement (``refine_iterations > 0``): fix Y from the last solution and solve
(19) for X and the rest; fix the new X, solve for Y and the rest; and so on.
The previous solution is feasible for the next problem, so gamma_n is
non-increasing (up to solver tolerance); it stops when the relative
improvement is below ``refine_tol`` or after ``refine_iterations`` solves.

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

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np

from wtftc.lpv.settings import LPVPassive
from wtftc.lpv.synthesis import (
    AffinePlant,
    LyapunovStructure,
    SolveInfo,
    SynthesisResult,
    SynthesisSettings,
    SynthesisVariables,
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
]

Init = Literal["X", "Y"]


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
        delta_nominal = lo if abs(lo) < abs(hi) else hi  # the end nearer Delta = 0 (NOTES 5)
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
    if info.status not in ("optimal", "optimal_inaccurate"):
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
) -> PFTCStep:
    """Convex relaxation of the PFTC's (19): X*A^Delta*Y replaced by a free matrix H.

    Every solution of the BMI gives a solution of the relaxation (H = X*A^Delta*Y),
    so its optimum is a lower bound on the BMI's gamma_n (same Lyapunov
    structure), and it contains (20) and (21) as principal sub-matrices, so the
    bound is at least max(gamma_lower_X, gamma_lower_Y). Its X and Y are
    Delta-independent and come with Delta-independent B^, C^, D^: a start for
    step 2 that is compatible with a Delta-independent controller. Never raises.
    """
    from wtftc.lpv.synthesis import _values, build_problem

    built = build_problem(plant, structure, settings, gamma=gamma, relax_delta=True)
    info = solve_problem(built, settings)
    if info.status not in ("optimal", "optimal_inaccurate"):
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
) -> PFTCStep:
    """Solve (19a)-(19c) with X (``fixed="X"``) or Y fixed to ``value = (P0, [P_i])``: an LMI problem.

    The conditioning re-solve of :func:`wtftc.lpv.synthesis.synthesize` is
    switched off here: it trades up to ``conditioning_slack`` of gamma for a
    better cond(I - X*Y), and the PFTC reports a *tight* gamma_n (the one
    certified by the returned matrices). cond(I - X*Y) is still recorded.
    """
    kw = {"fixed_X": value} if fixed == "X" else {"fixed_Y": value}
    settings = settings.model_copy(update={"conditioning_resolve": False})
    res = synthesize(plant, structure, settings, gamma=gamma, **kw)
    return PFTCStep(
        f"fixed-{fixed}", res.status, res.gamma, res.solves[0] if res.solves else None, res, res.values
    )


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
        bound on the BMI's gamma_n for this Lyapunov structure (nan if both failed).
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
        """True when the final solve is ``optimal`` (``optimal_inaccurate`` needs the independent check)."""
        return self.status == "optimal" and self.values is not None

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
            "gamma_n": self.gamma_n, "gamma_f": self.gamma_f, "robust": self.passive.robust,
            "init": self.passive.init, "centre": self.passive.centre, "centre_slack": self.passive.centre_slack,
            "centre_bound": self.passive.centre_bound, "refine_iterations": self.passive.refine_iterations,
            "gamma_lower": self.gamma_lower, "gamma_lower_X": self.gamma_lower_X,
            "gamma_lower_Y": self.gamma_lower_Y, "gamma_lower_relaxation": self.gamma_lower_relaxation,
            "step1": self.passive.step1, "two_step_gamma_n": self.two_step_gamma_n,
            "steps": [{"kind": s.kind, "status": s.status, "gamma": s.gamma,
                       "solve_time": s.info.solve_time if s.info else None,
                       "compile_time": s.info.compile_time if s.info else None,
                       "wall_time": s.info.wall_time if s.info else None} for s in self.steps],
            "wall_time": self.wall_time,
        }

    @property
    def refinement(self) -> list[tuple[str, str, float]]:
        """(kind, status, gamma_n) of every (19) solve: step 2 then the refinements."""
        return [(s.kind, s.status, s.gamma) for s in self.steps if s.kind.startswith("fixed")]


def _pair(values: dict[str, np.ndarray], name: str) -> tuple[np.ndarray, list[np.ndarray]]:
    return values[name + "0"], list(values[name])


def synthesize_pftc(
    plant: AffinePlant,
    structure: LyapunovStructure | None = None,
    settings: SynthesisSettings | None = None,
    passive: PassiveSettings | None = None,
    *,
    delta_nominal: float | None = None,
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
        NOTES 5 puts the fault-free plant at Delta = 0).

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
    picked = None
    for which in (first, "Y" if first == "X" else "X"):
        st = solve_necessary(plant, structure, settings, which=which, gamma=rule)
        steps.append(st)
        lower[which] = st.gamma if st.has_solution else float("nan")
        if which == first:
            picked = st
    if passive.step1 == "relaxation":
        st = solve_relaxation(plant, structure, settings, gamma=rule)
        steps.append(st)
        lower["relaxation"] = st.gamma if st.has_solution else float("nan")
        if not st.has_solution:
            return done(st.status, float("nan"), None, msg=f"step 1 relaxation returned {st.status}")
        picked = st
    elif not picked.has_solution:
        return done(picked.status, float("nan"), None, msg=f"step 1 {eq[first]} returned {picked.status}")
    if passive.centre and passive.step1 == "necessary":
        g_c = (1.0 + passive.centre_slack) * max(v for v in lower.values() if np.isfinite(v))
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
    step = solve_fixed(plant, structure, settings, fixed=fixed, value=_pair(picked.values, fixed), gamma=rule)
    steps.append(step)
    if not step.has_solution:
        return done(step.status, float("nan"), None, msg=f"step 2 ((19) with {fixed} fixed) returned {step.status}")
    best = step
    two_step = step.gamma
    for _ in range(passive.refine_iterations):
        fixed = "Y" if fixed == "X" else "X"
        nxt = solve_fixed(plant, structure, settings, fixed=fixed, value=_pair(best.values, fixed), gamma=rule)
        steps.append(nxt)
        if not nxt.has_solution or not nxt.gamma < best.gamma:
            break
        improvement = (best.gamma - nxt.gamma) / best.gamma
        best = nxt
        if improvement < passive.refine_tol:
            break
    if settings.conditioning_resolve:
        # at the backed-off gamma, with the step-2 matrix fixed and then the other one (both LMIs): the
        # first moves the free matrix, the second the one step 1 chose; each is kept only if cond(I - X*Y) drops
        for which in (fixed, "Y" if fixed == "X" else "X"):
            kw = {"fixed_X": _pair(best.values, "X")} if which == "X" else {"fixed_Y": _pair(best.values, "Y")}
            res = recondition(plant, structure, settings, best.result, gamma=rule, **kw)
            info = res.solves[-1]
            used = res.conditioning_used and res.values is not best.values
            steps.append(PFTCStep(f"conditioning-{which}", info.status, res.gamma if used else float("nan"),
                                  info, res, res.values if used else None))
            if used:
                best = steps[-1]
    return done(best.status, best.gamma, best.values, two_step)
