"""Fault diagnosis for the AFTC: estimation of theta_f = omega_n^2 from the pitch angles.

The air-in-oil fault changes the pitch dynamics (5) through zeta(alpha) and
omega_n(alpha), paper (6). Full-load pitch activity excites the actuator, so
the three measured pitch angles and the pitch reference carry enough
information to tell the fault level apart. Two estimators are provided,
selected by :attr:`FaultEstimatorSettings.method`:

``"mm"`` (default) - multiple-model adaptive estimation (paper ref [14])
    A bank of ``n_models`` Kalman filters, one per grid value alpha_i in
    [0, 1]. Each is the exact zero-order-hold discretisation of (5) at
    zeta(alpha_i), omega_n(alpha_i), including the reference delay t_d
    (an integer number of samples plus a fractional part, both exact)::

        x = [beta, beta_dot]                    per blade
        x_{k} = Phi_i x_{k-1} + Gam_a,i u_{k-2-m} + Gam_b,i u_{k-1-m} + w_k
        y_k   = beta_k + v_k,   v ~ N(0, sigma_beta^2)

    with t_d = (m + f) T_s, Phi_i = exp(A_i T_s),
    Gam_a,i = exp(A_i (1-f) T_s) int_0^{f T_s} exp(A_i s) ds B_i and
    Gam_b,i = int_0^{(1-f) T_s} exp(A_i s) ds B_i, A_i = [[0, 1],
    [-omega_n,i^2, -2 zeta_i omega_n,i]], B_i = [0, omega_n,i^2]' (5).
    w_k is white pitch-acceleration noise of spectral density q
    (``process_noise``), Q = q [[T^3/3, T^2/2], [T^2/2, T]]. Each filter
    uses its steady-state Kalman gain K_i and innovation variance S_i (the
    models are time invariant and the noise stationary, so the Riccati
    recursion converges within a few tens of samples; the states are
    initialised from the first measurement).

    Posterior weights, in the log domain::

        l_i <- l_i + sum_b [ -e_{i,b}^2 / (2 S_i) - log(S_i)/2 ]
        l_i <- l_i - logsumexp(l);  p_i = max(exp(l_i), p_floor), renormalised

    where e_{i,b} is the innovation of model i on blade b. The probability
    floor p_floor keeps every model alive so the estimate can follow a
    changing fault. The estimate is theta_f_hat = sum_i p_i omega_n,i^2,
    clipped to the synthesis range [omega_n,ha^2, omega_n,0^2]. With
    ``blades="per_blade"`` each blade has its own weights and the estimate is
    the mean of the three posterior means (the kernel's true theta_f is the
    mean omega_n^2 over the blades).

``"ekf"`` - augmented-state extended Kalman filter
    State [beta_1, beta_dot_1, beta_2, beta_dot_2, beta_3, beta_dot_3,
    theta_f], theta_f a random walk of spectral density ``random_walk``
    [rad^4/s^5]. The pitch blocks use the same exact discretisation at the
    current theta_f (alpha from omega_n = sqrt(theta_f) by (6b), zeta by
    (6a)); the Jacobian column d x_k / d theta_f is a central difference of
    the exact discrete map. Measurements are processed one blade at a time
    (scalar updates, Joseph form).

Rate and range limits. When the pitch saturates in rate (|beta_dot| at
10 deg/s) or reaches its range, the linear model (5) is wrong and its
innovations would bias the weights. At every sample and for every blade,
if any model's predicted |beta_dot| exceeds ``rate_margin`` times the rate
limit, or the predicted pitch or the reference is within
``range_margin_deg`` of the range limits, that blade's innovations are
*not* used for the fault (MM: no likelihood term; EKF: the theta_f gain is
set to zero) for that sample and for ``holdoff_s`` after. The state
estimates are still corrected, and their predictions are clipped to the
rate and range limits, so the filters stay locked to the measured pitch.
No likelihood is accumulated during the first ``startup_s`` either (filter
transient).

Parameter vector layout (``params``, float64; see :func:`fault_estimator_params`)::

    0 method (0 mm, 1 ekf)   1 T_s [s]           2 M (number of models)
    3 per_blade (0/1)        4 R = sigma_beta^2 [rad^2]
    5 p_floor [-]            6 theta_min [rad^2/s^2]   7 theta_max [rad^2/s^2]
    8 rate limit [rad/s]     9 rate_margin [-]
    10 beta_min [rad]        11 beta_max [rad]   12 range margin [rad]
    13 holdoff [samples]     14 startup [samples]
    15 m (delay samples)     16 f (delay fraction [-])
    17 q [rad^2/s^3]         18 random walk [rad^4/s^5]
    19 theta_f,0 (EKF) [rad^2/s^2]   20 EKF initial std [rad^2/s^2]
    21 omega_n,0 22 omega_n,ha [rad/s]   23 zeta_0 24 zeta_ha [-]
    25 output low-pass coefficient T_s/(tau + T_s) [-] (1: no filter)
    26.. per model i (stride 12): theta_i, Phi (4, C order), Gam_a (2),
         Gam_b (2), K (2), S

State layout (``state``): see :func:`fault_estimator_state0`.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Sec. II-C and ref. [14].
.. [2] P. S. Maybeck, "Stochastic models, estimation and control", vol. 2,
   Academic Press 1982, ch. 10 (multiple-model adaptive estimation).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from wtftc.control.fault_estimator_settings import FaultEstimatorSettings
from wtftc.params import Measurement, PitchSystem
from wtftc.turbine.pitch import pitch_discretization, pitch_discretization_nb, zeta_of_theta

__all__ = [
    "FaultEstimatorSettings",
    "fault_estimator_params",
    "fault_estimator_state0",
    "fault_estimator_step",
    "fault_estimator_estimate",
    "fault_estimator_weights",
    "pitch_discretization",
    "model_grid",
    "METHOD_MM",
    "METHOD_EKF",
]

METHOD_MM = 0
METHOD_EKF = 1

# params header indices
_P_METHOD = 0
_P_TS = 1
_P_M = 2
_P_PERBLADE = 3
_P_R = 4
_P_FLOOR = 5
_P_THMIN = 6
_P_THMAX = 7
_P_RATE = 8
_P_RATE_MARGIN = 9
_P_BMIN = 10
_P_BMAX = 11
_P_RANGE_MARGIN = 12
_P_HOLDOFF = 13
_P_STARTUP = 14
_P_DM = 15
_P_DF = 16
_P_Q = 17
_P_RW = 18
_P_TH0 = 19
_P_EKF_STD = 20
_P_WN0 = 21
_P_WNHA = 22
_P_Z0 = 23
_P_ZHA = 24
_P_LP = 25
_HEADER = 26
_STRIDE = 13  # per model: theta, phi (4), gam_a (2), gam_b (2), K (2), s_v, log(s_v)

# state header indices
_S_K = 0  # samples processed
_S_HOLD = 1  # 1..3 hold-off counters per blade [samples]
_S_EST = 4  # last estimate [rad^2/s^2]
_S_BUF = 5  # input buffer, most recent first (length m + 2)


def _process_noise(q: float, ts: float) -> np.ndarray:
    return q * np.array([[ts**3 / 3.0, ts**2 / 2.0], [ts**2 / 2.0, ts]])


def model_grid(pitch: PitchSystem, settings: FaultEstimatorSettings) -> tuple[np.ndarray, np.ndarray]:
    """Fault levels alpha_i [-] and theta_i = omega_n(alpha_i)^2 [rad^2/s^2] of the bank."""
    n = settings.n_models
    if settings.grid == "alpha":
        alpha = np.linspace(0.0, 1.0, n)
    else:
        lo, hi = pitch.omega_n(1.0) ** 2, pitch.omega_n(0.0) ** 2
        if settings.grid == "theta_f":
            th = np.linspace(hi, lo, n)
        else:
            th = np.geomspace(hi, lo, n)
        alpha = pitch.alpha_from_omega_n(np.sqrt(th))  # (6b) inverted
    theta = np.array([pitch.omega_n(float(a)) ** 2 for a in alpha])
    return alpha, theta


def fault_estimator_params(
    pitch: PitchSystem,
    sample_time: float,
    settings: FaultEstimatorSettings | None = None,
    *,
    pitch_std_deg: float | None = None,
) -> np.ndarray:
    """Pack the fault estimator for :func:`fault_estimator_step`.

    Parameters
    ----------
    pitch : PitchSystem
        The pitch actuator the controller is designed for (fault model (6)).
    sample_time : float
        Controller sample time T_s [s].
    settings : FaultEstimatorSettings, optional
        Defaults if None.
    pitch_std_deg : float, optional
        Pitch measurement noise std of the sensor [deg] (pass
        ``turbine.measurement.pitch_std_deg``); used when
        ``settings.measurement_std_deg`` is None. With neither: the paper's
        0.2 deg (II-E, the default of :class:`wtftc.params.Measurement`).

    Returns
    -------
    numpy.ndarray
        Flat float64 parameter vector (layout in the module docstring).
    """
    s = settings if settings is not None else FaultEstimatorSettings()
    if not sample_time > 0:
        raise ValueError(f"sample_time must be > 0 (got {sample_time})")
    if s.measurement_std_deg is not None:
        std_deg = s.measurement_std_deg
    elif pitch_std_deg is not None:
        std_deg = pitch_std_deg
    else:
        std_deg = Measurement.model_fields["pitch_std_deg"].default  # paper II-E
    std = math.radians(std_deg)
    if std <= 0:
        raise ValueError("the pitch measurement noise std must be > 0 for the fault estimator")
    r = std**2
    ts = float(sample_time)
    th_lo = pitch.omega_n(1.0) ** 2
    th_hi = pitch.omega_n(0.0) ** 2
    alpha, theta = model_grid(pitch, s) if s.method == "mm" else (np.zeros(0), np.zeros(0))
    _, _, _, m, f = pitch_discretization(th_hi, pitch.zeta(0.0), ts, pitch.delay)
    head = np.zeros(_HEADER)
    head[_P_METHOD] = METHOD_MM if s.method == "mm" else METHOD_EKF
    head[_P_TS] = ts
    head[_P_M] = theta.size
    head[_P_PERBLADE] = 1.0 if s.blades == "per_blade" else 0.0
    head[_P_R] = r
    head[_P_FLOOR] = s.probability_floor
    head[_P_THMIN] = th_lo
    head[_P_THMAX] = th_hi
    head[_P_RATE] = pitch.rate_limit
    head[_P_RATE_MARGIN] = s.rate_margin
    head[_P_BMIN] = pitch.min_angle
    head[_P_BMAX] = pitch.max_angle
    head[_P_RANGE_MARGIN] = math.radians(s.range_margin_deg)
    head[_P_HOLDOFF] = round(s.holdoff_s / ts)
    head[_P_STARTUP] = round(s.startup_s / ts)
    head[_P_DM] = m
    head[_P_DF] = f
    head[_P_Q] = s.process_noise
    head[_P_RW] = s.random_walk
    head[_P_TH0] = th_hi
    head[_P_EKF_STD] = s.ekf_initial_std
    head[_P_WN0] = pitch.natural_frequency_fault_free
    head[_P_WNHA] = pitch.natural_frequency_high_air
    head[_P_Z0] = pitch.damping_fault_free
    head[_P_ZHA] = pitch.damping_high_air
    head[_P_LP] = ts / (s.output_time_constant_s + ts)
    q = _process_noise(s.process_noise, ts)
    h = np.array([[1.0, 0.0]])
    import scipy.linalg  # here: a stored packing (the simulate path of stored cases) needs no scipy.linalg

    blocks = []
    for a_i, th in zip(alpha, theta, strict=True):
        phi, gam_a, gam_b, _, _ = pitch_discretization(float(th), pitch.zeta(float(a_i)), ts, pitch.delay)
        p = scipy.linalg.solve_discrete_are(phi.T, h.T, q + 1e-18 * np.eye(2), np.array([[r]]))  # prior
        sv = float(p[0, 0] + r)
        k = p[:, 0] / sv
        blk = np.zeros(_STRIDE)
        blk[0] = th
        blk[1:5] = phi.ravel()
        blk[5:7] = gam_a
        blk[7:9] = gam_b
        blk[9:11] = k
        blk[11] = sv
        blk[12] = math.log(sv)  # once here, not 3 times per model and sample (issue 17)
        blocks.append(blk)
    return np.concatenate([head, *blocks]).astype(np.float64)


def _n_buf(params: np.ndarray) -> int:
    return int(params[_P_DM]) + 2


def _layout(params: np.ndarray) -> tuple[int, int, int]:
    """(offset of filter states, offset of log-weights / EKF cov, number of weight sets)."""
    nb_ = _n_buf(params)
    xo = _S_BUF + nb_
    if int(params[_P_METHOD]) == METHOD_MM:
        m = int(params[_P_M])
        nw = 3 if params[_P_PERBLADE] > 0.5 else 1
        return xo, xo + 6 * m, nw
    return xo, xo + 7, 0


def fault_estimator_state0(params: np.ndarray) -> np.ndarray:
    """Initial state for :func:`fault_estimator_step`.

    Layout: ``[k, hold_1, hold_2, hold_3, theta_hat, u buffer (m+2)``, then
    for ``mm`` the filter states (M models x 3 blades x [beta, beta_dot]) and
    the log-weights (1 or 3 sets of M, uniform prior), scratch space
    (6 + 3 M) and the weights themselves (1 or 3 sets of M: the estimate reads
    them, so a sample costs M exponentials, not 2 M + M logs); for ``ekf`` the state
    (7) and its covariance (7 x 7). The filters are initialised from the
    first measurement (k = 0).
    """
    params = np.asarray(params, dtype=np.float64)
    xo, wo, nw = _layout(params)
    if int(params[_P_METHOD]) == METHOD_MM:
        m = int(params[_P_M])
        st = np.zeros(wo + nw * m + 6 + 3 * m + nw * m)  # + scratch + linear weights
        st[wo : wo + nw * m] = -math.log(m)
        st[wo + nw * m + 6 + 3 * m :] = 1.0 / m
        st[_S_EST] = float(np.mean(params[_HEADER :: _STRIDE][:m]))
    else:
        st = np.zeros(wo + 49)
        st[_S_EST] = params[_P_TH0]
    return st


# --------------------------------------------------------------------------- numba kernels


@nb.njit(cache=True)
def _zeta_of_theta(theta, params):
    return zeta_of_theta(theta, params[_P_WN0], params[_P_WNHA], params[_P_Z0], params[_P_ZHA])  # (6)


@nb.njit(cache=True)
def _blocked(b, xb, rb, u_now, params, state):
    """Rate/range check for blade b; returns True when the fault must not be updated."""
    lim = params[_P_RATE]
    bmin = params[_P_BMIN]
    bmax = params[_P_BMAX]
    mar = params[_P_RANGE_MARGIN]
    flag = abs(rb) > params[_P_RATE_MARGIN] * lim
    if xb < bmin + mar or xb > bmax - mar or u_now < bmin + mar or u_now > bmax - mar:
        flag = True
    h = state[_S_HOLD + b]
    if flag:
        state[_S_HOLD + b] = params[_P_HOLDOFF]
        return True
    if h > 0.0:
        state[_S_HOLD + b] = h - 1.0
        return True
    return False


@nb.njit(cache=True)
def _mm_step(y, state, params, u_a, u_b, learn, first):
    m = int(params[_P_M])
    nbuf = int(params[_P_DM]) + 2
    xo = _S_BUF + nbuf
    wo = xo + 6 * m
    perblade = params[_P_PERBLADE] > 0.5
    lim = params[_P_RATE]
    bmin = params[_P_BMIN]
    bmax = params[_P_BMAX]
    if first:
        for i in range(m):
            for b in range(3):
                j = xo + 6 * i + 2 * b
                state[j] = y[3 + b]
                state[j + 1] = 0.0
        return
    # scratch space at the end of the state (no allocation per step):
    # [max predicted rate (3), use flags (3), log-likelihood terms (3 M)]
    so = wo + (3 if perblade else 1) * m
    for b in range(6):
        state[so + b] = 0.0
    lo_ = so + 6
    # views (indices provably >= 0: no negative-index wraparound in the loops, issue 17)
    xs = state[xo : xo + 6 * m]
    pb = params[_HEADER : _HEADER + _STRIDE * m]
    sc = state[so : so + 6]
    ll = state[lo_ : lo_ + 3 * m]
    for i in range(m):
        o = _STRIDE * i
        for b in range(3):
            j = 6 * i + 2 * b
            x0 = xs[j]
            x1 = xs[j + 1]
            p0 = pb[o + 1] * x0 + pb[o + 2] * x1 + pb[o + 5] * u_a + pb[o + 7] * u_b
            p1 = pb[o + 3] * x0 + pb[o + 4] * x1 + pb[o + 6] * u_a + pb[o + 8] * u_b
            if abs(p1) > sc[b]:
                sc[b] = abs(p1)
            xs[j] = p0
            xs[j + 1] = p1
    for b in range(3):
        blk = _blocked(b, xs[2 * b], sc[b], u_b, params, state)
        sc[3 + b] = 1.0 if (learn and not blk) else 0.0
    for i in range(m):
        o = _STRIDE * i
        k0 = pb[o + 9]
        k1 = pb[o + 10]
        sv = pb[o + 11]
        log_sv = pb[o + 12]
        for b in range(3):
            j = 6 * i + 2 * b
            p0 = xs[j]
            p1 = xs[j + 1]
            # the plant saturates: clip the prediction to the rate and range limits
            if p1 > lim:
                p1 = lim
            elif p1 < -lim:
                p1 = -lim
            if p0 > bmax:
                p0 = bmax
            elif p0 < bmin:
                p0 = bmin
            e = y[3 + b] - p0  # innovation
            xs[j] = p0 + k0 * e
            xs[j + 1] = p1 + k1 * e
            ll[3 * i + b] = -0.5 * (e * e / sv + log_sv) if sc[3 + b] > 0.5 else 0.0
    nw = 3 if perblade else 1
    lw = so + 6 + 3 * m  # the linear weights (for the estimate), after the scratch space
    log_floor = math.log(params[_P_FLOOR])
    for w in range(nw):
        any_use = False
        for b in range(3):
            if state[so + 3 + b] > 0.5 and ((not perblade) or b == w):
                any_use = True
        if not any_use:
            continue
        lg = state[wo + w * m : wo + (w + 1) * m]  # log-weights
        ex = state[lw + w * m : lw + (w + 1) * m]
        mx = -1e300
        for i in range(m):
            if perblade:
                acc = ll[3 * i + w]
            else:
                acc = ll[3 * i] + ll[3 * i + 1] + ll[3 * i + 2]
            lg[i] += acc
            if lg[i] > mx:
                mx = lg[i]
        # normalise (log-sum-exp), floor, renormalise: one exp per model and three logs per sample
        # (issue 17; the weights exp(lg - lse) are the e_i/tot of the same exponentials)
        tot = 0.0
        for i in range(m):
            ex[i] = math.exp(lg[i] - mx)
            tot += ex[i]
        log_tot = math.log(tot)
        floor = params[_P_FLOOR]
        tot2 = 0.0
        for i in range(m):
            p = ex[i] / tot
            if p < floor:
                p = floor
                lg[i] = log_floor
            else:
                lg[i] = lg[i] - mx - log_tot
            ex[i] = p
            tot2 += p
        log_tot2 = math.log(tot2)
        for i in range(m):
            lg[i] -= log_tot2
            ex[i] /= tot2


@nb.njit(cache=True)
def _mm_estimate(state, params):
    """Posterior mean of theta_f over the bank(s), from the linear weights that :func:`_mm_step` keeps."""
    m = int(params[_P_M])
    nbuf = int(params[_P_DM]) + 2
    nw = 3 if params[_P_PERBLADE] > 0.5 else 1
    lw = _S_BUF + nbuf + 6 * m + nw * m + 6 + 3 * m
    est = 0.0
    for w in range(nw):
        for i in range(m):
            est += state[lw + w * m + i] * params[_HEADER + _STRIDE * i]
    return est / nw


@nb.njit(cache=True, _nrt=True)
def _ekf_step(y, state, params, u_a, u_b, learn, first):
    nbuf = int(params[_P_DM]) + 2
    xo = _S_BUF + nbuf
    po = xo + 7
    ts = params[_P_TS]
    f = params[_P_DF]
    r = params[_P_R]
    lim = params[_P_RATE]
    bmin = params[_P_BMIN]
    bmax = params[_P_BMAX]
    thmin = params[_P_THMIN]
    thmax = params[_P_THMAX]
    q = params[_P_Q]
    if first:
        for b in range(3):
            state[xo + 2 * b] = y[3 + b]
            state[xo + 2 * b + 1] = 0.0
        state[xo + 6] = params[_P_TH0]
        for k in range(49):
            state[po + k] = 0.0
        for b in range(3):
            d = po + (2 * b) * 7 + 2 * b
            state[d] = r
            state[d + 8] = (5.0 * lim / 10.0) ** 2  # rate std ~ half the limit
        sd = params[_P_EKF_STD]
        state[po + 48] = sd * sd
        return
    th = state[xo + 6]
    phi = np.empty(4)
    ga = np.empty(2)
    gb = np.empty(2)
    tmp = np.empty(4)
    phip = np.empty(4)
    gap = np.empty(2)
    gbp = np.empty(2)
    phim = np.empty(4)
    gam = np.empty(2)
    gbm = np.empty(2)
    pitch_discretization_nb(th, _zeta_of_theta(th, params), ts, f, phi, ga, gb, tmp)
    h = 1e-3 * th
    thp = th + h
    thm = th - h
    pitch_discretization_nb(thp, _zeta_of_theta(thp, params), ts, f, phip, gap, gbp, tmp)
    pitch_discretization_nb(thm, _zeta_of_theta(thm, params), ts, f, phim, gam, gbm, tmp)
    fm = np.zeros((7, 7))
    fm[6, 6] = 1.0
    use = np.zeros(3, dtype=np.bool_)
    for b in range(3):
        j = xo + 2 * b
        x0 = state[j]
        x1 = state[j + 1]
        p0 = phi[0] * x0 + phi[1] * x1 + ga[0] * u_a + gb[0] * u_b
        p1 = phi[2] * x0 + phi[3] * x1 + ga[1] * u_a + gb[1] * u_b
        d0 = ((phip[0] - phim[0]) * x0 + (phip[1] - phim[1]) * x1 + (gap[0] - gam[0]) * u_a
              + (gbp[0] - gbm[0]) * u_b) / (2.0 * h)
        d1 = ((phip[2] - phim[2]) * x0 + (phip[3] - phim[3]) * x1 + (gap[1] - gam[1]) * u_a
              + (gbp[1] - gbm[1]) * u_b) / (2.0 * h)
        blk = _blocked(b, p0, abs(p1), u_b, params, state)
        use[b] = learn and not blk
        if p1 > lim:
            p1 = lim
            d1 = 0.0
        elif p1 < -lim:
            p1 = -lim
            d1 = 0.0
        if p0 > bmax:
            p0 = bmax
        elif p0 < bmin:
            p0 = bmin
        state[j] = p0
        state[j + 1] = p1
        i0 = 2 * b
        fm[i0, i0] = phi[0]
        fm[i0, i0 + 1] = phi[1]
        fm[i0 + 1, i0] = phi[2]
        fm[i0 + 1, i0 + 1] = phi[3]
        fm[i0, 6] = d0
        fm[i0 + 1, 6] = d1
    p = np.empty((7, 7))
    for a in range(7):
        for c in range(7):
            p[a, c] = state[po + 7 * a + c]
    p = fm @ p @ fm.T
    q00 = q * ts**3 / 3.0
    q01 = q * ts**2 / 2.0
    q11 = q * ts
    for b in range(3):
        i0 = 2 * b
        p[i0, i0] += q00
        p[i0, i0 + 1] += q01
        p[i0 + 1, i0] += q01
        p[i0 + 1, i0 + 1] += q11
    p[6, 6] += params[_P_RW] * ts
    x = np.empty(7)
    for a in range(7):
        x[a] = state[xo + a]
    kv = np.empty(7)
    mrow = np.empty((7, 7))
    for b in range(3):
        i0 = 2 * b
        sv = p[i0, i0] + r
        e = y[3 + b] - x[i0]
        for a in range(7):
            kv[a] = p[a, i0] / sv
        if not use[b]:
            kv[6] = 0.0
        for a in range(7):
            x[a] += kv[a] * e
        # Joseph form: P = (I - K H) P (I - K H)' + K R K'
        for a in range(7):
            for c in range(7):
                mrow[a, c] = p[a, c] - kv[a] * p[i0, c]
        for a in range(7):
            for c in range(7):
                p[a, c] = mrow[a, c] - mrow[a, i0] * kv[c] + r * kv[a] * kv[c]
    if x[6] < thmin:
        x[6] = thmin
    elif x[6] > thmax:
        x[6] = thmax
    for a in range(7):
        state[xo + a] = x[a]
    for a in range(7):
        for c in range(7):
            state[po + 7 * a + c] = 0.5 * (p[a, c] + p[c, a])


@nb.njit(cache=True, _nrt=False)
def fault_estimator_step(y, beta_ref_prev, state, params):
    """One 100 Hz step of the fault estimator; mutates ``state``.

    Parameters
    ----------
    y : numpy.ndarray
        Kernel measurement vector (uses ``y[Y_BETA1..Y_BETA3]`` = y[3:6], measured
        pitch angles [rad]).
    beta_ref_prev : float
        Collective pitch reference [rad] the controller sent at the previous sample.
    state : numpy.ndarray
        Estimator state from :func:`fault_estimator_state0`.
    params : numpy.ndarray
        From :func:`fault_estimator_params`.

    Returns
    -------
    float
        theta_f_hat = omega_n^2 estimate [rad^2/s^2], clipped to
        [omega_n,ha^2, omega_n,0^2].
    """
    nbuf = int(params[_P_DM]) + 2
    k = state[_S_K]
    first = k < 0.5
    if first:
        for j in range(nbuf):
            state[_S_BUF + j] = beta_ref_prev
    else:
        for j in range(nbuf - 1, 0, -1):
            state[_S_BUF + j] = state[_S_BUF + j - 1]
        state[_S_BUF] = beta_ref_prev
    mdel = int(params[_P_DM])
    u_b = state[_S_BUF + mdel]  # u_{k-1-m}
    u_a = state[_S_BUF + mdel + 1]  # u_{k-2-m}
    learn = k >= params[_P_STARTUP]
    if int(params[_P_METHOD]) == METHOD_MM:
        _mm_step(y, state, params, u_a, u_b, learn, first)
        est = _mm_estimate(state, params)
    else:
        _ekf_step(y, state, params, u_a, u_b, learn, first)
        est = state[_S_BUF + nbuf + 6]
    lo = params[_P_THMIN]
    hi = params[_P_THMAX]
    if est < lo:
        est = lo
    elif est > hi:
        est = hi
    if not first:
        est = state[_S_EST] + params[_P_LP] * (est - state[_S_EST])  # output low-pass
    state[_S_K] = k + 1.0
    state[_S_EST] = est
    return est


def fault_estimator_estimate(state: np.ndarray) -> float:
    """Last estimate theta_f_hat [rad^2/s^2] held in a state vector."""
    return float(state[_S_EST])


def fault_estimator_weights(state: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Posterior weights [-] of the bank, shape (n_sets, M) (mm only; 1 or 3 sets)."""
    if int(params[_P_METHOD]) != METHOD_MM:
        raise ValueError("posterior weights exist only for method 'mm'")
    m = int(params[_P_M])
    _, wo, nw = _layout(params)
    return np.exp(state[wo : wo + nw * m].reshape(nw, m))
