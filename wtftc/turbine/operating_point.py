"""Steady full-load operating trajectory and the aerodynamic partial derivatives.

At a steady wind v the turbine runs at rated generator speed with the
constant full-load generator torque T_g = P_rated/(eta_g*omega_g,nom) [from
(8)], and the pitch sits on the high-pitch branch (dCp/dbeta < 0, above the
Cp maximum) where the aerodynamic torque balances torque and friction. The
steady state of (2)-(4) (all derivatives zero, omega_r = omega_g/N_g) gives

    K_dt*theta_Delta = N_g*(B_g*omega_g + T_g)/eta_dt          from (3)
    T_a = K_dt*theta_Delta + B_r*omega_r                       from (2)

The linearisation of (1) along the trajectory uses the analytic gradients of
the Cp surface:

    dT_a/domega_r = rho*A*v^3/(2*omega_r) * (Cp_lambda*R/v - Cp/omega_r)
    dT_a/dbeta    = rho*A*v^3/(2*omega_r) * Cp_beta
    dT_a/dv       = rho*A/(2*omega_r) * (3*v^2*Cp - v*omega_r*R*Cp_lambda)

and of the thrust F = rho*A*v^2*Ct/2 (the tower's load, :mod:`wtftc.turbine.tower`), with the
gradient of Ct by central differences on the same surface (:func:`ct_grad`):

    dF/domega_r = rho*A/2 * v*R*Ct_lambda
    dF/dbeta    = rho*A/2 * v^2*Ct_beta
    dF/dv       = rho*A/2 * (2*v*Ct - omega_r*R*Ct_lambda)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wtftc.params import Turbine
from wtftc.turbine.aero import CpSurface, cp_ct_grad, ct
from wtftc.turbine.drivetrain import steady_twist

__all__ = ["OperatingPoint", "operating_point", "operating_trajectory", "steady_aero_torque", "ct_grad"]


@dataclass(frozen=True)
class OperatingPoint:
    """One steady full-load operating point (SI units; beta in [rad]).

    Attributes
    ----------
    v : float  wind speed [m/s]
    omega_r, omega_g : float  rotor and generator speed [rad/s]
    beta : float  pitch angle [rad]
    T_g : float  generator torque [N m]
    T_a : float  aerodynamic torque [N m]
    theta_delta : float  drive-train torsion angle [rad]
    dTa_domega_r : float  [N m s/rad]
    dTa_dbeta : float  [N m/rad]
    dTa_dv : float  [N s]
    F : float  rotor thrust [N]
    dF_domega_r : float  [N s/rad]
    dF_dbeta : float  [N/rad]
    dF_dv : float  [N s/m]
    """

    v: float
    omega_r: float
    omega_g: float
    beta: float
    T_g: float
    T_a: float
    theta_delta: float
    dTa_domega_r: float
    dTa_dbeta: float
    dTa_dv: float
    F: float
    dF_domega_r: float
    dF_dbeta: float
    dF_dv: float


#: Central-difference steps of :func:`ct_grad`: lambda [-] and beta [rad].
CT_GRAD_STEPS = (1e-5, 1e-6)


def ct_grad(lam: float, beta: float, surface: CpSurface) -> tuple[float, float, float]:
    """(Ct [-], dCt/dlambda [-], dCt/dbeta [1/rad]) at one point, by central differences of
    :func:`wtftc.turbine.aero.ct` (the surface stores Cp's gradient, not Ct's); the steps
    :data:`CT_GRAD_STEPS` are far below the spline's knot spacing, so the error is rounding-level."""
    hl, hb = CT_GRAD_STEPS
    c = float(ct(lam, beta, surface))
    c_l = float((ct(lam + hl, beta, surface) - ct(lam - hl, beta, surface)) / (2.0 * hl))
    c_b = float((ct(lam, beta + hb, surface) - ct(lam, beta - hb, surface)) / (2.0 * hb))
    return c, c_l, c_b


def steady_aero_torque(turbine: Turbine) -> tuple[float, float, float, float]:
    """(omega_r, omega_g, T_g, T_a) of the steady full-load state of (2)-(4)."""
    dt = turbine.drive_train
    g = turbine.generator
    w_g = g.rated_speed
    w_r = w_g / dt.gear_ratio
    t_g = g.rated_torque
    k_theta = dt.gear_ratio * (dt.generator_friction * w_g + t_g) / dt.efficiency  # K_dt*theta from (3)
    t_a = k_theta + dt.rotor_friction * w_r  # (2) with omega_r = omega_g/N_g
    return w_r, w_g, t_g, t_a


def _pitch_on_high_branch(lam: float, cp_req: float, surface: CpSurface, v: float) -> float:
    b_lo, b_hi = surface.beta_range
    grid = np.linspace(b_lo, b_hi, 801)
    c = cp_ct_grad(np.full_like(grid, lam), grid, surface)[0]
    i_max = int(np.argmax(c))
    if c[i_max] < cp_req:
        raise ValueError(
            f"no full-load operating point at v = {v:.3g} m/s: needs Cp = {cp_req:.4f} at "
            f"lambda = {lam:.3f}, the surface gives at most {c[i_max]:.4f} (wind below rated)"
        )
    below = np.nonzero(c[i_max:] < cp_req)[0]
    if below.size == 0:
        raise ValueError(
            f"no full-load operating point at v = {v:.3g} m/s: Cp stays above {cp_req:.4f} "
            f"up to the surface's pitch limit (lambda = {lam:.3f})"
        )
    j = i_max + int(below[0])

    def f(b: float) -> float:
        return float(cp_ct_grad(lam, b, surface)[0]) - cp_req

    # Cp falls with beta on this bracket: safeguarded Newton (bisection fallback)
    lo, hi = float(grid[j - 1]), float(grid[j])
    b = 0.5 * (lo + hi)
    for _ in range(100):
        c, _, c_b, _ = (float(x) for x in cp_ct_grad(lam, b, surface))
        r = c - cp_req
        if r > 0:
            lo = b
        else:
            hi = b
        nb = b - r / c_b if c_b < 0 else 0.5 * (lo + hi)
        if not lo < nb < hi:
            nb = 0.5 * (lo + hi)
        if abs(nb - b) < 1e-15 or hi - lo < 1e-15:
            b = nb
            break
        b = nb
    if abs(f(b)) > 1e-12:
        raise ValueError(f"operating point at v = {v:.3g} m/s did not converge")
    return b


def operating_point(v: float, turbine: Turbine, surface: CpSurface) -> OperatingPoint:
    """Steady full-load operating point at wind speed v [m/s].

    Raises ValueError when no pitch angle on the high-pitch branch balances
    the torque (wind below rated, or outside the surface).
    """
    a = turbine.aerodynamics
    w_r, w_g, t_g, t_a = steady_aero_torque(turbine)
    R = a.radius
    q = 0.5 * a.air_density * a.rotor_area
    lam = w_r * R / v
    lo, hi = surface.lambda_range
    if not lo <= lam <= hi:
        raise ValueError(
            f"v = {v:.3g} m/s gives lambda = {lam:.3f}, outside the Cp surface's range [{lo:g}, {hi:g}]"
        )
    cp_req = t_a * w_r / (q * v**3)  # (1) solved for Cp
    beta = _pitch_on_high_branch(lam, cp_req, surface, v)
    c, c_l, c_b, _ = (float(x) for x in cp_ct_grad(lam, beta, surface))
    k = q * v**3 / w_r
    t_c, t_l, t_b = ct_grad(lam, beta, surface)
    dt = turbine.drive_train
    theta = steady_twist(dt, w_g, t_g)  # (3)
    return OperatingPoint(
        v=float(v),
        omega_r=w_r,
        omega_g=w_g,
        beta=beta,
        T_g=t_g,
        T_a=k * c,
        theta_delta=theta,
        dTa_domega_r=k * (c_l * R / v - c / w_r),
        dTa_dbeta=k * c_b,
        dTa_dv=q / w_r * (3.0 * v**2 * c - v * w_r * R * c_l),
        F=q * v**2 * t_c,
        dF_domega_r=q * v * R * t_l,
        dF_dbeta=q * v**2 * t_b,
        dF_dv=q * (2.0 * v * t_c - w_r * R * t_l),
    )


def operating_trajectory(v_array, turbine: Turbine, surface: CpSurface) -> dict[str, np.ndarray]:
    """Operating points over an array of wind speeds [m/s].

    Returns a dict with one array per :class:`OperatingPoint` field.
    """
    pts = [operating_point(float(v), turbine, surface) for v in np.atleast_1d(v_array)]
    names = OperatingPoint.__dataclass_fields__.keys()
    return {n: np.array([getattr(p, n) for p in pts]) for n in names}
