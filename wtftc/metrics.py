"""Performance metrics of a closed-loop run (paper Sec. IV, Table I).

Table I of the paper compares controllers by two integrals over the run:

- ``ise_omega_g`` = int (omega_g - omega_g,nom)^2 dt   [rad^2/s]
  (generator speed error, with omega_g the *true* generator speed);
- ``ise_beta_dot`` = int beta_dot^2 dt                [deg^2/s]
  (pitch activity, beta_dot the *true* pitch rate of the actuator output,
  averaged over the three blades).

Both are accumulated by the simulation kernel at the full sample rate
(:mod:`wtftc.sim.kernel`); this module reads them from the
:class:`~wtftc.sim.result.SimResult` and adds secondary metrics computed from
the decimated series. We use the true pitch, not the measured one: the
measured pitch carries 0.2 deg white noise at 100 Hz, and its finite
difference has a variance of about 2*(0.2 deg)^2/T_s^2 = 800 deg^2/s^2, which
would swamp the signal (the paper's figures show a smooth pitch; it plots the
true one).

The generic numerical helpers (:func:`integral_of_square`,
:func:`integral_of_squared_rate`, :func:`total_variation`) work on any
uniformly or non-uniformly sampled signal and are tested against signals
with known integrals.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Sec. IV and Table I.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "METRIC_COLUMNS",
    "METRIC_UNITS",
    "integral_of_square",
    "integral_of_squared_rate",
    "total_variation",
    "run_metrics",
]

#: Metric columns of ``metrics.csv`` and their units.
METRIC_UNITS: dict[str, str] = {
    "ise_omega_g": "rad^2/s",  # int (omega_g - omega_g,nom)^2 dt, true omega_g, full rate
    "ise_beta_dot": "deg^2/s",  # int beta_dot^2 dt, true pitch rate, blade mean, full rate
    "rms_speed_error": "rad/s",  # sqrt(ise_omega_g / T)
    "max_overspeed": "rad/s",  # max(omega_g - omega_g,nom, 0), decimated true omega_g
    "max_overspeed_pct": "%",  # the same relative to omega_g,nom
    "mean_speed_error": "rad/s",  # mean(omega_g - omega_g,nom), decimated
    "rms_pitch_rate": "deg/s",  # sqrt(ise_beta_dot / T)
    "pitch_travel": "deg",  # int |beta_dot| dt, blade mean, decimated true pitch
    "mean_power": "W",  # mean P_g, decimated
    "std_power": "W",
    "std_tower_x": "m",  # std of the tower-top fore-aft displacement, decimated (0 with a rigid tower)
    "simulated_time": "s",  # t_end of the run
}
METRIC_COLUMNS: tuple[str, ...] = tuple(METRIC_UNITS)


def integral_of_square(t: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal int x(t)^2 dt [unit(x)^2 s].

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], increasing, shape (n,).
    x : numpy.ndarray
        Signal, shape (n,).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError("t and x must be 1-D arrays of equal length")
    if t.size < 2:
        return 0.0
    return float(np.trapezoid(x * x, t))


def integral_of_squared_rate(t: np.ndarray, x: np.ndarray) -> float:
    """int (dx/dt)^2 dt from finite differences [unit(x)^2 / s].

    The rate on each interval is the forward difference, constant over the
    interval, so the integral is sum(dx^2 / dt). Exact for piecewise-linear
    signals; for smooth ones the error is O(dt^2).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError("t and x must be 1-D arrays of equal length")
    if t.size < 2:
        return 0.0
    dt = np.diff(t)
    dx = np.diff(x)
    return float(np.sum(dx * dx / dt))


def total_variation(x: np.ndarray) -> float:
    """Total variation sum |x_{k+1} - x_k| = int |dx/dt| dt [unit(x)]."""
    x = np.asarray(x, float)
    if x.size < 2:
        return 0.0
    return float(np.sum(np.abs(np.diff(x))))


def run_metrics(result: Any, rated_generator_speed: float) -> dict[str, float]:
    """All metrics of one run, as a flat dict (units in :data:`METRIC_UNITS`).

    Parameters
    ----------
    result : wtftc.sim.result.SimResult
        A finished run. Its full-rate accumulators ``ise_omega_g`` [rad^2/s]
        and ``ise_beta_dot`` [deg^2/s] (true pitch rate, blade mean) are used
        as they are; the rest comes from the decimated series.
    rated_generator_speed : float
        omega_g,nom [rad/s].

    Returns
    -------
    dict
        Keys :data:`METRIC_COLUMNS`. For a diverged run the integrals cover
        the run up to ``t_end``.
    """
    t = np.asarray(result.t, float)
    t_end = float(result.t_end) if getattr(result, "t_end", None) is not None else float(t[-1])
    span = max(t_end, 1e-12)
    ise_w = float(result.ise_omega_g)
    ise_b = float(result.ise_beta_dot)
    e = np.asarray(result.omega_g, float) - rated_generator_speed
    beta_deg = np.degrees(np.asarray(result.beta, float))
    if beta_deg.ndim == 1:
        beta_deg = beta_deg[:, None]
    travel = float(np.mean([total_variation(beta_deg[:, i]) for i in range(beta_deg.shape[1])]))
    p = np.asarray(result.P_g, float)
    xt = getattr(result, "tower_x", None)
    xt = np.asarray(xt if xt is not None else [], float)
    finite = np.isfinite(e)
    over = float(max(np.max(e[finite]), 0.0)) if finite.any() else math.nan
    return {
        "ise_omega_g": ise_w,
        "ise_beta_dot": ise_b,
        "rms_speed_error": math.sqrt(max(ise_w, 0.0) / span),
        "max_overspeed": over,
        "max_overspeed_pct": 100.0 * over / rated_generator_speed,
        "mean_speed_error": float(np.mean(e[finite])) if finite.any() else math.nan,
        "rms_pitch_rate": math.sqrt(max(ise_b, 0.0) / span),
        "pitch_travel": travel,
        "mean_power": float(np.nanmean(p)) if p.size else math.nan,
        "std_power": float(np.nanstd(p)) if p.size else math.nan,
        "std_tower_x": float(np.nanstd(xt)) if xt.size else math.nan,
        "simulated_time": t_end,
    }
