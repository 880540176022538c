"""Slow, independent reference integration of the same plant (scipy ``solve_ivp``).

This integrates the continuous model of :mod:`wtftc.sim.kernel` with an
adaptive high-order method (DOP853, tight tolerances), restarted at every
control sample (the controller and the delayed references change there).
It shares with the kernel only the inputs (wind, fault timeline, noise, from
:func:`wtftc.sim.kernel.prepare`), the Cp surface and the controller, not the
discretisation: the blade wind factors are evaluated pointwise from the
azimuth (no step means), the aerodynamic torque continuously, the pitch and
converter limits as a projected right-hand side, the metrics as two extra
quadrature states. Delays are realised exactly: the references are switched
at t_k + t_d inside the sample when the delay is not a whole number of samples.

It exists to check the kernel (``tests/test_kernel.py``) and to time it
against (``bench/bench_kernel.py``).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

from wtftc import _jit  # noqa: F401
from wtftc.control.interface import (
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
from wtftc.params import Scenario, Turbine
from wtftc.sim.kernel import (
    P_B_HI,
    P_B_LO,
    P_BMAX,
    P_BMIN,
    P_HUB,
    P_R,
    P_RATE,
    P_RHO_A,
    P_SHADOW_ON,
    P_SHEAR_M,
    P_SHEAR_ON,
    P_TAU_G,
    P_TG_MAX,
    P_TG_RATE,
    P_TOWER_ON,
    P_TS,
    P_TWR_A,
    P_TWR_K,
    P_WG_NOM,
    P_WN0,
    P_WN1,
    P_Z0,
    P_Z1,
    X_B,
    X_BD,
    X_PSI,
    X_TG,
    X_VT,
    X_WG,
    X_WR,
    X_XT,
    _controller_step,
    prepare,
)
from wtftc.turbine.aero import cp_ct_eval
from wtftc.turbine.drivetrain import drive_train_matrices
from wtftc.turbine.tower import tower_matrices
from wtftc.wind import blade_wind_factor

__all__ = ["reference_simulate", "ReferenceResult"]

N_Z = 15  # the 13 kernel states + ise_omega_g + ise_beta_dot [rad^2/s]


@nb.njit(cache=True)
def _blade_winds(z, v_r, p, out):
    for i in range(3):
        psi = z[X_PSI] + i * (2.0 * math.pi / 3.0)
        out[i] = v_r * blade_wind_factor(
            psi, p[P_R], p[P_HUB], p[P_SHEAR_M], p[P_TWR_A], p[P_TWR_K], p[P_SHEAR_ON] > 0.5, p[P_SHADOW_ON] > 0.5
        )


@nb.njit(cache=True)
def _rhs(t, z, t0, v0, v1, ts, b_ref, tg_ref, alpha, p, surf, a_dt, b_dt, a_tw, b_tw):
    dz = np.zeros(N_Z)
    v_r = v0 + (v1 - v0) * (t - t0) / ts  # rotor wind, linear between samples
    vb = np.empty(3)
    _blade_winds(z, v_r, p, vb)
    wr = z[X_WR]
    ta = 0.0
    f = 0.0
    for i in range(3):
        v = vb[i] - z[X_VT]
        lam = wr * p[P_R] / v
        cp, _, _, ct = cp_ct_eval(lam, z[X_B + i], surf)
        ta += p[P_RHO_A] / 6.0 * v**3 * cp / wr  # (1)
        f += p[P_RHO_A] / 6.0 * v**2 * ct
    tg = z[X_TG]
    for r in range(3):  # (2)-(4)
        dz[r] = a_dt[r, 0] * z[0] + a_dt[r, 1] * z[1] + a_dt[r, 2] * z[2] + b_dt[r, 0] * ta + b_dt[r, 1] * tg
    rate = p[P_RATE]
    s = 0.0
    for i in range(3):  # (5)-(6), projected onto the rate and range limits
        al = alpha[i]
        wn = (1.0 - al) * p[P_WN0] + al * p[P_WN1]
        ze = (1.0 - al) * p[P_Z0] + al * p[P_Z1]
        b = z[X_B + i]
        bd = z[X_BD + i]
        acc = -2.0 * ze * wn * bd - wn * wn * (b - b_ref[i])
        if abs(bd) >= rate and acc * bd > 0.0:
            acc = 0.0
        if (b <= p[P_BMIN] and bd < 0.0) or (b >= p[P_BMAX] and bd > 0.0):
            dz[X_B + i] = 0.0
        else:
            dz[X_B + i] = bd
        dz[X_BD + i] = acc
        s += bd * bd / 3.0
    dz[X_TG] = min(max((tg_ref - tg) / p[P_TAU_G], -p[P_TG_RATE]), p[P_TG_RATE])  # (7)
    if p[P_TOWER_ON] > 0.5:
        dz[X_XT] = z[X_VT]
        dz[X_VT] = a_tw[1, 0] * z[X_XT] + a_tw[1, 1] * z[X_VT] + b_tw[1, 0] * f
    dz[X_PSI] = wr
    e = z[X_WG] - p[P_WG_NOM]
    dz[13] = e * e
    dz[14] = s * (180.0 / math.pi) ** 2
    return dz


@nb.njit(cache=True)
def _veff(z, v_r, p):
    vb = np.empty(3)
    _blade_winds(z, v_r, p, vb)
    return (vb[0] + vb[1] + vb[2]) / 3.0


class ReferenceResult:
    """States at every control sample: ``t`` (n+1,), ``x`` (n+1, 13), metrics, wall time."""

    def __init__(self, t, x, ise_omega_g, ise_beta_dot, wall_time, n_rhs):
        self.t = t
        self.x = x
        self.ise_omega_g = ise_omega_g
        self.ise_beta_dot = ise_beta_dot
        self.wall_time = wall_time
        self.n_rhs = n_rhs


def reference_simulate(
    turbine: Turbine,
    scenario: Scenario,
    controller: ControllerSpec,
    *,
    seed: int | None = None,
    duration: float | None = None,
    rtol: float = 1e-9,
    atol_scale: float = 1e-9,
) -> ReferenceResult:
    """Integrate the plant with ``solve_ivp`` (DOP853), restarted at each control sample.

    Same inputs as :func:`wtftc.sim.kernel.simulate`; ``atol`` is
    ``atol_scale`` times a typical magnitude per state.
    """
    t_wall = time.perf_counter()
    pin = prepare(turbine, scenario, seed=seed, duration=duration, n_sub=1)
    p = pin.plant
    surf = pin.surface.packed
    ts = p[P_TS]
    n = pin.n
    a_dt, b_dt = drive_train_matrices(turbine.drive_train)
    a_tw, b_tw = tower_matrices(turbine.tower)
    td, tgd = turbine.pitch.delay, turbine.converter.delay
    z = np.zeros(N_Z)
    z[:13] = pin.x0
    scale = np.array([1.0, 100.0, 1e-3, 1, 1, 1, 1, 1, 1, 1e4, 1, 1, 10, 1e3, 1e3])
    atol = atol_scale * scale
    xs = np.empty((n + 1, 13))
    xs[0] = z[:13]
    y = np.zeros(N_Y)
    u = np.empty(N_U)
    u[:3] = pin.x0[X_B : X_B + 3]
    u[U_T_G] = pin.x0[X_TG]
    hist_t = [-1e9]  # controller output history: time it was issued, pitch refs, torque ref
    hist_b = [u[:3].copy()]
    hist_g = [u[U_T_G]]
    cstate = np.array(controller.state0, dtype=np.float64, copy=True)
    cparams = np.ascontiguousarray(controller.params, dtype=np.float64)
    tq = np.ascontiguousarray(controller.torque_params, dtype=np.float64)  # torque law (issue 14)
    n_rhs = 0

    def active(t_now: float, delay: float) -> int:
        # index of the last output issued at or before t_now - delay
        j = len(hist_t) - 1
        while j > 0 and hist_t[j] > t_now - delay + 1e-12:
            j -= 1
        return j

    for k in range(n):
        t0 = k * ts
        al = pin.alpha[k]
        y[Y_OMEGA_R] = z[X_WR] + pin.noise[k, 0]
        y[Y_OMEGA_G] = z[X_WG] + pin.noise[k, 1]
        y[Y_T_G] = z[X_TG] + pin.noise[k, 2]
        for i in range(3):
            y[Y_BETA1 + i] = z[X_B + i] + pin.noise[k, 3 + i]
        y[Y_V_TRUE] = _veff(z, pin.wind.v_rotor[k], p)
        wn = (1.0 - al) * p[P_WN0] + al * p[P_WN1]
        y[Y_THETA_F_TRUE] = float(np.mean(wn**2))
        y[Y_TS] = ts
        _controller_step(int(controller.kind), t0, y, cstate, cparams, u, tq)
        hist_t.append(t0)
        hist_b.append(u[:3].copy())
        hist_g.append(min(max(u[U_T_G], 0.0), p[P_TG_MAX]))
        # switching instants of the delayed references inside this sample
        cuts = sorted({t0, t0 + ts} | {c for c in (t0 + (td % ts), t0 + (tgd % ts)) if t0 < c < t0 + ts - 1e-12})
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            tm = 0.5 * (a + b)
            bref = hist_b[active(tm, td)]
            gref = hist_g[active(tm, tgd)]
            sol = solve_ivp(
                _rhs, (a, b), z, method="DOP853", rtol=rtol, atol=atol,
                args=(t0, pin.wind.v_rotor[k], pin.wind.v_rotor[k + 1], ts, bref, gref, al, p, surf, a_dt, b_dt, a_tw, b_tw),
            )
            n_rhs += sol.nfev
            z = sol.y[:, -1].copy()
            for i in range(3):  # range limits as end stops
                if z[X_B + i] < p[P_BMIN]:
                    z[X_B + i] = p[P_BMIN]
                    z[X_BD + i] = 0.0
                elif z[X_B + i] > p[P_BMAX]:
                    z[X_B + i] = p[P_BMAX]
                    z[X_BD + i] = 0.0
            if not (p[P_B_LO] <= z[X_B] <= p[P_B_HI]):
                raise RuntimeError("reference integration left the Cp surface")
        if len(hist_t) > 64:  # keep the history short
            del hist_t[1:-32], hist_b[1:-32], hist_g[1:-32]
        xs[k + 1] = z[:13]
    return ReferenceResult(
        t=np.arange(n + 1) * ts, x=xs, ise_omega_g=float(z[13]), ise_beta_dot=float(z[14]),
        wall_time=time.perf_counter() - t_wall, n_rhs=n_rhs,
    )
