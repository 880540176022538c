"""Affine LPV model of the full-load turbine and the generalised plant of Fig. 4.

The nonlinear plant of Sec. II is linearised along the steady full-load
trajectory (rated speed, constant torque, pitch on the high-pitch branch,
:func:`wtftc.turbine.operating_point.operating_point`). All signals are
deviations from the trajectory point at the scheduling wind v = theta_op.

Physical states (deviations, SI)::

    0 omega_r [rad/s]   1 omega_g [rad/s]   2 theta_Delta [rad]        (2)-(4)
    3 beta [rad]        4 beta_dot [rad/s]                            (5)
    5 u_d [rad]   pitch reference after the input lag 1/(t_d*s + 1)  (delay t_d of (5))
    6 x_D [m/s]   wind disturbance, W_D = k_D/(s/(1.5*omega_3P) + 1)  (27)
    7 x_S [rad]   W_S state, W_S = k_S/(s + eps_S) on omega_g,e        (26)
    8 x_M [rad]   W_M state, W_M = k_M*s/(s/(10*omega_3P) + 1) on beta_ref (26)

With ``model.tower: turbine`` (and a turbine whose tower is enabled) two more,
the first fore-aft tower mode of :mod:`wtftc.turbine.tower`, which the paper's
model does not have::

    9 x_t [m]     tower-top displacement     10 x_t' [m/s]  tower-top velocity

The time delay t_d of (5) is modelled as the first-order lag u_d: then the
pitch reference u enters only through u_d_dot = (u - u_d)/t_d and B2 is
constant, while omega_n^2 multiplies the *state* u_d in A (docs/design-notes.md, section 2).

Equations (T_g is constant at full load, so its deviation is zero)::

    J_r*omega_r_dot = a_w*omega_r + a_b*beta + a_v*x_D + B_dt/N_g*omega_g
                      - K_dt*theta_Delta - (B_dt + B_r)*omega_r                 (2), (1) linearised
    J_g*omega_g_dot = eta*K_dt/N_g*theta_Delta + eta*B_dt/N_g*omega_r
                      - (eta*B_dt/N_g^2 + B_g)*omega_g                          (3)
    theta_Delta_dot = omega_r - omega_g/N_g                                     (4)
    beta_ddot = -c(theta_f)*beta_dot - theta_f*beta + theta_f*u_d               (5), theta_f = omega_n^2
    u_d_dot = (u - u_d)/t_d

and, with the tower mode, the blades see the relative wind x_D - x_t', so (2) gains
-a_v*x_t' and the thrust F (f_w, f_b, f_v = dF/domega_r, dF/dbeta, dF/dv) drives the tower::

    x_t_dot = x_t'
    m_t*x_t'_dot = -m_t*omega_t^2*x_t - 2*zeta_t*omega_t*m_t*x_t' + f_w*omega_r + f_b*beta
                   + f_v*(x_D - x_t')                                          tower, linearised

with a_w, a_b, a_v (and f_w, f_b, f_v) = dT_a/domega_r, ... fitted affinely in v
over the wind range, and c = 2*zeta*omega_n fitted affinely in omega_n^2 over
alpha in [0, 1] (6). Both fit errors are reported in :attr:`LPVModel.fit`.

Inputs and outputs of the generalised plant (Fig. 4, (25)-(27))::

    w = [w_D, n_g, n_r, n_b]   unit-size: wind (through W_D) and noise (through W_N)
    u = beta_ref deviation (collective) [rad]
    z = [k_S*x_S, W_M*beta_ref]   x_S driven by the measured omega_g; W_M acts on beta_ref in deg
    y = [omega_g + W_N,g*n_g, omega_r + W_N,r*n_r, beta + W_N,b*n_b]

The paper measures omega_g, omega_r, beta and T_g; T_g is constant at full
load and carries no information about the linear model, so y has the other
three. As in Fig. 4 (classic mixed sensitivity), W_S acts on the *measured*
speed error y_g = omega_g + W_N,g*n_g, the signal the controller regulates:
on the true omega_g, the noise would reach z_S at low frequency through the
complementary sensitivity T(0) ~ 1 and fix gamma at k_S*W_N,g/eps_S whatever
the controller (we measured exactly that: gamma = 0.480 for 0.3*0.016/0.01).

Synthesis coordinates: the parameters are normalised to [-1, 1]
(theta_tilde = (theta - centre)/half_width) and one diagonal per-unit state
scaling x = T*x_s is used for all vertices (docs/design-notes.md, section 4), with u = T_u*u_s (1 deg)
and y_s = T_y^-1*y (1 rad/s, 0.01 rad/s, 1 deg).

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, (1)-(6), (11), (25)-(27).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wtftc.lpv.plant import AffinePlant
from wtftc.lpv.settings import LPVModelSettings, LPVScaling, LPVScheduling, LPVWeights
from wtftc.params import Turbine
from wtftc.turbine.drivetrain import drive_train_matrices
from wtftc.turbine.operating_point import operating_point
from wtftc.turbine.tower import tower_matrices

__all__ = [
    "LPVModel",
    "build_lpv_model",
    "state_scaling",
    "aero_fit",
    "pitch_damping_fit",
    "physical_matrices",
    "STATE_NAMES",
    "TOWER_STATE_NAMES",
    "W_NAMES",
    "Z_NAMES",
    "Y_NAMES",
]

STATE_NAMES = ("omega_r", "omega_g", "theta_delta", "beta", "beta_dot", "u_d", "x_D", "x_S", "x_M")
STATE_UNITS = ("rad/s", "rad/s", "rad", "rad", "rad/s", "rad", "m/s", "rad", "rad")
TOWER_STATE_NAMES = ("x_t", "x_t_dot")  # appended with model.tower: turbine
TOWER_STATE_UNITS = ("m", "m/s")
W_NAMES = ("wind", "noise_omega_g", "noise_omega_r", "noise_beta")
Z_NAMES = ("z_S", "z_M")
Y_NAMES = ("omega_g", "omega_r", "beta")
Y_UNITS = ("rad/s", "rad/s", "rad")
U_NAMES = ("beta_ref",)
PARAM_NAMES = ("theta_op", "theta_f")
PARAM_UNITS = ("m/s", "rad^2/s^2")


def state_scaling(scaling: LPVScaling, tower: bool = False) -> np.ndarray:
    """Diagonal of T (x = T*x_s) in :data:`STATE_NAMES` order (then :data:`TOWER_STATE_NAMES` when
    ``tower``) [state units], docs/design-notes.md section 4."""
    b = math.radians(scaling.beta_deg)
    t = [scaling.omega_r, scaling.omega_g, scaling.theta_delta, b, math.radians(scaling.beta_dot_deg_s), b,
         scaling.weight_states, scaling.weight_states, b]
    if tower:
        t += [scaling.tower_x_m, scaling.tower_v_m_s]
    return np.array(t)


@dataclass(frozen=True)
class AffineFit:
    """Least-squares affine fit f(x) ~ c0 + c1*x with its error over the fitted range."""

    name: str
    c0: float
    c1: float
    max_abs_error: float
    max_rel_error: float  # relative to max |f| over the range

    def __call__(self, x):
        return self.c0 + self.c1 * np.asarray(x)


def _fit(name: str, x: np.ndarray, f: np.ndarray) -> AffineFit:
    c1, c0 = np.polyfit(x, f, 1)
    err = np.abs(c0 + c1 * x - f)
    return AffineFit(name, float(c0), float(c1), float(err.max()), float(err.max() / np.abs(f).max()))


#: The thrust derivatives the tower mode needs (:class:`wtftc.turbine.operating_point.OperatingPoint`).
THRUST_KEYS = ("dF_domega_r", "dF_dbeta", "dF_dv")


def aero_fit(turbine: Turbine, surface, v_range=(18.0, 25.0), n: int = 57,
             thrust: bool = False) -> tuple[dict[str, AffineFit], dict]:
    """Affine fits in v of dT_a/domega_r, dT_a/dbeta, dT_a/dv along the trajectory
    (and of dF/domega_r, dF/dbeta, dF/dv when ``thrust``).

    Returns the fits and the sampled trajectory (``v``, ``beta`` [rad], the
    partial derivatives).
    """
    v = np.linspace(v_range[0], v_range[1], n)
    ops = [operating_point(float(x), turbine, surface) for x in v]
    keys = ("dTa_domega_r", "dTa_dbeta", "dTa_dv") + (THRUST_KEYS if thrust else ())
    traj = {"v": v, "beta": np.array([o.beta for o in ops])}
    traj.update({k: np.array([getattr(o, k) for o in ops]) for k in keys})
    fits = {k: _fit(k, v, traj[k]) for k in keys}
    return fits, traj


def pitch_damping_fit(turbine: Turbine, n: int = 101) -> AffineFit:
    """Affine fit of 2*zeta*omega_n [rad/s] in omega_n^2 [rad^2/s^2] over alpha in [0, 1], (6)."""
    p = turbine.pitch
    a = np.linspace(0.0, 1.0, n)
    wn = np.array([p.omega_n(x) for x in a])  # (6b)
    ze = np.array([p.zeta(x) for x in a])  # (6a)
    return _fit("two_zeta_omega_n", wn**2, 2.0 * ze * wn)


def physical_matrices(
    turbine: Turbine,
    weights: LPVWeights,
    a_w: float,
    a_b: float,
    a_v: float,
    theta_f: float,
    damping: float,
    thrust: tuple[float, float, float] | None = None,
) -> tuple[np.ndarray, ...]:
    """Frozen generalised plant (A, B1, B2, C1, C2, D11, D12, D21) in physical units.

    ``a_w, a_b, a_v`` are dT_a/domega_r [N m s/rad], dT_a/dbeta [N m/rad],
    dT_a/dv [N s]; ``theta_f`` = omega_n^2 [rad^2/s^2]; ``damping`` = 2*zeta*omega_n [rad/s].
    ``thrust`` = (dF/domega_r [N s/rad], dF/dbeta [N/rad], dF/dv [N s/m]) adds the tower mode of
    ``turbine.tower`` as states 9, 10 (module docstring); None: the paper's rigid tower.
    """
    d = turbine.drive_train
    jr, ng = d.rotor_inertia, d.gear_ratio
    a_dt, _ = drive_train_matrices(d, aero_damping=a_w)  # (2)-(4), (1) linearised in omega_r
    td = max(turbine.pitch.delay, 1e-4)
    w3p = weights.omega_3p or 3.0 * turbine.generator.rated_speed / ng
    aD = 1.5 * w3p
    bM = 10.0 * w3p
    n = 9 if thrust is None else 11
    A = np.zeros((n, n))
    A[:3, :3] = a_dt  # (2)-(4)
    A[0, 3] = a_b / jr  # (2): dT_a/dbeta, (1) linearised
    A[0, 6] = a_v / jr  # (2): dT_a/dv
    A[3, 4] = 1.0  # (5)
    A[4, 3] = -theta_f
    A[4, 4] = -damping
    A[4, 5] = theta_f
    A[5, 5] = -1.0 / td  # input lag (delay t_d)
    A[6, 6] = -aD  # W_D (27)
    A[7, 1] = 1.0  # W_S (26): x_S_dot = -eps*x_S + omega_g,e (measured, Fig. 4)
    A[7, 7] = -weights.eps_S
    A[8, 8] = -bM  # W_M (26)
    if thrust is not None:  # tower, linearised (module docstring)
        f_w, f_b, f_v = thrust
        mt = turbine.tower.modal_mass
        A[9:, 9:] = tower_matrices(turbine.tower)[0]  # the mode as the kernel steps it
        A[10, 10] -= f_v / mt  # the relative wind x_D - x_t' in the thrust
        A[10, 0] = f_w / mt
        A[10, 3] = f_b / mt
        A[10, 6] = f_v / mt
        A[0, 10] = -a_v / jr  # (2): the relative wind x_D - x_t'
    B1 = np.zeros((n, 4))
    B1[6, 0] = aD * weights.disturbance_gain_m_s
    B1[7, 1] = weights.noise_omega_g  # W_S sees the measured speed error y_g = omega_g + W_N,g*n_g
    B2 = np.zeros((n, 1))
    B2[5, 0] = 1.0 / td
    B2[8, 0] = bM
    deg = 180.0 / math.pi
    C1 = np.zeros((2, n))
    C1[0, 7] = weights.k_S
    C1[1, 8] = -weights.k_M * bM * deg  # W_M = k_M*bM*(1 - bM/(s + bM)) on beta_ref [deg]
    D12 = np.array([[0.0], [weights.k_M * bM * deg]])
    D11 = np.zeros((2, 4))
    C2 = np.zeros((3, n))
    C2[0, 1] = 1.0
    C2[1, 0] = 1.0
    C2[2, 3] = 1.0
    D21 = np.zeros((3, 4))
    D21[0, 1] = weights.noise_omega_g
    D21[1, 2] = weights.noise_omega_r
    D21[2, 3] = math.radians(weights.noise_beta_deg)
    return A, B1, B2, C1, C2, D11, D12, D21


@dataclass(frozen=True)
class LPVModel:
    """The affine LPV generalised plant and everything needed to use it.

    Attributes
    ----------
    plant : AffinePlant
        Form (11) in synthesis coordinates, both parameters measured (AFTC).
    ranges, rates : tuple of (float, float)
        Physical parameter boxes: theta_op [m/s], theta_f [rad^2/s^2] and their rates.
    T, T_u, T_y : numpy.ndarray
        Diagonal scalings: x = T*x_s, u = T_u*u_s, y = T_y*y_s.
    fit : dict
        Fit errors (max absolute and relative) of the affine approximations.
    trajectory : dict
        Sampled operating trajectory (``v``, ``beta``, derivatives) for the run time.
    """

    plant: AffinePlant
    ranges: tuple[tuple[float, float], ...]
    rates: tuple[tuple[float, float], ...]
    T: np.ndarray
    T_u: np.ndarray
    T_y: np.ndarray
    fit: dict
    trajectory: dict
    weights: LPVWeights
    operating: dict = field(default_factory=dict)
    state_names: tuple[str, ...] = STATE_NAMES

    @property
    def centres(self) -> np.ndarray:
        """Parameter box centres (physical)."""
        return np.array([(lo + hi) / 2 for lo, hi in self.ranges])

    @property
    def half_widths(self) -> np.ndarray:
        """Parameter box half widths (physical)."""
        return np.array([(hi - lo) / 2 for lo, hi in self.ranges])

    def normalise(self, p_phys) -> np.ndarray:
        """Physical (theta_op, theta_f) -> normalised [-1, 1]^2."""
        return (np.asarray(p_phys, float) - self.centres) / self.half_widths

    def physical_plant(self, p_phys) -> tuple[np.ndarray, ...]:
        """Frozen physical-unit plant from the affine model at (theta_op, theta_f)."""
        th = self.normalise(p_phys)
        A, B1, B2, C1, C2, D11, D12, D21 = self.plant.matrices(th)
        Ti = np.diag(1.0 / self.T)
        T = np.diag(self.T)
        Tu = np.diag(self.T_u)
        Tyi = np.diag(self.T_y)
        return (T @ A @ Ti, T @ B1, T @ B2 @ np.linalg.inv(Tu), C1 @ Ti, Tyi @ C2 @ Ti, D11,
                D12 @ np.linalg.inv(Tu), Tyi @ D21)


def build_lpv_model(
    turbine: Turbine,
    surface,
    weights: LPVWeights | None = None,
    scaling: LPVScaling | None = None,
    scheduling: LPVScheduling | None = None,
    model: LPVModelSettings | None = None,
) -> LPVModel:
    """Linearise, fit and assemble the affine generalised plant (11) with one state scaling.

    ``weights``, ``scaling``, ``scheduling`` and ``model`` are the config blocks of the
    same names (:mod:`wtftc.lpv.settings`; defaults if None). ``model.tower: turbine``
    adds the turbine's tower mode when ``turbine.tower.enabled`` (else the model is rigid, as
    the plant it is for).
    The affine coefficients in the normalised parameters are exact for the
    fitted functions: with p = c + h*p_tilde, f(p) = (c0 + c1*c) + (c1*h)*p_tilde.
    """
    weights = weights or LPVWeights()
    scaling = scaling or LPVScaling()
    scheduling = scheduling or LPVScheduling()
    model = model or LPVModelSettings()
    tower = model.tower == "turbine" and turbine.tower.enabled
    wind_range, wind_rate = scheduling.wind_range_m_s, scheduling.wind_rate_m_s2
    fault_range, fault_rate = scheduling.fault_range, scheduling.fault_rate
    fits, traj = aero_fit(turbine, surface, wind_range, thrust=tower)
    dfit = pitch_damping_fit(turbine)
    (v_lo, v_hi), (f_lo, f_hi) = wind_range, fault_range
    cv, hv = (v_lo + v_hi) / 2, (v_hi - v_lo) / 2
    cf, hf = (f_lo + f_hi) / 2, (f_hi - f_lo) / 2

    def mats(v, tf):
        return physical_matrices(
            turbine, weights,
            fits["dTa_domega_r"](v), fits["dTa_dbeta"](v), fits["dTa_dv"](v), tf, dfit(tf),
            tuple(fits[k](v) for k in THRUST_KEYS) if tower else None,
        )

    # affine in (v, theta_f) by construction: coefficients from differences
    P0 = mats(cv, cf)
    Pv = mats(cv + hv, cf)
    Pf = mats(cv, cf + hf)
    T = state_scaling(scaling, tower)
    T_u = np.array([math.radians(1.0)])
    T_y = np.array([1.0, 0.01, math.radians(1.0)])
    Td, Ti = np.diag(T), np.diag(1.0 / T)
    Tu = np.diag(T_u)
    Tyi = np.diag(1.0 / T_y)

    def sA(M):
        return Ti @ M @ Td

    A0 = sA(P0[0])
    A_v = sA(Pv[0] - P0[0])
    A_f = sA(Pf[0] - P0[0])
    for k in (1, 2, 3, 4, 5, 6, 7):
        if not (np.allclose(Pv[k], P0[k]) and np.allclose(Pf[k], P0[k])):
            raise AssertionError("only A may depend on the parameters in this model")  # (11)
    _, B1, B2, C1, C2, D11, D12, D21 = P0
    plant = AffinePlant(
        A0=A0,
        B1_0=Ti @ B1,
        B2=Ti @ B2 @ Tu,
        C1_0=C1 @ Td,
        C2=Tyi @ C2 @ Td,
        D11_0=D11,
        D12=D12 @ Tu,
        D21=Tyi @ D21,
        A_theta=(A_v, A_f),
        B1_theta=(np.zeros_like(B1), np.zeros_like(B1)),
        C1_theta=(np.zeros_like(C1), np.zeros_like(C1)),
        D11_theta=(np.zeros_like(D11), np.zeros_like(D11)),
        theta_box=((-1.0, 1.0), (-1.0, 1.0)),
        theta_rate=((wind_rate[0] / hv, wind_rate[1] / hv), (fault_rate[0] / hf, fault_rate[1] / hf)),
    )
    fit = {k: {"max_abs_error": f.max_abs_error, "max_rel_error": f.max_rel_error, "c0": f.c0, "c1": f.c1}
           for k, f in fits.items()}
    fit["two_zeta_omega_n"] = {"max_abs_error": dfit.max_abs_error, "max_rel_error": dfit.max_rel_error,
                               "c0": dfit.c0, "c1": dfit.c1}
    op = operating_point(cv, turbine, surface)
    return LPVModel(
        plant=plant,
        ranges=(tuple(wind_range), tuple(fault_range)),
        rates=(tuple(wind_rate), tuple(fault_rate)),
        T=T,
        T_u=T_u,
        T_y=T_y,
        fit=fit,
        trajectory=traj,
        weights=weights,
        operating={"omega_r": op.omega_r, "omega_g": op.omega_g, "T_g": op.T_g},
        state_names=STATE_NAMES + (TOWER_STATE_NAMES if tower else ()),
    )
