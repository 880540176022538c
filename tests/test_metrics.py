"""Metrics on synthetic signals with known integrals (wtftc.metrics)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wtftc.metrics import (
    METRIC_COLUMNS,
    integral_of_square,
    integral_of_squared_rate,
    run_metrics,
    total_variation,
)


def test_integral_of_square_of_sine_is_half_the_span():
    # int_0^T (A sin(w t))^2 dt = A^2 T / 2 over whole periods
    a, w = 3.0, 2 * math.pi * 0.5
    t = np.linspace(0.0, 20.0, 20001)
    assert integral_of_square(t, a * np.sin(w * t)) == pytest.approx(a**2 * 20.0 / 2, rel=1e-6)


def test_integral_of_square_nonuniform_grid_linear_signal():
    # int_0^1 t^2 dt = 1/3; trapezoid error O(h^2) on a random grid
    rng = np.random.default_rng(1)
    t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 5000)]))
    assert integral_of_square(t, t) == pytest.approx(1 / 3, rel=1e-5)


def test_integral_of_squared_rate_of_sine():
    # int_0^T (d/dt A sin(w t))^2 dt = A^2 w^2 T / 2
    a, w, span = 2.0, 2 * math.pi * 0.2, 50.0
    t = np.linspace(0.0, span, 50001)
    exact = a**2 * w**2 * span / 2
    assert integral_of_squared_rate(t, a * np.sin(w * t)) == pytest.approx(exact, rel=1e-5)


def test_integral_of_squared_rate_exact_for_piecewise_linear():
    # ramp at 2 deg/s for 3 s, then flat: int beta_dot^2 = 4 * 3 = 12 deg^2/s
    t = np.array([0.0, 1.0, 3.0, 4.0, 10.0])
    x = np.array([0.0, 2.0, 6.0, 6.0, 6.0])
    assert integral_of_squared_rate(t, x) == pytest.approx(12.0, rel=1e-12)


def test_total_variation_of_sine_is_four_amplitudes_per_period():
    t = np.linspace(0.0, 3.0, 30001)  # three periods of 1 Hz
    assert total_variation(1.5 * np.sin(2 * math.pi * t)) == pytest.approx(3 * 4 * 1.5, rel=1e-6)


def test_length_mismatch_is_an_error():
    with pytest.raises(ValueError, match="equal length"):
        integral_of_square(np.arange(3.0), np.arange(4.0))


def _fake_result(span=100.0, n=1001, amp=0.5, rated=162.0):
    t = np.linspace(0.0, span, n)
    w = 2 * math.pi * 0.1
    e = amp * np.sin(w * t)
    beta = np.radians(10.0 + np.sin(w * t))[:, None] * np.ones(3)
    return SimpleNamespace(
        t=t,
        omega_g=rated + e,
        beta=beta,
        P_g=np.full(n, 4.8e6),
        tower_x=0.3 + 0.02 * np.sin(2.0 * t),
        ise_omega_g=integral_of_square(t, e),
        ise_beta_dot=integral_of_squared_rate(t, np.degrees(beta[:, 0])),
        t_end=span,
        status="ok",
    )


def test_run_metrics_from_a_synthetic_run():
    res = _fake_result()
    m = run_metrics(res, 162.0)
    assert set(m) == set(METRIC_COLUMNS)
    # RMS of a sine of amplitude 0.5 is 0.5/sqrt(2)
    assert m["rms_speed_error"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-3)
    assert m["max_overspeed"] == pytest.approx(0.5, rel=1e-4)
    assert m["max_overspeed_pct"] == pytest.approx(100 * 0.5 / 162.0, rel=1e-4)
    assert m["mean_power"] == pytest.approx(4.8e6)
    # 10 periods of a 1 deg sine: travel 40 deg; rms rate = w/sqrt(2) deg/s
    assert m["pitch_travel"] == pytest.approx(40.0, rel=1e-3)
    assert m["rms_pitch_rate"] == pytest.approx(2 * math.pi * 0.1 / math.sqrt(2), rel=1e-3)
    assert m["ise_omega_g"] == res.ise_omega_g
    # the static deflection does not count; a 2 cm sine has std 2 cm/sqrt(2)
    assert m["std_tower_x"] == pytest.approx(0.02 / math.sqrt(2), rel=1e-3)


def test_run_metrics_no_overspeed_is_zero():
    res = _fake_result()
    res.omega_g = np.full_like(res.t, 160.0)
    assert run_metrics(res, 162.0)["max_overspeed"] == 0.0


def test_the_tables_ci_is_scipy_stats_student_t_interval():
    """issue 17: ``wtftc.report._ci95`` takes the t quantile from scipy.special.stdtrit (scipy.stats costs
    ~1 s to import per ``wtftc table``); pinned to scipy.stats.t.ppf, bit for bit, for every n it meets."""
    from scipy import stats

    from wtftc.report import _ci95

    rng = np.random.default_rng(3)
    for n in (2, 3, 5, 10, 30, 200):
        x = rng.standard_normal(n)
        want = float(stats.t.ppf(0.975, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
        assert _ci95(x) == want
    assert math.isnan(_ci95(np.array([1.0, np.nan])))
