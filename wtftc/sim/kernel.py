"""The simulation kernel: the time loop over the plant of paper Sec. II, compiled.

The physics is in one module per subsystem, called from here:
:mod:`wtftc.turbine.pitch` (5)-(6), :mod:`wtftc.turbine.converter` (7),
:mod:`wtftc.turbine.drivetrain` (2)-(4), :mod:`wtftc.turbine.aero` (1),
:mod:`wtftc.turbine.tower`, :mod:`wtftc.wind`, and the exact steps from
:mod:`wtftc.discretize`. This module keeps the loop (:func:`_run`, which allocates the work
arrays, and :func:`_loop`, compiled without numba's reference counting, with its
steps :func:`_fault_levels`, :func:`_measure`, :func:`_record`,
:func:`_pitch_step`, :func:`_mechanics`), the state and parameter layouts
(``X_*``, ``P_*``, ``M_*``, ``OF_*``, ``OB_*``) and the Python side
(:func:`prepare`, :func:`simulate`).

Plant, per plant step h = T_s/n_sub (T_s = 1/f_s the 100 Hz control sample):

- pitch (5)-(6), each blade: beta'' = -2 zeta omega_n beta' - omega_n^2 (beta -
  beta_ref(t - t_d)), zeta and omega_n from the blade's fault level alpha(t)
  (held over the sample). Stepped exactly (closed-form matrix exponential,
  the delayed reference is piecewise constant), then the slew limit
  |beta'| <= r and the range beta_min..beta_max are enforced: while the rate
  is saturated and the dynamics push outward, beta moves at exactly +-r; at a
  range limit beta stops (beta' = 0).
- converter (7): T_g' = clip((T_g,ref(t - t_g,d) - T_g)/tau_g, +-rate), with
  T_g,ref clipped to [0, max_torque]; solved exactly (ramp, then exponential).
- drive train (2)-(4) with the benchmark's eta_dt on the generator side
  (paper: eta_dt = 1): exact zero-order-hold step of the linear 3-state
  system with inputs T_a (trapezoid of its start and predicted end values,
  a predictor-corrector) and T_g (its exact mean over the step).
- aerodynamics (1) per blade: T_a = sum_i rho A v_i^3 Cp(lambda_i, beta_i) /
  (6 omega_r), thrust F = sum_i rho A v_i^2 Ct(lambda_i, beta_i)/6, with the
  relative blade wind v_i = v_r(t)*(1 + w_s(psi_i) + w_t(psi_i)) - x_t'
  (:mod:`wtftc.wind`) and lambda_i = omega_r R / v_i.
- tower: m_t x'' + 2 zeta_t omega_t m_t x' + m_t omega_t^2 x = F, exact ZOH
  with the same trapezoid thrust.
- rotor azimuth psi' = omega_r (trapezoid); blade i at psi + 2 pi i/3.

At each control sample the kernel adds the measurement noise (drawn in
Python, 100 Hz, std devs of paper II-E) to omega_r, omega_g, T_g and the three
pitch angles, calls the controller (:mod:`wtftc.control.interface`), and pushes
the references into integer-step ring buffers that realise the delays
(t_d and t_g,d are rounded to whole plant steps).

Divergence (NaN, omega_g > 1.5x rated, lambda or beta outside the Cp
surface, v_i <= 0 or omega_r <= 0) ends the run with a status code.
"""

from __future__ import annotations

import collections
import contextlib
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from wtftc import _jit  # noqa: F401
from wtftc.control.interface import (
    KIND_CONSTANT,
    KIND_LPV,
    KIND_PI,
    KIND_ROSCO,
    N_U,
    N_Y,
    U_T_G,
    Y_BETA1,
    Y_OMEGA_G,
    Y_OMEGA_R,
    Y_T_G,
    Y_THETA_F_TRUE,
    Y_TS,
    Y_V_TRUE,
    ControllerSpec,
)
from wtftc.control.lpv_runtime import lpv_step
from wtftc.control.pi import pi_step
from wtftc.control.rosco import rosco_step
from wtftc.control.torque import TQ_ENABLED, steady_state, torque_law
from wtftc.discretize import foh
from wtftc.params import Scenario, Turbine
from wtftc.sim.result import STATUS_REASONS, SimResult
from wtftc.turbine.aero import CpSurface, load_surface, rotor_loads
from wtftc.turbine.converter import converter_step
from wtftc.turbine.drivetrain import drive_train_matrices, steady_twist
from wtftc.turbine.operating_point import operating_point, steady_aero_torque
from wtftc.turbine.pitch import air_content_mix, rate_limited_step, transition
from wtftc.turbine.tower import static_deflection, tower_matrices
from wtftc.wind import WindSeries, blade_wind_factor, wind_series

__all__ = ["simulate", "plant_params", "PlantInputs", "prepare"]

# --- plant parameter vector layout (float64)
P_RHO_A = 0  # rho*A [kg/m]
P_R = 1  # rotor radius [m]
P_WN0 = 2  # omega_n,0 [rad/s]
P_Z0 = 3  # zeta_0
P_WN1 = 4  # omega_n,ha [rad/s]
P_Z1 = 5  # zeta_ha
P_RATE = 6  # pitch rate limit [rad/s]
P_BMIN = 7  # pitch range [rad]
P_BMAX = 8
P_TAU_G = 9  # converter time constant [s]
P_TG_RATE = 10  # converter rate limit [N m/s]
P_TG_MAX = 11  # torque limit [N m]
P_ETA_G = 12  # generator efficiency
P_WG_NOM = 13  # rated generator speed [rad/s]
P_HUB = 14  # hub height [m]
P_SHEAR_M = 15  # shear exponent
P_TWR_A = 16  # tower radius [m]
P_TWR_K = 17  # blade-tower distance [m]
P_SHEAR_ON = 18
P_SHADOW_ON = 19
P_TOWER_ON = 20
P_TS = 21  # control sample time [s]
P_LAM_LO = 22  # Cp surface range
P_LAM_HI = 23
P_B_LO = 24
P_B_HI = 25
P_OVERSPEED = 26  # omega_g limit [rad/s]
P_ZONE = 27  # half-width of the tower-shadow zone in azimuth [rad] (half steps there); -1: none
N_P = 28

# --- state vector layout (float64, length N_X)
X_WR, X_WG, X_TH = 0, 1, 2  # drive train
X_B = 3  # beta_1..3 at 3, 4, 5
X_BD = 6  # beta_dot_1..3 at 6, 7, 8
X_TG = 9  # generator torque
X_XT, X_VT = 10, 11  # tower displacement and velocity
X_PSI = 12  # azimuth of blade 1
N_X = 13


# --- mechanics memory (float64, length N_M): the linear-in-time aerodynamic inputs of the last
# step (for the predictor of the next one) and the running speed-error integral
M_TA = 0  # T_a, mean over the last step [N m]
M_TA_SLOPE = 1  # its slope [N m/s]
M_F = 2  # rotor thrust F, mean over the last step [N]
M_F_SLOPE = 3  # its slope [N/s]
M_ISE_W = 4  # int (omega_g - omega_g,nom)^2 dt so far [rad^2/s]
N_M = 5

# --- stored series: columns of out_f (float64, N_OF) and out_b (float64, N_OB)
OF_T, OF_OMEGA_G, OF_OMEGA_R, OF_T_G, OF_P_G, OF_V_EFF, OF_TOWER_X, OF_THETA_F = range(8)
N_OF = 8
OB_BETA = 0  # beta_1..3 [rad] at 0, 1, 2
OB_BETA_MEAS = 3  # measured pitch angles [rad] at 3, 4, 5
OB_BETA_REF = 6  # pitch references [rad] at 6, 7, 8
N_OB = 9


class KernelPlant(NamedTuple):
    """The plant data of one run, as the compiled loop reads it (built by :func:`simulate`)."""

    p: np.ndarray  # plant parameters, layout P_*
    surf: np.ndarray  # the Cp/Ct surface's patch array (wtftc.turbine.aero.CpSurface.patches)
    cum: np.ndarray  # cumulative blade-wind-factor table (factor_table)
    phi_dt: np.ndarray  # drive train (2)-(4): FOH step per level [level, 3, 3]
    gam_dt: np.ndarray  # [level, 3, 2]: inputs T_a (mean), T_g (mean)
    gsl_dt: np.ndarray  # [level, 3]: T_a slope
    phi_dh: np.ndarray  # half-step state for Simpson's rule [level, 3, 3]
    gam_dh: np.ndarray  # [level, 3, 2]
    phi_tw: np.ndarray  # tower [level, 2, 2]
    gam_tw: np.ndarray  # [level, 2]: thrust mean
    gsl_tw: np.ndarray  # [level, 2]: thrust slope


class KernelSeries(NamedTuple):
    """The inputs over time of one run: one row per control sample."""

    v_rotor: np.ndarray  # rotor-effective wind [m/s], n + 1 samples
    alpha: np.ndarray  # fault level per blade [-], (n + 1, 3)
    noise: np.ndarray  # measurement noise (omega_r, omega_g, T_g, beta_1..3), (n + 1, 6)


class KernelController(NamedTuple):
    """The controller as the kernel calls it (:mod:`wtftc.control.interface`)."""

    kind: int  # KIND_*
    params: np.ndarray
    state: np.ndarray  # mutated in place
    torque: np.ndarray  # torque-law parameters (empty: none)


class KernelOutputs(NamedTuple):
    """Where the loop stores every ``decimation``-th sample."""

    fast: np.ndarray  # out_f, columns OF_*
    blades: np.ndarray  # out_b, columns OB_*
    controller: np.ndarray  # recorded controller state entries (issue 16)
    record_index: np.ndarray  # which state entries (int64)
    decimation: int


def plant_params(turbine: Turbine, scenario: Scenario, surface: CpSurface) -> np.ndarray:
    """Pack the plant parameter vector (layout ``P_*``)."""
    a, p, c, g, tw, w = (
        turbine.aerodynamics,
        turbine.pitch,
        turbine.converter,
        turbine.generator,
        turbine.tower,
        scenario.wind,
    )
    v = np.zeros(N_P)
    v[P_RHO_A] = a.air_density * a.rotor_area
    v[P_R] = a.radius
    v[P_WN0], v[P_Z0] = p.natural_frequency_fault_free, p.damping_fault_free
    v[P_WN1], v[P_Z1] = p.natural_frequency_high_air, p.damping_high_air
    v[P_RATE], v[P_BMIN], v[P_BMAX] = p.rate_limit, p.min_angle, p.max_angle
    v[P_TAU_G], v[P_TG_RATE], v[P_TG_MAX] = c.time_constant, c.rate_limit, c.max_torque
    v[P_ETA_G], v[P_WG_NOM] = g.efficiency, g.rated_speed
    v[P_HUB], v[P_SHEAR_M], v[P_TWR_A], v[P_TWR_K] = tw.hub_height, w.shear_exponent, tw.radius, tw.blade_distance
    v[P_SHEAR_ON] = float(w.shear)
    v[P_SHADOW_ON] = float(w.tower_shadow)
    v[P_TOWER_ON] = float(tw.enabled)
    v[P_TS] = turbine.measurement.sample_time
    v[P_LAM_LO], v[P_LAM_HI] = surface.lambda_range
    v[P_B_LO], v[P_B_HI] = surface.beta_range
    v[P_OVERSPEED] = 1.5 * g.rated_speed
    v[P_ZONE] = min(math.pi / 2, 2.5 * tw.blade_distance / a.radius) if w.tower_shadow else -1.0
    return v


# --------------------------------------------------------------------------- compiled pieces


@nb.njit(cache=True, _nrt=False)
def _controller_step(kind, t, y, state, params, u, tq):
    """Dispatch to the controller's compiled step (see :mod:`wtftc.control.interface`).

    Compiled without numba's reference counting, as :func:`_loop` (the setting passes on to the
    PI and torque-law steps, which allocate nothing); the LPV step sets the same explicitly
    (:func:`wtftc.control.lpv_runtime.lpv_step`), the ROSCO step reference counting (its avrSWAP
    view).

    ``tq``: the torque law of :mod:`wtftc.control.torque` (empty: none); when
    enabled it sets the torque reference of the PI and LPV controllers.
    """
    if kind == KIND_PI:
        pi_step(t, y, state, params, u)
    elif kind == KIND_LPV:
        lpv_step(t, y, state, params, u)
    elif kind == KIND_ROSCO:
        rosco_step(t, y, state, params, u)  # ROSCO runs its own torque law: torque_params stay empty
    else:  # KIND_CONSTANT
        for i in range(N_U):
            u[i] = params[i]
    if kind != KIND_CONSTANT and tq.shape[0] > 0 and tq[TQ_ENABLED] > 0.5:
        u[U_T_G] = torque_law(y[Y_OMEGA_G], tq)  # partial load and transition (issue 14)


_SQ3 = math.sqrt(3.0)
_G1 = 0.5 - 0.5 / math.sqrt(3.0)  # 2-point Gauss-Legendre node on [0, 1]
N_FAC = 8192  # points of the cumulative blade-wind-factor table over one revolution


def factor_table(turbine: Turbine, scenario: Scenario) -> np.ndarray:
    """Cumulative integral over psi of the blade wind factor (shear + shadow) [rad].

    ``cum[j]`` = integral from 0 to j*2pi/N_FAC of 1 + w_s + w_t (exact for the
    piecewise-linear factor through 16 points per cell), so the kernel gets the
    exact mean factor of each blade over a plant step, however sharp the
    tower-shadow pulse.
    """
    a, tw, w = turbine.aerodynamics, turbine.tower, scenario.wind
    sub = 16
    psi = np.linspace(0.0, 2.0 * math.pi, N_FAC * sub + 1)
    f = np.empty_like(psi)
    _factors_at(psi, a.radius, tw.hub_height, w.shear_exponent, tw.radius, tw.blade_distance, w.shear, w.tower_shadow, f)
    seg = 0.5 * (f[1:] + f[:-1]) * np.diff(psi)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return np.ascontiguousarray(cum[::sub])


@nb.njit(cache=True)
def _factors_at(psi, radius, hub, m, a_t, k_t, shear_on, shadow_on, out):
    for j in range(psi.shape[0]):
        out[j] = blade_wind_factor(psi[j], radius, hub, m, a_t, k_t, shear_on, shadow_on)


@nb.njit(cache=True, inline='always')
def _cum_factor(cum, psi):
    n = cum.shape[0] - 1
    two_pi = 2.0 * math.pi
    nw = math.floor(psi / two_pi)
    r = (psi - nw * two_pi) / two_pi * n
    i = int(r)
    if i >= n:
        i = n - 1
    fr = r - i
    return nw * cum[n] + cum[i] + fr * (cum[i + 1] - cum[i])


@nb.njit(cache=True, inline='always')
def _mean_factor(cum, psi0, psi1):
    """Mean blade wind factor over the azimuth interval [psi0, psi1] [-]."""
    d = psi1 - psi0
    if d > 1e-9:
        return (_cum_factor(cum, psi1) - _cum_factor(cum, psi0)) / d
    n = cum.shape[0] - 1
    return (_cum_factor(cum, psi0 + 1e-6) - _cum_factor(cum, psi0)) / 1e-6 if n > 0 else 1.0


@nb.njit(cache=True, inline='always')
def _aero(x, v_r, fac, p, surf, out):
    """Rotor torque and thrust (1) at the state x: :func:`wtftc.turbine.aero.rotor_loads`; out = [T_a, F, v_eff]."""
    return rotor_loads(x[X_WR], x[X_VT], x[X_B : X_B + 3], v_r, fac, p[P_RHO_A], p[P_R], p[P_LAM_LO], p[P_LAM_HI],
                       p[P_B_LO], p[P_B_HI], surf, out)


@nb.njit(cache=True, inline='always')
def _step_factors(cum, x, h, fac):
    psi0 = x[X_PSI]
    psi1 = psi0 + h * x[X_WR]
    for i in range(3):
        off = i * (2.0 * math.pi / 3.0)
        fac[i] = _mean_factor(cum, psi0 + off, psi1 + off)


@nb.njit(cache=True, inline='always')
def _hermite(y0, d0, y1, d1, h, th):
    """Cubic Hermite interpolation on [0, h] at the fraction th [-]."""
    t2 = th * th
    t3 = t2 * th
    return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + th) * h * d0 + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * d1


@nb.njit(cache=True, inline='always')
def _mech_step(x, b1, bq1, bq3, tg_mean, v_a, v_b, h, lev, pl, aer, fac, fac2, xq, mst):
    """One step of the mechanics over h: drive train (2)-(4), tower, azimuth, with T_a and F (1).

    T_a and F are taken linear in time over the step (mean, slope: their L2
    projection), from two evaluations at the 2-point Gauss nodes, each with
    the blades' exact mean wind factor over its half step; the linear parts are then stepped exactly for
    that input (first-order hold). x is updated in place (pitch set to b1); ``pl`` is the
    :class:`KernelPlant`, ``lev`` the step level (0: the plant step, 1: a half step), ``mst``
    the mechanics memory (layout M_*).
    """
    p, surf, cum = pl.p, pl.surf, pl.cum
    phi_dt, gam_dt, gsl_dt, phi_dh, gam_dh = pl.phi_dt, pl.gam_dt, pl.gsl_dt, pl.phi_dh, pl.gam_dh
    phi_tw, gam_tw, gsl_tw = pl.phi_tw, pl.gam_tw, pl.gsl_tw
    psi0 = x[X_PSI]
    psi1 = psi0 + h * x[X_WR]
    psim = 0.5 * (psi0 + psi1)
    dpsi = 0.5 * (psi1 - psi0)
    if dpsi > 1e-9:
        for i in range(3):
            off = i * (2.0 * math.pi / 3.0)
            c0 = _cum_factor(cum, psi0 + off)
            cm = _cum_factor(cum, psim + off)
            c1 = _cum_factor(cum, psi1 + off)
            fac[i] = (cm - c0) / dpsi
            fac2[i] = (c1 - cm) / dpsi
    else:
        for i in range(3):
            off = i * (2.0 * math.pi / 3.0)
            fac[i] = _mean_factor(cum, psi0 + off, psim + off)
            fac2[i] = fac[i]
    tower_on = p[P_TOWER_ON] > 0.5
    # predictor: end state with the extrapolated torque and thrust of the last step
    ta_p = mst[M_TA] + mst[M_TA_SLOPE] * h
    f_p = mst[M_F] + mst[M_F_SLOPE] * h
    wr_p = (phi_dt[lev, 0, 0] * x[0] + phi_dt[lev, 0, 1] * x[1] + phi_dt[lev, 0, 2] * x[2]
            + gam_dt[lev, 0, 0] * ta_p + gam_dt[lev, 0, 1] * tg_mean)
    vt_p = 0.0
    if tower_on:
        vt_p = phi_tw[lev, 1, 0] * x[X_XT] + phi_tw[lev, 1, 1] * x[X_VT] + gam_tw[lev, 1] * f_p
    g1 = _G1
    g2 = 1.0 - _G1
    xq[X_WR] = g2 * x[X_WR] + g1 * wr_p
    xq[X_VT] = g2 * x[X_VT] + g1 * vt_p
    for i in range(3):
        xq[X_B + i] = bq1[i]
    st = _aero(xq, g2 * v_a + g1 * v_b, fac, p, surf, aer)
    if st != 0:
        return st
    ta_a = aer[0]
    f_a = aer[1]
    xq[X_WR] = g1 * x[X_WR] + g2 * wr_p
    xq[X_VT] = g1 * x[X_VT] + g2 * vt_p
    for i in range(3):
        xq[X_B + i] = bq3[i]
    st = _aero(xq, g1 * v_a + g2 * v_b, fac2, p, surf, aer)
    if st != 0:
        return st
    # corrector: exact step of the linear parts for the linear-in-time input
    ta_m = 0.5 * (ta_a + aer[0])
    ta_s = _SQ3 * (aer[0] - ta_a) / h  # L2 projection onto linear functions, 2-point Gauss
    f_m = 0.5 * (f_a + aer[1])
    f_s = _SQ3 * (aer[1] - f_a) / h
    mst[M_TA] = ta_m
    mst[M_TA_SLOPE] = ta_s
    mst[M_F] = f_m
    mst[M_F_SLOPE] = f_s
    wr0 = x[X_WR]
    wg0 = x[X_WG]
    x0 = x[0]
    x1 = x[1]
    x2 = x[2]
    for r in range(3):
        x[r] = (phi_dt[lev, r, 0] * x0 + phi_dt[lev, r, 1] * x1 + phi_dt[lev, r, 2] * x2
                + gam_dt[lev, r, 0] * ta_m + gam_dt[lev, r, 1] * tg_mean + gsl_dt[lev, r] * ta_s)
    # ise_omega_g by Simpson's rule, with the half-step state
    wmid = (phi_dh[lev, 1, 0] * x0 + phi_dh[lev, 1, 1] * x1 + phi_dh[lev, 1, 2] * x2
            + gam_dh[lev, 1, 0] * (ta_m - 0.25 * h * ta_s) + gam_dh[lev, 1, 1] * tg_mean)
    wnom = p[P_WG_NOM]
    e0 = wg0 - wnom
    em = wmid - wnom
    e1 = x[X_WG] - wnom
    mst[M_ISE_W] += h / 6.0 * (e0 * e0 + 4.0 * em * em + e1 * e1)  # Simpson
    if tower_on:
        xt = phi_tw[lev, 0, 0] * x[X_XT] + phi_tw[lev, 0, 1] * x[X_VT] + gam_tw[lev, 0] * f_m + gsl_tw[lev, 0] * f_s
        x[X_VT] = phi_tw[lev, 1, 0] * x[X_XT] + phi_tw[lev, 1, 1] * x[X_VT] + gam_tw[lev, 1] * f_m + gsl_tw[lev, 1] * f_s
        x[X_XT] = xt
    x[X_PSI] = psi0 + 0.5 * h * (wr0 + x[X_WR])
    for i in range(3):
        x[X_B + i] = b1[i]
    return 0


@nb.njit(cache=True, inline='always')
def _fault_levels(alpha_k, p, h, wn_b, ze_b, pf, pfh, last_alpha):
    """omega_n and zeta of each blade by (6) for this sample; the pitch transition matrices (full and
    half step) are recomputed when a blade's alpha changed. Returns theta_f = mean omega_n^2 [rad^2/s^2]."""
    th_f = 0.0
    for i in range(3):
        al = alpha_k[i]
        wn = air_content_mix(al, p[P_WN0], p[P_WN1])  # (6b)
        wn_b[i] = wn
        ze_b[i] = air_content_mix(al, p[P_Z0], p[P_Z1])  # (6a)
        th_f += wn * wn / 3.0
        if al != last_alpha[i]:
            f00, f01, f10, f11 = transition(wn, ze_b[i], h)
            pf[i, 0] = f00
            pf[i, 1] = f01
            pf[i, 2] = f10
            pf[i, 3] = f11
            g00, g01, g10, g11 = transition(wn, ze_b[i], 0.5 * h)
            pfh[i, 0] = g10
            pfh[i, 1] = g11
            last_alpha[i] = al
    return th_f


@nb.njit(cache=True, inline='always')
def _measure(x, noise_k, v_eff, th_f, ts, y):
    """The measurement vector y (layout Y_*): the states plus noise (paper II-E), and the oracles."""
    y[Y_OMEGA_R] = x[X_WR] + noise_k[0]
    y[Y_OMEGA_G] = x[X_WG] + noise_k[1]
    y[Y_T_G] = x[X_TG] + noise_k[2]
    for i in range(3):
        y[Y_BETA1 + i] = x[X_B + i] + noise_k[3 + i]
    y[Y_V_TRUE] = v_eff
    y[Y_THETA_F_TRUE] = th_f
    y[Y_TS] = ts


@nb.njit(cache=True, inline='always')
def _record(row, t, x, y, u, v_eff, th_f, p, state, out):
    """Store one sample in row ``row`` of the outputs."""
    f = out.fast
    f[row, OF_T] = t
    f[row, OF_OMEGA_G] = x[X_WG]
    f[row, OF_OMEGA_R] = x[X_WR]
    f[row, OF_T_G] = x[X_TG]
    f[row, OF_P_G] = p[P_ETA_G] * x[X_WG] * x[X_TG]  # (8)
    f[row, OF_V_EFF] = v_eff
    f[row, OF_TOWER_X] = x[X_XT]
    f[row, OF_THETA_F] = th_f
    for i in range(3):
        out.blades[row, OB_BETA + i] = x[X_B + i]
        out.blades[row, OB_BETA_MEAS + i] = y[Y_BETA1 + i]
        out.blades[row, OB_BETA_REF + i] = u[i]
    for j in range(out.record_index.size):  # recorded controller signals (issue 16)
        out.controller[row, j] = state[out.record_index[j]]


@nb.njit(cache=True, inline='always')
def _pitch_step(x, xp, beta_ref, p, pf, pfh, wn_b, ze_b, h):
    """Pitch (5) of each blade over one plant step toward its delayed reference, with the rate and
    range limits; writes xp's pitch entries. Returns int over the step of the blade-mean beta_dot^2
    [rad^2/s]."""
    rate = p[P_RATE]
    bd2 = 0.0
    for i in range(3):
        br = beta_ref[i]
        b0 = x[X_B + i]
        bd0 = x[X_BD + i]
        wn = wn_b[i]
        e0 = b0 - br
        b1 = br + pf[i, 0] * e0 + pf[i, 1] * bd0
        bd1 = pf[i, 2] * e0 + pf[i, 3] * bd0
        bdm = pfh[i, 0] * e0 + pfh[i, 1] * bd0
        if abs(bd0) >= rate * (1.0 - 1e-12) or abs(bd1) > rate or abs(bdm) > rate:
            # the slew limit acts within this step: exact piecewise solution
            b1, bd1, ib = rate_limited_step(b0, bd0, br, wn, ze_b[i], rate, h)
        else:
            ib = h / 6.0 * (bd0 * bd0 + 4.0 * bdm * bdm + bd1 * bd1)  # Simpson
        if b1 <= p[P_BMIN]:  # range limit: the blade stops at the end stop
            b1 = p[P_BMIN]
            bd1 = 0.0
        elif b1 >= p[P_BMAX]:
            b1 = p[P_BMAX]
            bd1 = 0.0
        xp[X_B + i] = b1
        xp[X_BD + i] = bd1
        bd2 += ib / 3.0
    return bd2


@nb.njit(cache=True, inline='always')
def _mechanics(x, xp, tg_mean, v0, v1, h, pl, mst, w):
    """Aero (1), drive train (2)-(4), tower and azimuth over one plant step, with the pitch moving from
    x to xp (cubic Hermite inside the step); two half steps while a blade passes the tower shadow,
    whose pulse is sharp. ``w``: work arrays (aer, fac, fac2, xq, bstart, bdstart, bend, bq1, bq3).
    Returns a status (0: ok)."""
    aer, fac, fac2, xq, bstart, bdstart, bend, bq1, bq3 = w
    p = pl.p
    nm = 1
    if p[P_ZONE] > 0.0:
        for i in range(3):
            q = (x[X_PSI] + i * (2.0 * math.pi / 3.0)) % (2.0 * math.pi)
            if abs(q - math.pi) < p[P_ZONE]:
                nm = 2
    for i in range(3):
        bstart[i] = x[X_B + i]
        bdstart[i] = x[X_BD + i]
    for jm in range(nm):
        fa = jm / nm
        fb = (jm + 1.0) / nm
        for i in range(3):  # pitch inside the step: cubic Hermite through both ends
            bend[i] = _hermite(bstart[i], bdstart[i], xp[X_B + i], xp[X_BD + i], h, fb)
            bq1[i] = _hermite(bstart[i], bdstart[i], xp[X_B + i], xp[X_BD + i], h, fa + _G1 * (fb - fa))
            bq3[i] = _hermite(bstart[i], bdstart[i], xp[X_B + i], xp[X_BD + i], h, fa + (1.0 - _G1) * (fb - fa))
            # a blade that hits an end stop has a rate jump: the cubic may overshoot the stop
            bend[i] = min(max(bend[i], p[P_BMIN]), p[P_BMAX])
            bq1[i] = min(max(bq1[i], p[P_BMIN]), p[P_BMAX])
            bq3[i] = min(max(bq3[i], p[P_BMIN]), p[P_BMAX])
        status = _mech_step(x, bend, bq1, bq3, tg_mean, v0 + fa * (v1 - v0), v0 + fb * (v1 - v0), h / nm, nm - 1,
                            pl, aer, fac, fac2, xq, mst)
        if status != 0:
            return status
    return 0


@nb.njit(cache=True)
def _run(x, pl, series, n_sub, d_pitch, d_conv, ctrl, u0, out):
    """The time loop over the control samples. Returns (status, k_end, ise_omega_g, ise_beta_dot).

    ``pl`` :class:`KernelPlant`, ``series`` :class:`KernelSeries`, ``ctrl`` :class:`KernelController`,
    ``out`` :class:`KernelOutputs`; x (layout X_*) is the plant state, updated in place.
    """
    p = pl.p
    h = p[P_TS] / n_sub
    y = np.zeros(N_Y)
    u = u0.copy()
    xp = np.zeros(N_X)
    nb_p = d_pitch + 1
    nb_c = d_conv + 1
    buf_b = np.empty((nb_p, 3))  # delay lines of the references, whole plant steps
    buf_t = np.empty(nb_c)
    for j in range(nb_p):
        for i in range(3):
            buf_b[j, i] = u0[i]
    for j in range(nb_c):
        buf_t[j] = u0[U_T_G]
    pf = np.zeros((3, 4))  # pitch transition per blade
    pfh = np.zeros((3, 2))  # rate row of the half-step transition (Simpson's rule for the metric)
    last_alpha = np.full(3, -1.0)
    wn_b = np.empty(3)
    ze_b = np.empty(3)
    w = (np.zeros(3), np.ones(3), np.ones(3), np.zeros(N_X), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
         np.zeros(3))
    aer, fac = w[0], w[1]
    _step_factors(pl.cum, x, h, fac)
    status = _aero(x, series.v_rotor[0], fac, p, pl.surf, aer)
    if status != 0:
        return status, 0, 0.0, 0.0
    mst = np.zeros(N_M)
    mst[M_TA] = aer[0]
    mst[M_F] = aer[1]
    return _loop(x, pl, series, n_sub, d_pitch, d_conv, ctrl, u, out, y, xp, buf_b, buf_t, pf, pfh, last_alpha, wn_b,
                 ze_b, w, mst)


@nb.njit(cache=True, _nrt=False)
def _loop(x, pl, series, n_sub, d_pitch, d_conv, ctrl, u, out, y, xp, buf_b, buf_t, pf, pfh, last_alpha, wn_b, ze_b,
          w, mst):
    """The time loop of :func:`_run`, over work arrays it allocated.

    Compiled without numba's reference counting (``_nrt=False``): the loop allocates nothing, and the
    views and tuples it makes of the run's arrays would otherwise cost an atomic increment and
    decrement each, about 140 per control sample (issue 17: most of a PI run's kernel time).
    """
    p = pl.p
    n_samples = series.alpha.shape[0] - 1
    ts = p[P_TS]
    h = ts / n_sub
    deg = 180.0 / math.pi
    nb_p = d_pitch + 1
    nb_c = d_conv + 1
    ise_b = 0.0
    aer = w[0]
    m = 0  # global plant-step counter
    row = 0
    for k in range(n_samples):
        t = k * ts
        th_f = _fault_levels(series.alpha[k], p, h, wn_b, ze_b, pf, pfh, last_alpha)
        _measure(x, series.noise[k], aer[2], th_f, ts, y)
        _controller_step(ctrl.kind, t, y, ctrl.state, ctrl.params, u, ctrl.torque)
        tg_ref = min(max(u[U_T_G], 0.0), p[P_TG_MAX])
        if k % out.decimation == 0:
            _record(row, t, x, y, u, aer[2], th_f, p, ctrl.state, out)
            row += 1
        for js in range(n_sub):
            for i in range(3):  # delay lines: write the current references, read the delayed ones
                buf_b[m % nb_p, i] = u[i]
            buf_t[m % nb_c] = tg_ref
            bd2 = _pitch_step(x, xp, buf_b[(m - d_pitch) % nb_p], p, pf, pfh, wn_b, ze_b, h)  # (5)
            tg1, tg_mean = converter_step(x[X_TG], buf_t[(m - d_conv) % nb_c], p[P_TAU_G], p[P_TG_RATE], h)  # (7)
            xp[X_TG] = tg1
            w0 = js / n_sub
            w1 = (js + 1.0) / n_sub
            v0 = (1.0 - w0) * series.v_rotor[k] + w0 * series.v_rotor[k + 1]
            v1 = (1.0 - w1) * series.v_rotor[k] + w1 * series.v_rotor[k + 1]
            status = _mechanics(x, xp, tg_mean, v0, v1, h, pl, mst, w)
            if status != 0:
                return status, k, mst[M_ISE_W], ise_b
            ise_b += bd2 * deg * deg
            for i in range(3):
                x[X_BD + i] = xp[X_BD + i]
            x[X_TG] = xp[X_TG]
            if x[X_PSI] > 2.0 * math.pi:
                x[X_PSI] -= 2.0 * math.pi
            if not (x[X_WG] == x[X_WG]) or not (abs(x[X_TH]) < 1e3):
                return 1, k, mst[M_ISE_W], ise_b
            if x[X_WG] > p[P_OVERSPEED]:
                return 2, k, mst[M_ISE_W], ise_b
            m += 1
    return 0, n_samples, mst[M_ISE_W], ise_b


# --------------------------------------------------------------------------- Python side


@dataclass(frozen=True)
class PlantInputs:
    """Everything the kernel and the reference integration share for one run (:func:`prepare`).

    Step matrices are stacked per level: 0 the plant step h, 1 the half step of
    the tower-shadow zone.
    """

    surface: CpSurface  # the Cp/Ct surface
    plant: np.ndarray  # plant parameters, layout P_*
    n: int  # control samples [-]
    n_sub: int  # plant steps per control sample [-]
    h: float  # plant step [s]
    t: np.ndarray  # sample times [s], n + 1
    wind: object  # wtftc.wind.WindSeries (v_rotor [m/s], ...)
    alpha: np.ndarray  # fault level per blade [-], (n + 1, 3)
    noise: np.ndarray  # measurement noise, (n + 1, 6) in omega_r, omega_g, T_g, beta_1..3 units
    phi_dt: np.ndarray  # drive train (2)-(4), FOH: [level, 3, 3]
    gam_dt: np.ndarray  # [level, 3, 2]
    gsl_dt: np.ndarray  # [level, 3]
    phi_dh: np.ndarray  # the half-step state for Simpson's rule: [level, 3, 3]
    gam_dh: np.ndarray  # [level, 3, 2]
    phi_tw: np.ndarray  # tower, FOH: [level, 2, 2]
    gam_tw: np.ndarray  # [level, 2]
    gsl_tw: np.ndarray  # [level, 2]
    d_pitch: int  # pitch reference delay t_d [plant steps]
    d_conv: int  # converter reference delay t_g,d [plant steps]
    x0: np.ndarray  # initial plant state, layout X_*
    fac_cum: np.ndarray  # cumulative blade-wind-factor table (factor_table)

    def kernel_plant(self) -> KernelPlant:
        """The arrays the compiled loop reads."""
        return KernelPlant(self.plant, self.surface.patches, self.fac_cum, self.phi_dt, self.gam_dt, self.gsl_dt,
                           self.phi_dh, self.gam_dh, self.phi_tw, self.gam_tw, self.gsl_tw)


def _alpha_timeline(scenario: Scenario, turbine: Turbine, t: np.ndarray) -> np.ndarray:
    out = np.empty((t.size, 3))
    for i, ac in enumerate(scenario.blade_air_content()):
        if ac.kind == "constant":
            out[:, i] = ac.alpha(0.0, turbine.pitch)
        else:
            out[:, i] = [ac.alpha(float(tt), turbine.pitch) for tt in t]
    # the air-content model (6) is defined for alpha in [0, 1] (7..15 %); the config rejects
    # anything outside, so a value here that is outside is a bug, never a silent clamp (issue 14)
    if not np.all((out >= -1e-12) & (out <= 1.0 + 1e-12)):
        raise ValueError(
            f"scenario '{scenario.name}': fault level alpha outside the model's [0, 1] "
            f"(got {float(out.min()):g}..{float(out.max()):g})"
        )
    return np.clip(out, 0.0, 1.0)  # rounding only


def initial_state(turbine: Turbine, surface: CpSurface, v0: float, plant: np.ndarray) -> np.ndarray:
    """Steady state at the rotor wind v0 [m/s].

    Above rated: the full-load trajectory (rated speed, constant torque). Below
    rated: with the partial-load torque law, its steady state at beta_min
    (:func:`wtftc.control.torque.steady_state`); without it, rated speed and
    torque with the pitch clamped at beta_min (the rotor then decelerates).
    """
    x = np.zeros(N_X)
    w_r, w_g, t_g, _ = steady_aero_torque(turbine)
    try:
        op = operating_point(v0, turbine, surface)
        beta = op.beta
        theta = op.theta_delta
        if beta < turbine.pitch.min_angle:
            raise ValueError("below rated: the full-load pitch is under beta_min")
    except ValueError:
        beta = turbine.pitch.min_angle
        d = turbine.drive_train
        theta = steady_twist(d, w_g, t_g)
        if turbine.torque_control.partial_load:
            ss = steady_state(v0, turbine, surface)
            w_r, w_g, t_g, theta = ss.omega_r, ss.omega_g, ss.T_g, ss.theta_delta
    x[X_WR], x[X_WG], x[X_TH] = w_r, w_g, theta
    x[X_B : X_B + 3] = min(max(beta, turbine.pitch.min_angle), turbine.pitch.max_angle)
    x[X_TG] = t_g
    if turbine.tower.enabled:  # static deflection under the thrust
        aer = np.zeros(3)
        fac = np.ones(3)
        for _ in range(3):
            _aero(x, v0, fac, plant, surface.patches, aer)
            x[X_XT] = static_deflection(turbine.tower, aer[1])
    return x


#: The wind and noise of recent runs, kept per process (:func:`_wind_and_noise`): key -> arrays.
_INPUTS_KEPT: collections.OrderedDict = collections.OrderedDict()
#: At most this many bytes of wind and noise are kept per process [B]; a run whose wind and noise
#: are larger than a quarter of it (more than about 8600 s at 100 Hz) is not kept.
INPUTS_KEPT_BYTES = 256 * 2**20


def _wind_and_noise(turbine: Turbine, scenario: Scenario, seed: int, t: np.ndarray, ts: float):
    """The run's wind (:func:`wtftc.wind.wind_series`) and measurement noise, both from ``seed``.

    They depend only on the wind model, the rotor radius, the measurement settings, the seed
    and the sample instants, not on the controller or the fault timeline: every controller and
    air content of a seed shares them (common random numbers). So the last few are kept in
    this process (at most :data:`INPUTS_KEPT_BYTES`) and the next run with the same inputs gets
    copies of them: the same numbers bit for bit, and the caller may change its arrays without
    touching the kept ones. Returns ``(WindSeries, noise (n + 1, 6) [rad/s, rad/s, N m, rad x 3])``.
    """
    me = turbine.measurement
    n = t.size - 1
    key = (scenario.wind.model_dump_json(), float(turbine.aerodynamics.radius), me.model_dump_json(), int(seed),
           n, float(ts))  # t = arange(n + 1)*ts
    kept = _INPUTS_KEPT.get(key)
    if kept is None:
        s_wind, s_noise = np.random.SeedSequence(int(seed)).spawn(2)
        ws = wind_series(scenario.wind, t, ts, turbine.aerodynamics.radius, np.random.default_rng(s_wind))
        std = np.array(
            [me.rotor_speed_std, me.generator_speed_std, me.torque_std] + [math.radians(me.pitch_std_deg)] * 3
        )
        noise = (np.random.default_rng(s_noise).standard_normal((n + 1, 6)) * std if me.enabled
                 else np.zeros((n + 1, 6)))
        arrays = (ws.v_mean, ws.v_hub, ws.v_rotor, noise)
        # a mean wind read from a CSV file is read again each run (the file may change)
        if scenario.wind.mean.kind != "csv" and sum(a.nbytes for a in arrays) <= INPUTS_KEPT_BYTES // 4:
            _INPUTS_KEPT[key] = tuple(a.copy() for a in arrays)  # the caller's arrays stay its own
            while sum(a.nbytes for v in _INPUTS_KEPT.values() for a in v) > INPUTS_KEPT_BYTES:
                _INPUTS_KEPT.popitem(last=False)
        return ws, noise
    _INPUTS_KEPT.move_to_end(key)
    v_mean, v_hub, v_rotor, noise = (a.copy() for a in kept)
    return WindSeries(t, v_mean, v_hub, v_rotor), noise


def prepare(
    turbine: Turbine,
    scenario: Scenario,
    *,
    seed: int | None = None,
    duration: float | None = None,
    n_sub: int = 1,
) -> PlantInputs:
    """Precompute the inputs of one run: wind, fault timeline, noise, matrices, initial state."""
    surface = load_surface(turbine.aerodynamics)
    ts = turbine.measurement.sample_time
    dur = scenario.duration if duration is None else float(duration)
    if dur <= 0:
        raise ValueError(f"duration must be positive, got {dur}")
    n = int(round(dur / ts))
    t = np.arange(n + 1) * ts
    ws, noise = _wind_and_noise(turbine, scenario, scenario.seed if seed is None else int(seed), t, ts)
    alpha = _alpha_timeline(scenario, turbine, t)
    h = ts / n_sub
    a, b = drive_train_matrices(turbine.drive_train)
    at, bt = tower_matrices(turbine.tower)
    lv = [h, 0.5 * h]  # level 0: the plant step; level 1: half steps in the tower-shadow zone
    fo = [foh(a, b, hh) for hh in lv]
    zh = [foh(a, b, 0.5 * hh)[:2] for hh in lv]  # the half-step state for Simpson's rule
    ft = [foh(at, bt, hh) for hh in lv]
    phi_dt = np.stack([f[0] for f in fo])
    gam_dt = np.stack([f[1] for f in fo])
    gsl_dt = np.stack([f[2][:, 0] for f in fo])
    phi_dh = np.stack([z[0] for z in zh])
    gam_dh = np.stack([z[1] for z in zh])
    phi_tw = np.stack([f[0] for f in ft])
    gam_tw = np.stack([f[1][:, 0] for f in ft])
    gsl_tw = np.stack([f[2][:, 0] for f in ft])
    plant = plant_params(turbine, scenario, surface)
    x0 = initial_state(turbine, surface, float(ws.v_rotor[0]), plant)
    return PlantInputs(
        surface=surface,
        plant=plant,
        n=n,
        n_sub=n_sub,
        h=h,
        t=t,
        wind=ws,
        alpha=np.ascontiguousarray(alpha),
        noise=np.ascontiguousarray(noise),
        phi_dt=phi_dt,
        gam_dt=gam_dt,
        phi_dh=phi_dh,
        gsl_dt=gsl_dt,
        gsl_tw=gsl_tw,
        gam_dh=gam_dh,
        phi_tw=phi_tw,
        gam_tw=gam_tw,
        d_pitch=int(round(turbine.pitch.delay / h)),
        d_conv=int(round(turbine.converter.delay / h)),
        x0=x0,
        fac_cum=factor_table(turbine, scenario),
    )


def simulate(
    turbine: Turbine,
    scenario: Scenario,
    controller: ControllerSpec,
    *,
    seed: int | None = None,
    duration: float | None = None,
    decimation: int = 10,
    n_sub: int = 1,
) -> SimResult:
    """Simulate one run of the plant under a controller.

    Parameters
    ----------
    turbine, scenario : Turbine, Scenario
        Plant and situation (wind, fault timeline).
    controller : ControllerSpec
        Kernel controller (``kind``, ``params``, ``state0``).
    seed : int, optional
        Root of the ``numpy.random.SeedSequence`` (default ``scenario.seed``);
        the same seed gives a bit-identical result.
    duration : float, optional
        Simulated time [s] (default ``scenario.duration``).
    decimation : int
        Store every ``decimation``-th control sample.
    n_sub : int
        Plant steps per control sample (1 = 100 Hz plant step).

    Returns
    -------
    SimResult
        Divergence is reported in ``status``/``reason``, never raised.
    """
    t_wall = time.perf_counter()
    if decimation < 1 or n_sub < 1:
        raise ValueError("decimation and n_sub must be >= 1")
    kinds = (KIND_CONSTANT, KIND_PI, KIND_LPV, KIND_ROSCO)
    if controller.kind not in kinds:
        raise ValueError(f"unknown controller kind {controller.kind}; allowed: {', '.join(map(str, kinds))}")
    pin = prepare(turbine, scenario, seed=seed, duration=duration, n_sub=n_sub)
    n = pin.n
    n_out = (n - 1) // decimation + 1
    x = pin.x0.copy()
    u0 = np.empty(N_U)
    u0[:3] = x[X_B : X_B + 3]
    u0[U_T_G] = x[X_TG]
    ctrl = KernelController(
        int(controller.kind), np.ascontiguousarray(controller.params, dtype=np.float64),
        np.array(controller.state0, dtype=np.float64, copy=True),
        np.ascontiguousarray(controller.torque_params, dtype=np.float64),
    )
    # --- recorded controller signals (issue 16): state entries named by spec.info["record"]
    rec = dict(controller.info.get("record", {}))
    rec_idx = np.array(list(rec.values()), dtype=np.int64)
    out = KernelOutputs(np.full((n_out, N_OF), np.nan), np.full((n_out, N_OB), np.nan),
                        np.full((n_out, rec_idx.size), np.nan), rec_idx, int(decimation))
    series = KernelSeries(pin.wind.v_rotor, pin.alpha, pin.noise)
    session = contextlib.nullcontext(ctrl.params)
    notes: list[str] = []  # what the controller library reported (ROSCO's warnings)
    if controller.session is not None:  # per-run resources (ROSCO's library, issue 18)
        y0 = np.zeros(N_Y)
        y0[Y_OMEGA_R], y0[Y_OMEGA_G], y0[Y_T_G] = x[X_WR], x[X_WG], x[X_TG]
        y0[Y_BETA1 : Y_BETA1 + 3] = x[X_B : X_B + 3]
        y0[Y_V_TRUE], y0[Y_TS] = pin.wind.v_rotor[0], pin.plant[P_TS]
        session = controller.session(ctrl.params, y0, notes)
    with session as live:
        ctrl = ctrl._replace(params=np.ascontiguousarray(live, dtype=np.float64))
        t_k = time.perf_counter()
        c_k = time.thread_time()
        status, k_end, ise_w, ise_b = _run(x, pin.kernel_plant(), series, n_sub, pin.d_pitch, pin.d_conv, ctrl, u0, out)
        kernel_time = time.perf_counter() - t_k
        kernel_cpu = time.thread_time() - c_k
    ts = pin.plant[P_TS]
    n_keep = n_out if status == 0 else min(n_out, k_end // decimation + 1)
    f = out.fast[:n_keep]
    bb = out.blades[:n_keep]
    return SimResult(
        t=f[:, OF_T].copy(), omega_g=f[:, OF_OMEGA_G].copy(), omega_r=f[:, OF_OMEGA_R].copy(),
        beta=bb[:, OB_BETA : OB_BETA + 3].copy(), beta_meas=bb[:, OB_BETA_MEAS : OB_BETA_MEAS + 3].copy(),
        beta_ref=bb[:, OB_BETA_REF : OB_BETA_REF + 3].copy(),
        T_g=f[:, OF_T_G].copy(), P_g=f[:, OF_P_G].copy(), v_eff=f[:, OF_V_EFF].copy(), tower_x=f[:, OF_TOWER_X].copy(),
        theta_f_true=f[:, OF_THETA_F].copy(),
        ise_omega_g=float(ise_w), ise_beta_dot=float(ise_b),
        status="ok" if status == 0 else "diverged",
        t_end=float(k_end * ts) if status else float(n * ts),
        reason=STATUS_REASONS.get(int(status), f"status {status}"),
        wall_time=time.perf_counter() - t_wall,
        kernel_time=kernel_time,
        info={"controller": controller.name, "n_sub": n_sub, **({"controller_messages": notes} if notes else {}),
              "kernel_cpu_time": kernel_cpu, "seed": scenario.seed if seed is None else int(seed)},
        **{name: out.controller[:n_keep, j].copy() for j, name in enumerate(rec)},  # v_hat, theta_f_hat (issue 16)
    )
