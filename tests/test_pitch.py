"""Pitch system (5)-(6) in the kernel: step overshoot, slew limit, delay, range, fault."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _simhelp import QUIET, SURF, calm, constant

from wtftc.params import AirContent, PitchSystem, Scenario, Turbine
from wtftc.sim.kernel import simulate
from wtftc.turbine.operating_point import operating_point

OP = operating_point(21.5, QUIET, SURF)


def _step(pct: float, step_deg: float, turbine: Turbine = QUIET, duration: float = 3.0, n_sub: int = 1):
    sc = calm(21.5, duration).model_copy(update={"air_content": AirContent(value_pct=pct)})
    return simulate(turbine, sc, constant(OP.beta + math.radians(step_deg), OP.T_g), decimation=1, n_sub=n_sub)


@pytest.mark.parametrize(("pct", "zeta", "expected"), [(7.0, 0.6, 9.5), (15.0, 0.45, 20.5)])
def test_pitch_step_overshoot_matches_second_order_theory(pct, zeta, expected):
    r = _step(pct, 0.5)  # small step: the slew limit stays inactive
    d = np.degrees(r.beta[:, 0] - OP.beta)
    overshoot = 100.0 * (d.max() / 0.5 - 1.0)
    theory = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert abs(theory - expected) < 0.05  # the numbers quoted in the issue
    assert abs(overshoot - theory) < 0.5, (overshoot, theory)
    # peak time pi/omega_d after the delay
    wn = 11.11 if pct == 7.0 else 5.73
    t_peak = r.t[np.argmax(d)]
    assert t_peak == pytest.approx(0.01 + math.pi / (wn * math.sqrt(1 - zeta**2)), abs=0.011)


def test_pitch_rate_is_limited_to_10_deg_per_s():
    r = _step(7.0, 10.0)
    rate = np.degrees(np.diff(r.beta[:, 0])) / 0.01
    assert rate.max() <= 10.0 + 1e-9
    assert np.sum(np.abs(rate - 10.0) < 1e-9) > 50  # a long saturated stretch at exactly 10 deg/s
    # and the pitch still reaches the reference
    assert np.degrees(r.beta[-1, 0] - OP.beta) == pytest.approx(10.0, abs=0.05)


@pytest.mark.parametrize("n_sub", [1, 2])
def test_pitch_and_torque_delays_are_exact(n_sub):
    r = _step(7.0, 1.0, duration=0.2, n_sub=n_sub)
    b = r.beta[:, 0]
    # reference issued at t = 0, delay t_d = 10 ms: nothing moves until 0.01 s
    assert b[0] == b[1] == pytest.approx(OP.beta, abs=0)
    assert b[2] > OP.beta + 1e-6
    sc = calm(21.5, 0.2)
    rt = simulate(QUIET, sc, constant(OP.beta, OP.T_g + 1000.0), decimation=1, n_sub=n_sub)
    # converter delay t_g,d = 20 ms
    assert rt.T_g[0] == rt.T_g[1] == rt.T_g[2] == OP.T_g
    assert rt.T_g[3] > OP.T_g + 100.0
    # first-order lag tau_g = 10 ms after the delay
    assert rt.T_g[3] - OP.T_g == pytest.approx(1000.0 * (1 - math.exp(-1.0)), rel=1e-9)


def test_pitch_range_limit_holds_at_minus_2_deg():
    t = QUIET.model_copy(update={"pitch": PitchSystem(min_angle_deg=-2.0)})
    r = simulate(t, calm(21.5, 4.0), constant(math.radians(-5.0), OP.T_g), decimation=1)
    assert np.degrees(r.beta.min()) >= -2.0 - 1e-12
    assert np.degrees(r.beta[-1, 0]) == pytest.approx(-2.0, abs=1e-9)


def test_fault_per_blade_changes_only_that_blade():
    sc = calm(21.5, 3.0).model_copy(update={
        "air_content_per_blade": [AirContent(value_pct=7.0), AirContent(value_pct=15.0), AirContent(value_pct=7.0)]
    })
    r = simulate(QUIET, sc, constant(OP.beta + math.radians(0.5), OP.T_g), decimation=1)
    assert np.array_equal(r.beta[:, 0], r.beta[:, 2])
    assert r.beta[:, 1].max() > r.beta[:, 0].max()  # more overshoot at 15 % air
    assert r.theta_f_true[0] == pytest.approx((2 * 11.11**2 + 5.73**2) / 3)


def test_fault_ramp_timeline_drives_theta_f():
    sc = Scenario(duration=20.0, air_content=AirContent(kind="ramp", before_pct=7.0, value_pct=15.0, t1_s=5.0, t2_s=15.0))
    r = simulate(QUIET, sc, constant(OP.beta, OP.T_g), decimation=100)
    assert r.theta_f_true[0] == pytest.approx(11.11**2)
    assert r.theta_f_true[10] == pytest.approx(((11.11 + 5.73) / 2) ** 2, rel=1e-3)  # t = 10 s, alpha = 0.5
    assert r.theta_f_true[-1] == pytest.approx(5.73**2)
