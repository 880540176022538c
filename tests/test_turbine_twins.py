"""Compiled subsystem functions against their Python or scipy counterparts (issue 13).

- (6a)/(6b): :func:`wtftc.turbine.pitch.air_content_mix` (the kernel's) is
  bit-identical to :meth:`wtftc.params.PitchSystem.zeta` / ``omega_n``, and
  :func:`wtftc.turbine.pitch.zeta_of_theta` (the fault estimator's) inverts (6b)
  exactly as :meth:`~wtftc.params.PitchSystem.alpha_from_omega_n` does;
- exp(A h) of (5): the two closed forms (:func:`transition` in omega_n, the
  kernel's; :func:`transition_theta` in omega_n^2, the fault estimator's) agree
  with ``scipy.linalg.expm`` to 1e-12, under-, critically and over-damped.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from wtftc.params import PitchSystem
from wtftc.turbine.pitch import air_content_mix, transition, transition_theta, zeta_of_theta

PITCH = PitchSystem()


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 0.9, 1.0])
def test_compiled_air_content_model_6_is_bit_identical_to_params(alpha):
    p = PITCH
    assert air_content_mix(alpha, p.damping_fault_free, p.damping_high_air) == p.zeta(alpha)
    assert air_content_mix(alpha, p.natural_frequency_fault_free, p.natural_frequency_high_air) == p.omega_n(alpha)
    th = p.omega_n(alpha) ** 2
    want = p.zeta(p.alpha_from_omega_n(math.sqrt(th)))
    got = zeta_of_theta(th, p.natural_frequency_fault_free, p.natural_frequency_high_air,
                        p.damping_fault_free, p.damping_high_air)
    assert got == want
    assert abs(got - p.zeta(alpha)) < 1e-12


@pytest.mark.parametrize("wn, zeta", [(11.11, 0.6), (5.73, 0.45), (8.0, 1.0), (8.0, 1.4), (3.0, 0.05)])
@pytest.mark.parametrize("h", [0.01, 0.005, 0.3])
def test_both_closed_forms_of_exp_5_match_scipy(wn, zeta, h):
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])  # (5)
    ref = scipy.linalg.expm(a * h)
    tol = dict(rtol=1e-12, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_allclose(np.array(transition(wn, zeta, h)).reshape(2, 2), ref, **tol)
    out = np.empty(4)
    transition_theta(wn * wn, zeta, h, out)
    np.testing.assert_allclose(out.reshape(2, 2), ref, **tol)


def test_the_pin_fails_on_a_wrong_damping():
    wn, h = 11.11, 0.01
    ref = scipy.linalg.expm(np.array([[0.0, 1.0], [-wn * wn, -2.0 * 0.6 * wn]]) * h)
    got = np.array(transition(wn, 0.6 * (1 + 1e-6), h)).reshape(2, 2)
    assert not np.allclose(got, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
