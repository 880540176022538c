"""The affine LPV model against finite-difference linearisations of the nonlinear plant.

Nonlinear plant: aerodynamic torque (1) from :func:`wtftc.turbine.aero.aerodynamic_torque`,
the drive train (2)-(4) from :func:`wtftc.turbine.drivetrain.drive_train_matrices`, the pitch
system (5)-(6) with the true 2*zeta*omega_n, and the lag u_d standing for the delay t_d.

Tolerance and why: the model uses affine fits in v of dT_a/domega_r, dT_a/dbeta,
dT_a/dv and an affine fit in omega_n^2 of 2*zeta*omega_n. An entry that depends on a
fitted function may differ from the finite difference by at most the fit's reported
maximum absolute error (on a 57-point / 101-point grid; x1.05 for points between grid
nodes) plus the central-difference error (1e-5 relative); every other entry is exact
physics and must agree to 1e-6 relative.
"""

import math

import numpy as np
import pytest

from wtftc.lpv.model import build_lpv_model
from wtftc.params import Turbine
from wtftc.turbine.aero import aerodynamic_torque, load_surface
from wtftc.turbine.drivetrain import drive_train_matrices
from wtftc.turbine.operating_point import operating_point

TB = Turbine()
SURF = load_surface(TB.aerodynamics)
MODEL = build_lpv_model(TB, SURF)


def _rhs(x, u, v, alpha):
    """Nonlinear f(x, u, v) for x = [omega_r, omega_g, theta_Delta, beta, beta_dot, u_d]."""
    a, bm = drive_train_matrices(TB.drive_train)
    ta = float(aerodynamic_torque(v, x[0], x[3], TB, SURF))
    tg = TB.generator.rated_torque
    dt = a @ x[:3] + bm @ np.array([ta, tg])
    p = TB.pitch
    wn, ze = p.omega_n(alpha), p.zeta(alpha)
    bdd = -2 * ze * wn * x[4] - wn**2 * (x[3] - x[5])  # (5)
    return np.array([dt[0], dt[1], dt[2], x[4], bdd, (u - x[5]) / p.delay])


def _fd_jacobian(v, alpha):
    op = operating_point(v, TB, SURF)
    x0 = np.array([op.omega_r, op.omega_g, op.theta_delta, op.beta, 0.0, op.beta])
    u0 = op.beta
    h = np.array([1e-4, 1e-3, 1e-8, 1e-5, 1e-4, 1e-5])
    J = np.zeros((6, 8))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h[i]
        J[:, i] = (_rhs(x0 + e, u0, v, alpha) - _rhs(x0 - e, u0, v, alpha)) / (2 * h[i])
    J[:, 6] = (_rhs(x0, u0, v + 1e-3, alpha) - _rhs(x0, u0, v - 1e-3, alpha)) / 2e-3  # wind (x_D)
    J[:, 7] = (_rhs(x0, u0 + 1e-5, v, alpha) - _rhs(x0, u0 - 1e-5, v, alpha)) / 2e-5  # u
    return J, x0


@pytest.mark.parametrize("v", [18.0, 21.5, 25.0])
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_lpv_model_matches_finite_differences_at_vertices_and_midpoints(v, alpha):
    theta_f = TB.pitch.omega_n(alpha) ** 2
    A, B1, B2, *_ = MODEL.physical_plant((v, theta_f))
    J, _ = _fd_jacobian(v, alpha)
    model = np.hstack([A[:6, :7], B2[:6, :]])
    jr = TB.drive_train.rotor_inertia
    tol = np.abs(J) * 1e-6 + 1e-12
    fit = MODEL.fit
    tol[0, 0] += 1.05 * fit["dTa_domega_r"]["max_abs_error"] / jr + 1e-5 * abs(J[0, 0])
    tol[0, 3] += 1.05 * fit["dTa_dbeta"]["max_abs_error"] / jr + 1e-5 * abs(J[0, 3])
    tol[0, 6] += 1.05 * fit["dTa_dv"]["max_abs_error"] / jr + 1e-5 * abs(J[0, 6])
    tol[4, 4] += 1.05 * fit["two_zeta_omega_n"]["max_abs_error"]
    tol[2, 2] += 1e-9
    np.testing.assert_array_less(np.abs(model - J), tol)


def test_fit_errors_are_reported_and_small():
    for key in ("dTa_domega_r", "dTa_dbeta", "dTa_dv", "two_zeta_omega_n"):
        assert 0.0 < MODEL.fit[key]["max_rel_error"] < 0.06  # values printed in docs/lpv.md


def test_form_11_only_A_depends_on_the_parameters():
    p = MODEL.plant
    assert all(not np.any(m) for m in p.B1_theta + p.C1_theta + p.D11_theta)
    assert p.D12.shape == (2, 1) and np.linalg.matrix_rank(p.D12) == 1
    assert np.linalg.matrix_rank(p.D21 @ p.D21.T) == p.ny
    # pitch input only through the lag state: B2 constant by construction
    assert np.count_nonzero(p.B2) == 2
    assert math.isclose(p.theta_rate[0][1], 2.0 / 3.5)
