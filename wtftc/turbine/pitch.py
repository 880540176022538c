"""Pitch actuator, paper (5)-(6): the air content's omega_n and zeta, the exact (rate-limited) step.

Each blade follows the second-order model (5)::

    beta'' = -2 zeta omega_n beta' - omega_n^2 (beta - beta_ref(t - t_d))            (5)

with zeta and omega_n set by the fault level alpha in [0, 1] (7 % -> 15 % air
in the hydraulic oil)::

    zeta(alpha)    = (1 - alpha) zeta_0 + alpha zeta_ha                              (6a)
    omega_n(alpha) = (1 - alpha) omega_n,0 + alpha omega_n,ha                        (6b)

(:meth:`wtftc.params.PitchSystem.zeta` / ``omega_n`` are the Python side of (6);
:func:`air_content_mix` the compiled one, pinned to them by
``tests/test_turbine_twins.py``). Used by the simulation kernel (the exact step
with the slew limit |beta'| <= r, :func:`rate_limited_step`), the fault
estimator (:func:`pitch_discretization`, its compiled twin
:func:`pitch_discretization_nb`, :func:`zeta_of_theta`) and the LPV model
(omega_n^2 = theta_f as the scheduling parameter, :mod:`wtftc.lpv.model`).

Two closed forms of exp(A h) of (5) exist, in omega_n (:func:`transition`, the
kernel's) and in theta = omega_n^2 (:func:`transition_theta`, the fault
estimator's); both are kept bit for bit (the metrics and the estimator's
numbers depend on them) and pinned to each other and to ``scipy.linalg.expm``.

References
----------
C. Sloth, T. Esbensen and J. Stoustrup, "Active and passive fault-tolerant
LPV control of wind turbines", ACC 2010, Sec. II-C.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from wtftc import _jit  # noqa: F401  (numba cache folder)
from wtftc.discretize import zoh

__all__ = [
    "air_content_mix",
    "zeta_of_theta",
    "transition",
    "free_response",
    "rate_limited_step",
    "transition_theta",
    "continuous",
    "pitch_discretization",
    "pitch_discretization_nb",
]


@nb.njit(cache=True, inline='always')
def air_content_mix(alpha, fault_free, high_air):
    """(6a) / (6b): (1 - alpha)*fault_free + alpha*high_air, for zeta [-] or omega_n [rad/s]."""
    return (1.0 - alpha) * fault_free + alpha * high_air  # (6a), (6b)


@nb.njit(cache=True)
def zeta_of_theta(theta, wn0, wnha, z0, zha):
    """zeta [-] at theta = omega_n^2 [rad^2/s^2]: alpha from the inverse of (6b), then (6a)."""
    a = (wn0 - math.sqrt(theta)) / (wn0 - wnha)  # inverse of (6b)
    return (1.0 - a) * z0 + a * zha  # (6a)


@nb.njit(cache=True)
def transition(wn, zeta, h):
    """exp(A h) of (5) in closed form, A = [[0, 1], [-wn^2, -2 zeta wn]]: (f00, f01, f10, f11) [-, s, 1/s, -].

    The exact step of x' = A x + [0, wn^2] u with u held is x(h) - u = exp(A h) (x(0) - u);
    wn [rad/s], zeta [-], h [s]. Under-, over- and critically damped branches.
    """
    s = zeta * wn
    if zeta < 1.0 - 1e-9:
        wd = wn * math.sqrt(1.0 - zeta * zeta)
        e = math.exp(-s * h)
        c = math.cos(wd * h)
        sn = math.sin(wd * h)
        f00 = e * (c + s / wd * sn)
        f01 = e * sn / wd
        f10 = -e * wn * wn * sn / wd
        f11 = e * (c - s / wd * sn)
    elif zeta > 1.0 + 1e-9:
        q = wn * math.sqrt(zeta * zeta - 1.0)
        r1 = -s + q
        r2 = -s - q
        e1 = math.exp(r1 * h)
        e2 = math.exp(r2 * h)
        f00 = (r1 * e2 - r2 * e1) / (r1 - r2)
        f01 = (e1 - e2) / (r1 - r2)
        f10 = -wn * wn * f01
        f11 = (r1 * e1 - r2 * e2) / (r1 - r2)
    else:
        e = math.exp(-wn * h)
        f00 = e * (1.0 + wn * h)
        f01 = e * h
        f10 = -wn * wn * e * h
        f11 = e * (1.0 - wn * h)
    return f00, f01, f10, f11


@nb.njit(cache=True)
def free_response(b0, bd0, br, wn, ze, t):
    """(beta, beta') [rad, rad/s] after t [s] of (5) from (b0, bd0) with the reference br held, no limits."""
    f00, f01, f10, f11 = transition(wn, ze, t)
    e0 = b0 - br
    return br + f00 * e0 + f01 * bd0, f10 * e0 + f11 * bd0


@nb.njit(cache=True)
def rate_limited_step(b0, bd0, br, wn, ze, rate, h):
    """Exact step of (5) with the slew limit |beta'| <= rate, over h.

    Alternates saturated motion (beta' = +-rate while the free dynamics push
    outward; the exit time is explicit because beta is linear there) and free
    motion (closed form, with the first crossing of |beta'| = rate found by
    bisection). Returns (beta, beta', integral of beta'^2 over h).
    """
    b = b0
    bd = bd0
    t_rem = h
    integ = 0.0
    w2 = wn * wn
    free = False
    for _ in range(16):
        if t_rem <= 1e-15:
            break
        acc = -2.0 * ze * wn * bd - w2 * (b - br)  # (5)
        if not free and abs(bd) >= rate * (1.0 - 1e-12) and acc * bd > 0.0:
            sg = 1.0 if bd > 0.0 else -1.0
            t_exit = (-2.0 * ze * wn * rate - w2 * sg * (b - br)) / (w2 * rate)
            dt = min(max(t_exit, 0.0), t_rem)
            b += sg * rate * dt
            bd = sg * rate
            integ += rate * rate * dt
            t_rem -= dt
            free = True  # the saturation ends here: free motion next
            continue
        b1, bd1 = free_response(b, bd, br, wn, ze, t_rem)
        bm, bdm = free_response(b, bd, br, wn, ze, 0.5 * t_rem)
        if abs(bd1) <= rate and abs(bdm) <= rate:
            integ += t_rem / 6.0 * (bd * bd + 4.0 * bdm * bdm + bd1 * bd1)
            b = b1
            bd = bd1
            t_rem = 0.0
            break
        # first crossing: scan, then bisect
        t_hi = t_rem
        for j in range(1, 9):
            tt = t_rem * j / 8.0
            _, dd = free_response(b, bd, br, wn, ze, tt)
            if abs(dd) > rate:
                t_hi = tt
                break
        t_lo = 0.0
        for _ in range(50):
            tm = 0.5 * (t_lo + t_hi)
            _, dd = free_response(b, bd, br, wn, ze, tm)
            if abs(dd) > rate:
                t_hi = tm
            else:
                t_lo = tm
        tc = t_hi
        bc, bdc = free_response(b, bd, br, wn, ze, tc)
        _, bdh = free_response(b, bd, br, wn, ze, 0.5 * tc)
        integ += tc / 6.0 * (bd * bd + 4.0 * bdh * bdh + rate * rate)
        b = bc
        bd = rate if bdc > 0.0 else -rate
        t_rem -= tc
        free = False
    return b, bd, integ


@nb.njit(cache=True)
def transition_theta(theta, zeta, tau, out):
    """exp(A tau) of (5) in closed form in theta = omega_n^2 [rad^2/s^2]; out = [E00, E01, E10, E11].

    The fault estimator's form (it schedules on theta); :func:`transition` is the kernel's (in
    omega_n), and ``tests/test_turbine_twins.py`` pins the two and ``scipy.linalg.expm`` together.
    """
    wn = math.sqrt(theta)
    sig = -zeta * wn
    d = zeta * zeta - 1.0
    if d < -1e-12:
        wd = wn * math.sqrt(-d)
        c = math.cos(wd * tau)
        s = math.sin(wd * tau) / wd
    elif d > 1e-12:
        wd = wn * math.sqrt(d)
        c = math.cosh(wd * tau)
        s = math.sinh(wd * tau) / wd
    else:
        c = 1.0
        s = tau
    ex = math.exp(sig * tau)
    # exp(A t) = e^{sig t} [c I + s (A - sig I)], A = [[0, 1], [-wn^2, -2 zeta wn]]
    out[0] = ex * (c - s * sig)
    out[1] = ex * s
    out[2] = ex * s * (-theta)
    out[3] = ex * (c + s * (-2.0 * zeta * wn - sig))


@nb.njit(cache=True)
def pitch_discretization_nb(theta, zeta, ts, f, phi, ga, gb, tmp):
    """Exact ZOH discretisation of (5) with fractional delay f (njit twin of :func:`pitch_discretization`)."""
    transition_theta(theta, zeta, ts, phi)
    # int_0^tau e^{As} ds B = (e^{A tau} - I) A^-1 B, A^-1 B = [-1, 0]'
    transition_theta(theta, zeta, (1.0 - f) * ts, tmp)
    gb[0] = 1.0 - tmp[0]
    gb[1] = -tmp[2]
    if f > 0.0:
        e = np.empty(4)
        transition_theta(theta, zeta, f * ts, e)
        g0 = 1.0 - e[0]
        g1 = -e[2]
        ga[0] = tmp[0] * g0 + tmp[1] * g1
        ga[1] = tmp[2] * g0 + tmp[3] * g1
    else:
        ga[0] = 0.0
        ga[1] = 0.0


def continuous(theta: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of (5) in theta = omega_n^2 [rad^2/s^2]: x = [beta, beta'], input beta_ref."""
    wn = math.sqrt(theta)
    a = np.array([[0.0, 1.0], [-theta, -2.0 * zeta * wn]])  # (5)
    b = np.array([0.0, theta])
    return a, b


def pitch_discretization(
    theta: float, zeta: float, sample_time: float, delay: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Exact ZOH discretisation of the pitch model (5) with a reference delay.

    Parameters
    ----------
    theta : float
        omega_n^2 [rad^2/s^2].
    zeta : float
        Damping ratio [-].
    sample_time : float
        T_s [s].
    delay : float
        t_d [s], written t_d = (m + f) T_s with integer m >= 0, 0 <= f < 1.

    Returns
    -------
    phi : numpy.ndarray
        (2, 2) state transition exp(A T_s).
    gam_a : numpy.ndarray
        (2,) input vector of u_{k-2-m} (acts over the first f T_s).
    gam_b : numpy.ndarray
        (2,) input vector of u_{k-1-m} (acts over the last (1-f) T_s).
    m : int
        Whole samples of delay.
    f : float
        Fractional delay [-].

    Notes
    -----
    x_k = phi x_{k-1} + gam_a u_{k-2-m} + gam_b u_{k-1-m}, where u_j is the
    reference sent at sample j and held for one sample.
    """
    ratio = delay / sample_time
    m = int(math.floor(ratio + 1e-9))
    f = max(ratio - m, 0.0)
    if f < 1e-9:
        f = 0.0
    a, b = continuous(theta, zeta)
    phi, _ = zoh(a, b, sample_time)
    e_late, gam_b = zoh(a, b, (1.0 - f) * sample_time)
    if f > 0.0:
        _, g_early = zoh(a, b, f * sample_time)
        gam_a = e_late @ g_early
    else:
        gam_a = np.zeros(2)
    return phi, gam_a, gam_b, m, f
