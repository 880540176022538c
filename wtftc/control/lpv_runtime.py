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
2. the continuous controller at theta by (24) (X constant, N = I,
   M' = I - X*Y(theta); :mod:`wtftc.lpv.realize`), re-implemented here in
   numba, then discretised with the sample time (Tustin by default, ZOH on
   request): x_c[k+1] = A_d*x_c[k] + B_d*y_s[k], u_s[k] = C_d*x_c[k] + D_d*y_s[k];
3. y_s are the deviations from the trajectory point at v_hat, in synthesis units:
   [(omega_g - omega_g,nom)/1, (omega_r - omega_r,nom)/0.01, (mean beta - beta_op(v_hat))/1 deg];
4. beta_ref = beta_op(v_hat) + T_u*u_s (collective, clipped to the pitch range),
   T_g = the constant full-load torque. While beta_ref is clipped, the controller
   state is updated only if that moves the output back toward the range
   (conditional-update anti-windup; below-rated gusts drive the pitch to beta_min).
   Issue 14, partial load: once the reference is clipped at beta_min with the measured
   omega_g below omega_g,nom (the torque law of :mod:`wtftc.control.torque` then sets the
   speed), a latch (state n + 3) holds the output at beta_min until omega_g reaches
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

Parameter vector layout (``params``, float64), header of ``_H`` entries, then blocks:

    0 n (controller order)   1 n_traj   2 wind_source (0 oracle, 1 estimator)
    3 fault_source (0 oracle, 1 estimator, 2 fixed at the fault-free value)
    4 omega_g,nom  5 omega_r,nom  6 T_g  7 beta_min  8 beta_max [rad]
    9 v centre  10 v half width  11 f centre  12 f half width
    13 T_y0  14 T_y1  15 T_y2  16 T_u   17 discretisation (0 tustin, 1 zoh)
    18 offset wind-estimator params  19 its length
    20 offset fault-estimator params 21 its length
    22 offset wind-estimator state (in ``state``)  23 its length
    24 offset fault-estimator state  25 its length
    26 offset matrices  27 v range lo  28 v range hi  29 f lo  30 f hi
    31 tau_offset [s]: wind used for the trajectory offsets (0: v_hat, > 0: low-pass, < 0: v0)
    32 offset diagnosis-error params  33 its length (0: no diagnosis error)
    34 offset diagnosis-error state (in ``state``)  35 its length
    then trajectory v [n_traj], beta [n_traj]; matrices (C order):
    X, Y0, Y1, Y2, Ah0..2, Bh0..2 (n x 3), Ch0..2 (1 x n), Dh0..2 (1 x 3),
    A0, A1, A2, B2 (n x 1), C2 (3 x n); then the estimator and diagnosis-error parameters.

State vector: [x_c (n), beta_ref_prev, v_off, theta_f, partial-load latch (0/1), wind estimator state, fault estimator
state, diagnosis-error state]. ``theta_f`` (index n + 2, also ``spec.info["theta_f_index"]``) is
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

__all__ = ["lpv_step", "lpv_params"]

_H = 36
_NY = 3


@nb.njit(cache=True)
def _mat(params, off, r, c):
    return params[off : off + r * c].reshape((r, c)), off + r * c


@nb.njit(cache=True)
def controller_at(params, t0, t1):
    """Continuous (Ac, Bc, Cc, Dc) at normalised (theta_op, theta_f) by (24), N = I."""
    n = int(params[0])
    off = int(params[26])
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
def _discretize(Ac, Bc, Cc, Dc, h, method):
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


@nb.njit(cache=True)
def lpv_step(t, y, state, params, u):
    """Kernel step of the LPV controller; layouts in the module docstring."""
    n = int(params[0])
    nt = int(params[1])
    h = y[Y_TS]
    tv = params[_H : _H + nt]
    tb = params[_H + nt : _H + 2 * nt]
    # 1. scheduling parameters
    if params[2] > 0.5:
        wo, wl = int(params[18]), int(params[19])
        so, sl = int(params[22]), int(params[23])
        v = wind_estimator_step(y, state[so : so + sl], params[wo : wo + wl])
    else:
        v = y[Y_V_TRUE]
    f_hat = 0.0
    if params[21] > 0.5:  # the estimator always runs when packed (its state stays current)
        fo, fl = int(params[20]), int(params[21])
        so, sl = int(params[24]), int(params[25])
        f_hat = fault_estimator_step(y, state[n], state[so : so + sl], params[fo : fo + fl])
    if params[3] > 1.5:  # PFTC: fixed at the fault-free value, no diagnosis
        f = params[30]
    else:
        f = f_hat if params[3] > 0.5 else y[Y_THETA_F_TRUE]
        if params[33] > 0.5:  # the scenario's diagnosis error, on whichever source
            do, dl = int(params[32]), int(params[33])
            so, sl = int(params[34]), int(params[35])
            f = apply_diagnosis_error(t, f, state[so : so + sl], params[do : do + dl])
    v = min(max(v, params[27]), params[28])
    f = min(max(f, params[29]), params[30])
    state[n + 2] = f
    t0 = (v - params[9]) / params[10]
    t1 = (f - params[11]) / params[12]
    # 2. controller at theta, discretised
    Ac, Bc, Cc, Dc = controller_at(params, t0, t1)
    Ad, Bd, Cd, Dd = _discretize(Ac, Bc, Cc, Dc, h, int(params[17]))
    # 3. deviations from the trajectory point at the offset wind v_off: v itself (tau = 0),
    # a first-order low-pass of v (tau > 0), or frozen at the initial wind (tau < 0)
    tau = params[31]
    if tau > 0.0:
        state[n + 1] += (h / (tau + h)) * (v - state[n + 1])
    elif tau == 0.0:
        state[n + 1] = v
    b_op = interp(state[n + 1], tv, tb)
    ys = np.empty(_NY)
    ys[0] = (y[Y_OMEGA_G] - params[4]) / params[13]
    ys[1] = (y[Y_OMEGA_R] - params[5]) / params[14]
    ys[2] = ((y[Y_BETA1] + y[Y_BETA2] + y[Y_BETA3]) / 3.0 - b_op) / params[15]
    xc = state[:n].copy()
    us = (Cd @ xc)[0] + (Dd @ ys)[0]
    # 4. output; anti-windup by conditional update: the controller state is held while the
    # reference is clipped at a pitch limit and the update would push further into it
    br = b_op + params[16] * us
    clipped = min(max(br, params[7]), params[8])
    # issue 14, partial load: latched at beta_min from the first clipped sample below rated
    # speed until omega_g reaches omega_g,nom; output held, state frozen (module docstring, 4.)
    ip = n + 3  # the latch
    if state[ip] > 0.5 and y[Y_OMEGA_G] < params[4]:
        clipped = params[7]
        br = clipped
    elif br < params[7] and y[Y_OMEGA_G] < params[4]:
        state[ip] = 1.0
    else:
        state[ip] = 0.0
    if state[ip] > 0.5:
        state[:n] = _tracking_state(Ad, Bd, Cd, Dd, ys, (params[7] - b_op) / params[16])
    elif clipped == br:
        state[:n] = Ad @ xc + Bd @ ys
    else:
        xn = Ad @ xc + Bd @ ys
        un = (Cd @ xn)[0]
        if (br > clipped and un < (Cd @ xc)[0]) or (br < clipped and un > (Cd @ xc)[0]):
            state[:n] = xn  # moves back toward the admissible range
    br = clipped
    state[n] = br
    u[0] = br
    u[1] = br
    u[2] = br
    u[U_T_G] = params[6]


def _pack(ctrl) -> tuple[np.ndarray, int]:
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
        return np.concatenate([np.ascontiguousarray(b, dtype=float).ravel() for b in blocks]), n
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
    return np.concatenate([np.ascontiguousarray(b, dtype=float).ravel() for b in blocks]), n


def lpv_params(
    ctrl,
    *,
    wind_source: str = "oracle",
    fault_source: str = "oracle",
    discretization: str = "tustin",
    beta_limits: tuple[float, float] = (math.radians(-2.0), math.radians(90.0)),
    wind_params: np.ndarray | None = None,
    fault_params: np.ndarray | None = None,
    diagnosis_params: np.ndarray | None = None,
    offset_time_constant: float = 0.0,
) -> tuple[np.ndarray, int]:
    """Pack a :class:`wtftc.lpv.controller.LoadedController` for :func:`lpv_step`; returns (params, n)."""
    mats, n = _pack(ctrl)
    tr = ctrl.trajectory
    (vlo, vhi), (flo, fhi) = ctrl.parameters[0].range, ctrl.parameters[1].range
    Ty, Tu = ctrl.scaling["T_y"], ctrl.scaling["T_u"]
    wp = np.zeros(0) if wind_params is None else np.asarray(wind_params, float)
    fp = np.zeros(0) if fault_params is None else np.asarray(fault_params, float)
    dp = np.zeros(0) if diagnosis_params is None else np.asarray(diagnosis_params, float)
    nt = len(tr["v"])
    h = np.zeros(_H)
    h[0], h[1] = n, nt
    h[2] = {"oracle": 0.0, "estimator": 1.0}[wind_source]
    h[3] = {"oracle": 0.0, "estimator": 1.0, "fault_free": 2.0}[fault_source]
    h[4], h[5], h[6] = tr["omega_g_nom"], tr["omega_r_nom"], tr["T_g"]
    h[7], h[8] = beta_limits
    h[9], h[10] = 0.5 * (vlo + vhi), 0.5 * (vhi - vlo)
    h[11], h[12] = 0.5 * (flo + fhi), 0.5 * (fhi - flo)
    h[13:16] = Ty
    h[16] = Tu[0]
    h[17] = {"tustin": 0.0, "zoh": 1.0}[discretization]
    off_m = _H + 2 * nt
    off_w = off_m + mats.size
    off_f = off_w + wp.size
    off_d = off_f + fp.size
    h[18], h[19] = off_w, wp.size
    h[20], h[21] = off_f, fp.size
    h[32], h[33] = off_d, dp.size
    h[26] = off_m
    h[27], h[28], h[29], h[30] = vlo, vhi, flo, fhi
    h[31] = offset_time_constant
    return np.concatenate([h, tr["v"], tr["beta"], mats, wp, fp, dp]).astype(np.float64), n
