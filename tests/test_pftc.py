"""PFTC synthesis (issue 6): two-step BMI procedure, reliable gamma, verification.

The fast tests use a small synthetic generalised plant built here: one measured
parameter theta (scheduling a drift and a gain, rate-bounded) and one
unmeasured Delta that slows an actuator pole, as the hydraulic fault does.
B2, C2, D12, D21 are constant and D22 = 0, as form (11) requires. The LMIs are
recomputed here in plain numpy (np.block, written independently of
``wtftc.lpv.synthesis``), and the H-infinity norm by a refined frequency sweep (the rigorous
Hamiltonian check is ``wtftc verify``).
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from wtftc.lpv.pftc import (
    PassiveSettings,
    ReliableGamma,
    lmi_20a,
    passive_plant,
    solve_fixed,
    solve_necessary,
    synthesize_pftc,
)
from wtftc.lpv.realize import controller_matrices
from wtftc.lpv.synthesis import (
    AffinePlant,
    LyapunovStructure,
    SynthesisSettings,
    lmi_19a,
    make_variables,
)

warnings.filterwarnings("ignore", message="Solution may be inaccurate")

STRUCT = LyapunovStructure()  # X constant, Y affine (the default)
SETTINGS = SynthesisSettings()
GAMMA_F = 3.0  # bound at the faulty vertex of the small plant (its robust PFTC gamma is ~2.2)


def small_plant(fault: float = 0.3) -> AffinePlant:
    """x1: plant, x2: actuator with bandwidth 2 - fault*Delta, x3: input lag (B2 constant)."""
    A0 = np.array([[-0.5, 1.0, 0.0], [0.0, -2.0, 2.0], [0.0, 0.0, -10.0]])
    A_th = np.array([[0.3, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    A_d = np.array([[0.0, 0.0, 0.0], [0.0, fault, -fault], [0.0, 0.0, 0.0]])
    B1 = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    B1_th = np.array([[0.2, 0.0], [0.0, 0.0], [0.0, 0.0]])
    B2 = np.array([[0.0], [0.0], [10.0]])
    C1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    D12 = np.array([[0.0], [0.3]])
    C2 = np.array([[1.0, 0.0, 0.0]])
    D21 = np.array([[0.0, 0.1]])
    return AffinePlant(
        A0, B1, B2, C1, C2, np.zeros((2, 2)), D12, D21,
        A_theta=(A_th,), B1_theta=(B1_th,), C1_theta=(np.zeros((2, 3)),), D11_theta=(np.zeros((2, 2)),),
        A_delta=(A_d,), theta_box=((-1.0, 1.0),), theta_rate=((-0.5, 0.5),), delta_box=((0.0, 1.0),),
    )


# ----------------------------------------------------------------------------- independent numpy LMIs


def _aff(v, key, theta):
    return v[key + "0"] + sum(t * c for t, c in zip(theta, v[key], strict=False))


def np_19a(plant, v, theta, theta_dot, delta, gamma):
    """(19a) in numpy from the paper's blocks."""
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta)
    A_lin = sum(d * Aj for d, Aj in zip(delta, plant.A_delta, strict=True))
    X, Y = _aff(v, "X", theta), _aff(v, "Y", theta)
    Xd = sum(t * c for t, c in zip(theta_dot, v["X"], strict=False))
    Yd = sum(t * c for t, c in zip(theta_dot, v["Y"], strict=False))
    Ah, Bh, Ch, Dh = (_aff(v, k, theta) for k in ("Ah", "Bh", "Ch", "Dh"))
    p11 = Xd + X @ A + Bh @ C2 + (X @ A + Bh @ C2).T
    p21 = Ah.T + Y @ A_lin.T @ X + A + B2 @ Dh @ C2
    p22 = -Yd + A @ Y + B2 @ Ch + (A @ Y + B2 @ Ch).T
    p31 = (X @ B1 + Bh @ D21).T
    p32 = (B1 + B2 @ Dh @ D21).T
    p41 = C1 + D12 @ Dh @ C2
    p42 = C1 @ Y + D12 @ Ch
    p43 = D11 + D12 @ Dh @ D21
    nw, nz = B1.shape[1], C1.shape[0]
    return np.block([
        [p11, p21.T, p31.T, p41.T],
        [p21, p22, p32.T, p42.T],
        [p31, p32, -gamma * np.eye(nw), p43.T],
        [p41, p42, p43, -gamma * np.eye(nz)],
    ])


def np_20a(plant, v, theta, theta_dot, delta, gamma):
    """(20a) in numpy."""
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta)
    X = _aff(v, "X", theta)
    Xd = sum(t * c for t, c in zip(theta_dot, v["X"], strict=False))
    Bh, Dh = _aff(v, "Bh", theta), _aff(v, "Dh", theta)
    p11 = Xd + X @ A + Bh @ C2 + (X @ A + Bh @ C2).T
    p31 = (X @ B1 + Bh @ D21).T
    p41 = C1 + D12 @ Dh @ C2
    p43 = D11 + D12 @ Dh @ D21
    nw, nz = B1.shape[1], C1.shape[0]
    return np.block([[p11, p31.T, p41.T], [p31, -gamma * np.eye(nw), p43.T], [p41, p43, -gamma * np.eye(nz)]])


def max_eig(M):
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())


def corners(plant):
    return list(itertools.product(*[sorted(b) for b in plant.theta_box])), list(
        itertools.product(*[sorted(b) for b in plant.theta_rate])
    )


def hinf_norm(A, B, C, D):
    """H-infinity norm of a stable system: dense frequency sweep, then a bounded refinement of each peak."""
    from scipy.optimize import minimize_scalar

    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    n = A.shape[0]

    def sv(logw):
        w = 10.0**logw
        return np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, compute_uv=False)[0]

    grid = np.linspace(-4, 4, 1601)
    vals = np.array([sv(x) for x in grid])
    best = max(vals.max(), np.linalg.svd(D, compute_uv=False)[0])
    for k in np.argsort(vals)[-3:]:
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        r = minimize_scalar(lambda x: -sv(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
        best = max(best, -r.fun)
    return best


def closed_loop(plant, values, theta, delta):
    """Lower LFT of the plant at (theta, Delta) with the controller realised at theta (Delta-free)."""
    A, B1, B2, C1, C2, D11, D12, D21 = plant.matrices(theta, delta)
    A_ctrl = plant.matrices(theta, (0.0,))[0]  # the controller knows A(theta) only
    Ac, Bc, Cc, Dc = controller_matrices(values, A_ctrl, B2, C2, theta)
    Acl = np.block([[A + B2 @ Dc @ C2, B2 @ Cc], [Bc @ C2, Ac]])
    Bcl = np.vstack([B1 + B2 @ Dc @ D21, Bc @ D21])
    Ccl = np.hstack([C1 + D12 @ Dc @ C2, D12 @ Cc])
    Dcl = D11 + D12 @ Dc @ D21
    return Acl, Bcl, Ccl, Dcl


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def plant():
    return small_plant()


@pytest.fixture(scope="module")
def design(plant):
    return synthesize_pftc(plant, STRUCT, SETTINGS, PassiveSettings(gamma_f=GAMMA_F))


# ----------------------------------------------------------------------------- tests


def test_lmi_20a_is_the_principal_submatrix_of_19a(plant):
    """(20a) = (19a) without its 2nd block row/column (projection lemma on A^), at random numbers."""
    rng = np.random.default_rng(0)
    n, nw, nz, ny, nu = plant.n, plant.nw, plant.nz, plant.ny, plant.nu

    def sym(k):
        M = rng.normal(size=(k, k))
        return M + M.T

    v = {"X0": sym(n), "X": np.zeros((1, n, n)), "Y0": sym(n), "Y": sym(n)[None], "Ah0": rng.normal(size=(n, n)),
         "Ah": rng.normal(size=(1, n, n)), "Bh0": rng.normal(size=(n, ny)), "Bh": rng.normal(size=(1, n, ny)),
         "Ch0": rng.normal(size=(nu, n)), "Ch": rng.normal(size=(1, nu, n)), "Dh0": rng.normal(size=(nu, ny)),
         "Dh": rng.normal(size=(1, nu, ny))}
    V = make_variables(plant, STRUCT, fixed_X=(v["X0"], list(v["X"])), fixed_Y=(v["Y0"], list(v["Y"])))
    # replace the free hats by numbers
    V.Ah0, V.Ah, V.Bh0, V.Bh = v["Ah0"], tuple(v["Ah"]), v["Bh0"], tuple(v["Bh"])
    V.Ch0, V.Ch, V.Dh0, V.Dh = v["Ch0"], tuple(v["Ch"]), v["Dh0"], tuple(v["Dh"])
    th, thd, d, g = (0.3,), (0.2,), (0.7,), 0.9
    F19 = np.asarray(lmi_19a(plant, V, th, thd, d, g).value)
    F20 = np.asarray(lmi_20a(plant, V, th, thd, d, g).value)
    keep = np.r_[0:n, 2 * n: 2 * n + nw + nz]
    np.testing.assert_allclose(F20, F19[np.ix_(keep, keep)], atol=1e-12)
    np.testing.assert_allclose(F19, np_19a(plant, v, th, thd, d, g), atol=1e-12)
    np.testing.assert_allclose(F20, np_20a(plant, v, th, thd, d, g), atol=1e-12)


def test_19a_is_affine_in_delta_and_gamma_jointly(plant):
    """The basis of gamma(Delta): with X, Y fixed, F((1-s)D_n + s*D_f, (1-s)g_n + s*g_f) is the same mix of F."""
    rng = np.random.default_rng(1)
    n = plant.n
    S = rng.normal(size=(n, n))
    v = {"X0": S @ S.T, "X": np.zeros((1, n, n)), "Y0": np.eye(n), "Y": 0.1 * np.eye(n)[None],
         "Ah0": rng.normal(size=(n, n)), "Ah": rng.normal(size=(1, n, n)), "Bh0": rng.normal(size=(n, 1)),
         "Bh": rng.normal(size=(1, n, 1)), "Ch0": rng.normal(size=(1, n)), "Ch": rng.normal(size=(1, 1, n)),
         "Dh0": rng.normal(size=(1, 1)), "Dh": rng.normal(size=(1, 1, 1))}
    Fn = np_19a(plant, v, (0.4,), (0.5,), (0.0,), 0.6)
    Ff = np_19a(plant, v, (0.4,), (0.5,), (1.0,), 1.0)
    for s in (0.25, 0.5, 0.9):
        Fs = np_19a(plant, v, (0.4,), (0.5,), (s,), (1 - s) * 0.6 + s * 1.0)
        np.testing.assert_allclose(Fs, (1 - s) * Fn + s * Ff, atol=1e-12)


def test_step1_necessary_condition_holds_at_every_vertex(plant):
    rule = lambda dv, g: g if dv[0] == 0.0 else GAMMA_F  # noqa: E731
    st = solve_necessary(plant, STRUCT, SETTINGS, which="X", gamma=rule)
    assert st.status == "optimal", st.status
    v = dict(st.values)
    assert np.linalg.eigvalsh(v["X0"]).min() > 0
    ths, rates = corners(plant)
    worst = max(
        max_eig(np_20a(plant, v, th, rd, (d,), st.gamma if d == 0.0 else GAMMA_F))
        for th in ths for rd in rates for d in (0.0, 1.0)
    )
    assert worst < 0.0, worst


def test_two_step_gives_feasible_19_at_every_vertex(plant, design):
    assert design.has_solution, design.message
    assert design.status in ("optimal", "optimal_inaccurate")
    assert design.gamma_lower <= design.gamma_n * (1 + 1e-6)
    v = design.values
    ths, rates = corners(plant)
    scale = max(1.0, np.abs(v["X0"]).max())
    for th in ths:
        X, Y = _aff(v, "X", th), _aff(v, "Y", th)
        assert np.linalg.eigvalsh(np.block([[X, np.eye(plant.n)], [np.eye(plant.n), Y]])).min() > 0  # (19b)
        for rd in rates:
            for d in (0.0, 1.0):
                F = np_19a(plant, v, th, rd, (d,), design.gamma_at(d))
                assert max_eig(F) < 1e-7 * scale, (th, rd, d, max_eig(F))


def test_gamma_n_is_tight_with_X_fixed(plant, design):
    X = (design.values["X0"], list(design.values["X"]))
    g = (1 - 1e-3) * design.gamma_n
    st = solve_fixed(plant, STRUCT, SynthesisSettings(conditioning_resolve=False), fixed="X", value=X,
                     gamma=lambda dv, _g: g if dv[0] == 0.0 else GAMMA_F)
    assert st.status not in ("optimal", "optimal_inaccurate"), (st.status, st.gamma)


def test_reliable_gamma_holds_on_a_grid(plant, design):
    """Frozen closed loop (Delta-free controller) on a theta x Delta grid: stable, norm <= gamma(Delta)."""
    for th in np.linspace(-1, 1, 5):
        for d in np.linspace(0, 1, 5):
            Acl, Bcl, Ccl, Dcl = closed_loop(plant, design.values, (th,), (d,))
            assert np.linalg.eigvals(Acl).real.max() < 0
            assert hinf_norm(Acl, Bcl, Ccl, Dcl) <= design.gamma_at(d) * (1 + 1e-6), (th, d)


def test_robust_variant_holds_one_gamma_over_the_fault_range(plant):
    rob = synthesize_pftc(plant, STRUCT, SETTINGS, PassiveSettings(robust=True))
    assert rob.has_solution, rob.message
    assert rob.gamma_f == rob.gamma_n == rob.gamma_at(0.0) == rob.gamma_at(1.0)
    for th in (-1.0, 1.0):
        for d in (0.0, 0.5, 1.0):
            Acl, Bcl, Ccl, Dcl = closed_loop(plant, rob.values, (th,), (d,))
            assert hinf_norm(Acl, Bcl, Ccl, Dcl) <= rob.gamma_n * (1 + 1e-6), (th, d)


def test_refinement_never_worsens_gamma(plant, design):
    # the conditioning re-solve (on by default) would back gamma_n off by 3 % after the refinement
    tight = SETTINGS.model_copy(update={"conditioning_resolve": False})
    ref = synthesize_pftc(plant, STRUCT, tight, PassiveSettings(gamma_f=GAMMA_F, method="alternating", refine_iterations=3))
    assert ref.has_solution
    assert ref.gamma_n <= ref.two_step_gamma_n * (1 + 1e-6)
    gammas = [g for _, _, g in ref.refinement if np.isfinite(g)]
    assert all(b <= a * (1 + 1e-6) or b == gammas[-1] for a, b in zip(gammas, gammas[1:], strict=False))


def test_passive_plant_maps_theta_f_to_delta():
    rng = np.random.default_rng(3)
    A0, A1, A2 = (rng.normal(size=(3, 3)) for _ in range(3))
    z31, z21 = np.zeros((3, 1)), np.zeros((2, 1))
    meas = AffinePlant(
        A0, z31, np.ones((3, 1)), np.zeros((2, 3)), np.ones((1, 3)), np.zeros((2, 1)), np.ones((2, 1)),
        np.ones((1, 1)), A_theta=(A1, A2), B1_theta=(z31, z31), C1_theta=(np.zeros((2, 3)),) * 2,
        D11_theta=(z21, z21), theta_box=((-1.0, 1.0), (-1.0, 1.0)), theta_rate=((-1.0, 1.0), (0.0, 0.0)),
    )
    pas = passive_plant(meas, 1)
    assert pas.n_theta == 1 and pas.n_delta == 1 and pas.delta_box == ((-1.0, 1.0),)
    for th in (-1.0, 0.3):
        for tf in (1.0, -1.0, 0.2):
            np.testing.assert_allclose(pas.A((th,), (tf,)), meas.A((th, tf)), atol=1e-12)
    with pytest.raises(ValueError, match="frozen"):
        passive_plant(meas, 0)


def test_reliable_gamma_formulas():
    rg = ReliableGamma(delta_nominal=123.43, delta_fault=32.83, gamma_n=0.5, gamma_f=1.0)
    assert rg.gamma_at(123.43) == pytest.approx(0.5)
    assert rg.gamma_at(32.83) == pytest.approx(1.0)
    assert rg.gamma_at((123.43 + 32.83) / 2) == pytest.approx(0.75)
    assert rg.paper_gamma_at(0.0) == pytest.approx(0.5) and rg.paper_gamma_at(1.0) == pytest.approx(1.0)
    assert rg.paper_gamma_at(0.5) == pytest.approx(2 * 0.5 * 1.0 / 1.5)  # harmonic mean
    with pytest.raises(ValueError, match="outside the designed fault range"):
        rg.gamma_at(200.0)


# The shipped pftc's bounds (gamma_lower <= gamma_n < gamma_f on the turbine model) are checked on the
# cached design in tests/test_pftc_paper_ratio.py::test_the_shipped_pftc_lies_between_its_bounds.


def test_relaxation_is_a_lower_bound_and_a_start_for_step_2(plant, design):
    """The relaxation (X*A^Delta*Y free) bounds the BMI from below, above (20)/(21); its Y starts step 2."""
    from wtftc.lpv.pftc import _gamma_rule, solve_relaxation

    rule = _gamma_rule(0.0, 1.0, PassiveSettings(gamma_f=GAMMA_F))
    rel = solve_relaxation(plant, STRUCT, SETTINGS, gamma=rule)
    assert rel.has_solution, rel.status
    assert max(design.gamma_lower_X, design.gamma_lower_Y) <= rel.gamma * (1 + 1e-4)
    assert rel.gamma <= design.gamma_n * (1 + 1e-4)  # a BMI solution is feasible for the relaxation
    # X, Y, B^, C^, D^ of the relaxation have no Delta part (only the measured theta's coefficients)
    assert rel.values["Y"].shape == (plant.n_theta, plant.n, plant.n)
    r = synthesize_pftc(plant, STRUCT, SETTINGS, PassiveSettings(gamma_f=GAMMA_F, init="Y", step1="relaxation"))
    assert r.has_solution, r.message
    assert r.gamma_lower_relaxation == pytest.approx(rel.gamma, rel=1e-3)
    assert r.gamma_lower <= r.gamma_n * (1 + 1e-6)
    ths, rates = corners(plant)
    v = r.values
    for th in ths:
        for rd in rates:
            for d in (0.0, 1.0):
                assert max_eig(np_19a(plant, v, th, rd, (d,), r.gamma_at(d))) < 1e-7 * max(1.0, np.abs(v["X0"]).max())


def test_pftc_spec_equals_aftc_spec():
    """Paper: the same performance specification for AFTC and PFTC (a direct comparison)."""
    from wtftc.config import load_controller

    a, p = load_controller("aftc"), load_controller("pftc")
    assert p.fault_tolerance == "passive" and a.fault_tolerance == "active"
    for key in ("weights", "scheduling", "model", "lyapunov", "solver", "scaling"):
        assert getattr(a, key) == getattr(p, key), key
    assert a.runtime.wind_source == p.runtime.wind_source


def _fastest_pole(plant, res):
    """max |s| of the closed loop over the theta and Delta corners [rad/s]."""
    pts = itertools.product(itertools.product(*[sorted(b) for b in plant.theta_box]),
                            itertools.product(*[sorted(b) for b in plant.delta_box]))
    return max(np.abs(np.linalg.eigvals(closed_loop(plant, res.values, th, dv)[0])).max() for th, dv in pts)


def test_final_pole_region_runs_the_descent_without_the_disk(plant):
    """solver.pole_region_solves: final. Only the last conditioning solve imposes the disk, and the design
    it returns has every closed-loop pole inside it at every (theta, Delta) corner (r = 15 rad/s; without
    any disk the fastest pole is at 325 rad/s).

    Clarabel, not the default ipm: which solve can take the disk depends on the step-1 point, and the
    centring problem's optimum is not unique. ipm's centre (objective -0.5300239 against Clarabel's
    -0.5300215) gives a fixed-X gamma of 2.7417 (Clarabel on ipm's problem data: 2.74173, the same), at
    which the disk's conditioning solve fails for both solvers, so the procedure takes the fallback that
    the next test pins; with Clarabel's centre the fixed-X gamma is 1.883 and the disk fits."""
    st = SynthesisSettings(name="clarabel", pole_radius_rad_s=15.0, pole_region_solves="final")
    res = synthesize_pftc(plant, STRUCT, st, PassiveSettings(gamma_f=GAMMA_F))
    assert res.status == "optimal"
    flags = [s.info.pole_region for s in res.steps]
    assert flags == [False] * (len(flags) - 1) + [True] and res.steps[-1].kind.startswith("conditioning")
    assert res.final_result is res.steps[-1].result
    assert _fastest_pole(plant, res) < 15.0


def test_final_pole_region_falls_back_to_the_disk_in_every_solve(plant):
    """r = 11 rad/s: the disk's solve at the backed-off gamma of the disk-free descent is infeasible, so the
    procedure is repeated with the disk in every solve; that design comes back, both attempts on record."""
    common = dict(pole_radius_rad_s=11.0)
    every = synthesize_pftc(plant, STRUCT, SynthesisSettings(**common), PassiveSettings(gamma_f=GAMMA_F))
    final = synthesize_pftc(plant, STRUCT, SynthesisSettings(**common, pole_region_solves="final"),
                            PassiveSettings(gamma_f=GAMMA_F))
    n = len(every.steps)
    assert len(final.steps) == 2 * n
    assert final.steps[n - 1].info.pole_region and final.steps[n - 1].values is None  # the failed disk solve
    assert [s.info.pole_region for s in final.steps[n:]] == [s.info.pole_region for s in every.steps]
    assert final.gamma_n == every.gamma_n and final.settings.pole_region_solves == "final"
    assert _fastest_pole(plant, final) < 11.0
