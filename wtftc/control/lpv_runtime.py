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
    A0, A1, A2, B2 (n x 1), C2 (3 x n); then the estimator and diagnosis-error parameters.

State vector: [x_c (n), beta_ref_prev, v_off, theta_f, partial-load latch (0/1), wind estimator state, fault estimator
state, diagnosis-error state]. ``theta_f`` (index n + S_THETA_F, also ``spec.info["theta_f_index"]``) is
the fault parameter the controller scheduled on at the last sample [rad^2/s^2], after the
diagnosis error and the clip: the kernel does not record it, so tests read it from the state.
"""

from __future__ import annotations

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
N_HEADER = 36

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


@nb.njit(cache=True)
def lpv_step(t, y, state, params, u):
    """Kernel step of the LPV controller; layouts in the module docstring."""
    n = int(params[H_N])
    nt = int(params[H_N_TRAJ])
    h = y[Y_TS]
    tv = params[N_HEADER : N_HEADER + nt]
    tb = params[N_HEADER + nt : N_HEADER + 2 * nt]
    # 1. scheduling parameters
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
    t0 = (v - params[H_V_CENTRE]) / params[H_V_HALF]
    t1 = (f - params[H_F_CENTRE]) / params[H_F_HALF]
    # 2. controller at theta, discretised
    Ac, Bc, Cc, Dc = controller_at(params, t0, t1)
    Ad, Bd, Cd, Dd = discretize_nb(Ac, Bc, Cc, Dc, h, int(params[H_DISCRETIZATION]))
    # 3. deviations from the trajectory point at the offset wind v_off: v itself (tau = 0),
    # a first-order low-pass of v (tau > 0), or frozen at the initial wind (tau < 0)
    tau = params[H_TAU_OFFSET]
    if tau > 0.0:
        state[n + S_V_OFF] += (h / (tau + h)) * (v - state[n + S_V_OFF])
    elif tau == 0.0:
        state[n + S_V_OFF] = v
    b_op = interp(state[n + S_V_OFF], tv, tb)
    ys = np.empty(_NY)
    ys[0] = (y[Y_OMEGA_G] - params[H_OMEGA_G_NOM]) / params[H_T_Y]
    ys[1] = (y[Y_OMEGA_R] - params[H_OMEGA_R_NOM]) / params[H_T_Y + 1]
    ys[2] = ((y[Y_BETA1] + y[Y_BETA2] + y[Y_BETA3]) / 3.0 - b_op) / params[H_T_Y + 2]
    xc = state[:n].copy()
    us = (Cd @ xc)[0] + (Dd @ ys)[0]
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
    if state[ip] > 0.5:
        state[:n] = _tracking_state(Ad, Bd, Cd, Dd, ys, (params[H_BETA_MIN] - b_op) / params[H_T_U])
    elif clipped == br:
        state[:n] = Ad @ xc + Bd @ ys
    else:
        xn = Ad @ xc + Bd @ ys
        un = (Cd @ xn)[0]
        if (br > clipped and un < (Cd @ xc)[0]) or (br < clipped and un > (Cd @ xc)[0]):
            state[:n] = xn  # moves back toward the admissible range
    br = clipped
    state[n + S_BETA_REF] = br
    u[0] = br
    u[1] = br
    u[2] = br
    u[U_T_G] = params[H_T_G]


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
    beta_limits: tuple[float, float],
    wind_source: str = "oracle",
    fault_source: str = "oracle",
    discretization: str = "tustin",
    wind_params: np.ndarray | None = None,
    fault_params: np.ndarray | None = None,
    diagnosis_params: np.ndarray | None = None,
    offset_time_constant: float = 0.0,
) -> tuple[np.ndarray, int]:
    """Pack a :class:`wtftc.lpv.controller.LoadedController` for :func:`lpv_step`; returns (params, n).

    ``beta_limits`` is the pitch range (beta_min, beta_max) [rad] (``turbine.pitch``); the
    layout is the ``H_*`` header, then the blocks (module docstring).
    """
    mats, n = _pack(ctrl)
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
    h[H_WIND_PARAMS], h[H_WIND_PARAMS_LEN] = off_w, wp.size
    h[H_FAULT_PARAMS], h[H_FAULT_PARAMS_LEN] = off_f, fp.size
    h[H_DIAG_PARAMS], h[H_DIAG_PARAMS_LEN] = off_d, dp.size
    h[H_MATRICES] = off_m
    h[H_V_LO], h[H_V_HI], h[H_F_LO], h[H_F_HI] = vlo, vhi, flo, fhi
    h[H_TAU_OFFSET] = offset_time_constant
    return np.concatenate([h, tr["v"], tr["beta"], mats, wp, fp, dp]).astype(np.float64), n
