"""Effective wind speed estimator (paper ref. [13]; design notes section 6 (docs/design-notes.md)).

Two stages, run at every sample inside the simulation kernel:

1. A steady-state Kalman filter on the two-mass drive train, paper (2)-(4),
   augmented with the aerodynamic torque as a random-walk state,

       x = [omega_r, omega_g, theta_Delta, T_a],   T_a_dot = w,

   driven by the measured generator torque T_g and corrected by the measured
   omega_r and omega_g. The model is linear and time-invariant, so the gain is
   the stationary one (discrete algebraic Riccati equation, solved once in
   Python, in per-unit coordinates because the raw states span 9 orders of
   magnitude).
2. Newton's method inverts paper (1),

       T_a(v, omega_r_hat, beta) = rho*A*v^3*Cp(omega_r_hat*R/v, beta)/(2*omega_r_hat) = T_a_hat,

   for v, warm-started at the previous estimate, on the high-wind branch
   (where dT_a/dv > 0; a step that finds dT_a/dv <= 0 moves to higher wind),
   with every iterate clipped to the configured range. beta is the mean of the
   three measured pitch angles, optionally low-passed (``pitch_filter_time``)
   so that its delay matches the Kalman filter's torque estimate.

Parameter vector layout (``params``, float64) -- owned by this module:

    0 T_s [s]            1 rho*A/2 [kg/m]     2 R [m]
    3 v_min [m/s]        4 v_max [m/s]        5 Newton iterations [-]
    6 Newton tolerance [m/s]                  7 pitch filter coefficient a [-]
    8 N_g [-]            9 omega_g,nom [rad/s] 10 T_g,nom [N m]
    11 K_dt [N m/rad]    12 B_r [N m s/rad]   13 eta_dt [-]   14 B_g [N m s/rad]
    15..30 A_d (4x4, C order)   31..34 B_d (4,) for T_g
    35..42 K (4x2, C order) stationary Kalman gain
    43 n_surf            44..44+n_surf-1 the Cp surface's patch array (wtftc.turbine.aero.CpSurface.patches)

State vector (``state``): ``[omega_r, omega_g, theta_Delta, T_a, T_g,prev,
v_hat, beta_filt]`` in SI units.

References
----------
.. [1] K. Z. Ostergaard, P. Brath, J. Stoustrup, "Estimation of effective wind
   speed", J. Phys.: Conf. Ser. 75, 2007.
.. [2] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, (1)-(4).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import scipy.linalg as sla

from wtftc.control.interface import Y_BETA1, Y_BETA2, Y_BETA3, Y_OMEGA_G, Y_OMEGA_R, Y_T_G
from wtftc.discretize import zoh
from wtftc.params import Turbine
from wtftc.turbine.aero import cp_dlam_patch
from wtftc.turbine.drivetrain import drive_train_matrices

__all__ = [
    "drive_train_observer_model",
    "wind_estimator_params",
    "wind_estimator_state0",
    "wind_estimator_step",
    "invert_aero_torque",
    "N_STATE",
    "WS_V_HAT",
]

N_STATE = 7
WS_V_HAT = 5  # v_hat [m/s] in the state vector (the kernel records it, issue 16)
_H = 15  # start of A_d
_OFF_B = _H + 16
_OFF_K = _OFF_B + 4
_OFF_SURF = _OFF_K + 8  # = 43: n_surf, then the surface


def drive_train_observer_model(turbine: Turbine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous drive-train model with T_a as a state, paper (2)-(4).

    Returns
    -------
    A : (4, 4) ndarray
        d/dt [omega_r, omega_g, theta_Delta, T_a]; T_a is a random walk.
    B : (4,) ndarray
        Input vector of the generator torque T_g [N m].
    C : (2, 4) ndarray
        Measured outputs [omega_r, omega_g].

    Notes
    -----
    eta_dt multiplies the shaft torque that reaches the generator, as in the
    benchmark; the paper has eta_dt = 1.
    """
    a_dt, b_dt = drive_train_matrices(turbine.drive_train)
    a = np.zeros((4, 4))
    a[:3, :3] = a_dt  # (2)-(4)
    a[:3, 3] = b_dt[:, 0]  # (2): T_a/J_r
    bvec = np.zeros(4)
    bvec[:3] = b_dt[:, 1]  # (3): -T_g/J_g
    c = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return a, bvec, c


def wind_estimator_params(
    turbine: Turbine,
    surface,
    *,
    v_range: tuple[float, float] = (18.0, 25.0),
    torque_walk_std: float = 1.0e6,
    speed_process_std: tuple[float, float] = (1e-3, 1e-2),
    newton_iterations: int = 4,
    newton_tolerance: float = 1e-4,
    pitch_filter_time: float = 0.1,
) -> np.ndarray:
    """Pack the estimator's parameter vector (layout in the module docstring).

    Parameters
    ----------
    turbine : wtftc.params.Turbine
        Plant parameters (drive train, generator, measurement noise).
    surface : wtftc.turbine.aero.CpSurface
        The Cp surface the estimator inverts (its ``.patches``, evaluated by
        :func:`wtftc.turbine.aero.cp_dlam_patch`).
    v_range : (float, float)
        Output range [m/s]; every Newton iterate is clipped to it.
    torque_walk_std : float
        Intensity of the aerodynamic-torque random walk [N m/sqrt(s)]: the
        Kalman filter's process noise on T_a is ``torque_walk_std**2 * T_s``
        per sample. Larger: faster, noisier.
    speed_process_std : (float, float)
        Process noise on omega_r and omega_g per sqrt(s) [rad/s/sqrt(s)]
        (unmodelled dynamics: tower, shear, tower shadow).
    newton_iterations : int
        Maximum Newton iterations per sample (warm-started).
    newton_tolerance : float
        Stop when the Newton step is below this [m/s].
    pitch_filter_time : float
        Time constant of a first-order low-pass on the mean measured pitch [s]
        (0: none).

    Notes
    -----
    Defaults (1e6 N m/sqrt(s), 0.1 s) were chosen on 600 s turbulent runs at
    18, 21.5 and 25 m/s (tests/test_wind_estimator.py): a faster filter
    passes more sensor noise, a slower one lags the turbulence. About 0.3 m/s
    of the remaining RMS error is the 3P content of the simulator's v_eff
    (tower shadow and shear on each blade, above 0.5 Hz), which the torque
    estimate cannot follow through the rotor inertia.
    """
    v_lo, v_hi = float(v_range[0]), float(v_range[1])
    if not 0.0 < v_lo < v_hi:
        raise ValueError(f"v_range must satisfy 0 < v_min < v_max, got {v_range}")
    if torque_walk_std <= 0:
        raise ValueError("torque_walk_std must be positive")
    if newton_iterations < 1:
        raise ValueError("newton_iterations must be >= 1")
    ts = turbine.measurement.sample_time
    a, b, c = drive_train_observer_model(turbine)
    ad, bd = zoh(a, b, ts)
    # per-unit scaling of the states for the Riccati equation: x = S z
    s = np.diag([1e-2, 1.0, 4e-5, 1e5])
    si = np.linalg.inv(s)
    q = np.diag(
        [speed_process_std[0] ** 2 * ts, speed_process_std[1] ** 2 * ts, 0.0, torque_walk_std**2 * ts]
    )
    m = turbine.measurement
    r = np.diag([max(m.rotor_speed_std, 1e-6) ** 2, max(m.generator_speed_std, 1e-6) ** 2])
    adz = si @ ad @ s
    cz = c @ s
    qz = si @ q @ si + 1e-12 * np.eye(4)
    pz = sla.solve_discrete_are(adz.T, cz.T, qz, r)
    p = s @ pz @ s  # predicted (a priori) covariance
    gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    if not np.all(np.isfinite(gain)):
        raise ValueError("wind estimator: Kalman gain is not finite")
    alpha = ts / (pitch_filter_time + ts) if pitch_filter_time > 0 else 1.0
    d = turbine.drive_train
    g = turbine.generator
    aero = turbine.aerodynamics
    surf = np.asarray(surface.patches, dtype=np.float64)
    head = [
        ts,
        0.5 * aero.air_density * aero.rotor_area,
        aero.radius,
        v_lo,
        v_hi,
        float(newton_iterations),
        float(newton_tolerance),
        alpha,
        d.gear_ratio,
        g.rated_speed,
        g.rated_torque,
        d.torsion_stiffness,
        d.rotor_friction,
        d.efficiency,
        d.generator_friction,
    ]
    assert len(head) == _H
    return np.concatenate(
        [head, ad.ravel(), bd, gain.ravel(), [float(surf.size)], surf]
    ).astype(np.float64)


def wind_estimator_state0(params: np.ndarray, v0: float) -> np.ndarray:
    """Initial state: the drive train at its full-load steady state, v_hat = v0.

    The steady state follows from (2)-(4) with omega_r = omega_g/N_g:
    eta_dt*K_dt/N_g*theta = T_g + B_g*omega_g, and T_a = K_dt*theta + B_r*omega_r.
    The initial pitch estimate is set by the first sample.
    """
    ng, wg, tg = params[8], params[9], params[10]
    k, br, eta, bg = params[11], params[12], params[13], params[14]
    wr = wg / ng
    theta = (tg + bg * wg) * ng / (eta * k)  # (3) at rest
    ta = k * theta + br * wr  # (2) at rest
    v = min(max(float(v0), params[3]), params[4])
    return np.array([wr, wg, theta, ta, tg, v, math.nan], dtype=np.float64)


@nb.njit(cache=True)
def invert_aero_torque(ta, omega_r, beta, v0, params):
    """Newton solve of T_a(v, omega_r, beta) = ta for v [m/s], paper (1).

    Warm-started at ``v0``; high-wind branch; iterates clipped to
    [params[3], params[4]].
    """
    k_aero = params[1]
    rad = params[2]
    v_lo = params[3]
    v_hi = params[4]
    n_it = int(params[5])
    tol = params[6]
    n_surf = int(params[_OFF_SURF])
    surf = params[_OFF_SURF + 1 : _OFF_SURF + 1 + n_surf]
    v = min(max(v0, v_lo), v_hi)
    if omega_r <= 1e-3:
        return v
    for _ in range(n_it):
        lam = omega_r * rad / v
        cp, dcp_dlam = cp_dlam_patch(lam, beta, surf)
        f = k_aero * v * v * v * cp / omega_r - ta  # (1)
        df = k_aero * v * v / omega_r * (3.0 * cp - lam * dcp_dlam)  # d(1)/dv
        if df <= 1e-9 * max(abs(ta), 1.0):
            step = 0.5  # not on the high-wind branch: move to higher wind
        else:
            step = -f / df
            if step > 2.0:
                step = 2.0
            elif step < -2.0:
                step = -2.0
        v_new = min(max(v + step, v_lo), v_hi)
        done = abs(v_new - v) < tol
        v = v_new
        if done:
            break
    return v


@nb.njit(cache=True, _nrt=False)
def wind_estimator_step(y, state, params):
    """One sample of the estimator: returns v_hat [m/s] and updates ``state``.

    ``y`` is the kernel measurement vector (:mod:`wtftc.control.interface`).
    """
    ad = params[_H:_OFF_B].reshape((4, 4))
    bd = params[_OFF_B:_OFF_K]
    kg = params[_OFF_K:_OFF_SURF].reshape((4, 2))
    # predict with the previous torque sample (zero-order hold); scalars, no allocation (issue 17)
    xp0 = bd[0] * state[4]
    xp1 = bd[1] * state[4]
    xp2 = bd[2] * state[4]
    xp3 = bd[3] * state[4]
    for j in range(4):
        xp0 += ad[0, j] * state[j]
        xp1 += ad[1, j] * state[j]
        xp2 += ad[2, j] * state[j]
        xp3 += ad[3, j] * state[j]
    # correct with measured omega_r, omega_g
    e0 = y[Y_OMEGA_R] - xp0
    e1 = y[Y_OMEGA_G] - xp1
    state[0] = xp0 + kg[0, 0] * e0 + kg[0, 1] * e1
    state[1] = xp1 + kg[1, 0] * e0 + kg[1, 1] * e1
    state[2] = xp2 + kg[2, 0] * e0 + kg[2, 1] * e1
    state[3] = xp3 + kg[3, 0] * e0 + kg[3, 1] * e1
    state[4] = y[Y_T_G]
    beta_m = (y[Y_BETA1] + y[Y_BETA2] + y[Y_BETA3]) / 3.0
    if math.isnan(state[6]):
        state[6] = beta_m
    else:
        state[6] += params[7] * (beta_m - state[6])
    v = invert_aero_torque(state[3], state[0], state[6], state[WS_V_HAT], params)
    state[WS_V_HAT] = v
    return v
