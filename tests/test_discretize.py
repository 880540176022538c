"""The discretisation module against scipy (issue 13: one place for the matrix exponential).

:func:`wtftc.discretize.expm_series` (numpy only, the kernel's) and
``scipy.linalg.expm`` (the estimators' and the controller's) are two
independent exponentials; they agree to 1e-12 relative on the plant's
augmented matrices, and each block of :func:`foh` / :func:`zoh` is the integral
it names (checked against Simpson's rule on 401 points of exp(A s) B).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from wtftc.discretize import expm_series, foh, zoh
from wtftc.params import Turbine
from wtftc.turbine.drivetrain import drive_train_matrices
from wtftc.turbine.tower import tower_matrices

TURBINE = Turbine()
PLANTS = {"drive train": drive_train_matrices(TURBINE.drive_train), "tower": tower_matrices(TURBINE.tower)}


@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize("h", [0.01, 0.005])
def test_series_exponential_matches_scipy_on_the_plant(name, h):
    a, b = PLANTS[name]
    n, m = b.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * h
    big[:n, n : n + m] = b * h
    big[n : n + m, n + m :] = np.eye(m) * h
    ref = scipy.linalg.expm(big)
    np.testing.assert_allclose(expm_series(big), ref, rtol=1e-12, atol=1e-15 * np.abs(ref).max())
    phi, gam, _ = foh(a, b, h)
    np.testing.assert_allclose(phi, scipy.linalg.expm(a * h), rtol=1e-12, atol=1e-14)


def _quad(a, b, h, weight, n=401):
    """int_0^h exp(A (h - s)) B weight(s) ds by Simpson's rule, exp(A (h - s_k)) as powers of exp(A ds)."""
    s = np.linspace(0.0, h, n)
    step = scipy.linalg.expm(a * (s[1] - s[0]))
    e = np.eye(a.shape[0])
    vals = np.empty((n, *b.shape))
    for k in range(n - 1, -1, -1):
        vals[k] = e @ b * weight(s[k])
        e = e @ step
    return scipy.integrate.simpson(vals, x=s, axis=0)


@pytest.mark.parametrize("name", PLANTS)
def test_hold_blocks_are_the_integrals_they_name(name):
    a, b = PLANTS[name]
    h = 0.01
    phi, gam = zoh(a, b, h)
    gam_ref = _quad(a, b, h, lambda s: 1.0)
    np.testing.assert_allclose(gam, gam_ref, rtol=1e-6, atol=1e-12 * np.abs(gam_ref).max())
    _, gam_f, gsl = foh(a, b, h)
    np.testing.assert_allclose(gam_f, gam, rtol=1e-12, atol=1e-15 * np.abs(gam).max())
    gsl_ref = _quad(a, b, h, lambda s: s - 0.5 * h)
    np.testing.assert_allclose(gsl, gsl_ref, rtol=1e-5, atol=1e-9 * np.abs(gsl_ref).max())


def test_a_vector_input_gives_a_vector_gamma_and_a_wrong_series_is_caught():
    a, b = PLANTS["tower"]
    phi, g = zoh(a, b[:, 0], 0.01)
    assert g.shape == (2,)
    _, g2 = zoh(a, b, 0.01)
    np.testing.assert_array_equal(g, g2[:, 0])
    # the check can fail: a truncated series is far off
    big = a * 1.0
    bad = np.eye(2) + big
    assert not np.allclose(bad, scipy.linalg.expm(big), rtol=1e-12)
