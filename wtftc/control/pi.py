"""Reference PI pitch controller (the benchmark's full-load baseline).

Collective pitch from the generator-speed error, with constant generator
torque (paper Sec. IV; Odgaard et al. 2009):

    e      = omega_g,meas - omega_g,nom                 [rad/s]
    I_k    = clip(I_{k-1} + K_i*T_s*e_k, beta_min, beta_max)   [deg]
    beta_r = clip(K_p*e_k + I_k, beta_min, beta_max)    [deg]

The integrator clamp is the anti-windup. Gains are in deg/(rad/s) and
deg/(rad/s)/s as in the benchmark (K_p = 4, K_i = 1).

Parameter vector layout (``params``), all float64:

    0 K_p [deg/(rad/s)]        1 K_i [deg/(rad s)]
    2 omega_g,nom [rad/s]      3 beta_min [deg]      4 beta_max [deg]
    5 T_g,ref [N m]            6 scheduled (0 or 1)
    7 n_sched (number of schedule points, 0 if unscheduled)
    8 .. 8+n_sched-1          schedule pitch breakpoints beta [deg]
    8+n_sched .. 8+2n_sched-1 gain factors at those breakpoints [-]

When scheduled, both gains are multiplied by the factor interpolated at the
current integrator pitch (industry practice: gains scale with
1/|dT_a/dbeta| along the operating trajectory).

State vector (``state0``): ``[I]`` the integrator [deg].

References
----------
.. [1] P. F. Odgaard, J. Stoustrup, M. Kinnaert, "Fault tolerant control of
   wind turbines - a benchmark model", 2009, Sec. 4 (baseline controller).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from wtftc.sim.interface import KIND_PI, U_T_G, Y_OMEGA_G, Y_TS, ControllerSpec

__all__ = ["pi_step", "reference_pi"]


@nb.njit(cache=True)
def _interp(x, xp, fp):
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    for i in range(n - 1):
        if x <= xp[i + 1]:
            w = (x - xp[i]) / (xp[i + 1] - xp[i])
            return fp[i] + w * (fp[i + 1] - fp[i])
    return fp[n - 1]


@nb.njit(cache=True)
def pi_step(t, y, state, params, u):
    """Kernel step of the reference PI; see the module docstring for layouts."""
    kp = params[0]
    ki = params[1]
    w_nom = params[2]
    b_lo = params[3]
    b_hi = params[4]
    ts = y[Y_TS]
    if params[6] > 0.5:
        n = int(params[7])
        f = _interp(state[0], params[8 : 8 + n], params[8 + n : 8 + 2 * n])
        kp = kp * f
        ki = ki * f
    e = y[Y_OMEGA_G] - w_nom  # generator speed error [rad/s]
    integ = state[0] + ki * ts * e
    integ = min(max(integ, b_lo), b_hi)  # anti-windup clamp [deg]
    state[0] = integ
    b = min(max(kp * e + integ, b_lo), b_hi)  # [deg]
    br = b * math.pi / 180.0
    u[0] = br
    u[1] = br
    u[2] = br
    u[U_T_G] = params[5]


def reference_pi(
    *,
    kp: float = 4.0,
    ki: float = 1.0,
    rated_generator_speed: float = 162.0,
    beta_min_deg: float = -2.0,
    beta_max_deg: float = 90.0,
    generator_torque: float,
    beta0_deg: float = 0.0,
    schedule_beta_deg: np.ndarray | None = None,
    schedule_factor: np.ndarray | None = None,
    name: str = "reference",
) -> ControllerSpec:
    """Build the kernel spec of the reference PI.

    Parameters
    ----------
    kp, ki : float
        Proportional [deg/(rad/s)] and integral [deg/(rad/s)/s] gains.
    rated_generator_speed : float
        Speed reference omega_g,nom [rad/s].
    beta_min_deg, beta_max_deg : float
        Output and integrator clamp [deg].
    generator_torque : float
        Constant full-load torque reference [N m].
    beta0_deg : float
        Initial integrator value [deg] (the steady pitch at the initial wind).
    schedule_beta_deg, schedule_factor : numpy.ndarray, optional
        Gain schedule: factor [-] against pitch [deg]. None: unscheduled.
    """
    if schedule_beta_deg is None:
        sched = np.zeros(0)
        flag, n = 0.0, 0
    else:
        sb = np.asarray(schedule_beta_deg, float)
        sf = np.asarray(schedule_factor, float)
        if sb.shape != sf.shape or sb.ndim != 1 or sb.size < 2 or np.any(np.diff(sb) <= 0):
            raise ValueError("schedule needs increasing pitch breakpoints and matching factors")
        sched = np.concatenate([sb, sf])
        flag, n = 1.0, sb.size
    p = np.concatenate(
        [[kp, ki, rated_generator_speed, beta_min_deg, beta_max_deg, generator_torque, flag, n], sched]
    ).astype(np.float64)
    return ControllerSpec(
        name=name,
        kind=KIND_PI,
        params=p,
        state0=np.array([beta0_deg], dtype=np.float64),
        info={"kp": kp, "ki": ki, "scheduled": bool(flag)},
    )
