"""Settings of the LPV design, declared once: the config blocks of an LPV controller.

Each class is a block of ``configs/controllers/*.yaml`` (``weights``,
``scheduling``, ``model``, ``lyapunov``, ``solver``, ``scaling``, ``passive``).
:class:`wtftc.config.LPVControllerConfig` holds them, and the very same
objects reach the model (:func:`wtftc.lpv.model.build_lpv_model`), the
synthesis (:func:`wtftc.lpv.synthesis.synthesize`) and the PFTC procedure
(:func:`wtftc.lpv.pftc.synthesize_pftc`): there is no second copy to drift.
The run-time block (``runtime``) lives in :mod:`wtftc.config`, because the
fault-estimator settings belong to :mod:`wtftc.control`, above this layer.

Every field gives its symbol, unit and the source of its default; the table
in ``docs/config.md`` is generated from these descriptions
(:func:`wtftc.config.schema_rows`). ``tests/test_settings_reach_synthesis.py``
changes every key and checks that the built problem changes.

A model may list keys that were removed in ``removed_keys`` (key -> reason);
the config loader then names the reason instead of a look-alike key.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Sec. III, Fig. 4, (25)-(27).
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import BeforeValidator, Field, ValidationInfo, field_validator, model_validator

from wtftc.params import Frozen

__all__ = [
    "Pair",
    "LPVWeights",
    "LPVScheduling",
    "LPVModelSettings",
    "LPVLyapunov",
    "LPVSolver",
    "LPVScaling",
    "LPVPassive",
]


def _pair(v: Any) -> Any:
    """YAML gives lists; ranges are stored as tuples."""
    return tuple(v) if isinstance(v, list) else v


Pair = Annotated[tuple[float, float], BeforeValidator(_pair)]


class LPVWeights(Frozen):
    """Performance and noise weights, paper Fig. 4 and (25)-(27)."""

    removed_keys: ClassVar[dict[str, str]] = {
        "noise_T_g": "removed: T_g is constant at full load and is not a measurement of the LPV controller "
        "(y = omega_g, omega_r, beta; docs/lpv.md), so this weight never reached the model; delete the line",
    }

    k_S: float = Field(0.1, gt=0, description="W_S = k_S/(s + eps_S) gain [-] on omega_g,e; docs/design-notes.md section 3 trial value")
    eps_S: float = Field(0.01, gt=0, le=1.0, description="W_S pole eps_S [rad/s] (replaces the paper's integrator); docs/design-notes.md section 3")
    k_M: float = Field(0.5, gt=0, description="W_M = k_M s/(s/(10 omega_3p)+1) gain [-] on beta_ref; docs/design-notes.md section 3 trial value")
    omega_3p: float | None = Field(
        None, gt=0, description="3P frequency omega_3P [rad/s]; None: 3 * omega_r,nom from the turbine (paper (26))"
    )
    disturbance_gain_m_s: float = Field(1.0, gt=0, description="W_D static gain [m/s] on the wind disturbance; docs/design-notes.md section 4 trial")
    noise_omega_g: float = Field(0.5, gt=0, description="W_N on measured omega_g [rad/s]; docs/design-notes.md section 4 trial value")
    noise_omega_r: float = Field(0.025, gt=0, description="W_N on measured omega_r [rad/s]; our choice: sensor std, paper II-E")
    noise_beta_deg: float = Field(0.2, gt=0, description="W_N on measured pitch [deg]; our choice: sensor std, paper II-E")


class LPVScheduling(Frozen):
    """Scheduling-parameter box and rate box, paper Sec. III-A."""

    wind_range_m_s: Pair = Field((18.0, 25.0), description="theta_op = v range [m/s], paper IV (full load)")
    wind_rate_m_s2: Pair = Field((-2.0, 2.0), description="dv/dt bounds [m/s^2]; docs/design-notes.md section 2")
    fault_range: Pair = Field(
        (5.73**2, 11.11**2), description="theta_f = omega_n^2 range [rad^2/s^2], paper II-F (omega_n,ha^2, omega_n,0^2)"
    )
    fault_rate: Pair = Field(
        (0.0, 0.0), description="d theta_f/dt bounds [rad^2/s^3]; paper: 0 (slow fault); must be 0 for the PFTC"
    )

    @model_validator(mode="after")
    def _check(self) -> LPVScheduling:
        problems = []
        for key in ("wind_range_m_s", "fault_range"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                problems.append(f"{key} must be increasing (got [{lo}, {hi}])")
        for key in ("wind_rate_m_s2", "fault_rate"):
            lo, hi = getattr(self, key)
            if not lo <= 0.0 <= hi:
                problems.append(f"{key} must contain 0 (got [{lo}, {hi}]; expected lower <= 0 <= upper)")
        if problems:
            raise ValueError("; ".join(problems))
        return self


class LPVModelSettings(Frozen):
    """What the design model contains beyond the paper's (Sec. II), docs/lpv.md "Design model"."""

    tower: Literal["turbine", "rigid"] = Field(
        "turbine",
        description="turbine: the turbine's first fore-aft tower mode (x_t, x_t') with the thrust's "
        "linearisation, when the turbine has one (tower.enabled; our plant has it, issue 11); rigid: no "
        "tower mode, the paper's model (Sec. II); docs/lpv.md \"Design model\"",
    )


class LPVLyapunov(Frozen):
    """Parameter dependence of the Lyapunov matrices X(theta), Y(theta), paper Theorem 2 and Sec. III-E."""

    X: Literal["constant", "affine"] = Field("constant", description="X(theta); paper: constant works best")
    Y: Literal["constant", "affine"] = Field("affine", description="Y(theta); paper: affine")

    @property
    def label(self) -> str:
        """Short label, e.g. ``X const / Y affine``."""
        short = {"constant": "const", "affine": "affine"}
        return f"X {short[self.X]} / Y {short[self.Y]}"


#: The options of wtftc's interior-point method (``solver.name: ipm``, :mod:`wtftc.lpv.ipm`) and
#: their defaults: Clarabel's where Clarabel has the same option.
IPM_DEFAULTS: dict[str, float | int] = {
    "tol_feas": 1e-8,  # relative primal and dual residual [-]
    "tol_gap_abs": 1e-8,  # absolute duality gap [objective unit]
    "tol_gap_rel": 1e-8,  # relative duality gap [-]
    "tol_infeas": 1e-8,  # primal infeasibility certificate: |A'z| <= tol_infeas*|b'z| [-]
    "reduced_tol_feas": 1e-4,  # 'AlmostSolved' (optimal_inaccurate) [-]
    "reduced_tol_gap_abs": 5e-5,
    "reduced_tol_gap_rel": 5e-5,
    "max_iter": 100,  # iterations [-]
    "step_fraction": 0.99,  # of the step to the cone's boundary [-]
    "refine_steps": 3,  # conjugate-gradient (or refinement) steps on each Newton solve [-]
    "stall_iterations": 8,  # stop when neither the residuals nor the gap has halved in this many [-]
    "second_run": True,  # run once more with s, z carried by their steps when the first run does not solve
}


class LPVSolver(Frozen):
    """Numerical settings of the SDP (cvxpy), :mod:`wtftc.lpv.synthesis`.

    SCS is not offered: it returned gamma below the optimum with the LMIs
    violated in trials, so it is not fit for certificates. For Clarabel,
    ``equilibrate_enable=False`` is the default (docs/design-notes.md section 4: the default
    equilibration fails on this plant); ``options`` may override it.
    """

    name: Literal["ipm", "clarabel", "cvxopt"] = Field(
        "ipm", description="SDP solver: 'ipm', wtftc's own interior-point method (wtftc.lpv.ipm; Clarabel "
        "re-solves a solve it ends without a feasible point), or cvxpy's Clarabel or CVXOPT; docs/lpv.md, Solver")
    options: dict[str, Any] = Field(default_factory=dict, description="passed to the solver as keyword arguments")
    norm_bound: float = Field(1e6, gt=0, description="R in X <= R*I, Y <= R*I [-] (scaled); docs/design-notes.md section 4")
    margin: float = Field(
        1e-6, ge=0, le=1.0,
        description="m in the strict LMIs (19a) <= -m*I, (19b) >= m*I [-] (scaled); our choice",
    )
    multiconvexity: Literal["relaxed", "strict", "none"] = Field(
        "relaxed",
        description="how (19c) covers the box between the vertices: 'relaxed' (M_i >= 0 slack, Apkarian-Adams "
        "1998), 'strict' (paper (19c)), 'none' (vertices only; only verify's grid checks between them); docs/lpv.md",
    )
    conditioning_resolve: bool = Field(
        True, description="after the gamma-optimal solve, re-solve at the backed-off gamma for a better "
        "conditioned I - X*Y (maximise t in [[X, t*I], [t*I, Y]] >= 0); docs/lpv.md, Implementability",
    )
    conditioning_slack: float = Field(
        0.03, gt=0, le=1.0,
        description="delta: the re-solve fixes gamma = (1 + delta)*gamma_opt (the back-off) [-]; our choice",
    )
    conditioning_norm_bound: float = Field(
        1e3, gt=0, le=1e8,
        description="R_c in X, Y <= R_c*I during the re-solve [-] (scaled); our choice",
    )
    conditioning_trace_weight: float = Field(
        1e-4, ge=0, le=10.0,
        description="c in the re-solve's objective t - c*(tr X0 + tr Y0)/n [-]: keeps X, Y from growing to R_c "
        "for a little more t; our choice",
    )
    pole_radius_rad_s: float | None = Field(
        None, gt=0, le=1e6,
        description="closed-loop poles in the disk |s + q| < r of this radius r [rad/s] at every frozen "
        "parameter (Chilali & Gahinet 1996); null: no pole region; docs/lpv.md, Implementability",
    )
    pole_centre_rad_s: float = Field(
        0.0, ge=0, le=1e6, description="q [rad/s]: the pole disk's centre is at s = -q; our choice: 0",
    )
    pole_region_solves: Literal["all", "final"] = Field(
        "all",
        description="which solves impose the pole disk: 'all', or 'final': only the solve whose matrices are "
        "returned (the conditioning re-solve; the PFTC's last one), while the gamma-minimising solves run "
        "without it; needs conditioning_resolve (else it acts as 'all'); docs/lpv.md, Implementability",
    )

    @field_validator("options")
    @classmethod
    def _check_ipm_options(cls, options: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        if info.data.get("name") == "ipm":
            unknown = sorted(set(options) - set(IPM_DEFAULTS))
            if unknown:
                raise ValueError(f"{', '.join(map(repr, unknown))} not an option of solver ipm; "
                                 f"expected one of: {', '.join(sorted(IPM_DEFAULTS))}")
        return options


class LPVScaling(Frozen):
    """Per-unit state scaling before synthesis (typical deviations), docs/design-notes.md section 4."""

    omega_r: float = Field(0.01, gt=0, description="rotor speed scale [rad/s]")
    omega_g: float = Field(1.0, gt=0, description="generator speed scale [rad/s]")
    theta_delta: float = Field(4e-5, gt=0, description="drive-train torsion scale [rad]")
    beta_deg: float = Field(1.0, gt=0, description="pitch scale [deg] (also of the input lag state u_d and of x_M)")
    beta_dot_deg_s: float = Field(5.0, gt=0, description="pitch rate scale [deg/s]")
    weight_states: float = Field(1.0, gt=0, description="scale of the weight-filter states x_D, x_S [-]")
    tower_x_m: float = Field(0.05, gt=0, description="tower-top displacement scale [m] (model.tower: turbine)")
    tower_v_m_s: float = Field(0.1, gt=0, description="tower-top velocity scale [m/s] (model.tower: turbine)")


class LPVPassive(Frozen):
    """PFTC (reliable control) settings, paper Sec. III-C/D; :mod:`wtftc.lpv.pftc`. Used by the PFTC only."""

    gamma_f: float = Field(
        1.0, gt=0, description="performance bound at the faulty vertex [-], paper: 1; ignored when robust"
    )
    init: Literal["X", "Y"] = Field(
        "X", description="which Lyapunov matrix the two-step method fixes first: (20) for X (paper) or (21) for Y"
    )
    method: Literal["two_step", "alternating", "sequential"] = Field(
        "two_step", description="BMI method after the two steps: two_step (paper, no more solves), alternating "
        "(fix Y, fix X, ...) or sequential (convex-concave steps on X*A^Delta*Y, each certified); docs/pftc.md"
    )
    refine_iterations: int = Field(
        0, ge=0, le=100, description="solves after step 2 (alternating or sequential); must be 0 with two_step"
    )
    sequential_tau: float = Field(
        1e-3, gt=0, le=1e3, description="method sequential: Young's weight tau relative to ||A^Delta||_2 [-]; "
        "small lets X move and holds Y near the point; a step that fails is retried with 10x, twice (docs/pftc.md)"
    )
    sequential_start: Literal["reliable", "robust"] = Field(
        "reliable", description="method sequential: start from the reliable two-step design, and from the robust "
        "one only if its step 2 has no solution (reliable), or from the robust one directly (robust: the same "
        "path whenever the reliable step 2 fails, without its two solves); docs/pftc.md"
    )
    start_gap_tol: float | None = Field(
        None, gt=0, le=0.1, description="duality-gap tolerance (absolute and relative) of the robust start's "
        "solves (sequential_start: robust), which only give the reliable descent its start [-]; null: the "
        "solver's own (1e-6); feasibility keeps its 1e-8; docs/pftc.md"
    )
    retry: bool = Field(
        True, description="retry a step that ends in a numerical failure with the other solver, then with "
        "Clarabel's equilibration (rescaled data), before its status counts"
    )
    robust: bool = Field(False, description="design for the fault as unmeasured Delta over the whole range (one gamma)")
    step1: Literal["necessary", "relaxation"] = Field(
        "necessary", description="step-1 matrix from the necessary condition (20)/(21) (paper) or the convex "
        "relaxation of (19) (X*A^Delta*Y free); docs/pftc.md"
    )
    centre: bool = Field(True, description="step1 necessary: take the max-margin point of (20)/(21) at "
                         "(1 + centre_slack)*gamma_lower instead of the gamma-optimal one; false: paper literally")
    centre_slack: float = Field(0.3, gt=0, le=10, description="kappa in (1 + kappa)*gamma_lower for centring [-]")
    centre_bound: float = Field(1e3, gt=0, le=1e8, description="R_c in t*I <= X <= R_c*I during centring [-] (scaled)")
    refine_tol: float = Field(1e-3, gt=0, lt=1, description="stop refining when gamma_n improves by less than this [-]")

    @model_validator(mode="after")
    def _check(self) -> LPVPassive:
        if self.method == "two_step" and self.refine_iterations > 0:
            raise ValueError(
                f"refine_iterations = {self.refine_iterations} needs method: alternating or sequential "
                "(two_step solves step 2 only); allowed methods: two_step, alternating, sequential"
            )
        if self.method != "two_step" and self.refine_iterations == 0:
            raise ValueError(f"method: {self.method} needs refine_iterations >= 1 (the number of solves after step 2)")
        if self.sequential_start == "robust" and self.method != "sequential":
            raise ValueError(f"sequential_start: robust needs method: sequential (got method: {self.method}); "
                             "allowed sequential_start values: reliable, robust")
        return self
