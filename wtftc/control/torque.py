"""Generator-torque law over the whole operating region (partial load and the transition).

Every pitch controller (reference PI, AFTC, PFTC) runs with the same torque law,
so below-rated dips behave as on a real turbine (issue 14). With omega_g the
measured generator speed [rad/s] and T_rated = P_g,nom/(eta_g*omega_g,nom) [N m]:

    region 2   (omega_g <= omega_2):          T_g = K*omega_g^2
    region 2.5 (omega_2 < omega_g < omega_3): T_g = K*omega_2^2 + (T_rated - K*omega_2^2)
                                                    * (omega_g - omega_2)/(omega_3 - omega_2)
    region 3   (omega_g >= omega_3):          T_g = T_rated   (paper: constant full-load torque)

with omega_2, omega_3 = ``transition_start_fraction``, ``transition_end_fraction`` times
omega_g,nom. Region 2 is the benchmark's partial-load law (Odgaard et al. 2009, mode 1:
optimal tip-speed ratio); region 2.5 is the linear transition of the NREL 5 MW
baseline (Jonkman et al. 2009). The law is continuous in omega_g, so there is no
mode switch and no torque bump at the hand-over. The pitch controllers regulate
omega_g to omega_g,nom > omega_3: below rated the speed error is negative and
their anti-windup holds the pitch at its lower limit.

The optimal gain, unless set in the config, comes from the Cp surface at the
lower pitch limit beta_min (where the pitch sits below rated):

    K = rho*A*R^3*Cp_max/(2*lambda_opt^3*N_g^3) * eta_dt          [N m s^2/rad^2]

(from (1) with omega_r = omega_g/N_g and lambda = lambda_opt; friction neglected).

Parameter vector (``params``, float64): 0 enabled (0/1), 1 K [N m s^2/rad^2],
2 omega_2 [rad/s], 3 omega_3 [rad/s], 4 T_rated [N m]. An empty vector means
no torque law (the controller's own constant torque is used).

References
----------
.. [1] P. F. Odgaard, J. Stoustrup, M. Kinnaert, "Fault tolerant control of wind
   turbines - a benchmark model", IFAC SAFEPROCESS 2009, Sec. 4.
.. [2] J. Jonkman, S. Butterfield, W. Musial, G. Scott, "Definition of a 5-MW
   reference wind turbine", NREL/TP-500-38060, 2009, Sec. 7.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from wtftc.params import Turbine
from wtftc.turbine.drivetrain import steady_twist

__all__ = [
    "TQ_ENABLED", "TQ_K", "TQ_W2", "TQ_W3", "TQ_TRATED", "N_TQ",
    "torque_law", "optimal_gain", "stored_optimal_gain", "gain_key", "torque_params", "torque_reference",
    "SteadyState", "steady_state",
]

TQ_ENABLED = 0  # 1.0: the law replaces the controller's torque reference
TQ_K = 1  # optimal gain K [N m s^2/rad^2]
TQ_W2 = 2  # omega_2 [rad/s], end of region 2
TQ_W3 = 3  # omega_3 [rad/s], rated torque reached
TQ_TRATED = 4  # T_rated [N m]
N_TQ = 5


@nb.njit(cache=True)
def torque_law(omega_g, params):
    """Generator torque reference [N m] at the measured generator speed omega_g [rad/s]."""
    k = params[TQ_K]
    w2 = params[TQ_W2]
    w3 = params[TQ_W3]
    t_rated = params[TQ_TRATED]
    w = max(omega_g, 0.0)
    if w >= w3:
        return t_rated  # region 3
    t2 = k * w2 * w2
    if w <= w2:
        return k * w * w  # region 2, benchmark mode 1
    return t2 + (t_rated - t2) * (w - w2) / (w3 - w2)  # region 2.5


def optimal_gain(turbine: Turbine, surface) -> tuple[float, float, float]:
    """(K [N m s^2/rad^2], lambda_opt [-], Cp_max [-]) at the lower pitch limit beta_min."""
    from scipy.optimize import minimize_scalar

    from wtftc.turbine.aero import cp_ct_grad

    beta = turbine.pitch.min_angle
    lo, hi = surface.lambda_range
    lam = np.linspace(lo, hi, 2001)
    c = np.asarray(cp_ct_grad(lam, np.full_like(lam, beta), surface)[0], float)
    i = int(np.argmax(c))
    a, b = lam[max(i - 1, 0)], lam[min(i + 1, lam.size - 1)]
    res = minimize_scalar(lambda x: -float(cp_ct_grad(x, beta, surface)[0]), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-10})
    lam_opt = float(res.x)
    cp_max = float(cp_ct_grad(lam_opt, beta, surface)[0])
    a_ = turbine.aerodynamics
    d = turbine.drive_train
    k = a_.air_density * a_.rotor_area * a_.radius**3 * cp_max / (2.0 * lam_opt**3 * d.gear_ratio**3) * d.efficiency
    return k, lam_opt, cp_max


#: The package files :func:`optimal_gain` depends on (this module, the Cp surface, the parameter classes)
GAIN_SOURCES = ("control/torque.py", "turbine", "params.py")
_GAIN_FORMAT = 1


def gain_key(turbine: Turbine, surface) -> str:
    """Content address [hex] of :func:`optimal_gain`'s result: turbine, surface data and code."""
    from wtftc._store import turbine_surface_key

    return turbine_surface_key(_GAIN_FORMAT, GAIN_SOURCES, turbine, surface)


def stored_optimal_gain(turbine: Turbine, surface, cache_dir: Path) -> tuple[float, float, float]:
    """:func:`optimal_gain`, kept in ``cache_dir/optimal-gain-<key>.json`` (:func:`gain_key`, :mod:`wtftc._store`).

    The floats read back bit-identical, so a stored gain gives the same torque law; a run of
    stored cases then needs no scipy.optimize (issue 17). A missing, unreadable or foreign
    record is recomputed and rewritten.
    """
    from wtftc._store import kept

    def three_floats(v) -> tuple[float, float, float]:
        k, lam, cp = (float(x) for x in v)  # ValueError unless exactly three
        return k, lam, cp

    key = gain_key(turbine, surface)
    return kept(Path(cache_dir) / f"optimal-gain-{key}.json", key, _GAIN_FORMAT,
                lambda: optimal_gain(turbine, surface), three_floats, list)


_GAINS: dict[str, tuple[float, float, float]] = {}


def torque_params(turbine: Turbine, surface, *, cache_dir: Path | None = None) -> np.ndarray:
    """Pack the torque law of ``turbine.torque_control`` (layout ``TQ_*``); empty when disabled.

    ``cache_dir``: where the optimal gain is stored (:func:`stored_optimal_gain`); None computes it.
    """
    tc = turbine.torque_control
    if not tc.partial_load:
        return np.zeros(0)
    if tc.optimal_gain is not None:
        k = tc.optimal_gain
    elif cache_dir is not None:  # once per process (as the PI tunings), then from the stored record
        key = gain_key(turbine, surface)
        if key not in _GAINS:
            _GAINS[key] = stored_optimal_gain(turbine, surface, cache_dir)
        k = _GAINS[key][0]
    else:
        k = optimal_gain(turbine, surface)[0]
    g = turbine.generator
    p = np.zeros(N_TQ)
    p[TQ_ENABLED] = 1.0
    p[TQ_K] = k
    p[TQ_W2] = tc.transition_start_fraction * g.rated_speed
    p[TQ_W3] = tc.transition_end_fraction * g.rated_speed
    p[TQ_TRATED] = g.rated_torque
    if k * p[TQ_W2] ** 2 >= g.rated_torque:
        from wtftc.errors import ConfigError

        lim = math.sqrt(g.rated_torque / k) / g.rated_speed
        raise ConfigError([
            f"turbine '{turbine.name}': torque_control.transition_start_fraction: K*omega_2^2 = "
            f"{k * p[TQ_W2] ** 2:.4g} N m reaches the rated torque {g.rated_torque:.4g} N m before the "
            f"transition (got {tc.transition_start_fraction:g}; expected < {lim:.3f} with K = {k:.4g} N m s^2/rad^2)"
        ])
    return p


def torque_reference(omega_g, turbine: Turbine, surface) -> np.ndarray:
    """The law at an array of generator speeds [rad/s]; constant rated torque when disabled [N m]."""
    p = torque_params(turbine, surface)
    w = np.atleast_1d(np.asarray(omega_g, float))
    if p.size == 0:
        return np.full_like(w, turbine.generator.rated_torque)
    return np.array([torque_law(float(x), p) for x in w])


@dataclass(frozen=True)
class SteadyState:
    """Steady state of the turbine under the torque law, pitch at beta_min (partial load).

    Attributes: v [m/s], omega_r, omega_g [rad/s], beta [rad], T_g [N m], theta_delta [rad].
    """

    v: float
    omega_r: float
    omega_g: float
    beta: float
    T_g: float
    theta_delta: float


def steady_state(v: float, turbine: Turbine, surface) -> SteadyState:
    """Steady partial-load state at the wind v [m/s] with the pitch at beta_min.

    Solves (1)-(4) at rest, T_a(v, omega_r, beta_min) - B_r*omega_r =
    N_g*(B_g*omega_g + T_g(omega_g))/eta_dt, for the highest generator speed
    at or below rated (the stable, high-lambda root). Raises ValueError when
    the wind is above rated (no root below omega_g,nom: use the full-load
    operating point) or the torque law is disabled.
    """
    from wtftc.turbine.aero import aerodynamic_torque

    p = torque_params(turbine, surface)
    if p.size == 0:
        raise ValueError("torque_control.partial_load is false: no partial-load steady state")
    d = turbine.drive_train
    beta = turbine.pitch.min_angle
    ng = d.gear_ratio
    w_rated = turbine.generator.rated_speed
    lam_lo, lam_hi = surface.lambda_range
    r = turbine.aerodynamics.radius

    def g(wg: float) -> float:
        wr = wg / ng
        ta = float(np.asarray(aerodynamic_torque(v, wr, beta, turbine, surface)).ravel()[0])
        return ta - d.rotor_friction * wr - ng * (d.generator_friction * wg + torque_law(wg, p)) / d.efficiency

    # generator speeds whose tip-speed ratio lies on the surface, from rated downwards
    w_hi = min(w_rated, lam_hi * v * ng / r)
    w_lo = lam_lo * v * ng / r
    if w_hi <= w_lo:
        raise ValueError(f"v = {v:g} m/s: no tip-speed ratio on the Cp surface below rated speed")
    grid = np.linspace(w_hi, w_lo, 400)
    vals = np.array([g(w) for w in grid])
    if vals[0] > 0 and w_hi >= w_rated:
        raise ValueError(f"v = {v:g} m/s is above rated: the rotor accelerates past omega_g,nom at beta_min")
    idx = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if idx.size == 0:
        raise ValueError(f"v = {v:g} m/s: no steady partial-load state on the Cp surface")
    from scipy.optimize import brentq

    j = int(idx[0])
    wg = float(brentq(g, grid[j + 1], grid[j], xtol=1e-12))
    tg = float(torque_law(wg, p))
    theta = steady_twist(d, wg, tg)  # (3) at rest
    return SteadyState(v=float(v), omega_r=wg / ng, omega_g=wg, beta=beta, T_g=tg, theta_delta=theta)
