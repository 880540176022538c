"""The compiled run-time realisation against the numpy one (issue 13: one (24), twins pinned).

:func:`wtftc.control.lpv_runtime.controller_at` re-implements (22)-(24) in
numba for the 100 Hz loop and :func:`wtftc.control.lpv_runtime.discretize_nb`
the Tustin and ZOH discretisations; the reference is
:func:`wtftc.lpv.realize.controller_matrices` and
:func:`wtftc.lpv.realize.discretize` (scipy's expm for the ZOH). The run-time
Tustin step of issue 17 (one solve with S(theta) = M' - (h/2)P(theta),
:func:`wtftc.control.lpv_runtime.tustin_at`) is pinned to the same
reference, and a whole ``lpv_step`` to the kept explicit step; so is the
ZOH step as the action of the exponential (issue 17, ``_zoh_update``). A random
solution of the AFTC's shape (X constant, everything else affine in two
normalised parameters) packed by :func:`wtftc.control.lpv_runtime.lpv_params`
must give the same controller at every point, to 1e-10 relative.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from wtftc.control.interface import (
    N_U,
    N_Y,
    Y_BETA1,
    Y_BETA2,
    Y_BETA3,
    Y_OMEGA_G,
    Y_OMEGA_R,
    Y_THETA_F_TRUE,
    Y_TS,
    Y_V_TRUE,
)
from wtftc.control.lpv_runtime import (
    H_DISCRETIZATION,
    H_EXPLICIT,
    H_SCRATCH,
    H_ZOH_SCALE,
    N_S_EXTRA,
    S_LATCH,
    S_V_OFF,
    ZOH_SUBSTEP_NORM,
    _lu_factor_flat,
    _lu_solve,
    controller_at,
    discretize_nb,
    lpv_params,
    lpv_step,
    scratch_len,
    tustin_at,
    tustin_matrices,
)
from wtftc.lpv.realize import controller_matrices, discretize
from wtftc.params import PitchSystem

N, NY = 5, 3
BETA_LIMITS = (PitchSystem().min_angle, PitchSystem().max_angle)


def _random_controller(seed: int = 7):
    rng = np.random.default_rng(seed)

    def sym(scale):
        m = rng.standard_normal((N, N)) * scale
        return m @ m.T + np.eye(N)

    sol = {
        "X0": sym(0.3), "X": np.zeros((2, N, N)),
        "Y0": 0.1 * sym(0.3), "Y": 0.01 * rng.standard_normal((2, N, N)),
        "Ah0": rng.standard_normal((N, N)), "Ah": 0.1 * rng.standard_normal((2, N, N)),
        "Bh0": rng.standard_normal((N, NY)), "Bh": 0.1 * rng.standard_normal((2, N, NY)),
        "Ch0": rng.standard_normal((1, N)), "Ch": 0.1 * rng.standard_normal((2, 1, N)),
        "Dh0": rng.standard_normal((1, NY)), "Dh": 0.1 * rng.standard_normal((2, 1, NY)),
    }
    plant = types.SimpleNamespace(
        n=N, n_theta=2, n_delta=0, ny=NY, nu=1,
        A0=-np.eye(N) + 0.1 * rng.standard_normal((N, N)), A_theta=tuple(0.1 * rng.standard_normal((2, N, N))),
        B2=rng.standard_normal((N, 1)), C2=rng.standard_normal((NY, N)),
    )
    par = [types.SimpleNamespace(range=(18.0, 25.0)), types.SimpleNamespace(range=(30.0, 125.0))]
    traj = {"v": np.linspace(18.0, 25.0, 8), "beta": np.linspace(0.1, 0.4, 8), "omega_g_nom": 162.0,
            "omega_r_nom": 1.7, "T_g": 3e4}
    return types.SimpleNamespace(name="random", solution=sol, plant=plant, parameters=par, trajectory=traj,
                                 scaling={"T_y": np.ones(NY), "T_u": np.ones(1)})


def _numpy_controller(ctrl, t0, t1):
    pl = ctrl.plant
    A = pl.A0 + t0 * pl.A_theta[0] + t1 * pl.A_theta[1]
    return controller_matrices(ctrl.solution, A, pl.B2, pl.C2, [t0, t1])


@pytest.mark.parametrize("theta", [(-1.0, -1.0), (1.0, -1.0), (0.3, 0.7), (0.0, 0.0)])
def test_compiled_realisation_24_matches_realize(theta):
    ctrl = _random_controller()
    params, n = lpv_params(ctrl, beta_limits=BETA_LIMITS)
    assert n == N
    got = controller_at(params, *theta)
    want = _numpy_controller(ctrl, *theta)
    for g, w, name in zip(got, want, ("Ac", "Bc", "Cc", "Dc"), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10 * np.abs(w).max(), err_msg=name)


@pytest.mark.parametrize("method, code", [("tustin", 0), ("zoh", 1)])
def test_compiled_discretisation_matches_realize(method, code):
    ctrl = _random_controller()
    Ac, Bc, Cc, Dc = _numpy_controller(ctrl, 0.3, -0.4)
    h = 0.01
    got = discretize_nb(Ac, Bc, Cc, Dc, h, code)
    want = discretize(Ac, Bc, Cc, Dc, h, method)
    for g, w, name in zip(got, want, ("Ad", "Bd", "Cd", "Dd"), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12 * np.abs(w).max(), err_msg=name)


def test_the_pin_fails_when_the_twins_differ():
    ctrl = _random_controller()
    params, _ = lpv_params(ctrl, beta_limits=BETA_LIMITS)
    got = controller_at(params, 0.3, 0.7)[0]
    want = _numpy_controller(ctrl, 0.3, 0.69)[0]  # a slightly different theta_f
    assert not np.allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


@pytest.mark.parametrize("theta", [(-1.0, -1.0), (1.0, 1.0), (0.3, -0.7)])
def test_tustin_s_form_matches_the_explicit_realisation(theta):
    """Issue 17: A_d = 2 M' S^-1 - I, B_d = h M' S^-1 B_c, C_d = Q S^-1, D_d = D_c + (h/2) Q S^-1 B_c with
    S = M' - (h/2) P(theta) from precomputed quadratic coefficients equal (24) + Tustin."""
    ctrl = _random_controller()
    params, _ = lpv_params(ctrl, beta_limits=BETA_LIMITS)
    h = 0.01
    want = discretize(*_numpy_controller(ctrl, *theta), h, "tustin")
    got = tustin_matrices(*tustin_at(params, *theta, h), h)
    for g, w, name in zip(got, want, ("Ad", "Bd", "Cd", "Dd"), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10 * np.abs(w).max(), err_msg=name)


@pytest.mark.parametrize("n", [1, 9, 11])
def test_the_kernels_lu_is_lapacks_partial_pivoting(n):
    """Issue 17: the in-place LU of the LPV step (unsigned loop indices) picks LAPACK's pivots
    (scipy.linalg.lu_factor, first largest |entry| of the column) and solves like numpy; the
    matrix's first diagonal entry is zero, so the first step must swap rows."""
    import scipy.linalg

    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n))
    if n > 1:
        A[0, 0] = 0.0
        A[n - 1, 0] = 10.0  # the first pivot comes from the last row
    off = 3  # the block sits inside a larger work array, as in the state's work area
    w = np.full(off + n * n + n + 2, np.nan)
    w[off : off + n * n] = A.ravel()
    o_piv = off + n * n
    _lu_factor_flat(w, off, n, o_piv)
    lu_ref, piv_ref = scipy.linalg.lu_factor(A)
    np.testing.assert_array_equal(w[o_piv : o_piv + n].astype(int), piv_ref)
    np.testing.assert_allclose(w[off : off + n * n].reshape(n, n), lu_ref, rtol=1e-12, atol=1e-12)
    assert np.isnan(w[:off]).all() and np.isnan(w[o_piv + n :]).all()  # nothing outside the block written
    b = rng.standard_normal(n)
    x = b.copy()
    _lu_solve(w[off : off + n * n].reshape(n, n), w[o_piv : o_piv + n], x)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-11, atol=1e-12)


def _step(params, ys_omega_g, explicit, scale=1.0, scratch=False, h=0.01):
    p = params.copy()
    p[H_EXPLICIT] = 1.0 if explicit else 0.0
    n = int(p[0])
    state = np.zeros(n + N_S_EXTRA + (scratch_len(n) if scratch else 0))
    if scratch:  # the work area at the end of the state, as the factory packs it (issue 17)
        p[H_SCRATCH] = n + N_S_EXTRA
        state[n + N_S_EXTRA :] = np.nan  # stale contents must never be read
    state[:n] = scale * np.linspace(-0.2, 0.3, n)
    state[n + S_V_OFF] = 21.0
    y = np.zeros(N_Y)
    y[Y_OMEGA_G] = ys_omega_g
    y[Y_OMEGA_R] = 1.7
    y[Y_BETA1] = y[Y_BETA2] = y[Y_BETA3] = 0.2
    y[Y_V_TRUE] = 21.0
    y[Y_THETA_F_TRUE] = 80.0
    y[Y_TS] = h
    u = np.zeros(N_U)
    lpv_step(0.0, y, state, p, u)
    return u, state


@pytest.mark.parametrize("omega_g, scale, branch", [
    (162.3, 1.0, "free"), (175.0, 1.0, "clipped at beta_min: conditional update"),
    (150.0, 1.0, "clipped at beta_max: conditional update"), (161.9, -3.0, "partial-load latch: tracking state"),
])
def test_the_one_solve_step_matches_the_explicit_step(omega_g, scale, branch):
    ctrl = _random_controller()
    params, n = lpv_params(ctrl, beta_limits=BETA_LIMITS, offset_time_constant=0.0)
    u_ref, s_ref = _step(params, omega_g, explicit=True, scale=scale)
    u, s = _step(params, omega_g, explicit=False, scale=scale)
    lo, hi = BETA_LIMITS
    took = ("partial-load latch: tracking state" if s_ref[n + S_LATCH] > 0.5 else
            "clipped at beta_min: conditional update" if u_ref[0] == lo else
            "clipped at beta_max: conditional update" if u_ref[0] == hi else "free")
    assert took == branch  # each case exercises the branch it names
    np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s, s_ref, rtol=1e-9, atol=1e-9 * np.abs(s_ref).max())


@pytest.mark.parametrize("omega_g, scale", [(162.3, 1.0), (175.0, 1.0), (150.0, 1.0), (161.9, -3.0)])
def test_the_work_area_in_the_state_gives_the_same_step_bit_for_bit(omega_g, scale):
    """Issue 17: the S-form step in the state's work area (the kernel's case, no allocation per sample)
    equals the step with a fresh work area exactly, in every branch; the work area starts as NaN."""
    ctrl = _random_controller()
    params, n = lpv_params(ctrl, beta_limits=BETA_LIMITS, offset_time_constant=0.0)
    u_ref, s_ref = _step(params, omega_g, explicit=False, scale=scale)
    u, s = _step(params, omega_g, explicit=False, scale=scale, scratch=True)
    assert np.array_equal(u, u_ref)
    assert np.array_equal(s[: s_ref.size], s_ref)


def _zoh_params(ctrl):
    p, n = lpv_params(ctrl, beta_limits=BETA_LIMITS, offset_time_constant=0.0, discretization="zoh")
    assert p[H_DISCRETIZATION] == 1.0
    return p, n


def _branch(u_ref, s_ref, n):
    lo, hi = BETA_LIMITS
    return ("partial-load latch: tracking state" if s_ref[n + S_LATCH] > 0.5 else
            "clipped at beta_min: conditional update" if u_ref[0] == lo else
            "clipped at beta_max: conditional update" if u_ref[0] == hi else "free")


BRANCHES = [
    (162.3, 1.0, "free"), (175.0, 1.0, "clipped at beta_min: conditional update"),
    (150.0, 1.0, "clipped at beta_max: conditional update"), (161.9, -3.0, "partial-load latch: tracking state"),
]


@pytest.mark.parametrize("h", [0.01, 2.0])
@pytest.mark.parametrize("omega_g, scale, branch", BRANCHES)
def test_the_zoh_action_step_matches_the_explicit_zoh_step(omega_g, scale, branch, h):
    """Issue 17: the ZOH step as the action of exp on the scaled state (Taylor series over substeps,
    ``_zoh_update``) equals the explicit ZOH step ((24), then the augmented matrix exponential) in
    every branch, to rounding; at h = 2 s the step takes several substeps (checked)."""
    ctrl = _random_controller()
    p, n = _zoh_params(ctrl)
    u_ref, s_ref = _step(p, omega_g, explicit=True, scale=scale, h=h)
    u, s = _step(p, omega_g, explicit=False, scale=scale, h=h)
    assert _branch(u_ref, s_ref, n) == branch
    np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(s, s_ref, rtol=1e-12, atol=1e-12 * np.abs(s_ref).max())
    T = p[int(p[H_ZOH_SCALE]):][:n]
    Ac = controller_at(p, 0.0, 0.0)[0]
    nu = h * np.abs(T[:, None] * Ac / T[None, :]).sum(axis=1).max()
    assert (nu > 2 * ZOH_SUBSTEP_NORM) == (h > 0.1)  # substeps at h = 2 s only


def test_the_zoh_pin_fails_when_the_steps_differ():
    ctrl = _random_controller()
    p, n = _zoh_params(ctrl)
    _, s_ref = _step(p, 162.3, explicit=True, h=2.0)
    _, s = _step(p, 162.3, explicit=False, h=2.0 * (1 + 1e-9))
    assert not np.allclose(s[:n], s_ref[:n], rtol=1e-12, atol=1e-12 * np.abs(s_ref[:n]).max())


@pytest.mark.parametrize("omega_g, scale, branch", BRANCHES)
def test_the_zoh_work_area_in_the_state_gives_the_same_step_bit_for_bit(omega_g, scale, branch):
    ctrl = _random_controller()
    p, n = _zoh_params(ctrl)
    u_ref, s_ref = _step(p, omega_g, explicit=False, scale=scale)
    u, s = _step(p, omega_g, explicit=False, scale=scale, scratch=True)
    assert np.array_equal(u, u_ref)
    assert np.array_equal(s[: s_ref.size], s_ref)


def test_the_zoh_step_on_non_finite_data_is_the_explicit_step():
    """A NaN controller state: the series cannot converge, the explicit step takes over (no exception)."""
    ctrl = _random_controller()
    p, n = _zoh_params(ctrl)
    u_ref, s_ref = _step(p, 162.3, explicit=True, scale=np.nan)
    u, s = _step(p, 162.3, explicit=False, scale=np.nan)
    assert np.isnan(s[:n]).all()
    np.testing.assert_array_equal(u, u_ref)
    np.testing.assert_array_equal(s, s_ref)


def test_the_zoh_scaling_is_exact_and_balances():
    """T holds powers of 2 (so T A T^-1 is exact) and does not raise the norm of A_c over the box;
    packed for Tustin (which does not read it), T is all ones."""
    ctrl = _random_controller()
    tus, n = lpv_params(ctrl, beta_limits=BETA_LIMITS)
    np.testing.assert_array_equal(tus[int(tus[H_ZOH_SCALE]):][:n], np.ones(n))
    params, n = _zoh_params(ctrl)
    T = params[int(params[H_ZOH_SCALE]):][:n]
    assert not np.all(T == 1.0)
    np.testing.assert_array_equal(np.exp2(np.round(np.log2(T))), T)
    for th in [(-1.0, -1.0), (1.0, 1.0), (0.0, 0.5)]:
        A = controller_at(params, *th)[0]
        raw = np.abs(A).sum(axis=1).max()
        bal = np.abs(T[:, None] * A / T[None, :]).sum(axis=1).max()
        assert bal <= 1.5 * raw
