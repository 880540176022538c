"""Diagnosis-error scenarios: corrupt the AFTC's fault estimate theta_f_hat.

The paper's case for the PFTC is that the AFTC depends on a diagnosis that
may be wrong or late. These errors are applied inside the controller, to
the theta_f the AFTC schedules on (estimator or oracle), at every 100 Hz
sample, by :func:`apply_diagnosis_error`. The scenario carries the error as
:class:`wtftc.params.DiagnosisError` (``Scenario.diagnosis_error``):

- ``bias``: theta = theta_hat*(1 + bias_fraction) + bias_rad2_s2, from t_s on;
- ``delay``: theta(t) = theta_hat(t - delay_s), a ring buffer of
  round(delay_s/T_s) samples; the buffer starts at the fault-free
  omega_n,0^2 (the diagnosis reports no fault until it has seen delay_s of
  data);
- ``stuck``: from t_s on, theta = omega_n,0^2 (``stuck_at: fault_free``) or
  the estimate at t_s (``stuck_at: last``);
- ``false_alarm``: from t_s on, theta = omega_n(alpha_r)^2 with alpha_r the
  fault level of ``reported_air_content_pct`` (15 %: omega_n,ha^2).

The result is clipped to the synthesis range [omega_n,ha^2, omega_n,0^2]
(the LPV controller is defined only there). The incipient fault itself is
a plain scenario (``AirContent`` kind 'ramp', ``configs/scenarios/incipient.yaml``).

Parameter vector layout (``params``, float64)::

    0 kind (0 none, 1 bias, 2 delay, 3 stuck, 4 false_alarm)
    1 t_s [s]   2 additive bias [rad^2/s^2]   3 factor 1 + bias_fraction [-]
    4 n_d delay [samples]   5 reported value (stuck: omega_n,0^2; false alarm) [rad^2/s^2]
    6 stuck_at last (0/1)   7 theta_min   8 theta_max [rad^2/s^2]   9 T_s [s]

State layout: ``[frozen value, frozen flag, ring index, ring buffer (n_d)]``.

Usage inside ``lpv_step`` (once per sample)::

    theta = fault_estimator_step(y, beta_ref_prev, fe_state, fe_params)   # or the oracle
    theta = apply_diagnosis_error(t, theta, de_state, de_params)
"""

from __future__ import annotations

import numba as nb
import numpy as np

from wtftc.params import DiagnosisError, PitchSystem

__all__ = [
    "DiagnosisError",
    "KIND_NONE",
    "KIND_BIAS",
    "KIND_DELAY",
    "KIND_STUCK",
    "KIND_FALSE_ALARM",
    "diagnosis_error_params",
    "diagnosis_error_state0",
    "apply_diagnosis_error",
    "N_PARAMS",
]

KIND_NONE = 0
KIND_BIAS = 1
KIND_DELAY = 2
KIND_STUCK = 3
KIND_FALSE_ALARM = 4
_KINDS = {"none": KIND_NONE, "bias": KIND_BIAS, "delay": KIND_DELAY, "stuck": KIND_STUCK,
          "false_alarm": KIND_FALSE_ALARM}
N_PARAMS = 10


def diagnosis_error_params(
    error: DiagnosisError | None, pitch: PitchSystem, sample_time: float
) -> np.ndarray:
    """Pack a diagnosis error for :func:`apply_diagnosis_error`.

    Parameters
    ----------
    error : DiagnosisError or None
        ``scenario.diagnosis_error``; None means no error.
    pitch : PitchSystem
        Gives the fault-free and reported omega_n^2 and the synthesis range (6).
    sample_time : float
        Controller sample time T_s [s]; the delay is round(delay_s/T_s) samples.

    Returns
    -------
    numpy.ndarray
        Flat float64 vector of length :data:`N_PARAMS`.
    """
    if not sample_time > 0:
        raise ValueError(f"sample_time must be > 0 (got {sample_time})")
    e = error if error is not None else DiagnosisError()
    p = np.zeros(N_PARAMS)
    th_ff = pitch.omega_n(0.0) ** 2
    p[0] = _KINDS[e.kind]
    p[1] = e.t_s
    p[2] = e.bias_rad2_s2 or 0.0
    p[3] = 1.0 + (e.bias_fraction or 0.0)
    p[4] = round(e.delay_s / sample_time) if e.kind == "delay" and e.delay_s is not None else 0
    if e.kind == "false_alarm":
        p[5] = pitch.omega_n(pitch.alpha_from_air_content(e.reported_air_content_pct)) ** 2  # (6b)
    else:
        p[5] = th_ff
    p[6] = 1.0 if e.stuck_at == "last" else 0.0
    p[7] = pitch.omega_n(1.0) ** 2
    p[8] = th_ff
    p[9] = sample_time
    return p


def diagnosis_error_state0(params: np.ndarray) -> np.ndarray:
    """Initial state: ``[frozen value, frozen flag, ring index, buffer]``; the delay
    buffer starts at the fault-free omega_n,0^2."""
    n_d = int(params[4])
    st = np.zeros(3 + n_d)
    st[3:] = params[8]
    return st


@nb.njit(cache=True)
def apply_diagnosis_error(t, theta_hat, state, params):
    """The theta_f the AFTC sees under the diagnosis error [rad^2/s^2]; call once per sample.

    Parameters
    ----------
    t : float
        Time [s].
    theta_hat : float
        Fault estimate (or oracle) omega_n^2 [rad^2/s^2].
    state, params : numpy.ndarray
        From :func:`diagnosis_error_state0` and :func:`diagnosis_error_params`;
        ``state`` is mutated.
    """
    kind = int(params[0])
    out = theta_hat
    if kind == KIND_BIAS:
        if t >= params[1]:
            out = theta_hat * params[3] + params[2]
    elif kind == KIND_DELAY:
        n_d = int(params[4])
        if n_d > 0:
            i = int(state[2])
            out = state[3 + i]  # written n_d samples ago
            state[3 + i] = theta_hat
            i += 1
            if i >= n_d:
                i = 0
            state[2] = i
    elif kind == KIND_STUCK:
        if t >= params[1]:
            if state[1] < 0.5:
                state[0] = theta_hat if params[6] > 0.5 else params[5]
                state[1] = 1.0
            out = state[0]
    elif kind == KIND_FALSE_ALARM:
        if t >= params[1]:
            out = params[5]
    if out < params[7]:
        out = params[7]
    elif out > params[8]:
        out = params[8]
    return out
