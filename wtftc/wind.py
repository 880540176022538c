"""Wind model: mean profile, Kaimal turbulence, rotor admittance, shear, tower shadow.

The pieces, in the order the signal passes them:

1. Mean hub wind V(t) [m/s] (:func:`mean_wind`): constant, piecewise linear
   (held flat outside the breakpoints) or a CSV time series (columns time
   [s], speed [m/s], linearly interpolated).
2. Turbulence u(t) [m/s] (:func:`turbulence`): white noise through a rational
   filter whose spectrum follows the Kaimal spectrum
   S(f) = 4*sigma^2*T/(1 + 6*f*T)^(5/3), T = L/V(t), sigma = TI*V(t). The
   filter G(p) = (1 + b1 p)(1 + b2 p)/((1 + a1 p)(1 + a2 p)(1 + a3 p)),
   p = T*s, was fitted once to the Kaimal shape over f*T in [1e-3, 1e2]
   (max error 0.94 dB; ``tests/test_wind.py`` checks it); its output is
   normalised to unit variance, so the std is exactly TI*V. Its poles are real,
   so it runs in modal form with the exact discrete covariance at every step,
   even while T follows V(t). The initial state is drawn from the stationary
   distribution (no start-up transient). Hub wind v_hub = V + u.
3. Rotor admittance (:func:`rotor_admittance`): the rotor averages the
   turbulence over its disc. Filter (Knudsen & Bak / Oye form)
   H(s) = (sqrt2 + g*s)/((sqrt2 + g*sqrt(a)*s)(1 + g*s/sqrt(a))), g = gamma*R/V,
   gamma = 1.3, a = 0.55; unit gain at DC. Output: the rotor wind v_r(t).
4. Per-blade shear and tower shadow (:func:`blade_wind_factor`, numba, called
   by the kernel from the blade azimuth psi, psi = 0 blade up, integrated
   from the rotor speed): blade i sees v_i = v_r * (1 + w_s(psi_i) + w_t(psi_i)).
   Both terms are area-weighted means (weight 2r/R^2) over the blade span of
   the point formulas of Dolan & Lehn (2006):

   - shear, power law v(z) = V*(z/H)^m, z = H + r*cos(psi), third-order
     expansion: w_s = m*(2/3)*(R/H)*c + m(m-1)/2*(1/2)*(R/H)^2*c^2
     + m(m-1)(m-2)/6*(2/5)*(R/H)^3*c^3, c = cos(psi);
   - tower shadow, potential flow around a cylinder of radius a at distance
     k, on the lower half only (cos(psi) < 0): with s = sin(psi),
     w_t = a^2/(R^2 s^2) * (ln(1 + R^2 s^2/k^2) - 2 R^2 s^2/(k^2 + R^2 s^2)),
     which tends to -a^2/k^2 when the blade points straight down.

The rotor-effective wind v_eff (``Y_V_TRUE``, ``SimResult.v_eff``) is the mean
of the three blade winds v_i, including shear and shadow, excluding the
tower's own motion (the relative wind adds -dx_t/dt).

References
----------
.. [1] E. Dolan, P. Lehn, "Simulation model of wind turbine 3p torque
   oscillations due to wind shear and tower shadow", IEEE Trans. Energy
   Conversion 21(3), 2006.
.. [2] J. C. Kaimal et al., "Spectral characteristics of surface-layer
   turbulence", Q. J. R. Meteorol. Soc. 98, 1972; IEC 61400-1 Annex C.
.. [3] T. Knudsen, T. Bak, "Simple model for describing and estimating wind
   turbine dynamic inflow", ACC 2013 (rotor-admittance filter form).
.. [4] P. F. Odgaard, J. Stoustrup, M. Kinnaert, benchmark model, 2009.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba as nb
import numpy as np

from wtftc import _jit  # noqa: F401
from wtftc.params import MeanWind, Wind

__all__ = [
    "KAIMAL_FILTER",
    "mean_wind",
    "turbulence",
    "rotor_admittance",
    "blade_wind_factor",
    "kaimal_psd",
    "kaimal_filter_psd",
    "WindSeries",
    "wind_series",
]

# Kaimal filter, p = T*s: zeros b1, b2 and poles a1, a2, a3 [-] (fitted, see module docstring)
KAIMAL_FILTER = {"b": (0.93238812, 0.02397585), "a": (2.20458156, 0.28615681, 0.01286463)}
ADMITTANCE_GAMMA = 1.3
ADMITTANCE_A = 0.55


def mean_wind(mean: MeanWind, t: np.ndarray, base_dir: Path | None = None) -> np.ndarray:
    """Mean hub wind V(t) [m/s] at times t [s]."""
    t = np.asarray(t, float)
    if mean.kind == "constant":
        return np.full(t.shape, mean.speed)
    if mean.kind == "piecewise_linear":
        return np.interp(t, mean.times, mean.speeds)
    path = Path(mean.file)  # type: ignore[arg-type]
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise ValueError(f"mean wind CSV not found: {path}")
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2, skiprows=_header_rows(path))
    except ValueError as e:
        raise ValueError(f"mean wind CSV {path}: {e}") from e
    if data.shape[1] < 2 or data.shape[0] < 2:
        raise ValueError(f"mean wind CSV {path}: needs >= 2 rows of 'time_s, speed_m_s'")
    ts, vs = data[:, 0], data[:, 1]
    if np.any(np.diff(ts) <= 0):
        raise ValueError(f"mean wind CSV {path}: time column must be strictly increasing")
    if np.any(vs <= 0):
        raise ValueError(f"mean wind CSV {path}: speeds must be positive")
    return np.interp(t, ts, vs)


def _header_rows(path: Path) -> int:
    with open(path) as f:
        first = f.readline()
    try:
        [float(x) for x in first.split(",")]
        return 0
    except ValueError:
        return 1


def _kaimal_modal():
    b1, b2 = KAIMAL_FILTER["b"]
    a = np.array(KAIMAL_FILTER["a"])
    r = np.empty(3)
    for i in range(3):
        num = (1.0 - b1 / a[i]) * (1.0 - b2 / a[i])
        den = np.prod([1.0 - a[j] / a[i] for j in range(3) if j != i])
        r[i] = num / den
    p0 = 1.0 / (a[:, None] + a[None, :])  # stationary covariance, unit-intensity noise in p-time
    var = float(r @ p0 @ r)
    return a, r / math.sqrt(var), p0


@nb.njit(cache=True)
def _kaimal_run(xi, tscale, sigma, h, a, r, x0, out):
    n = xi.shape[0]
    x = x0.copy()
    q = np.empty((3, 3))
    lk = np.zeros((3, 3))
    for k in range(n):
        out[k] = sigma[k] * (r[0] * x[0] + r[1] * x[1] + r[2] * x[2])
        dtau = h / tscale[k]
        e = np.empty(3)
        for i in range(3):
            e[i] = math.exp(-dtau / a[i])
        for i in range(3):  # exact discrete covariance Q = P0 - Phi P0 Phi'
            for j in range(3):
                q[i, j] = (1.0 - e[i] * e[j]) / (a[i] + a[j])
        for i in range(3):  # Cholesky of the 3x3 covariance
            for j in range(i + 1):
                s = q[i, j]
                for m in range(j):
                    s -= lk[i, m] * lk[j, m]
                if i == j:
                    lk[i, i] = math.sqrt(max(s, 1e-300))
                else:
                    lk[i, j] = s / lk[j, j]
        w0 = lk[0, 0] * xi[k, 0]
        w1 = lk[1, 0] * xi[k, 0] + lk[1, 1] * xi[k, 1]
        w2 = lk[2, 0] * xi[k, 0] + lk[2, 1] * xi[k, 1] + lk[2, 2] * xi[k, 2]
        x[0] = e[0] * x[0] + w0
        x[1] = e[1] * x[1] + w1
        x[2] = e[2] * x[2] + w2


def turbulence(v_mean: np.ndarray, wind: Wind, h: float, rng: np.random.Generator) -> np.ndarray:
    """Kaimal turbulence u(t) [m/s] sampled every h [s] along the mean wind v_mean [m/s]."""
    v_mean = np.asarray(v_mean, float)
    n = v_mean.size
    if wind.turbulence_intensity == 0.0:
        return np.zeros(n)
    a, r, p0 = _kaimal_modal()
    x0 = np.linalg.cholesky(p0) @ rng.standard_normal(3)
    xi = rng.standard_normal((n, 3))
    out = np.empty(n)
    _kaimal_run(xi, wind.length_scale / v_mean, wind.turbulence_intensity * v_mean, h, a, r, x0, out)
    return out


@nb.njit(cache=True)
def _admittance_run(v_hub, v_mean, radius, h, gamma, a_adm, out):
    # H(s) = (sqrt2 + g s)/((sqrt2 + g sqrt(a) s)(1 + g s/sqrt(a))) as two real modes,
    # input held over each step (exact ZOH for frozen g).
    sa = math.sqrt(a_adm)
    s2 = math.sqrt(2.0)
    x1 = v_hub[0]
    x2 = v_hub[0]
    for k in range(v_hub.shape[0]):
        g = gamma * radius / v_mean[k]
        t1 = g * sa / s2  # time constants of the two poles [s]
        t2 = g / sa
        # H = c1/(1 + t1 s) + c2/(1 + t2 s); residues, with zero time constant tz = g/sqrt2
        tz = g / s2
        c1 = (1.0 - tz / t1) / (1.0 - t2 / t1)
        c2 = (1.0 - tz / t2) / (1.0 - t1 / t2)
        out[k] = c1 * x1 + c2 * x2
        u = v_hub[k]
        e1 = math.exp(-h / t1)
        e2 = math.exp(-h / t2)
        x1 = e1 * x1 + (1.0 - e1) * u
        x2 = e2 * x2 + (1.0 - e2) * u


def rotor_admittance(v_hub: np.ndarray, v_mean: np.ndarray, radius: float, h: float) -> np.ndarray:
    """Rotor wind v_r [m/s]: the hub wind through the rotor-admittance filter."""
    v_hub = np.ascontiguousarray(v_hub, float)
    out = np.empty_like(v_hub)
    _admittance_run(v_hub, np.ascontiguousarray(v_mean, float), radius, h, ADMITTANCE_GAMMA, ADMITTANCE_A, out)
    return out


@nb.njit(cache=True)
def blade_wind_factor(psi, radius, hub_height, m, a_tower, k_tower, shear_on, shadow_on):
    """Per-blade factor 1 + w_s(psi) + w_t(psi) [-] (module docstring); psi [rad], 0 = up."""
    f = 1.0
    c = math.cos(psi)
    if shear_on:
        q = radius / hub_height * c
        f += m * (2.0 / 3.0) * q + m * (m - 1.0) / 4.0 * q * q + m * (m - 1.0) * (m - 2.0) / 15.0 * q * q * q
    if shadow_on and c < 0.0:
        s = math.sin(psi)
        z = radius * radius * s * s / (k_tower * k_tower)
        if z < 1e-6:
            f += -a_tower * a_tower / (k_tower * k_tower) * (1.0 - 1.5 * z)
        else:
            f += a_tower * a_tower / (radius * radius * s * s) * (math.log1p(z) - 2.0 * z / (1.0 + z))
    return f


def kaimal_psd(f, sigma: float, tscale: float) -> np.ndarray:
    """One-sided Kaimal spectrum S(f) = 4 sigma^2 T/(1 + 6 f T)^(5/3) [m^2/s^2/Hz]."""
    f = np.asarray(f, float)
    return 4.0 * sigma**2 * tscale / (1.0 + 6.0 * f * tscale) ** (5.0 / 3.0)


def kaimal_filter_psd(f, sigma: float, tscale: float) -> np.ndarray:
    """One-sided spectrum of the normalised rational Kaimal filter [m^2/s^2/Hz]."""
    a, r, _ = _kaimal_modal()
    s = 2j * np.pi * np.asarray(f, float) * tscale
    g = sum(r[i] / (1.0 + a[i] * s) for i in range(3))
    # unit-intensity white noise in p-time: two-sided PSD 1/(2 pi) per rad; one-sided in Hz: 2*T*|G|^2
    return 2.0 * tscale * sigma**2 * np.abs(g) ** 2


class WindSeries:
    """Precomputed wind at the sample instants.

    Attributes
    ----------
    t : numpy.ndarray  sample times [s]
    v_mean : numpy.ndarray  mean hub wind V(t) [m/s]
    v_hub : numpy.ndarray  hub wind V + u [m/s]
    v_rotor : numpy.ndarray  rotor wind after the admittance filter [m/s]
    """

    def __init__(self, t, v_mean, v_hub, v_rotor):
        self.t = t
        self.v_mean = v_mean
        self.v_hub = v_hub
        self.v_rotor = v_rotor


def wind_series(
    wind: Wind, t: np.ndarray, h: float, radius: float, rng: np.random.Generator, base_dir: Path | None = None
) -> WindSeries:
    """Mean wind, Kaimal turbulence and rotor admittance at the times t (step h) [s]."""
    vm = mean_wind(wind.mean, t, base_dir)
    u = turbulence(vm, wind, h, rng)
    vh = vm + u
    vr = rotor_admittance(vh, vm, radius, h) if wind.rotor_admittance else vh.copy()
    return WindSeries(t, vm, vh, vr)
