"""Rotor aerodynamics, paper (1): Cp/Ct surfaces, aerodynamic torque, thrust.

A surface is a tensor-product cubic B-spline in (lambda [-], beta [rad]) for
Cp and one for Ct on the same knots, packed into one float64 array so numba
code evaluates it (:func:`cp_ct_eval`) with analytic first derivatives. The
spline is C2, so the gradients that feed the LPV linearisation are smooth.

Two sources give the same packed form:

- ``cp_model = "wtftc"``: the project's own surface, a penalised
  least-squares cubic spline (P-spline, a smoothing fit) fitted by
  ``tools/fit_cp.py`` to the benchmark Cp table (Odgaard et al. 2009). Only
  the knots and coefficients ship (``wtftc/data/cp_wtftc.npz``). Ct comes
  from one-dimensional momentum theory (see :func:`momentum_ct`).
- ``cp_model = "package:<file>"``: a ``Cp_Ct_Cq`` file shipped in
  ``wtftc/data`` (``package:Cp_Ct_Cq.NREL5MW.txt``: ROSCO 2.10.6's NREL 5 MW
  table, byte-identical to the wheel's ``Examples/Test_Cases/NREL-5MW`` copy,
  Apache-2.0), read like a path;
- a path to a ``Cp_Ct_Cq`` text file (the ROSCO / AeroDyn rotor-performance
  format: pitch vector [deg], TSR vector, optionally a wind-speed vector,
  then the Cp, Ct and Cq matrices with TSR along rows): a cubic spline
  through the table (penalty 1e-9, i.e. interpolating).

Packed layout (float64)::

    [0] format version (1)   [1] n_tx   [2] n_ty
    [3] lambda_min  [4] lambda_max  [5] beta_min [rad]  [6] beta_max [rad]
    [7] reserved
    [8 : 8+n_tx]                 knots in lambda
    [.. : ..+n_ty]               knots in beta [rad]
    [.. : ..+m]                  Cp coefficients, m = (n_tx-4)*(n_ty-4), lambda-major
    [.. : ..+m]                  Ct coefficients
    [.. : ..+6*(n_tx-4)]         reciprocal knot differences per lambda span (see _recips)
    [.. : ..+6*(n_ty-4)]         the same per beta span

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, eq. (1).
.. [2] P. F. Odgaard, J. Stoustrup, M. Kinnaert, "Fault tolerant control of
   wind turbines - a benchmark model", 2009 (Cp table).
.. [3] M. O. L. Hansen, "Aerodynamics of Wind Turbines", 2nd ed., ch. 4
   (momentum theory: Cp = 4a(1-a)^2, Ct = 4a(1-a)).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numba as nb
import numpy as np

from wtftc import _jit  # noqa: F401  (numba cache location)
from wtftc.params import Aerodynamics, Turbine

__all__ = [
    "CpSurface",
    "load_surface",
    "cp_ct_eval",
    "cp_ct_patch",
    "cp_dlam_patch",
    "pack_patches",
    "cp",
    "ct",
    "cp_ct_grad",
    "aerodynamic_torque",
    "thrust",
    "rotor_loads",
    "momentum_ct",
    "fit_spline_surface",
    "read_cp_ct_cq",
    "resolve_cp_model",
    "SurfaceError",
]

_HEAD = 8


def _recips(t: np.ndarray) -> np.ndarray:
    """Per span i (row i, spans 3..n-1 used): the six reciprocal knot differences of the cubic basis."""
    n = t.size - 4
    r = np.zeros((n, 6))
    for i in range(3, n):
        d = (t[i + 1] - t[i], t[i + 1] - t[i - 1], t[i + 2] - t[i], t[i + 1] - t[i - 2], t[i + 2] - t[i - 1], t[i + 3] - t[i])
        r[i] = [1.0 / x for x in d]
    return r.ravel()


class SurfaceError(ValueError):
    """A Cp surface could not be loaded (bad file, unknown name)."""


@dataclass(frozen=True)
class CpSurface:
    """A packed Cp/Ct surface.

    Attributes
    ----------
    packed : numpy.ndarray
        Float64 array for :func:`cp_ct_eval` (layout in the module docstring).
    lambda_range : tuple[float, float]
        Tip-speed-ratio range covered by the data [-].
    beta_range : tuple[float, float]
        Pitch range covered by the data [rad].
    name : str
        ``"wtftc"`` or the file the surface came from.
    """

    packed: np.ndarray
    lambda_range: tuple[float, float]
    beta_range: tuple[float, float]
    name: str
    patches: np.ndarray | None = None  # the same surface per knot cell in power form (pack_patches)

    @classmethod
    def from_splines(cls, tx, ty, c_cp, c_ct, lambda_range, beta_range, name) -> CpSurface:
        """Pack spline knots and coefficients (see the module docstring)."""
        tx = np.asarray(tx, float)
        ty = np.asarray(ty, float)
        m = (tx.size - 4) * (ty.size - 4)
        c_cp = np.asarray(c_cp, float).ravel()
        c_ct = np.asarray(c_ct, float).ravel()
        if c_cp.size != m or c_ct.size != m:
            raise SurfaceError(f"{name}: spline coefficients do not match the knots")
        head = np.array(
            [1.0, tx.size, ty.size, lambda_range[0], lambda_range[1], beta_range[0], beta_range[1], 0.0]
        )
        packed = np.concatenate([head, tx, ty, c_cp, c_ct, _recips(tx), _recips(ty)]).astype(np.float64)
        packed.setflags(write=False)
        patches = pack_patches(tx, ty, c_cp, c_ct)
        patches.setflags(write=False)
        return cls(
            packed=packed,
            lambda_range=(float(lambda_range[0]), float(lambda_range[1])),
            beta_range=(float(beta_range[0]), float(beta_range[1])),
            name=name,
            patches=patches,
        )

    @classmethod
    def from_npz(cls, path, name: str = "wtftc") -> CpSurface:
        """Load the generated surface file written by ``tools/fit_cp.py``."""
        with np.load(path) as d:
            return cls.from_splines(
                d["tx"], d["ty"], d["c_cp"], d["c_ct"], d["lambda_range"], d["beta_range"], name
            )


# --------------------------------------------------------------------------- power form per knot cell
#
# The kernel's evaluator (issue 17). On each knot cell [tx_i, tx_i+1) x [ty_j, ty_j+1) the tensor
# B-spline is one bicubic polynomial; pack_patches stores its 16 power coefficients for Cp and for
# Ct in the cell's unit coordinates u = (lambda - tx_i)/(tx_i+1 - tx_i), w = (beta - ty_j)/(ty_j+1 -
# ty_j), and a lookup table per axis gives the knot span without a search. cp_ct_patch is then two
# bicubic Horner schemes; it equals cp_ct_eval to rounding (tests/test_aero.py pins the two), and
# extrapolates outside the data with the same end polynomials.
#
# Patch layout (float64)::
#
#     [0] format version (1)  [1] n_tx  [2] n_ty  [3] n_lut_x  [4] n_lut_y
#     [5] lut_x origin  [6] 1/lut_x step  [7] lut_y origin  [8] 1/lut_y step  [9] reserved
#     [10 : ..+n_tx] knots in lambda    [.. : ..+n_ty] knots in beta [rad]
#     [.. : ..+n_tx-4] 1/width of each lambda span (0 where empty)   [.. : ..+n_ty-4] the same in beta
#     [.. : ..+n_lut_x] span index at each lut_x point   [.. : ..+n_lut_y] the same in beta
#     [.. : ..+32*(n_tx-7)*(n_ty-7)] per cell (lambda-major, spans 3..n-5): 16 Cp, then 16 Ct
#     coefficients, c[4*p + q] of u^p w^q
_PHEAD = 10
_LUT_MAX = 8192  # at most this many lookup points per axis (a finer knot grid is still exact: the
# span is corrected by comparisons after the lookup)


def _span_basis_power(t: np.ndarray, i: int) -> np.ndarray:
    """Power coefficients of the cubic B-splines B_(i-3..i) on the span [t_i, t_i+1): C[a, p] of s^p,
    s = x - t_i, by the Cox-de Boor recursion on polynomials."""
    polys = {i: np.array([1.0, 0.0, 0.0, 0.0])}
    for k in (1, 2, 3):
        nxt = {}
        for j in range(i - k, i + 1):
            q = np.zeros(4)
            if j in polys and t[j + k] != t[j]:  # (x - t_j)/(t_j+k - t_j) B_(j,k-1)
                b = polys[j]
                q += ((t[i] - t[j]) * b + np.concatenate([[0.0], b[:3]])) / (t[j + k] - t[j])
            if j + 1 in polys and t[j + k + 1] != t[j + 1]:  # (t_j+k+1 - x)/(t_j+k+1 - t_j+1) B_(j+1,k-1)
                b = polys[j + 1]
                q += ((t[j + k + 1] - t[i]) * b - np.concatenate([[0.0], b[:3]])) / (t[j + k + 1] - t[j + 1])
            nxt[j] = q
        polys = nxt
    return np.array([polys[i - 3 + a] for a in range(4)])


def _span_lut(t: np.ndarray, n: int) -> tuple[np.ndarray, float, float]:
    """Span index (as _span) at the points of a uniform grid over [t_3, t_n]: (table, origin, 1/step)."""
    x0, x1 = float(t[3]), float(t[n])
    widths = np.diff(t[3 : n + 1])
    step = max(float(widths[widths > 0].min()) / 2.0, (x1 - x0) / (_LUT_MAX - 1))
    m = int(math.floor((x1 - x0) / step)) + 1
    pts = x0 + step * np.arange(m)
    lut = np.clip(np.searchsorted(t[: n + 1], pts, side="right") - 1, 3, n - 1)
    return lut.astype(np.float64), x0, 1.0 / step


def pack_patches(tx, ty, c_cp, c_ct) -> np.ndarray:
    """The power-form patch array of a packed surface (layout above), for :func:`cp_ct_patch`."""
    tx = np.asarray(tx, float)
    ty = np.asarray(ty, float)
    mx, my = tx.size - 4, ty.size - 4
    cp = np.asarray(c_cp, float).reshape(mx, my)
    ct = np.asarray(c_ct, float).reshape(mx, my)
    wx = np.diff(tx)[:mx]
    wy = np.diff(ty)[:my]
    rx = np.where(wx > 0, 1.0 / np.where(wx > 0, wx, 1.0), 0.0)
    ry = np.where(wy > 0, 1.0 / np.where(wy > 0, wy, 1.0), 0.0)
    cells = np.zeros((mx - 3, my - 3, 2, 16))
    bx = {}
    by = {}
    for i in range(3, mx):
        if wx[i] > 0:
            bx[i] = _span_basis_power(tx, i) * wx[i] ** np.arange(4)  # in u = s/width
    for j in range(3, my):
        if wy[j] > 0:
            by[j] = _span_basis_power(ty, j) * wy[j] ** np.arange(4)
    for i, cxi in bx.items():
        for j, cyj in by.items():
            for s, c in enumerate((cp, ct)):
                cells[i - 3, j - 3, s] = (cxi.T @ c[i - 3 : i + 1, j - 3 : j + 1] @ cyj).ravel()
    lx, x0, ix = _span_lut(tx, mx)
    ly, y0, iy = _span_lut(ty, my)
    head = [1.0, tx.size, ty.size, lx.size, ly.size, x0, ix, y0, iy, 0.0]
    return np.concatenate([head, tx, ty, rx, ry, lx, ly, cells.ravel()]).astype(np.float64)


@nb.njit(cache=True, inline='always')
def _span_fast(pat, o, n, ol, nl, x0, inv, x):
    """Knot span of x as :func:`_span` (3 <= i <= n-1, clamped) in a patch array: the knots at
    ``pat[o:]``, the lookup table of ``nl`` points at ``pat[ol:]`` (origin x0, 1/step inv), then
    corrected by comparisons."""
    r = (x - x0) * inv
    if r >= 0.0 and r < nl:
        i = int(pat[ol + int(r)])
    elif r >= nl:
        i = n - 1
    else:
        i = 3
    while i < n - 1 and x >= pat[o + i + 1]:
        i += 1
    while i > 3 and x < pat[o + i]:
        i -= 1
    return i


@nb.njit(cache=True, inline='always')
def _patch_cell(lam, beta, pat):
    """(offset of the cell's coefficients, u, w, 1/width of the lambda span) for the point (lam, beta)
    in a patch array."""
    ntx = int(pat[1])
    nty = int(pat[2])
    nlx = int(pat[3])
    nly = int(pat[4])
    mx = ntx - 4
    my = nty - 4
    o_tx = _PHEAD
    o_ty = o_tx + ntx
    o_rx = o_ty + nty
    o_ry = o_rx + mx
    o_lx = o_ry + my
    o_ly = o_lx + nlx
    o_c = o_ly + nly
    ix = _span_fast(pat, o_tx, mx, o_lx, nlx, pat[5], pat[6], lam)
    iy = _span_fast(pat, o_ty, my, o_ly, nly, pat[7], pat[8], beta)
    u = (lam - pat[o_tx + ix]) * pat[o_rx + ix]
    w = (beta - pat[o_ty + iy]) * pat[o_ry + iy]
    return o_c + ((ix - 3) * (my - 3) + iy - 3) * 32, u, w, pat[o_rx + ix]


@nb.njit(cache=True, inline='always')
def _bicubic(c, o, u, w):
    """sum_p,q c[o + 4p + q] u^p w^q (Horner in w, then in u)."""
    r = 0.0
    for p in range(3, -1, -1):
        q = o + 4 * p
        r = r * u + (((c[q + 3] * w + c[q + 2]) * w + c[q + 1]) * w + c[q])
    return r


@nb.njit(cache=True)
def cp_ct_patch(lam, beta, pat):
    """(Cp, Ct) at (lambda [-], beta [rad]) from a patch array (:attr:`CpSurface.patches`).

    The same surface as :func:`cp_ct_eval`, equal to rounding; the kernel's evaluator (issue 17).
    """
    o, u, w, _ = _patch_cell(lam, beta, pat)
    return _bicubic(pat, o, u, w), _bicubic(pat, o + 16, u, w)


@nb.njit(cache=True)
def cp_dlam_patch(lam, beta, pat):
    """(Cp, dCp/dlambda) at (lambda [-], beta [rad]) from a patch array: the wind estimator's inversion."""
    o, u, w, rx = _patch_cell(lam, beta, pat)
    r = 0.0
    d = 0.0
    for p in range(3, -1, -1):
        q = o + 4 * p
        a = ((pat[q + 3] * w + pat[q + 2]) * w + pat[q + 1]) * w + pat[q]
        d = d * u + r
        r = r * u + a
    return r, d * rx


# --------------------------------------------------------------------------- numba evaluator


@nb.njit(cache=True, inline='always')
def _span(t, ncoef, x):
    """Knot span i (3 <= i <= ncoef-1) with t[i] <= x < t[i+1]; clamped at the ends."""
    lo = 3
    hi = ncoef
    if x >= t[hi]:
        return hi - 1
    if x < t[lo]:
        return lo
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x >= t[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@nb.njit(cache=True, inline='always')
def _basis3r(t, i, x, rec, o):
    """Cubic B-spline basis values and derivatives at x in span i, with the reciprocal knot differences of span i at rec[o + 6 i]."""
    q = o + 6 * i
    dl1 = x - t[i]
    dl2 = x - t[i - 1]
    dl3 = x - t[i - 2]
    dr1 = t[i + 1] - x
    dr2 = t[i + 2] - x
    dr3 = t[i + 3] - x
    a0 = dr1 * rec[q]
    a1 = dl1 * rec[q]
    tmp = a0 * rec[q + 1]
    b0 = dr1 * tmp
    sv = dl2 * tmp
    tmp = a1 * rec[q + 2]
    b1 = sv + dr2 * tmp
    b2 = dl1 * tmp
    u0 = b0 * rec[q + 3]
    u1 = b1 * rec[q + 4]
    u2 = b2 * rec[q + 5]
    c0 = dr1 * u0
    c1 = dl3 * u0 + dr2 * u1
    c2 = dl2 * u1 + dr3 * u2
    c3 = dl1 * u2
    return (c0, c1, c2, c3), (-3.0 * u0, 3.0 * (u0 - u1), 3.0 * (u1 - u2), 3.0 * u2)


@nb.njit(cache=True, inline='always')
def cp_ct_eval(lam, beta, surf):
    """Evaluate a packed surface.

    Parameters
    ----------
    lam : float
        Tip-speed ratio lambda [-].
    beta : float
        Pitch angle [rad].
    surf : numpy.ndarray
        Packed surface (:attr:`CpSurface.packed`).

    Returns
    -------
    cp, dcp_dlam, dcp_dbeta, ct : float
        Power coefficient [-], its partial derivatives [-] and [1/rad], and
        the thrust coefficient [-]. Outside the data range the end
        polynomials extrapolate; callers check the range.
    """
    ntx = int(surf[1])
    nty = int(surf[2])
    o_tx = _HEAD
    o_ty = o_tx + ntx
    o_c = o_ty + nty
    mx = ntx - 4
    my = nty - 4
    o_t = o_c + mx * my
    tx = surf[o_tx:o_ty]
    ty = surf[o_ty:o_c]
    ix = _span(tx, mx, lam)
    iy = _span(ty, my, beta)
    o_rx = o_t + mx * my
    o_ry = o_rx + 6 * mx
    bx, dbx = _basis3r(tx, ix, lam, surf, o_rx)
    by, dby = _basis3r(ty, iy, beta, surf, o_ry)
    v = 0.0
    vx = 0.0
    vy = 0.0
    w = 0.0
    for a in range(4):
        row = (ix - 3 + a) * my + iy - 3
        s = 0.0
        sy = 0.0
        st = 0.0
        for b in range(4):
            c = surf[o_c + row + b]
            s += c * by[b]
            sy += c * dby[b]
            st += surf[o_t + row + b] * by[b]
        v += bx[a] * s
        vx += dbx[a] * s
        vy += bx[a] * sy
        w += bx[a] * st
    return v, vx, vy, w


@nb.njit(cache=True, inline='always')
def rotor_loads(omega_r, tower_velocity, beta, v_r, fac, rho_a, radius, lam_lo, lam_hi, b_lo, b_hi, pat, out):
    """Rotor torque and thrust of the three blades, (1); out = [T_a [N m], F [N], v_eff [m/s]]; returns a status.

    Blade i sees v_i = v_r*fac[i] - x_t' (fac: its wind factor 1 + w_s + w_t,
    :mod:`wtftc.wind`; tower_velocity x_t' [m/s]) at the tip-speed ratio
    lambda_i = omega_r R/v_i and its pitch beta[i] [rad]; each carries one third
    of the rotor: T_a = sum_i rho A v_i^3 Cp(lambda_i, beta_i)/(6 omega_r),
    F = sum_i rho A v_i^2 Ct(lambda_i, beta_i)/6 (``rho_a`` = rho*A [kg/m]); ``pat`` the
    surface's patch array (:attr:`CpSurface.patches`, evaluated by :func:`cp_ct_patch`).
    Status: 0 ok, 1 NaN, 3 lambda outside [lam_lo, lam_hi], 4 beta outside
    [b_lo, b_hi], 5 omega_r <= 0 or v_i <= 0.
    """
    wr = omega_r
    if not (wr > 0.0):
        return 5 if wr == wr else 1
    q = rho_a / 6.0
    ta = 0.0
    f = 0.0
    ve = 0.0
    for i in range(3):
        vf = v_r * fac[i]
        ve += vf
        v = vf - tower_velocity
        if not (v > 0.0):
            return 5 if v == v else 1
        lam = wr * radius / v
        if lam < lam_lo or lam > lam_hi:
            return 3
        b = beta[i]
        if b < b_lo - 1e-12 or b > b_hi + 1e-12:
            return 4
        cp, ct = cp_ct_patch(lam, b, pat)
        ta += q * v * v * v * cp / wr  # (1), one third of the rotor per blade
        f += q * v * v * ct
    out[0] = ta
    out[1] = f
    out[2] = ve / 3.0
    return 0


@nb.njit(cache=True)
def _eval_many(lam, beta, surf, out):
    for k in range(lam.shape[0]):
        c, cl, cb, t = cp_ct_eval(lam[k], beta[k], surf)
        out[0, k] = c
        out[1, k] = cl
        out[2, k] = cb
        out[3, k] = t


def _evaluate(lam, beta, surface: CpSurface) -> np.ndarray:
    lam_b, beta_b = np.broadcast_arrays(np.asarray(lam, float), np.asarray(beta, float))
    out = np.empty((4, lam_b.size))
    _eval_many(np.ascontiguousarray(lam_b).ravel(), np.ascontiguousarray(beta_b).ravel(), surface.packed, out)
    return out.reshape((4, *lam_b.shape))


def cp(lam, beta, surface: CpSurface) -> np.ndarray:
    """Power coefficient Cp(lambda, beta) [-]; beta in [rad]; broadcasts."""
    return _evaluate(lam, beta, surface)[0]


def ct(lam, beta, surface: CpSurface) -> np.ndarray:
    """Thrust coefficient Ct(lambda, beta) [-]; beta in [rad]; broadcasts."""
    return _evaluate(lam, beta, surface)[3]


def cp_ct_grad(lam, beta, surface: CpSurface) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Cp, dCp/dlambda, dCp/dbeta [1/rad], Ct), broadcast over the inputs."""
    o = _evaluate(lam, beta, surface)
    return o[0], o[1], o[2], o[3]


def aerodynamic_torque(v, omega_r, beta, turbine: Turbine, surface: CpSurface) -> np.ndarray:
    """Aerodynamic rotor torque T_a [N m], paper (1).

    Parameters
    ----------
    v : array_like
        Rotor-effective wind speed v_r [m/s].
    omega_r : array_like
        Rotor speed [rad/s].
    beta : array_like
        Pitch angle [rad] (collective).
    """
    a = turbine.aerodynamics
    v = np.asarray(v, float)
    w = np.asarray(omega_r, float)
    lam = w * a.radius / v
    return 0.5 * a.air_density * a.rotor_area * v**3 * cp(lam, beta, surface) / w  # (1)


def thrust(v, omega_r, beta, turbine: Turbine, surface: CpSurface) -> np.ndarray:
    """Rotor thrust F_t = rho*A*v^2*Ct/2 [N]."""
    a = turbine.aerodynamics
    v = np.asarray(v, float)
    lam = np.asarray(omega_r, float) * a.radius / v
    return 0.5 * a.air_density * a.rotor_area * v**2 * ct(lam, beta, surface)


# --------------------------------------------------------------------------- fitting and loading


def momentum_ct(cp_values) -> np.ndarray:
    """Thrust coefficient from momentum theory, consistent with Cp [-].

    Solves Cp = 4a(1-a)^2 for the axial induction a on the windmill branch
    a <= 1/3 (a < 0 where Cp < 0), then Ct = 4a(1-a). Cp above the Betz limit
    16/27 is clipped to it.
    """
    c = np.minimum(np.asarray(cp_values, float), 16.0 / 27.0)
    lo = np.full(c.shape, -1.0)
    hi = np.full(c.shape, 1.0 / 3.0)
    for _ in range(80):  # bisection; f(a) = 4a(1-a)^2 increases on a < 1/3
        mid = 0.5 * (lo + hi)
        up = 4.0 * mid * (1.0 - mid) ** 2 < c
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    a = 0.5 * (lo + hi)
    return 4.0 * a * (1.0 - a)


def fit_spline_surface(lam, beta, cp_grid, ct_grid, smoothing: float = 1e-4):
    """Penalised least-squares cubic tensor spline (a P-spline) through gridded Cp and Ct.

    The knots are the grid points themselves (clamped cubic), and a
    second-difference penalty ``smoothing * (|D2x c|^2 + |D2y c|^2)`` on the
    coefficients makes the fit well posed and smooth where the grid is coarse
    (the benchmark's 5-deg pitch steps). A tiny ``smoothing`` interpolates.

    Parameters
    ----------
    lam, beta : numpy.ndarray
        Strictly increasing grid axes: tip-speed ratio [-] and pitch [rad].
    cp_grid, ct_grid : numpy.ndarray
        Values (len(lam), len(beta)) [-].
    smoothing : float
        Penalty weight [-].

    Returns
    -------
    tx, ty, c_cp, c_ct : numpy.ndarray
        Full knot vectors and coefficients (lambda-major).
    """
    from scipy.interpolate import BSpline

    lam = np.asarray(lam, float)
    beta = np.asarray(beta, float)
    tx = np.concatenate([[lam[0]] * 4, lam[1:-1], [lam[-1]] * 4])
    ty = np.concatenate([[beta[0]] * 4, beta[1:-1], [beta[-1]] * 4])
    bx = BSpline.design_matrix(lam, tx, 3).toarray()
    by = BSpline.design_matrix(beta, ty, 3).toarray()
    mx, my = bx.shape[1], by.shape[1]
    basis = np.kron(bx, by)  # rows lambda-major, like np.ravel of the grid

    def d2(m: int) -> np.ndarray:
        d = np.zeros((m - 2, m))
        for i in range(m - 2):
            d[i, i : i + 3] = (1.0, -2.0, 1.0)
        return d

    dx, dy = d2(mx), d2(my)
    pen = smoothing * (np.kron(dx.T @ dx, np.eye(my)) + np.kron(np.eye(mx), dy.T @ dy))
    lhs = basis.T @ basis + pen
    c_cp = np.linalg.solve(lhs, basis.T @ np.ravel(cp_grid))
    c_ct = np.linalg.solve(lhs, basis.T @ np.ravel(ct_grid))
    return tx, ty, c_cp, c_ct


_SECTIONS = {
    "pitch": re.compile(r"pitch", re.I),
    "tsr": re.compile(r"tsr|tip.?speed", re.I),
    # "wind speed", not "wind": ROSCO's title line reads "... tables for the NREL-5MW wind turbine"
    "wind": re.compile(r"wind[ _-]*speed", re.I),
    "cp": re.compile(r"power", re.I),
    "ct": re.compile(r"thrust", re.I),
    "cq": re.compile(r"torque", re.I),
}


def read_cp_ct_cq(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read a ``Cp_Ct_Cq`` rotor-performance text file.

    Returns
    -------
    pitch_deg, tsr, cp, ct, cq : numpy.ndarray
        Pitch vector [deg], TSR vector [-] and the (n_tsr, n_pitch) matrices.
    """
    p = Path(path)
    if not p.is_file():
        raise SurfaceError(f"Cp surface file not found: {p} (cp_model is 'wtftc' or a Cp_Ct_Cq file path)")
    blocks: dict[str, list[list[float]]] = {}
    current: str | None = None
    order = ["pitch", "tsr", "cp", "ct", "cq"]
    for ln, raw in enumerate(p.read_text().splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            current = None
            for key in ("pitch", "tsr", "wind", "cp", "ct", "cq"):  # order matters: 'pitch angle' vs 'power'
                if _SECTIONS[key].search(line) and key not in blocks:
                    current = key
                    blocks[key] = []
                    break
            continue
        try:
            row = [float(x) for x in line.replace(",", " ").split()]
        except ValueError as e:
            raise SurfaceError(f"{p}:{ln}: not a row of numbers: {line[:60]!r}") from e
        if current is None:  # headerless file: numeric blocks in the standard order
            nxt = next((k for k in order if k not in blocks), None)
            if nxt is None:
                raise SurfaceError(f"{p}:{ln}: data after the Cq matrix")
            current = nxt
            blocks[current] = []
        blocks[current].append(row)
        if current in ("pitch", "tsr", "wind"):
            current = None
    missing = [k for k in ("pitch", "tsr", "cp", "ct") if k not in blocks]
    if missing:
        raise SurfaceError(f"{p}: missing section(s) {', '.join(missing)} (need pitch vector, TSR vector, Cp, Ct, Cq)")
    pitch = np.array(blocks["pitch"][0])
    tsr = np.array(blocks["tsr"][0])
    mats = {}
    for k in ("cp", "ct", "cq"):
        if k not in blocks:
            continue
        m = np.array(blocks[k], dtype=float)
        if m.shape != (tsr.size, pitch.size):
            raise SurfaceError(
                f"{p}: {k.upper()} matrix is {m.shape[0]}x{m.shape[1] if m.ndim == 2 else '?'}, "
                f"expected {tsr.size} TSR rows x {pitch.size} pitch columns"
            )
        mats[k] = m
    for name, vec in (("pitch", pitch), ("TSR", tsr)):
        if vec.size < 4 or np.any(np.diff(vec) <= 0):
            raise SurfaceError(f"{p}: the {name} vector must be strictly increasing with >= 4 entries")
    cq = mats.get("cq", mats["cp"] / tsr[:, None])
    return pitch, tsr, mats["cp"], mats["ct"], cq


@lru_cache(maxsize=16)
def _load_cached(model: str) -> CpSurface:
    if model == "wtftc":
        ref = resources.files("wtftc") / "data" / "cp_wtftc.npz"
        with resources.as_file(ref) as f:
            if not Path(f).is_file():
                raise SurfaceError("the packaged surface wtftc/data/cp_wtftc.npz is missing; run tools/fit_cp.py")
            return CpSurface.from_npz(f, name="wtftc")
    pitch, tsr, cpm, ctm, _ = read_cp_ct_cq(model)
    beta = np.radians(pitch)
    tx, ty, ccp, cct = fit_spline_surface(tsr, beta, cpm, ctm, smoothing=1e-9)
    return CpSurface.from_splines(tx, ty, ccp, cct, (tsr[0], tsr[-1]), (beta[0], beta[-1]), str(model))


#: Prefix of a ``cp_model`` that names a ``Cp_Ct_Cq`` file shipped in ``wtftc/data``.
PACKAGE_PREFIX = "package:"


def resolve_cp_model(model: str) -> str:
    """``"wtftc"``, or the absolute path of the ``Cp_Ct_Cq`` file that ``model`` names.

    ``package:<file>`` is ``wtftc/data/<file>`` of the installed package; any
    other string is a path (``~`` expanded, relative to the working folder).
    Raises :class:`SurfaceError` for an unknown packaged name.
    """
    if model == "wtftc":
        return model
    if model.startswith(PACKAGE_PREFIX):
        name = model[len(PACKAGE_PREFIX):]
        data = resources.files("wtftc") / "data"
        shipped = sorted(p.name for p in data.iterdir() if p.name.endswith(".txt"))
        if name not in shipped:
            raise SurfaceError(f"no packaged Cp file {name!r} (got {model!r}; expected one of: "
                               f"{', '.join(PACKAGE_PREFIX + n for n in shipped) or 'none'})")
        return str(Path(str(data / name)).resolve())
    return str(Path(model).expanduser().resolve())


def load_surface(aero: Aerodynamics) -> CpSurface:
    """The Cp/Ct surface named by ``aero.cp_model``.

    ``"wtftc"`` is the project's fitted surface, ``package:<file>`` a
    ``Cp_Ct_Cq`` file shipped in ``wtftc/data``; anything else is a path to a
    ``Cp_Ct_Cq`` text file. Raises :class:`SurfaceError` with the reason.
    """
    return _load_cached(resolve_cp_model(aero.cp_model))
