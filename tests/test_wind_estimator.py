"""Effective wind speed estimator (wtftc.control.wind_estimator; NOTES section 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.control.interface import N_Y, Y_BETA1, Y_OMEGA_G, Y_OMEGA_R, Y_T_G, Y_TS, Y_V_TRUE
from wtftc.control.wind_estimator import (
    N_STATE,
    drive_train_observer_model,
    invert_aero_torque,
    wind_estimator_params,
    wind_estimator_state0,
    wind_estimator_step,
)
from wtftc.params import AirContent, MeanWind, Scenario, Turbine, Wind
from wtftc.turbine.aero import aerodynamic_torque, load_surface
from wtftc.turbine.operating_point import operating_point

TURBINE = Turbine()


@pytest.fixture(scope="module")
def surface():
    return load_surface(TURBINE.aerodynamics)


def test_state0_is_the_steady_state_of_the_observer_model(surface):
    p = wind_estimator_params(TURBINE, surface)
    x0 = wind_estimator_state0(p, 21.5)
    assert x0.shape == (N_STATE,)
    a, b, _ = drive_train_observer_model(TURBINE)
    xdot = a @ x0[:4] + b * x0[4]
    # rates relative to the state scales: steady within round-off
    assert np.all(np.abs(xdot / np.array([1e-2, 1.0, 4e-5, 1e5])) < 1e-6)
    # the steady aerodynamic torque is the one the operating point balances
    assert x0[3] == pytest.approx(operating_point(21.5, TURBINE, surface).T_a, rel=1e-9)


@pytest.mark.parametrize("v", [18.0, 20.0, 21.5, 23.0, 25.0])
@pytest.mark.parametrize("dbeta_deg", [-3.0, 0.0, 3.0])
def test_newton_inverts_the_aerodynamic_torque(surface, v, dbeta_deg):
    p = wind_estimator_params(TURBINE, surface, v_range=(5.0, 40.0), newton_iterations=8)
    op = operating_point(v, TURBINE, surface)
    beta = op.beta + math.radians(dbeta_deg)
    ta = float(aerodynamic_torque(v, op.omega_r, beta, TURBINE, surface))
    for v0 in (v - 3.0, v + 3.0):  # warm start off by 3 m/s either side
        assert invert_aero_torque(ta, op.omega_r, beta, v0, p) == pytest.approx(v, abs=1e-6)


def test_newton_result_is_clipped_to_the_range(surface):
    p = wind_estimator_params(TURBINE, surface, v_range=(18.0, 25.0), newton_iterations=20)
    op = operating_point(25.0, TURBINE, surface)
    ta = float(aerodynamic_torque(28.0, op.omega_r, op.beta, TURBINE, surface))
    assert invert_aero_torque(ta, op.omega_r, op.beta, 21.0, p) == 25.0
    ta = float(aerodynamic_torque(15.0, op.omega_r, op.beta, TURBINE, surface))
    assert invert_aero_torque(ta, op.omega_r, op.beta, 21.0, p) == 18.0


def test_kalman_filter_tracks_a_torque_step_on_the_linear_model(surface):
    """The drive-train model itself (ZOH at 100 Hz) with a T_a step: T_a_hat converges."""
    import scipy.linalg as sla

    p = wind_estimator_params(TURBINE, surface, v_range=(5.0, 40.0))
    ts = TURBINE.measurement.sample_time
    a, b, _ = drive_train_observer_model(TURBINE)
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a * ts
    m[:n, n] = b * ts
    e = sla.expm(m)
    ad, bd = e[:n, :n], e[:n, n]
    st = wind_estimator_state0(p, 21.5)
    x = st[:4].copy()
    ta0 = x[3]
    tg = st[4]
    rng = np.random.default_rng(3)
    y = np.zeros(N_Y)
    y[Y_TS] = ts
    op = operating_point(21.5, TURBINE, surface)
    y[Y_BETA1 : Y_BETA1 + 3] = op.beta
    est = []
    for k in range(1000):
        ta = ta0 * (1.05 if k >= 200 else 1.0)  # +5 % torque step at 2 s
        x[3] = ta  # T_a held over the sample
        x = ad @ x + bd * tg
        y[Y_OMEGA_R] = x[0] + rng.normal(0, TURBINE.measurement.rotor_speed_std)
        y[Y_OMEGA_G] = x[1] + rng.normal(0, TURBINE.measurement.generator_speed_std)
        y[Y_T_G] = tg + rng.normal(0, TURBINE.measurement.torque_std)
        wind_estimator_step(y, st, p)
        est.append(st[3])
    est = np.array(est)
    assert np.mean(est[100:200]) == pytest.approx(ta0, rel=0.01)
    assert np.mean(est[600:]) == pytest.approx(1.05 * ta0, rel=0.01)


def run_estimator_offline(turbine, surface, res, *, seed=7, **kw):
    """Run the estimator on 100 Hz series of a kernel run, with sensor noise added.

    ``res`` must be a SimResult at decimation 1. Returns (t, v_hat, v_true).
    """
    p = wind_estimator_params(turbine, surface, **kw)
    st = wind_estimator_state0(p, float(res.v_eff[0]))
    m = turbine.measurement
    rng = np.random.default_rng(seed)
    n = res.t.size
    y = np.zeros(N_Y)
    y[Y_TS] = m.sample_time
    w_r = res.omega_r + rng.normal(0, m.rotor_speed_std, n)
    w_g = res.omega_g + rng.normal(0, m.generator_speed_std, n)
    t_g = res.T_g + rng.normal(0, m.torque_std, n)
    beta = res.beta_meas
    out = np.empty(n)
    for k in range(n):
        y[Y_OMEGA_R], y[Y_OMEGA_G], y[Y_T_G] = w_r[k], w_g[k], t_g[k]
        y[Y_BETA1 : Y_BETA1 + 3] = beta[k]
        y[Y_V_TRUE] = res.v_eff[k]
        out[k] = wind_estimator_step(y, st, p)
    return res.t, out, res.v_eff


def _tracking_rms(v_mean, duration, seed=11):
    from wtftc.config import ReferenceControllerConfig
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate

    sc = Scenario(
        name=f"const{v_mean:g}",
        duration=duration,
        wind=Wind(mean=MeanWind(kind="constant", speed=v_mean)),
        air_content=AirContent(value_pct=7.0),
    )
    surf = load_surface(TURBINE.aerodynamics)
    spec = build_controller(ReferenceControllerConfig(), TURBINE, sc, root=RESULTS_ROOT)
    res = simulate(TURBINE, sc, spec, seed=seed, duration=duration, decimation=1)
    assert res.status == "ok"
    t, vh, vt = run_estimator_offline(TURBINE, surf, res, v_range=(5.0, 40.0))
    k = t >= 30.0
    rms_wide = float(np.sqrt(np.mean((vh[k] - vt[k]) ** 2)))
    vh_c = np.clip(vh, 18.0, 25.0)
    rms_clip = float(np.sqrt(np.mean((vh_c[k] - np.clip(vt[k], 18.0, 25.0)) ** 2)))
    # the part of v_eff above 0.5 Hz (3P: tower shadow, shear) that no torque-based
    # estimator follows through the rotor inertia
    from scipy.signal import butter, sosfiltfilt

    vt_slow = sosfiltfilt(butter(4, 0.5, fs=1.0 / (t[1] - t[0]), output="sos"), vt)
    rms_fast = float(np.sqrt(np.mean((vt[k] - vt_slow[k]) ** 2)))
    rms_slow = float(np.sqrt(np.mean((vh[k] - vt_slow[k]) ** 2)))
    return rms_wide, rms_clip, float(np.mean(vh[k] - vt[k])), rms_fast, rms_slow


def test_estimator_tracks_true_wind_short_run():
    """Fast mode of the 600 s check (CI): 120 s at 21.5 m/s."""
    rms = _tracking_rms(21.5, 120.0)[0]
    assert rms < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("v_mean", [18.0, 21.5, 25.0])
def test_estimator_tracks_true_wind_600s(v_mean):
    """Issue 4: RMS error after the first 30 s of a 600 s turbulent run < 0.5 m/s."""
    rms, rms_clip, bias, rms_fast, rms_slow = _tracking_rms(v_mean, 600.0)
    print(
        f"v_mean={v_mean}: rms={rms:.3f} m/s, rms(both clipped to 18-25)={rms_clip:.3f}, "
        f"bias={bias:+.3f}, v_eff content above 0.5 Hz={rms_fast:.3f}, rms vs v_eff below 0.5 Hz={rms_slow:.3f}"
    )
    assert rms < 0.5
