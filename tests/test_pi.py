"""Reference PI controller (wtftc.control.pi) and its gain schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.config import ReferenceControllerConfig
from wtftc.control.interface import KIND_PI, N_U, N_Y, U_T_G, Y_OMEGA_G, Y_TS
from wtftc.control.pi import gain_schedule, pi_step, reference_pi
from wtftc.params import AirContent, MeanWind, Scenario, Turbine, Wind
from wtftc.sim.factory import build_controller
from wtftc.turbine.aero import load_surface
from wtftc.turbine.operating_point import operating_point

TURBINE = Turbine()


def _y(omega_g, ts=0.01):
    y = np.zeros(N_Y)
    y[Y_OMEGA_G] = omega_g
    y[Y_TS] = ts
    return y


def test_pi_step_matches_the_benchmark_law():
    spec = reference_pi(kp=4.0, ki=1.0, rated_generator_speed=162.0, beta_min_deg=-2.0, beta_max_deg=90.0,
                        generator_torque=3.2e4, beta0_deg=10.0)  # the values of the hand computation below
    st = spec.state0.copy()
    u = np.zeros(N_U)
    pi_step(0.0, _y(163.0), st, spec.params, u)  # e = +1 rad/s
    # I = 10 + Ki*Ts*e = 10.01 deg; beta_r = Kp*e + I = 14.01 deg
    assert st[0] == pytest.approx(10.01)
    assert np.degrees(u[:3]) == pytest.approx([14.01] * 3)
    assert u[U_T_G] == 3.2e4


def test_pi_output_and_integrator_clamped_to_pitch_limits():
    spec = reference_pi(kp=4.0, ki=1.0, rated_generator_speed=162.0, beta_min_deg=-2.0, beta_max_deg=90.0,
                        generator_torque=3.2e4, beta0_deg=0.0)
    st = spec.state0.copy()
    u = np.zeros(N_U)
    for _ in range(1000):
        pi_step(0.0, _y(100.0), st, spec.params, u)  # huge underspeed
    assert st[0] == -2.0 and np.degrees(u[0]) == pytest.approx(-2.0)
    for _ in range(20000):
        pi_step(0.0, _y(300.0), st, spec.params, u)  # huge overspeed
    assert st[0] == 90.0 and np.degrees(u[0]) == pytest.approx(90.0)
    # anti-windup: one sample back at zero error leaves the output at the clamp, not beyond
    pi_step(0.0, _y(162.0), st, spec.params, u)
    assert np.degrees(u[0]) == pytest.approx(90.0)


@pytest.fixture(scope="module")
def surface():
    return load_surface(TURBINE.aerodynamics)


def test_gain_schedule_keeps_loop_gain_constant(surface):
    beta, f = gain_schedule(TURBINE, surface, reference_wind=18.0)
    assert np.all(np.diff(beta) > 0)
    op18 = operating_point(18.0, TURBINE, surface)
    # factor 1 at the reference wind's pitch
    assert np.interp(math.degrees(op18.beta), beta, f) == pytest.approx(1.0, abs=1e-3)
    # K*dTa/dbeta is the same at every tabulated wind, 18..25 m/s
    for v in (20.0, 22.5, 25.0):
        op = operating_point(v, TURBINE, surface)
        fv = np.interp(math.degrees(op.beta), beta, f)
        assert fv * op.dTa_dbeta == pytest.approx(op18.dTa_dbeta, rel=2e-3)
    assert f[-1] < 1.0 < f[0]  # higher wind: more sensitive rotor, lower gains


def test_scheduled_pi_scales_the_gains(surface):
    sc = Scenario(wind=Wind(mean=MeanWind(kind="constant", speed=25.0)))
    spec = build_controller(ReferenceControllerConfig(scheduled=True), TURBINE, sc, root=RESULTS_ROOT)
    assert spec.kind == KIND_PI and spec.params[6] == 1.0
    st = spec.state0.copy()  # steady pitch at 25 m/s
    u = np.zeros(N_U)
    pi_step(0.0, _y(163.0), st, spec.params, u)
    beta, f = gain_schedule(TURBINE, surface)
    fv = np.interp(spec.state0[0], beta, f)
    assert np.degrees(u[0]) - st[0] == pytest.approx(4.0 * fv, rel=1e-3)


def test_factory_starts_at_the_steady_pitch_and_rated_torque(surface):
    sc = Scenario(wind=Wind(mean=MeanWind(kind="piecewise_linear", times=[0, 10], speeds=[18, 25])))
    spec = build_controller(ReferenceControllerConfig(), TURBINE, sc, root=RESULTS_ROOT)
    op = operating_point(18.0, TURBINE, surface)
    assert spec.state0[0] == pytest.approx(math.degrees(op.beta))
    assert spec.params[5] == pytest.approx(TURBINE.generator.rated_torque)


def _mean_speed_error_pct(duration, scheduled=False, v=21.5, air=7.0):
    from wtftc.sim.kernel import simulate

    sc = Scenario(
        duration=duration,
        wind=Wind(mean=MeanWind(kind="constant", speed=v)),
        air_content=AirContent(value_pct=air),
    )
    spec = build_controller(ReferenceControllerConfig(scheduled=scheduled), TURBINE, sc, root=RESULTS_ROOT)
    res = simulate(TURBINE, sc, spec, seed=5, duration=duration)
    assert res.status == "ok", res.reason
    w = TURBINE.generator.rated_speed
    return 100.0 * (np.mean(res.omega_g) - w) / w, res


def test_pi_holds_mean_speed_short_run():
    """Fast mode (CI) of the 600 s check."""
    err, _ = _mean_speed_error_pct(120.0)
    assert abs(err) < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("scheduled", [False, True])
def test_pi_holds_mean_speed_within_half_percent_600s(scheduled):
    """Issue 4: mean generator speed within 0.5 % of rated over 600 s at 7 % air."""
    err, res = _mean_speed_error_pct(600.0, scheduled=scheduled)
    assert abs(err) < 0.5


def test_the_stored_start_pitch_is_the_operating_points_and_is_read_back(tmp_path, monkeypatch):
    """issue 17: the reference PI's starting pitch is kept (``cache_dir``), so re-planning stored cases
    evaluates no Cp; the stored float is the computed one, below rated too (beta_min, issue 14)."""
    import json

    import wtftc.control.pi as pi
    import wtftc.turbine.operating_point as op
    from wtftc.control.pi import start_pitch, start_pitch_key

    monkeypatch.setattr(pi, "_START_PITCHES", {})  # as in a fresh process

    surf = load_surface(TURBINE.aerodynamics)
    want = {v: max(operating_point(v, TURBINE, surf).beta, TURBINE.pitch.min_angle) for v in (15.0, 21.0)}
    want[8.0] = TURBINE.pitch.min_angle  # below rated: no full-load point
    for v, w in want.items():
        assert start_pitch(v, TURBINE, surf) == w
        assert start_pitch(v, TURBINE, surf, cache_dir=tmp_path) == w  # computed and stored
    assert len(list(tmp_path.glob("start-pitch-*.json"))) == 3  # one record per wind

    def no_operating_point(*a, **k):
        raise AssertionError("computed again although the start pitch is stored")

    monkeypatch.setattr(op, "operating_point", no_operating_point)
    monkeypatch.setattr(pi, "_START_PITCHES", {})  # a new process: from the records
    for v, w in want.items():
        assert start_pitch(v, TURBINE, surf, cache_dir=tmp_path) == w  # read back, bit for bit
    monkeypatch.setattr(op, "operating_point", operating_point)
    monkeypatch.setattr(pi, "_START_PITCHES", {})
    rec = tmp_path / f"start-pitch-{start_pitch_key(21.0, TURBINE, surf)}.json"
    doc = json.loads(rec.read_text())
    rec.write_text(json.dumps({**doc, "key": "another", "value": 0.5}))  # a foreign record
    assert start_pitch(21.0, TURBINE, surf, cache_dir=tmp_path) == want[21.0]
    assert json.loads(rec.read_text()) == doc  # recomputed and rewritten
