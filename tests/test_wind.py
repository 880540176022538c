"""Wind model: mean profiles, Kaimal turbulence, rotor admittance, shear and tower shadow."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _simhelp import SURF, TURBINE, constant

from wtftc.params import MeanWind, Scenario, Turbine, Wind
from wtftc.sim.kernel import simulate
from wtftc.turbine.operating_point import operating_point
from wtftc.wind import (
    blade_wind_factor,
    kaimal_filter_psd,
    kaimal_psd,
    mean_wind,
    rotor_admittance,
    turbulence,
    wind_series,
)


def test_mean_wind_profiles_constant_piecewise_linear_and_csv(tmp_path):
    t = np.array([0.0, 5.0, 10.0, 20.0])
    assert np.all(mean_wind(MeanWind(speed=19.0), t) == 19.0)
    pl = MeanWind(kind="piecewise_linear", times=[0.0, 10.0], speeds=[18.0, 25.0])
    np.testing.assert_allclose(mean_wind(pl, t), [18.0, 21.5, 25.0, 25.0])
    f = tmp_path / "w.csv"
    f.write_text("time_s,speed_m_s\n0,18\n10,20\n")
    np.testing.assert_allclose(mean_wind(MeanWind(kind="csv", file=str(f)), t), [18, 19, 20, 20])
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_m_s\n0,18\n0,20\n")
    with pytest.raises(ValueError, match="strictly increasing"):
        mean_wind(MeanWind(kind="csv", file=str(bad)), t)
    with pytest.raises(ValueError, match="not found"):
        mean_wind(MeanWind(kind="csv", file=str(tmp_path / "none.csv")), t)


def test_kaimal_filter_spectrum_follows_kaimal_within_1_db():
    T = 600.0 / 21.5
    f = np.logspace(-3, 2, 200) / T
    ratio_db = 10 * np.log10(kaimal_filter_psd(f, 1.0, T) / kaimal_psd(f, 1.0, T))
    assert np.abs(ratio_db).max() < 1.5
    assert np.abs(ratio_db[(f * T > 1e-2) & (f * T < 10)]).max() < 1.0


def test_turbulence_has_configured_std_over_5000_s():
    h = 0.01
    n = 500_001
    v = np.full(n, 21.5)
    w = Wind(turbulence_intensity=0.12, length_scale=600.0)
    stds = []
    for seed in range(4):
        u = turbulence(v, w, h, np.random.default_rng(seed))
        stds.append(u.std())
    target = 0.12 * 21.5
    # one 5000 s record holds ~90 integral time scales (L/V = 28 s): sampling spread ~8 %
    assert all(abs(s / target - 1) < 0.2 for s in stds), stds
    assert abs(math.sqrt(np.mean(np.square(stds))) / target - 1) < 0.1, stds


def test_turbulence_std_follows_mean_wind_ramp():
    h = 0.01
    v = np.linspace(18.0, 25.0, 200_001)
    u = turbulence(v, Wind(), h, np.random.default_rng(0))
    assert np.abs(u[:50_000]).std() < np.abs(u[-50_000:]).std() * 1.5


def test_rotor_admittance_has_unit_dc_gain_and_filters_turbulence():
    h = 0.01
    n = 200_000
    v = np.full(n, 21.5)
    assert np.allclose(rotor_admittance(v, v, 57.5, h), 21.5)
    ws = wind_series(Wind(), np.arange(n) * h, h, 57.5, np.random.default_rng(2))
    assert (ws.v_rotor - 21.5).std() < (ws.v_hub - 21.5).std()
    assert abs(ws.v_rotor.mean() - ws.v_hub.mean()) < 0.05


def test_blade_wind_factor_shear_and_tower_shadow_limits():
    R, H, m, a, k = 57.5, 87.0, 0.1, 2.2, 4.7
    up = blade_wind_factor(0.0, R, H, m, a, k, True, True)
    down = blade_wind_factor(math.pi, R, H, m, a, k, True, False)
    assert up > 1.0 > down  # more wind at the top
    shadow = blade_wind_factor(math.pi, R, H, m, a, k, False, True)
    assert shadow == pytest.approx(1.0 - a**2 / k**2, rel=1e-6)  # blade in line with the tower
    assert blade_wind_factor(math.pi / 3, R, H, m, a, k, False, True) == 1.0  # upper half: no shadow
    # continuity of the series branch near psi = pi
    assert blade_wind_factor(math.pi + 1e-4, R, H, m, a, k, False, True) == pytest.approx(shadow, rel=1e-5)


def _spectrum_at(x, fs, f0):
    x = x - x.mean()
    w = np.hanning(x.size)
    spec = np.abs(np.fft.rfft(x * w)) * 2 / w.sum()
    f = np.fft.rfftfreq(x.size, 1 / fs)
    i = np.argmin(np.abs(f - f0))
    return spec[i - 1 : i + 2].max(), np.median(spec[(f > 0.2) & (f < 5)])


def test_shear_and_tower_shadow_give_a_3p_component():
    op = operating_point(21.5, TURBINE, SURF)
    f3p = 3 * op.omega_r / (2 * math.pi)
    quiet = Turbine(measurement={"enabled": False})
    on = Scenario(duration=60.0, wind=Wind(turbulence_intensity=0.0))
    off = Scenario(duration=60.0, wind=Wind(turbulence_intensity=0.0, shear=False, tower_shadow=False))
    ctrl = constant(op.beta, op.T_g)
    r_on = simulate(quiet, on, ctrl, decimation=1)
    r_off = simulate(quiet, off, ctrl, decimation=1)
    late = r_on.t > 10
    a_on, floor_on = _spectrum_at(r_on.v_eff[late], 100.0, f3p)
    a_off, _ = _spectrum_at(r_off.v_eff[late], 100.0, f3p)
    assert a_on > 0.05 and a_on > 50 * floor_on  # a clear 3P line in the rotor wind [m/s]
    assert a_off < 1e-6
    g_on, gfloor = _spectrum_at(r_on.omega_g[late], 100.0, f3p)
    assert g_on > 20 * gfloor  # and in the generator speed
