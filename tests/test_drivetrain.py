"""Drive train (2)-(4): the kernel's torsional mode against the eigenvalues of the equations."""

from __future__ import annotations

import numpy as np
from _simhelp import QUIET, SURF, calm, constant
from scipy.optimize import curve_fit

from wtftc.sim.kernel import simulate
from wtftc.turbine.drivetrain import drive_train_matrices
from wtftc.turbine.operating_point import operating_point


def _paper_matrix(t):
    # (2)-(4) written out again from the paper, eta_dt on the generator side as in the benchmark
    d = t.drive_train
    jr, jg, k, b, br, bg, n, e = (d.rotor_inertia, d.generator_inertia, d.torsion_stiffness, d.torsion_damping,
                                  d.rotor_friction, d.generator_friction, d.gear_ratio, d.efficiency)
    return np.array([
        [-(b + br) / jr, b / (n * jr), -k / jr],
        [e * b / (n * jg), -(e * b / n**2 + bg) / jg, e * k / (n * jg)],
        [1.0, -1.0 / n, 0.0],
    ])


def test_drive_train_matrix_is_equations_2_to_4():
    a, b = drive_train_matrices(QUIET.drive_train)
    np.testing.assert_allclose(a, _paper_matrix(QUIET), rtol=1e-14)
    assert b[0, 0] == 1 / QUIET.drive_train.rotor_inertia and b[1, 1] == -1 / QUIET.drive_train.generator_inertia


def test_torsional_mode_frequency_and_damping_match_eigenvalues():
    op = operating_point(21.5, QUIET, SURF)
    r = simulate(QUIET, calm(21.5, 2.0), constant(op.beta, op.T_g + 2000.0), decimation=1)
    ng = QUIET.drive_train.gear_ratio
    s = r.omega_g - ng * r.omega_r  # the torsional relative speed; the rigid-body mode cancels
    t = r.t
    sel = t > 0.05

    def model(tt, a, sig, w, ph, c0, c1):
        return a * np.exp(-sig * tt) * np.cos(w * tt + ph) + c0 + c1 * tt

    a_ = _paper_matrix(QUIET)
    a_[0, 0] += op.dTa_domega_r / QUIET.drive_train.rotor_inertia  # aerodynamic damping on the rotor
    ev = np.linalg.eigvals(a_)
    lam = ev[np.argmax(ev.imag)]
    p0 = (np.ptp(s[sel]) / 2, -lam.real, lam.imag, 0.0, s[sel].mean(), 0.0)
    popt, _ = curve_fit(model, t[sel], s[sel], p0=p0, maxfev=20000)
    w_fit, sig_fit = abs(popt[2]), popt[1]
    assert w_fit == np.float64(w_fit) and abs(w_fit / lam.imag - 1) < 1e-3, (w_fit, lam)
    assert abs(sig_fit / -lam.real - 1) < 0.02, (sig_fit, lam)
