"""Tests of the diagnosis-error scenarios (issue 7)."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest
from pydantic import ValidationError

from wtftc.control.diagnosis_errors import (
    apply_diagnosis_error,
    diagnosis_error_params,
    diagnosis_error_state0,
)
from wtftc.params import DiagnosisError, PitchSystem, Scenario

PITCH = PitchSystem()
TS = 0.01
TH0 = PITCH.omega_n(0.0) ** 2
THHA = PITCH.omega_n(1.0) ** 2


@nb.njit(cache=True)
def _run(theta, ts, state, params):
    out = np.empty(theta.shape[0])
    for k in range(theta.shape[0]):
        out[k] = apply_diagnosis_error(k * ts, theta[k], state, params)
    return out


def run(err: DiagnosisError | None, theta: np.ndarray) -> np.ndarray:
    p = diagnosis_error_params(err, PITCH, TS)
    return _run(theta, TS, diagnosis_error_state0(p), p)


def ramp(n: int = 2000) -> np.ndarray:
    return np.linspace(TH0, THHA, n)


def test_none_passes_through_and_clips():
    th = ramp()
    np.testing.assert_array_equal(run(None, th), th)
    np.testing.assert_array_equal(run(DiagnosisError(), th), th)
    out = run(None, np.array([THHA - 5.0, TH0 + 5.0]))
    np.testing.assert_allclose(out, [THHA, TH0])


def test_bias_fraction_and_additive_from_t_s():
    th = np.full(1000, 50.0)
    out = run(DiagnosisError(kind="bias", bias_fraction=0.2, bias_rad2_s2=3.0, t_s=5.0), th)
    np.testing.assert_allclose(out[:500], 50.0)
    np.testing.assert_allclose(out[500:], 50.0 * 1.2 + 3.0)


def test_delay_is_a_ring_buffer_starting_fault_free():
    th = ramp()
    out = run(DiagnosisError(kind="delay", delay_s=3.0), th)
    n_d = 300
    np.testing.assert_allclose(out[:n_d], TH0)
    np.testing.assert_allclose(out[n_d:], th[:-n_d])


def test_stuck_fault_free_and_last():
    th = ramp()
    out = run(DiagnosisError(kind="stuck", t_s=5.0), th)
    np.testing.assert_array_equal(out[:500], th[:500])
    np.testing.assert_allclose(out[500:], TH0)
    out = run(DiagnosisError(kind="stuck", t_s=5.0, stuck_at="last"), th)
    np.testing.assert_allclose(out[500:], th[500])


def test_false_alarm_reports_high_air():
    th = np.full(1000, TH0)
    out = run(DiagnosisError(kind="false_alarm", t_s=2.0), th)
    np.testing.assert_allclose(out[:200], TH0)
    np.testing.assert_allclose(out[200:], THHA)
    out = run(DiagnosisError(kind="false_alarm", reported_air_content_pct=11.0), th)
    np.testing.assert_allclose(out, PITCH.omega_n(0.5) ** 2)


@pytest.mark.parametrize(
    ("kw", "msg"),
    [
        ({"kind": "bias"}, "needs bias_rad2_s2"),
        ({"kind": "delay"}, "needs delay_s"),
        ({"kind": "bias", "bias_fraction": 0.1, "delay_s": 3}, "does not use delay_s"),
        ({"kind": "stuck", "reported_air_content_pct": 15}, "does not use reported_air_content_pct"),
        ({"kind": "offset"}, "none"),
    ],
)
def test_invalid_errors_are_rejected_with_the_key(kw, msg):
    with pytest.raises(ValidationError, match=msg):
        DiagnosisError(**kw)


def test_scenario_field_is_optional():
    assert Scenario().diagnosis_error is None
    s = Scenario(diagnosis_error={"kind": "delay", "delay_s": 60.0})
    assert s.diagnosis_error == DiagnosisError(kind="delay", delay_s=60.0)
