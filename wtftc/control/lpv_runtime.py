"""Run-time LPV controller (AFTC; the PFTC uses the same step) for the simulation kernel.

At every sample (100 Hz):

1. theta_op = v_hat from the wind estimator
   (:func:`wtftc.control.wind_estimator.wind_estimator_step`) or the oracle
   ``y[Y_V_TRUE]``; theta_f from the fault estimator
   (:func:`wtftc.control.fault_estimator.fault_estimator_step`) or the oracle
   ``y[Y_THETA_F_TRUE]``, then corrupted by the scenario's diagnosis error
   (:func:`wtftc.control.diagnosis_errors.apply_diagnosis_error`; AFTC only);
   both clipped to the design box and normalised. The fault estimator runs at
   every sample whenever it is packed (always for the AFTC, also with the
   oracle source, so its state stays current); the PFTC packs neither;
2. the controller at theta by (24) (X constant, N = I, M' = I - X*Y(theta);
   :mod:`wtftc.lpv.realize`), discretised with the sample time (Tustin by
   default, ZOH on request): x_c[k+1] = A_d*x_c[k] + B_d*y_s[k],
   u_s[k] = C_d*x_c[k] + D_d*y_s[k]. Tustin runs in the S form (issue 17):
   with A_c = P(theta) M'^-1 and C_c = Q(theta) M'^-1, S = M' - (h/2) P is
   quadratic in theta, its coefficient blocks are packed once
   (:func:`tustin_coefficients`), and a sample is one solve
   z = S^-1 (x_c + (h/2) B_c y_s): u_s = Q z + D_c y_s, x_c+ = 2 M' z - x_c
   (:func:`tustin_at`). The sums over the monomials run element by element on
   slices (so the loops vectorise; same operations in the same order, bit-identical
   to the block-by-block form) in the state's work area, with no allocation per sample.
   ZOH builds A_c = P M'^-1 and C_c = Q M'^-1 from the same blocks (one LU of M',
   :func:`_zoh_fill`) and applies the exponential to the state instead of forming it:
   a Taylor series in the scaled state T x_c over substeps (:func:`_zoh_update`;
   issue 17: 5.7x faster per 5000 s run than the explicit exponential below, equal to
   it to rounding). With ``explicit_realization`` (the kept pre-issue-17 reference,
   ``H_EXPLICIT``) both build (24) explicitly (:func:`controller_at`,
   :func:`discretize_nb`: the ZOH by the augmented matrix exponential), as ZOH does on
   latched samples (the tracking state needs A_d and B_d) and on non-finite data;
   ``tests/test_realize_twins.py`` pins all of them to :mod:`wtftc.lpv.realize`;
3. y_s are the deviations from the trajectory point at v_hat, in synthesis units:
   [(omega_g - omega_g,nom)/1, (omega_r - omega_r,nom)/0.01, (mean beta - beta_op(v_hat))/1 deg];
4. beta_ref = beta_op(v_hat) + T_u*u_s (collective, clipped to the pitch range),
   T_g = the constant full-load torque. While beta_ref is clipped, the controller
   state is updated only if that moves the output back toward the range
   (conditional-update anti-windup; below-rated gusts drive the pitch to beta_min).
   Issue 14, partial load: once the reference is clipped at beta_min with the measured
   omega_g below omega_g,nom (the torque law of :mod:`wtftc.control.torque` then sets the
   speed), a latch (state n + S_LATCH) holds the output at beta_min until omega_g reaches
   omega_g,nom, and the controller state tracks the equilibrium that outputs beta_min
   (:func:`_tracking_state`, bumpless transfer), so the pitch takes over from beta_min.
   Without it the conditional update accepted every noisy step "toward the range" and
   ratcheted the state up, and the D-term on the noisy measurements poked the reference
   above beta_min: on a 9 -> 16 m/s ramp 18 samples with |d beta_ref| > 0.5 deg (max 1.75)
   before the pitch took over (``tests/test_partial_load.py``).

The LPV model is in deviations from the steady trajectory, hence the
beta_op offsets in 3 and 4 (beta_op tabulated from the cache file). They use a
low-passed wind (``runtime.offset_time_constant_s``, default 30 s): with the
raw v_hat the offsets close a fast positive loop beta -> v_hat -> beta_op(v_hat)
(the estimator inverts T_a(v, omega_r, beta), so dv_hat/dbeta ~ 44 m/s/rad and
dbeta_op/dv ~ 0.019 rad/(m/s): loop gain ~0.84), measured over 1000 s of
nominal7: rms speed error 1.35 rad/s unfiltered, 0.47 rad/s with 30 s, 0.48
frozen. The controller's near-integral action (W_S) absorbs the slow rest.

Parameter vector layout (``params``, float64): a header of ``N_HEADER`` entries named by the
``H_*`` constants below (with their units), then blocks:

    trajectory v [n_traj], beta [n_traj]; matrices (C order):
    X, Y0, Y1, Y2, Ah0..2, Bh0..2 (n x 3), Ch0..2 (1 x n), Dh0..2 (1 x 3),
    A0, A1, A2, B2 (n x 1), C2 (3 x n); then the estimator and diagnosis-error parameters;
    then the Tustin S-form blocks (at ``H_TUSTIN``): M' (3 blocks, n x n), P (6, n x n),
    Q (6, 1 x n), B_c (3, n x 3), D_c (3, 1 x 3) on the monomials 1, t0, t1, t0^2, t0 t1, t1^2;
    then the ZOH step's diagonal state scaling T (n, at ``H_ZOH_SCALE``, :func:`zoh_scaling`; ones
    unless packed for ZOH).

State vector: [x_c (n), beta_ref_prev, v_off, theta_f, partial-load latch (0/1), wind estimator state, fault estimator
state, diagnosis-error state, work area of the S-form step (:func:`scratch_len`, at ``H_SCRATCH``; its contents are
rewritten before they are read at every sample: the step allocates nothing, issue 17)]. ``theta_f`` (index n + S_THETA_F, also ``spec.info["theta_f_index"]``) is
the fault parameter the controller scheduled on at the last sample [rad^2/s^2], after the
diagnosis error and the clip: the kernel does not record it, so tests read it from the state.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from wtftc.control._nb import interp
from wtftc.control.diagnosis_errors import apply_diagnosis_error
from wtftc.control.fault_estimator import fault_estimator_step
from wtftc.control.interface import (
    U_T_G,
    Y_BETA1,
    Y_BETA2,
    Y_BETA3,
    Y_OMEGA_G,
    Y_OMEGA_R,
    Y_THETA_F_TRUE,
    Y_TS,
    Y_V_TRUE,
)
from wtftc.control.wind_estimator import wind_estimator_step

__all__ = ["lpv_step", "lpv_params", "controller_at", "discretize_nb"]

# --- parameter header layout (float64, N_HEADER entries; the blocks follow)
H_N = 0  # controller order n [-]
H_N_TRAJ = 1  # trajectory points n_traj [-]
H_WIND_SOURCE = 2  # wind source: 0 oracle, 1 estimator
H_FAULT_SOURCE = 3  # fault source: 0 oracle, 1 estimator, 2 fixed at the fault-free value (PFTC)
H_OMEGA_G_NOM = 4  # omega_g,nom [rad/s]
H_OMEGA_R_NOM = 5  # omega_r,nom [rad/s]
H_T_G = 6  # T_g, the constant full-load torque [N m]
H_BETA_MIN = 7  # beta_min [rad]
H_BETA_MAX = 8  # beta_max [rad]
H_V_CENTRE = 9  # v centre [m/s]
H_V_HALF = 10  # v half width [m/s]
H_F_CENTRE = 11  # theta_f centre [rad^2/s^2]
H_F_HALF = 12  # theta_f half width [rad^2/s^2]
H_T_Y = 13  # T_y, 3 entries: output scaling [rad/s, rad/s, rad]
H_T_U = 16  # T_u: input scaling [rad]
H_DISCRETIZATION = 17  # discretisation: 0 Tustin, 1 ZOH
H_WIND_PARAMS = 18  # offset of the wind-estimator params
H_WIND_PARAMS_LEN = 19  # their length
H_FAULT_PARAMS = 20  # offset of the fault-estimator params
H_FAULT_PARAMS_LEN = 21  # their length (0: not packed)
H_WIND_STATE = 22  # offset of the wind-estimator state (in ``state``)
H_WIND_STATE_LEN = 23  # its length
H_FAULT_STATE = 24  # offset of the fault-estimator state (in ``state``)
H_FAULT_STATE_LEN = 25  # its length
H_MATRICES = 26  # offset of the matrices
H_V_LO = 27  # v range lo [m/s]
H_V_HI = 28  # v range hi [m/s]
H_F_LO = 29  # theta_f range lo [rad^2/s^2]
H_F_HI = 30  # theta_f range hi [rad^2/s^2]
H_TAU_OFFSET = 31  # tau_offset [s]: wind used for the trajectory offsets (0: v_hat, > 0: low-pass, < 0: v0)
H_DIAG_PARAMS = 32  # offset of the diagnosis-error params
H_DIAG_PARAMS_LEN = 33  # their length (0: no diagnosis error)
H_DIAG_STATE = 34  # offset of the diagnosis-error state (in ``state``)
H_DIAG_STATE_LEN = 35  # its length
H_TUSTIN = 36  # offset of the Tustin S-form coefficient blocks (issue 17, :func:`tustin_coefficients`)
H_EXPLICIT = 37  # 1: Tustin from the explicit (24) at every sample, the pre-issue-17 reference (bench, tests)
H_SCRATCH = 38  # offset of the per-sample work area in ``state`` (0: none, lpv_step allocates; :func:`scratch_len`)
H_ZOH_SCALE = 39  # offset of the ZOH step's diagonal state scaling T (n powers of 2, :func:`zoh_scaling`)
N_HEADER = 40

#: The ZOH step's substeps: each has ||(h/s) T A_c T^-1||_inf <= this [-] (:func:`_zoh_update`)
ZOH_SUBSTEP_NORM = 4.0
#: The ZOH step's Taylor series stops once a term is below this times the sum (inf-norms) [-]
ZOH_SERIES_TOL = 2.0**-56
#: At most this many Taylor terms per substep; more means non-finite data: the explicit step takes over
ZOH_MAX_TERMS = 60

# --- state layout after the controller state x_c (index n + S_*)
S_BETA_REF = 0  # the last collective beta_ref [rad]
S_V_OFF = 1  # the wind of the trajectory offsets [m/s]
S_THETA_F = 2  # theta_f scheduled on at the last sample [rad^2/s^2]
S_LATCH = 3  # partial-load latch (0/1)
N_S_EXTRA = 4  # then the wind estimator, fault estimator and diagnosis-error states
_NY = 3


@nb.njit(cache=True)
def _mat(params, off, r, c):
    return params[off : off + r * c].reshape((r, c)), off + r * c


@nb.njit(cache=True)
def controller_at(params, t0, t1):
    """Continuous (Ac, Bc, Cc, Dc) at normalised (theta_op, theta_f) by (24), N = I.

    Compiled twin of :func:`wtftc.lpv.realize.controller_matrices` (the X-constant case),
    pinned to it by ``tests/test_realize_twins.py``.
    """
    n = int(params[H_N])
    off = int(params[H_MATRICES])
    X, off = _mat(params, off, n, n)
    Y0, off = _mat(params, off, n, n)
    Y1, off = _mat(params, off, n, n)
    Y2, off = _mat(params, off, n, n)
    A0h, off = _mat(params, off, n, n)
    A1h, off = _mat(params, off, n, n)
    A2h, off = _mat(params, off, n, n)
    B0h, off = _mat(params, off, n, _NY)
    B1h, off = _mat(params, off, n, _NY)
    B2h, off = _mat(params, off, n, _NY)
    C0h, off = _mat(params, off, 1, n)
    C1h, off = _mat(params, off, 1, n)
    C2h, off = _mat(params, off, 1, n)
    D0h, off = _mat(params, off, 1, _NY)
    D1h, off = _mat(params, off, 1, _NY)
    D2h, off = _mat(params, off, 1, _NY)
    A0, off = _mat(params, off, n, n)
    A1, off = _mat(params, off, n, n)
    A2, off = _mat(params, off, n, n)
    B2, off = _mat(params, off, n, 1)
    C2, off = _mat(params, off, _NY, n)
    Y = Y0 + t0 * Y1 + t1 * Y2
    Ah = A0h + t0 * A1h + t1 * A2h
    Bh = B0h + t0 * B1h + t1 * B2h
    Ch = C0h + t0 * C1h + t1 * C2h
    Dc = D0h + t0 * D1h + t1 * D2h  # (23d)
    A = A0 + t0 * A1 + t1 * A2
    Mt_inv = np.linalg.inv(np.eye(n) - X @ Y)  # (22), N = I
    Cc = (Ch - Dc @ C2 @ Y) @ Mt_inv  # (23c)
    Bc = Bh - X @ B2 @ Dc  # (23b)
    Ac = (Ah - Bh @ C2 @ Y - X @ (A - B2 @ Dc @ C2) @ Y - X @ B2 @ Ch) @ Mt_inv  # (24)
    return Ac, Bc, Cc, Dc


@nb.njit(cache=True)
def discretize_nb(Ac, Bc, Cc, Dc, h, method):
    """Compiled twin of :func:`wtftc.lpv.realize.discretize`: method 0 Tustin, 1 ZOH (``tests/test_realize_twins.py``)."""
    n = Ac.shape[0]
    if method == 0:  # Tustin
        mi = np.linalg.inv(np.eye(n) - 0.5 * h * Ac)
        Ad = mi @ (np.eye(n) + 0.5 * h * Ac)
        Bd = h * (mi @ Bc)
        Cd = Cc @ mi
        Dd = Dc + 0.5 * h * (Cc @ mi @ Bc)
        return Ad, Bd, Cd, Dd
    # ZOH: series of the augmented exponential (h*||Ac|| is small at 100 Hz for this controller)
    m = Bc.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = Ac * h
    big[:n, n:] = Bc * h
    # scaling and squaring with a Taylor series
    nrm = np.abs(big).sum(axis=1).max()
    s = 0
    while nrm > 0.5:
        nrm *= 0.5
        s += 1
    big = big / (2.0**s)
    e = np.eye(n + m)
    term = np.eye(n + m)
    for k in range(1, 14):
        term = term @ big / k
        e = e + term
    for _ in range(s):
        e = e @ e
    return e[:n, :n].copy(), e[:n, n:].copy(), Cc, Dc


@nb.njit(cache=True)
def _tracking_state(Ad, Bd, Cd, Dd, ys, u_t):
    """Issue 14: the controller equilibrium that outputs u_t (synthesis units) at the measured ys.

    Solves x = Ad x + Bd [e, ys1, ys2], u_t = Cd x + Dd [e, ys1, ys2] for (x, e): the state the
    controller would hold if a steady speed error e kept its output at u_t. Tracked while the
    partial-load latch holds the pitch at beta_min, so the hand-over at rated speed starts from
    beta_min without a bump (e ~ 0 through the near-integral W_S).
    """
    n = Ad.shape[0]
    M = np.zeros((n + 1, n + 1))
    r = np.zeros(n + 1)
    for i in range(n):
        for j in range(n):
            M[i, j] = -Ad[i, j]
        M[i, i] += 1.0
        M[i, n] = -Bd[i, 0]
        r[i] = Bd[i, 1] * ys[1] + Bd[i, 2] * ys[2]
    for j in range(n):
        M[n, j] = Cd[0, j]
    M[n, n] = Dd[0, 0]
    r[n] = u_t - Dd[0, 1] * ys[1] - Dd[0, 2] * ys[2]
    z = np.linalg.solve(M, r)
    return z[:n]


# ---------------------------------------------------------------- issue 17: the Tustin step through S(theta)

# monomials of the quadratic coefficient blocks: 1, t0, t1, t0^2, t0*t1, t1^2
N_MONO = 6
#: Unsigned loop indices for the small dense kernels (issue 17): numba adds a negative-index
#: wraparound to every access through a signed index it cannot prove >= 0 (``range(k + 1, n)``),
#: and none through an unsigned one. Mixed with a signed int, numba promotes uint64 to float64,
#: so every constant in such a loop is one of these.
_U = np.uint64
_U1 = np.uint64(1)


def _affine(c0, c1, c2) -> list[np.ndarray]:
    z = np.zeros_like(c0)
    return [np.asarray(c0, float), np.asarray(c1, float), np.asarray(c2, float), z, z, z]


def _pmul(a: list[np.ndarray], b: list[np.ndarray]) -> list[np.ndarray]:
    """Product of two affine polynomials in (t0, t1) on the monomials 1, t0, t1, t0^2, t0 t1, t1^2."""
    return [a[0] @ b[0], a[0] @ b[1] + a[1] @ b[0], a[0] @ b[2] + a[2] @ b[0], a[1] @ b[1],
            a[1] @ b[2] + a[2] @ b[1], a[2] @ b[2]]


def _lmul(m: np.ndarray, a: list[np.ndarray]) -> list[np.ndarray]:
    return [m @ c for c in a]


def _rmul(a: list[np.ndarray], m: np.ndarray) -> list[np.ndarray]:
    return [c @ m for c in a]


def _add(*ps: list[np.ndarray]) -> list[np.ndarray]:
    return [sum(cs) for cs in zip(*ps, strict=True)]


def _neg(a: list[np.ndarray]) -> list[np.ndarray]:
    return [-c for c in a]


def tustin_coefficients(X, Y, Ah, Bh, Ch, Dh, A, B2, C2) -> list[list[np.ndarray]]:
    """Coefficient blocks of M'(theta), P(theta), Q(theta), B_c(theta), D_c(theta) [synthesis units].

    With N = I and M' = I - X*Y(theta) (22), (24) is A_c = P*M'^-1 with
    P = A^ - B^ C2 Y - X (A - B2 D_c C2) Y - X B2 C^, and (23c) C_c = Q*M'^-1 with
    Q = C^ - D_c C2 Y. The Tustin discretisation then needs only S = M' - (h/2) P:

        A_d = 2 M' S^-1 - I,  B_d = h M' S^-1 B_c,  C_d = Q S^-1,  D_d = D_c + (h/2) Q S^-1 B_c

    so one sample is one solve z = S^-1 (x + (h/2) B_c y): u = Q z + D_c y,
    x+ = 2 M' z - x. Each block is given on the monomials 1, t0, t1, t0^2,
    t0 t1, t1^2 (the affine ones have zero quadratic terms). ``Y, Ah, ...`` are
    [c0, c1, c2] (affine in the normalised theta); ``X`` is constant.
    """
    n = X.shape[0]
    Yp, Ahp, Bhp, Chp, Dcp, Ap = (_affine(*c) for c in (Y, Ah, Bh, Ch, Dh, A))
    Mp = _add(_affine(np.eye(n), np.zeros((n, n)), np.zeros((n, n))), _neg(_lmul(X, Yp)))  # (22), N = I
    XB2 = X @ B2
    Bc = _add(Bhp, _neg(_lmul(XB2, Dcp)))  # (23b)
    left = _add(_neg(_rmul(Bhp, C2)), _neg(_lmul(X, Ap)), _lmul(XB2, _rmul(Dcp, C2)))
    P = _add(Ahp, _neg(_lmul(XB2, Chp)), _pmul(left, Yp))  # (24): A_c = P M'^-1
    Q = _add(Chp, _neg(_pmul(_rmul(Dcp, C2), Yp)))  # (23c): C_c = Q M'^-1
    return [Mp, P, Q, Bc, Dcp]


@nb.njit(cache=True)
def _lu_solve(lu, piv, b):
    """Solve with the factors of :func:`_lu_factor_flat` (``lu`` n x n, pivots ``piv`` as ints or
    floats); ``b`` is overwritten with the solution. Unsigned indices (:data:`_U1`)."""
    n = _U(lu.shape[0])
    for k in range(n):
        p = _U(int(piv[k]))
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for ii in range(n):
        i = n - _U1 - ii
        s = b[i]
        for j in range(i + _U1, n):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]


@nb.njit(cache=True)
def scratch_len(n):
    """Length of the per-sample work area of :func:`lpv_step` for a controller of order n [-].

    Layout (flat, float64): monomials (6), M' (n x n), S (n x n, then its LU factors), Q (n),
    B_c (n x 3), D_c (3), pivots (n, stored as floats), y_s (3), x_c (n), z (n), x_c+ (n); then for
    the ZOH step: T A_c T^-1 transposed (n x n), C_c (n), T B_c y_s (n), the Taylor sum (n) and term (n).
    The Tustin step uses M' and S as named; the ZOH step holds the LU factors of M' in the M'
    slot and T^-1 in the S slot (:func:`_zoh_fill`).
    """
    return N_MONO + 2 * n * n + n + n * _NY + _NY + n + _NY + 3 * n + n * n + 4 * n


@nb.njit(cache=True)
def _w_offsets(n):
    """Offsets in the work area: (M', S, Q, B_c, D_c, pivots, y_s, x_c, z, x_c+)."""
    o_mp = N_MONO
    o_s = o_mp + n * n
    o_q = o_s + n * n
    o_bc = o_q + n
    o_dc = o_bc + n * _NY
    o_piv = o_dc + _NY
    o_ys = o_piv + n
    o_xc = o_ys + _NY
    o_z = o_xc + n
    o_xn = o_z + n
    return o_mp, o_s, o_q, o_bc, o_dc, o_piv, o_ys, o_xc, o_z, o_xn


@nb.njit(cache=True)
def _w_zoh_offsets(n):
    """Offsets of the ZOH step's part of the work area: (T A_c T^-1, C_c, T B_c y_s, sum, term)."""
    o_a = _w_offsets(n)[9] + n
    o_cc = o_a + n * n
    o_g = o_cc + n
    o_acc = o_g + n
    o_t = o_acc + n
    return o_a, o_cc, o_g, o_acc, o_t


@nb.njit(cache=True)
def _poly3(params, off, m, w, o_out):
    """w[o_out:o_out+m] = B0 + t0 B1 + t1 B2 for the 3 blocks of m entries at ``off`` (mono = w[0:6]).

    The sums are those of a block-by-block accumulation, in the same order (bit-identical), but
    element by element on slices (indices provably >= 0) so that the loop vectorises. Returns the
    next offset."""
    m1 = w[1]
    m2 = w[2]
    b0 = params[off : off + m]
    b1 = params[off + m : off + 2 * m]
    b2 = params[off + 2 * m : off + 3 * m]
    out = w[o_out : o_out + m]
    for e in range(m):
        acc = b0[e]
        acc += m1 * b1[e]
        acc += m2 * b2[e]
        out[e] = acc
    return off + 3 * m


@nb.njit(cache=True)
def _poly6(params, off, m, w, o_out):
    """w[o_out:o_out+m] = sum_k mono[k] B_k over the N_MONO blocks at ``off`` (as :func:`_poly3`)."""
    m1 = w[1]
    m2 = w[2]
    m3 = w[3]
    m4 = w[4]
    m5 = w[5]
    b0 = params[off : off + m]
    b1 = params[off + m : off + 2 * m]
    b2 = params[off + 2 * m : off + 3 * m]
    b3 = params[off + 3 * m : off + 4 * m]
    b4 = params[off + 4 * m : off + 5 * m]
    b5 = params[off + 5 * m : off + 6 * m]
    out = w[o_out : o_out + m]
    for e in range(m):
        acc = b0[e]
        acc += m1 * b1[e]
        acc += m2 * b2[e]
        acc += m3 * b3[e]
        acc += m4 * b4[e]
        acc += m5 * b5[e]
        out[e] = acc
    return off + 6 * m


@nb.njit(cache=True)
def _lu_factor_flat(w, o, n, o_piv):
    """In-place LU factorisation with partial pivoting of the n x n block of ``w`` at ``o``
    (row-major); the row swaps at ``o_piv`` (as floats).

    The loops run on unsigned indices (:data:`_U1`): numba then emits no negative-index
    wraparound for them, which it did for the signed ``range(k + 1, n)`` (issue 17: 0.49 -> 0.34 us
    for n = 11, the same operations in the same order, so the same bits)."""
    un = _U(n)
    a = w[o : o + n * n]
    piv = w[o_piv : o_piv + n]
    for k in range(un):
        rk = k * un
        p = k
        big = abs(a[rk + k])
        for i in range(k + _U1, un):
            v = abs(a[i * un + k])
            if v > big:
                big = v
                p = i
        piv[k] = float(p)
        if p != k:
            rp = p * un
            for j in range(un):
                tmp = a[rk + j]
                a[rk + j] = a[rp + j]
                a[rp + j] = tmp
        d = a[rk + k]
        for i in range(k + _U1, un):
            ri = i * un
            a[ri + k] /= d
            f = a[ri + k]
            for j in range(k + _U1, un):
                a[ri + j] -= f * a[rk + j]


@nb.njit(cache=True)
def _lu_solve_flat(w, o, n, o_piv, b, ob):
    """:func:`_lu_solve` with the factors of :func:`_lu_factor_flat`; b[ob:ob+n] is overwritten."""
    _lu_solve(w[o : o + n * n].reshape((n, n)), w[o_piv : o_piv + n], b[ob : ob + n])


@nb.njit(cache=True)
def _blocks_at(params, t0, t1, w, o_q):
    """The monomials (w[0:6]), M'(theta) (M' slot), P(theta) (S slot), Q(theta) (at ``o_q``), B_c and
    D_c (their slots) at normalised theta from the coefficient blocks (:func:`tustin_coefficients`)."""
    n = int(params[H_N])
    nn = n * n
    off = int(params[H_TUSTIN])
    o_mp, o_s, _, o_bc, o_dc, _, _, _, _, _ = _w_offsets(n)
    w[0] = 1.0
    w[1] = t0
    w[2] = t1
    w[3] = t0 * t0
    w[4] = t0 * t1
    w[5] = t1 * t1
    off = _poly3(params, off, nn, w, o_mp)
    off = _poly6(params, off, nn, w, o_s)
    off = _poly6(params, off, n, w, o_q)
    off = _poly3(params, off, n * _NY, w, o_bc)
    _poly3(params, off, _NY, w, o_dc)


@nb.njit(cache=True, _nrt=False)
def _tustin_fill(params, t0, t1, h, w):
    """The S form at normalised theta into the work area ``w`` (:func:`scratch_len`): M', S = M' -
    (h/2) P(theta) factored in place, Q, B_c, D_c, pivots. No allocation (issue 17)."""
    n = int(params[H_N])
    nn = n * n
    o_mp, o_s, o_q, _, _, o_piv, _, _, _, _ = _w_offsets(n)
    _blocks_at(params, t0, t1, w, o_q)  # P(theta) in the S slot for now
    hh = 0.5 * h
    mp = w[o_mp : o_mp + nn]
    sm = w[o_s : o_s + nn]
    for e in range(nn):
        sm[e] = mp[e] - hh * sm[e]
    _lu_factor_flat(w, o_s, n, o_piv)


@nb.njit(cache=True)
def tustin_at(params, t0, t1, h):
    """The Tustin-discretised controller at normalised theta in the S form (issue 17).

    Returns (S factored in place, pivots, M', Q, B_c, D_c) at theta, from the
    coefficient blocks of :func:`tustin_coefficients`; S = M' - (h/2) P(theta).
    The arrays are views of a fresh work area filled by :func:`_tustin_fill`, the
    step :func:`lpv_step` runs. Pinned to :func:`controller_at` +
    :func:`discretize_nb` by ``tests/test_realize_twins.py``.
    """
    n = int(params[H_N])
    w = np.zeros(scratch_len(n))
    _tustin_fill(params, t0, t1, h, w)
    return _tustin_views(w, n)


@nb.njit(cache=True)
def _tustin_views(w, n):
    """(LU of S, pivots (int64 copy), M', Q, B_c, D_c) as 2-d views of a filled work area."""
    o_mp, o_s, o_q, o_bc, o_dc, o_piv, _, _, _, _ = _w_offsets(n)
    piv = np.empty(n, dtype=np.int64)
    for k in range(n):
        piv[k] = int(w[o_piv + k])
    return (w[o_s : o_s + n * n].reshape((n, n)), piv, w[o_mp : o_mp + n * n].reshape((n, n)),
            w[o_q : o_q + n].reshape((1, n)), w[o_bc : o_bc + n * _NY].reshape((n, _NY)),
            w[o_dc : o_dc + _NY].reshape((1, _NY)))


@nb.njit(cache=True)
def tustin_matrices(lu, piv, Mp, Q, Bc, Dc, h):
    """Explicit (A_d, B_d, C_d, D_d) from the S form (for the partial-load tracking state and the tests)."""
    n = Mp.shape[0]
    Sinv = np.zeros((n, n))
    col = np.empty(n)
    for j in range(n):
        for i in range(n):
            col[i] = 0.0
        col[j] = 1.0
        _lu_solve(lu, piv, col)
        for i in range(n):
            Sinv[i, j] = col[i]
    MS = Mp @ Sinv
    Ad = 2.0 * MS - np.eye(n)
    Bd = h * (MS @ Bc)
    Cd = Q @ Sinv
    Dd = Dc + 0.5 * h * (Cd @ Bc)
    return Ad, Bd, Cd, Dd


@nb.njit(cache=True, _nrt=False)
def _tustin_update(w, n, h):
    """One Tustin sample in the S form on the work area (:func:`_tustin_fill` done, y_s and x_c in place):
    z = S^-1 (x_c + (h/2) B_c y_s), x_c+ = 2 M' z - x_c into ``w``; returns u_s = Q z + D_c y_s."""
    o_mp, o_s, o_q, o_bc, o_dc, o_piv, o_ys, o_xc, o_z, o_xn = _w_offsets(n)
    bc = w[o_bc : o_bc + n * _NY].reshape((n, _NY))
    ys = w[o_ys : o_ys + _NY]
    xc = w[o_xc : o_xc + n]
    z = w[o_z : o_z + n]
    for i in range(n):
        acc = 0.0
        for j in range(_NY):
            acc += bc[i, j] * ys[j]
        z[i] = xc[i] + (0.5 * h) * acc
    _lu_solve_flat(w, o_s, n, o_piv, w, o_z)
    q = w[o_q : o_q + n]
    dc = w[o_dc : o_dc + _NY]
    us = 0.0
    for i in range(n):
        us += q[i] * z[i]
    for j in range(_NY):
        us += dc[j] * ys[j]
    mp = w[o_mp : o_mp + n * n].reshape((n, n))
    xn = w[o_xn : o_xn + n]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += mp[i, j] * z[j]
        xn[i] = 2.0 * acc - xc[i]
    return us


@nb.njit(cache=True, _nrt=False)
def _s_output(w, n, o_v):
    """C_d v = Q S^-1 v for v = w[o_v:o_v+n], solved in the z slot of the work area (z is overwritten)."""
    _, o_s, o_q, _, _, o_piv, _, _, o_z, _ = _w_offsets(n)
    for i in range(n):
        w[o_z + i] = w[o_v + i]
    _lu_solve_flat(w, o_s, n, o_piv, w, o_z)
    acc = 0.0
    for i in range(n):
        acc += w[o_q + i] * w[o_z + i]
    return acc


# ---------------------------------------------------------------- issue 17: the ZOH step as the action of exp


@nb.njit(cache=True)
def _right_solve(lu, piv, z):
    """z <- z M^-1 for the row vector z, with the LU factors of M (P_m M = L U, :func:`_lu_factor_flat`).

    z M^-1 = (z U^-1 L^-1) P_m: a forward sweep with U's rows, a backward sweep with L's rows, then
    the column swaps in reverse order."""
    n = lu.shape[0]
    for j in range(n):
        zj = z[j] / lu[j, j]
        z[j] = zj
        for k in range(j + 1, n):
            z[k] -= zj * lu[j, k]
    for j in range(n - 1, 0, -1):
        zj = z[j]
        for k in range(j):
            z[k] -= zj * lu[j, k]
    for k in range(n - 1, -1, -1):
        p = int(piv[k])
        if p != k:
            tmp = z[k]
            z[k] = z[p]
            z[p] = tmp


@nb.njit(cache=True)
def _right_solve_t(lu, piv, zt):
    """Z <- Z M^-1 for a matrix Z held transposed (``zt[k, r] = Z[r, k]``), with the LU factors of M.

    The steps of :func:`_right_solve` for all rows at once; each inner loop runs over a contiguous
    row of ``zt`` (so it vectorises)."""
    n = lu.shape[0]
    m = zt.shape[1]
    for j in range(n):
        d = 1.0 / lu[j, j]
        for r in range(m):
            zt[j, r] *= d
        for k in range(j + 1, n):
            f = lu[j, k]
            for r in range(m):
                zt[k, r] -= f * zt[j, r]
    for j in range(n - 1, 0, -1):
        for k in range(j):
            f = lu[j, k]
            for r in range(m):
                zt[k, r] -= f * zt[j, r]
    for k in range(n - 1, -1, -1):
        p = int(piv[k])
        if p != k:
            for r in range(m):
                tmp = zt[k, r]
                zt[k, r] = zt[p, r]
                zt[p, r] = tmp


@nb.njit(cache=True, _nrt=False)
def _zoh_fill(params, t0, t1, h, w):
    """The ZOH step's matrices at normalised theta into the work area ``w`` (no allocation, issue 17).

    From the S-form coefficient blocks (:func:`tustin_coefficients`): M'(theta), P(theta), Q(theta),
    B_c, D_c; the LU factors of M', then A_c = P M'^-1 (all rows at once, :func:`_right_solve_t`) and
    C_c = Q M'^-1 explicitly, as (24) and (23c) with N = I. A_c is stored transposed and scaled,
    ``at[k, r] = (T A_c T^-1)[r, k]`` with the packed diagonal T (:func:`zoh_scaling`; powers of 2,
    so the scaling is exact). ``h`` [s] is unused here (the discretisation is in :func:`_zoh_update`).
    """
    n = int(params[H_N])
    nn = n * n
    o_mp, o_s, _, _, _, o_piv, _, _, _, _ = _w_offsets(n)
    o_a, o_cc, _, _, _ = _w_zoh_offsets(n)
    _blocks_at(params, t0, t1, w, o_cc)  # Q in the C_c slot
    _lu_factor_flat(w, o_mp, n, o_piv)
    lu = w[o_mp : o_mp + nn].reshape((n, n))
    piv = w[o_piv : o_piv + n]
    pm = w[o_s : o_s + nn].reshape((n, n))
    at = w[o_a : o_a + nn].reshape((n, n))
    for k in range(n):  # P^T
        for r in range(n):
            at[k, r] = pm[r, k]
    _right_solve_t(lu, piv, at)
    _right_solve(lu, piv, w[o_cc : o_cc + n])
    so = int(params[H_ZOH_SCALE])
    tsc = params[so : so + n]
    for k in range(n):
        f = 1.0 / tsc[k]  # exact: powers of 2
        for r in range(n):
            at[k, r] *= tsc[r] * f


@nb.njit(cache=True, _nrt=False)
def _zoh_update(params, w, n, h):
    """One ZOH sample on the work area (:func:`_zoh_fill` done, y_s and x_c in place); x_c+ into ``w``.

    x_c+ = exp(h A_c) x_c + int_0^h exp(A_c s) ds B_c y_s, the ZOH of (24) (the explicit step's
    A_d, B_d: :func:`discretize_nb`), as the action of the exponential on the vector: in the scaled
    state T x_c, over s substeps of h/s with ||(h/s) T A_c T^-1||_inf = nu_s <= ZOH_SUBSTEP_NORM, the
    Taylor series of each substep (term 1: (h/s)(A x + T B_c y_s); term k: (h/s)/k A term_{k-1})
    stops at the first term k >= 2 nu_s - 1 whose inf-norm is below ZOH_SERIES_TOL times the sum's.
    The rest of the series is then below that term (the ratio of successive terms is at most
    nu_s/(k + 1) <= 1/2). Returns (u_s = C_c x_c + D_c y_s, ok); ok False (a non-finite norm or no
    convergence in ZOH_MAX_TERMS terms) leaves x_c+ unset.
    """
    o_a, o_cc, o_g, o_acc, o_t = _w_zoh_offsets(n)
    _, _, _, o_bc, o_dc, _, o_ys, o_xc, o_z, o_xn = _w_offsets(n)
    so = int(params[H_ZOH_SCALE])
    at = w[o_a : o_a + n * n].reshape((n, n))
    tsc = params[so : so + n]
    cc = w[o_cc : o_cc + n]
    xc = w[o_xc : o_xc + n]
    ys = w[o_ys : o_ys + _NY]
    bc = w[o_bc : o_bc + n * _NY].reshape((n, _NY))
    g = w[o_g : o_g + n]
    sm = w[o_acc : o_acc + n]
    src = w[o_t : o_t + n]
    dst = w[o_z : o_z + n]
    us = 0.0
    for i in range(n):
        us += cc[i] * xc[i]
    for j in range(_NY):
        us += w[o_dc + j] * ys[j]
    for r in range(n):  # row sums of |T A_c T^-1| (the columns of at)
        dst[r] = 0.0
    for k in range(n):
        for r in range(n):
            dst[r] += abs(at[k, r])
    nu = 0.0
    for r in range(n):
        nu = max(nu, dst[r])
    nu *= h
    if not nu < 1e12:
        return us, False
    ns = max(1, int(math.ceil(nu / ZOH_SUBSTEP_NORM)))
    d = h / ns
    nus = nu / ns
    for i in range(n):
        acc = 0.0
        for j in range(_NY):
            acc += bc[i, j] * ys[j]
        g[i] = tsc[i] * acc  # T B_c y_s
        sm[i] = tsc[i] * xc[i]  # T x_c
    for _ in range(ns):
        for r in range(n):  # term 1 from the substep's start (the sum so far)
            src[r] = g[r]
        for k in range(n):
            xk = sm[k]
            for r in range(n):
                src[r] += at[k, r] * xk
        for r in range(n):
            src[r] *= d
            sm[r] += src[r]
        converged = False
        for k in range(2, ZOH_MAX_TERMS + 1):
            for r in range(n):
                dst[r] = 0.0
            for j in range(n):
                sj = src[j]
                for r in range(n):
                    dst[r] += at[j, r] * sj
            c = d / k
            tn = 0.0
            sn = 0.0
            for r in range(n):
                v = c * dst[r]
                dst[r] = v
                sm[r] += v
                tn = max(tn, abs(v))
                sn = max(sn, abs(sm[r]))
            if k + 1 >= 2.0 * nus and tn <= ZOH_SERIES_TOL * sn:
                converged = True
                break
            src, dst = dst, src
        if not converged:
            return us, False
    for i in range(n):
        w[o_xn + i] = sm[i] / tsc[i]
    return us, True


def zoh_scaling(mp: list[np.ndarray], pp: list[np.ndarray]) -> np.ndarray:
    """The ZOH step's diagonal state scaling T [-]: powers of 2 balancing sum |A_c(theta)| over a 5 x 5 grid.

    ``mp``, ``pp``: the coefficient blocks of M' and P on the monomials (:func:`tustin_coefficients`),
    A_c = P M'^-1 (24). ``scipy.linalg.matrix_balance`` (no permutation) of the summed magnitudes;
    T A_c T^-1 then has a smaller norm (shipped AFTC: max ||h A_c||_inf over the box 28 -> 9.7 at
    h = 0.01 s), so :func:`_zoh_update` needs fewer substeps and its series cancels less. The step
    is exact for any T.
    """
    from scipy.linalg import matrix_balance

    n = mp[0].shape[0]
    acc = np.zeros((n, n))
    for t0 in np.linspace(-1.0, 1.0, 5):
        for t1 in np.linspace(-1.0, 1.0, 5):
            mono = (1.0, t0, t1, t0 * t0, t0 * t1, t1 * t1)
            m = sum(c * b for c, b in zip(mono, mp, strict=True))
            p = sum(c * b for c, b in zip(mono, pp, strict=True))
            acc += np.abs(np.linalg.solve(m.T, p.T).T)
    if not np.all(np.isfinite(acc)) or not acc.any():
        return np.ones(n)
    _, (scale, _) = matrix_balance(acc, permute=False, separate=True)
    return 1.0 / scale


@nb.njit(cache=True, _nrt=False)
def _scheduling(t, y, state, params, n):
    """Step 1 of :func:`lpv_step`: the estimators and the clipped scheduling point (v [m/s], theta_f
    [rad^2/s^2]); stores theta_f in the state. Compiled without reference counting (``_nrt=False``,
    issue 17): it allocates nothing, and the views it hands the estimators would otherwise cost two
    atomic operations each per sample."""
    if params[H_WIND_SOURCE] > 0.5:
        wo, wl = int(params[H_WIND_PARAMS]), int(params[H_WIND_PARAMS_LEN])
        so, sl = int(params[H_WIND_STATE]), int(params[H_WIND_STATE_LEN])
        v = wind_estimator_step(y, state[so : so + sl], params[wo : wo + wl])
    else:
        v = y[Y_V_TRUE]
    f_hat = 0.0
    if params[H_FAULT_PARAMS_LEN] > 0.5:  # the estimator always runs when packed (its state stays current)
        fo, fl = int(params[H_FAULT_PARAMS]), int(params[H_FAULT_PARAMS_LEN])
        so, sl = int(params[H_FAULT_STATE]), int(params[H_FAULT_STATE_LEN])
        f_hat = fault_estimator_step(y, state[n + S_BETA_REF], state[so : so + sl], params[fo : fo + fl])
    if params[H_FAULT_SOURCE] > 1.5:  # PFTC: fixed at the fault-free value, no diagnosis
        f = params[H_F_HI]
    else:
        f = f_hat if params[H_FAULT_SOURCE] > 0.5 else y[Y_THETA_F_TRUE]
        if params[H_DIAG_PARAMS_LEN] > 0.5:  # the scenario's diagnosis error, on whichever source
            do, dl = int(params[H_DIAG_PARAMS]), int(params[H_DIAG_PARAMS_LEN])
            so, sl = int(params[H_DIAG_STATE]), int(params[H_DIAG_STATE_LEN])
            f = apply_diagnosis_error(t, f, state[so : so + sl], params[do : do + dl])
    v = min(max(v, params[H_V_LO]), params[H_V_HI])
    f = min(max(f, params[H_F_LO]), params[H_F_HI])
    state[n + S_THETA_F] = f
    return v, f


@nb.njit(cache=True, _nrt=False)
def _operating_pitch(params, v):
    """The trajectory's pitch [rad] at the wind v [m/s] (linear interpolation in the packed table)."""
    nt = int(params[H_N_TRAJ])
    return interp(v, params[N_HEADER : N_HEADER + nt], params[N_HEADER + nt : N_HEADER + 2 * nt])


@nb.njit(cache=True, _nrt=True)
def _explicit_matrices(params, t0, t1, h, ys0, ys1, ys2):
    """(24) at theta, discretised by ``params[H_DISCRETIZATION]`` (the explicit step): (A_d, B_d,
    C_d, D_d) and the scaled measurement y_s as an array. Allocates (``_nrt=True``)."""
    Ac, Bc, Cc, Dc = controller_at(params, t0, t1)
    Ad, Bd, Cd, Dd = discretize_nb(Ac, Bc, Cc, Dc, h, int(params[H_DISCRETIZATION]))
    ys = np.empty(_NY)
    ys[0] = ys0
    ys[1] = ys1
    ys[2] = ys2
    return Ad, Bd, Cd, Dd, ys


@nb.njit(cache=True, _nrt=True)
def _explicit_update(params, t0, t1, h, state, n, ys0, ys1, ys2, xw):
    """The explicit step's update (reference, ``H_EXPLICIT``, and the ZOH step's fallback on non-finite
    data); x+ into ``xw[:n]``. Returns (u_s, C_d x+, C_d x). Allocates (``_nrt=True``)."""
    Ad, Bd, Cd, Dd, ys = _explicit_matrices(params, t0, t1, h, ys0, ys1, ys2)
    xc = state[:n].copy()
    us = (Cd @ xc)[0] + (Dd @ ys)[0]
    xn = Ad @ xc + Bd @ ys
    xw[:n] = xn
    return us, (Cd @ xn)[0], (Cd @ xc)[0]


@nb.njit(cache=True, _nrt=True)
def _explicit_tracking(params, t0, t1, h, state, n, ys0, ys1, ys2, u_t):
    """The latched tracking state from the explicit matrices (explicit step; ZOH latched samples):
    state[:n] = :func:`_tracking_state`. Allocates (``_nrt=True``)."""
    Ad, Bd, Cd, Dd, ys = _explicit_matrices(params, t0, t1, h, ys0, ys1, ys2)
    state[:n] = _tracking_state(Ad, Bd, Cd, Dd, ys, u_t)


@nb.njit(cache=True, _nrt=True)
def _tustin_tracking(w, n, h, u_t, state):
    """The latched tracking state from the S-form factors (Tustin): state[:n]. Allocates (``_nrt=True``)."""
    o_ys = _w_offsets(n)[6]
    lu, piv, Mp, Q, Bc_, Dc_ = _tustin_views(w, n)
    Ad_, Bd_, Cd_, Dd_ = tustin_matrices(lu, piv, Mp, Q, Bc_, Dc_, h)
    state[:n] = _tracking_state(Ad_, Bd_, Cd_, Dd_, w[o_ys : o_ys + _NY], u_t)


@nb.njit(cache=True, _nrt=True)
def _lpv_step_fresh(t, y, state, params, u):
    """:func:`lpv_step` with a fresh work area (a state packed without one: tests). Allocates."""
    _lpv_core(t, y, state, params, u, np.zeros(scratch_len(int(params[H_N]))))


@nb.njit(cache=True, _nrt=False)
def lpv_step(t, y, state, params, u):
    """Kernel step of the LPV controller; layouts in the module docstring.

    Compiled without numba's reference counting (issue 17; set explicitly, so the same whoever
    calls it first): it allocates nothing itself. What allocates
    (the explicit step, the latched tracking state, a fresh work area) is in helpers compiled with
    it (``_nrt=True``) that write their results in place."""
    so = int(params[H_SCRATCH])
    if so > 0:  # the work area at the end of the state (factory)
        _lpv_core(t, y, state, params, u, state[so : so + scratch_len(int(params[H_N]))])
    else:
        _lpv_step_fresh(t, y, state, params, u)


@nb.njit(cache=True, _nrt=False)
def _lpv_core(t, y, state, params, u, w):
    """:func:`lpv_step` on the work area ``w`` (:func:`scratch_len`)."""
    n = int(params[H_N])
    h = y[Y_TS]
    # 1. scheduling parameters
    v, f = _scheduling(t, y, state, params, n)
    t0 = (v - params[H_V_CENTRE]) / params[H_V_HALF]
    t1 = (f - params[H_F_CENTRE]) / params[H_F_HALF]
    # 2. controller at theta, discretised: Tustin in the S form (one solve per sample), ZOH as the
    # action of the exponential on the state (issue 17); with H_EXPLICIT both from the explicit (24)
    explicit = params[H_EXPLICIT] > 0.5
    tustin = int(params[H_DISCRETIZATION]) == 0 and not explicit
    zoh = int(params[H_DISCRETIZATION]) == 1 and not explicit
    if tustin:
        _tustin_fill(params, t0, t1, h, w)
    elif zoh:
        _zoh_fill(params, t0, t1, h, w)
    # 3. deviations from the trajectory point at the offset wind v_off: v itself (tau = 0),
    # a first-order low-pass of v (tau > 0), or frozen at the initial wind (tau < 0)
    tau = params[H_TAU_OFFSET]
    if tau > 0.0:
        state[n + S_V_OFF] += (h / (tau + h)) * (v - state[n + S_V_OFF])
    elif tau == 0.0:
        state[n + S_V_OFF] = v
    b_op = _operating_pitch(params, state[n + S_V_OFF])
    ys0 = (y[Y_OMEGA_G] - params[H_OMEGA_G_NOM]) / params[H_T_Y]
    ys1 = (y[Y_OMEGA_R] - params[H_OMEGA_R_NOM]) / params[H_T_Y + 1]
    ys2 = ((y[Y_BETA1] + y[Y_BETA2] + y[Y_BETA3]) / 3.0 - b_op) / params[H_T_Y + 2]
    _, _, _, _, _, _, o_ys, o_xc, _, o_xn = _w_offsets(n)
    un_x = 0.0  # the explicit step's C_d x+ and C_d x
    uc_x = 0.0
    if tustin or zoh:  # Tustin: z = S^-1 (x + (h/2) B_c y): u = Q z + D_c y, x+ = 2 M' z - x (no allocation)
        w[o_ys] = ys0
        w[o_ys + 1] = ys1
        w[o_ys + 2] = ys2
        for i in range(n):
            w[o_xc + i] = state[i]
        if tustin:
            us = _tustin_update(w, n, h)
        else:
            us, ok = _zoh_update(params, w, n, h)
            if not ok:  # non-finite data: the explicit step below (which then carries the NaN on)
                zoh = False
    if not (tustin or zoh):  # x+ into the x+ slot of the work area
        us, un_x, uc_x = _explicit_update(params, t0, t1, h, state, n, ys0, ys1, ys2, w[o_xn : o_xn + n])
    # 4. output; anti-windup by conditional update: the controller state is held while the
    # reference is clipped at a pitch limit and the update would push further into it
    br = b_op + params[H_T_U] * us
    clipped = min(max(br, params[H_BETA_MIN]), params[H_BETA_MAX])
    # issue 14, partial load: latched at beta_min from the first clipped sample below rated
    # speed until omega_g reaches omega_g,nom; output held, state frozen (module docstring, 4.)
    ip = n + S_LATCH
    if state[ip] > 0.5 and y[Y_OMEGA_G] < params[H_OMEGA_G_NOM]:
        clipped = params[H_BETA_MIN]
        br = clipped
    elif br < params[H_BETA_MIN] and y[Y_OMEGA_G] < params[H_OMEGA_G_NOM]:
        state[ip] = 1.0
    else:
        state[ip] = 0.0
    u_t = (params[H_BETA_MIN] - b_op) / params[H_T_U]
    if state[ip] > 0.5:
        if tustin:
            _tustin_tracking(w, n, h, u_t, state)
        else:  # the explicit matrices (ZOH: latched samples only)
            _explicit_tracking(params, t0, t1, h, state, n, ys0, ys1, ys2, u_t)
    elif clipped == br:
        for i in range(n):
            state[i] = w[o_xn + i]
    else:
        if tustin:  # C_d v = Q S^-1 v
            un = _s_output(w, n, o_xn)
            uc = _s_output(w, n, o_xc)
        elif zoh:  # C_d v = C_c v (ZOH)
            o_cc = _w_zoh_offsets(n)[1]
            un = 0.0
            uc = 0.0
            for i in range(n):
                un += w[o_cc + i] * w[o_xn + i]
                uc += w[o_cc + i] * w[o_xc + i]
        else:
            un = un_x
            uc = uc_x
        if (br > clipped and un < uc) or (br < clipped and un > uc):
            for i in range(n):
                state[i] = w[o_xn + i]  # moves back toward the admissible range
    br = clipped
    state[n + S_BETA_REF] = br
    u[0] = br
    u[1] = br
    u[2] = br
    u[U_T_G] = params[H_T_G]


def _pack(ctrl) -> tuple[np.ndarray, int, list[np.ndarray]]:
    sol = ctrl.solution
    pl = ctrl.plant
    n = pl.n
    if pl.n_theta == 1 and pl.n_delta == 1:
        # PFTC (issue 6): theta_f is unmeasured. Pack it as a second parameter whose coefficients
        # are all zero (Y, A^, B^, C^, D^ and the controller's model A(theta) are Delta-free),
        # so theta_f cannot influence the controller; the factory also sets fault_source to
        # "fault_free", so lpv_step reads no fault information at all.
        z = np.zeros_like
        sol = dict(sol)
        for k in ("Y", "Ah", "Bh", "Ch", "Dh"):
            sol[k] = np.concatenate([sol[k], z(sol[k][:1])])
        if not len(sol["X"]) or not np.any(sol["X"]):
            sol["X"] = np.zeros((2, n, n))
        blocks = [sol["X0"], sol["Y0"], sol["Y"][0], sol["Y"][1]]
        for k in ("Ah", "Bh", "Ch", "Dh"):
            blocks += [sol[k + "0"], sol[k][0], sol[k][1]]
        blocks += [pl.A0, pl.A_theta[0], np.zeros_like(pl.A0), pl.B2, pl.C2]
        return np.concatenate([np.ascontiguousarray(b, dtype=float).ravel() for b in blocks]), n, blocks
    if pl.n_theta != 2 or pl.ny != _NY or pl.nu != 1:
        raise ValueError("the run-time supports the AFTC layout: two measured parameters, 3 measurements, 1 input")
    if np.any(sol["X"]):
        raise ValueError(
            f"controller '{ctrl.name}': X is affine; the run-time implements the default "
            "X constant (N = I) realisation only"
        )
    blocks = [sol["X0"], sol["Y0"], sol["Y"][0], sol["Y"][1]]
    for k in ("Ah", "Bh", "Ch", "Dh"):
        blocks += [sol[k + "0"], sol[k][0], sol[k][1]]
    blocks += [pl.A0, pl.A_theta[0], pl.A_theta[1], pl.B2, pl.C2]
    return np.concatenate([np.ascontiguousarray(b, dtype=float).ravel() for b in blocks]), n, blocks


def lpv_params(
    ctrl,
    *,
    beta_limits: tuple[float, float],
    wind_source: str = "oracle",
    fault_source: str = "oracle",
    discretization: str = "tustin",
    wind_params: np.ndarray | None = None,
    fault_params: np.ndarray | None = None,
    diagnosis_params: np.ndarray | None = None,
    offset_time_constant: float = 0.0,
    explicit_realization: bool = False,
) -> tuple[np.ndarray, int]:
    """Pack a :class:`wtftc.lpv.controller.LoadedController` for :func:`lpv_step`; returns (params, n).

    ``beta_limits`` is the pitch range (beta_min, beta_max) [rad] (``turbine.pitch``); the
    layout is the ``H_*`` header, then the blocks (module docstring).
    """
    mats, n, b = _pack(ctrl)
    X, Y, Ah, Bh, Ch, Dh, A = b[0], b[1:4], b[4:7], b[7:10], b[10:13], b[13:16], b[16:19]
    tc = tustin_coefficients(X, Y, Ah, Bh, Ch, Dh, A, b[19], b[20])
    # M' (3 blocks), P (6), Q (6), B_c (3), D_c (3): the affine ones without their zero quadratic terms
    tus = np.concatenate([np.ascontiguousarray(c, dtype=float).ravel()
                          for blk, k in zip(tc, (3, N_MONO, N_MONO, 3, 3), strict=True) for c in blk[:k]])
    tr = ctrl.trajectory
    (vlo, vhi), (flo, fhi) = ctrl.parameters[0].range, ctrl.parameters[1].range
    Ty, Tu = ctrl.scaling["T_y"], ctrl.scaling["T_u"]
    wp = np.zeros(0) if wind_params is None else np.asarray(wind_params, float)
    fp = np.zeros(0) if fault_params is None else np.asarray(fault_params, float)
    dp = np.zeros(0) if diagnosis_params is None else np.asarray(diagnosis_params, float)
    nt = len(tr["v"])
    h = np.zeros(N_HEADER)
    h[H_N], h[H_N_TRAJ] = n, nt
    h[H_WIND_SOURCE] = {"oracle": 0.0, "estimator": 1.0}[wind_source]
    h[H_FAULT_SOURCE] = {"oracle": 0.0, "estimator": 1.0, "fault_free": 2.0}[fault_source]
    h[H_OMEGA_G_NOM], h[H_OMEGA_R_NOM], h[H_T_G] = tr["omega_g_nom"], tr["omega_r_nom"], tr["T_g"]
    h[H_BETA_MIN], h[H_BETA_MAX] = beta_limits
    h[H_V_CENTRE], h[H_V_HALF] = 0.5 * (vlo + vhi), 0.5 * (vhi - vlo)
    h[H_F_CENTRE], h[H_F_HALF] = 0.5 * (flo + fhi), 0.5 * (fhi - flo)
    h[H_T_Y : H_T_Y + 3] = Ty
    h[H_T_U] = Tu[0]
    h[H_DISCRETIZATION] = {"tustin": 0.0, "zoh": 1.0}[discretization]
    off_m = N_HEADER + 2 * nt
    off_w = off_m + mats.size
    off_f = off_w + wp.size
    off_d = off_f + fp.size
    off_t = off_d + dp.size
    off_z = off_t + tus.size
    h[H_WIND_PARAMS], h[H_WIND_PARAMS_LEN] = off_w, wp.size
    h[H_FAULT_PARAMS], h[H_FAULT_PARAMS_LEN] = off_f, fp.size
    h[H_DIAG_PARAMS], h[H_DIAG_PARAMS_LEN] = off_d, dp.size
    h[H_MATRICES] = off_m
    h[H_V_LO], h[H_V_HI], h[H_F_LO], h[H_F_HI] = vlo, vhi, flo, fhi
    h[H_TAU_OFFSET] = offset_time_constant
    h[H_TUSTIN] = off_t
    h[H_EXPLICIT] = float(explicit_realization)
    h[H_SCRATCH] = 0.0  # the factory appends the work area to the state and sets it
    h[H_ZOH_SCALE] = off_z
    params = np.concatenate([h, tr["v"], tr["beta"], mats, wp, fp, dp, tus, np.ones(n)]).astype(np.float64)
    if discretization == "zoh":  # only the ZOH step reads T (Tustin keeps the ones)
        params[off_z : off_z + n] = zoh_scaling(tc[0], tc[1])
    return params, n
