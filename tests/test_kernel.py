"""Simulation kernel: steady state, reference integration, convergence, seeds, divergence."""

from __future__ import annotations

import numpy as np
import pytest
from _simhelp import QUIET as QUIET_TURBINE
from _simhelp import RESULTS_ROOT, SURF, TURBINE, benchmark_pi, calm, constant, pi_for

from wtftc.params import AirContent, Measurement, Scenario, Turbine, Wind
from wtftc.sim.kernel import X_B, X_TG, X_WG, X_WR, X_XT, prepare, simulate
from wtftc.sim.reference import reference_simulate
from wtftc.turbine.operating_point import operating_point


@pytest.mark.parametrize("v", [18.0, 21.5, 25.0])
def test_steady_state_at_rated_holds_speed_and_rated_power_without_turbulence(v):
    # PI pitch, constant torque, noise on, mean wind only (no shear, shadow, turbulence)
    r = simulate(TURBINE, calm(v, 120.0), pi_for(TURBINE, v), decimation=1)
    assert r.status == "ok"
    late = r.t > 60.0
    p_rated = TURBINE.generator.rated_power
    assert abs(r.P_g[late].mean() / p_rated - 1.0) < 0.005
    assert abs(r.omega_g[late].mean() / TURBINE.generator.rated_speed - 1.0) < 1e-3
    op = operating_point(v, TURBINE, SURF)
    assert np.degrees(abs(r.beta[late].mean() - op.beta)) < 0.1
    # the steady state is an equilibrium: open loop at the operating point nothing moves
    q = Turbine(measurement=Measurement(enabled=False))
    r0 = simulate(q, calm(v, 20.0), constant(op.beta, op.T_g))
    assert np.abs(r0.omega_g - op.omega_g).max() < 1e-6
    assert np.abs(r0.P_g / p_rated - 1.0).max() < 1e-8


def _compare(turbine, scenario, ctrl, duration):
    r = simulate(turbine, scenario, ctrl, duration=duration, decimation=1)
    ref = reference_simulate(turbine, scenario, ctrl, duration=duration)
    x = ref.x[:-1]
    rel = {}
    for name, a, b in [
        ("omega_g", r.omega_g, x[:, X_WG]),
        ("omega_r", r.omega_r, x[:, X_WR]),
        ("beta", r.beta, x[:, X_B : X_B + 3]),
        ("T_g", r.T_g, x[:, X_TG]),
        ("tower_x", r.tower_x, x[:, X_XT]),
    ]:
        scale = max(np.ptp(b), 1e-3 * np.abs(b).max())  # relative to the signal's excursion
        rel[name] = float(np.abs(a - b).max() / scale)
    rel["ise_omega_g"] = abs(r.ise_omega_g / ref.ise_omega_g - 1.0)
    rel["ise_beta_dot"] = abs(r.ise_beta_dot / ref.ise_beta_dot - 1.0)
    return rel


@pytest.mark.parametrize(
    "duration", [pytest.param(10.0, id="10s"), pytest.param(60.0, id="60s", marks=pytest.mark.slow)]
)
def test_kernel_matches_solve_ivp_reference_in_turbulent_wind(duration):
    # full plant: Kaimal turbulence, shear, tower shadow, tower, noise, PI control, 15 % air
    sc = Scenario(duration=duration, seed=3, air_content=AirContent(value_pct=15.0))
    ctrl = pi_for(TURBINE, float(prepare(TURBINE, sc, duration=1.0).wind.v_rotor[0]))
    rel = _compare(TURBINE, sc, ctrl, duration)
    assert max(rel.values()) < 1e-3, rel


def test_kernel_matches_solve_ivp_reference_across_rated_with_the_torque_law():
    # issue 14: mean wind near rated with turbulence, the rule-tuned PI and the partial-load torque
    # law (regions 2.5 and 3), so the torque reference varies and the pitch leaves its lower limit
    from wtftc.config import load_controller
    from wtftc.sim.factory import build_controller

    # 12.2 m/s is just below rated (12.29): the run starts at the partial-load equilibrium
    sc = Scenario(duration=10.0, seed=7, wind=Wind(mean={"kind": "constant", "speed": 12.2}))
    ctrl = build_controller(load_controller("reference"), TURBINE, sc, root=RESULTS_ROOT)
    assert ctrl.torque_params.size
    r = simulate(TURBINE, sc, ctrl, decimation=1)
    assert np.ptp(r.T_g) > 100.0 and np.degrees(np.ptp(r.beta)) > 1.0  # both the torque law and the pitch act
    rel = _compare(TURBINE, sc, ctrl, 10.0)
    assert max(rel.values()) < 1e-3, rel


@pytest.mark.parametrize(
    ("pct", "duration"),
    [pytest.param(7.0, 300.0, id="7pct-300s"), pytest.param(15.0, 300.0, id="15pct-300s"),
     pytest.param(7.0, 5000.0, id="7pct-5000s", marks=pytest.mark.slow),
     pytest.param(15.0, 5000.0, id="15pct-5000s", marks=pytest.mark.slow)],
)
def test_halving_the_step_changes_table1_metrics_by_less_than_0_1_percent(pct, duration):
    # At 15 % air the benchmark PI (K_p = 4, K_i = 1) is past its stability limit on this
    # plant: a rate-saturated limit cycle whose metrics are chaotic (over 5000 s, any change,
    # even of the step, moves them by tens of %). That is the loop, not the integrator, so at
    # 15 % the check uses a detuned PI (K_p = 2, K_i = 0.5) that is stable there.
    sc = Scenario(duration=duration, seed=11, air_content=AirContent(value_pct=pct))
    if pct == 7.0:
        ctrl = pi_for(TURBINE, 21.5)
    else:
        op = operating_point(21.5, TURBINE, SURF)
        ctrl = benchmark_pi(TURBINE, float(np.degrees(op.beta)), kp=2.0, ki=0.5)
    a = simulate(TURBINE, sc, ctrl, n_sub=1)
    b = simulate(TURBINE, sc, ctrl, n_sub=2)
    assert a.ok and b.ok
    assert abs(a.ise_omega_g / b.ise_omega_g - 1.0) < 1e-3
    assert abs(a.ise_beta_dot / b.ise_beta_dot - 1.0) < 1e-3


def test_same_seed_is_bit_identical_and_different_seeds_give_different_wind():
    sc = Scenario(duration=30.0)
    ctrl = pi_for(TURBINE, 21.5)
    a = simulate(TURBINE, sc, ctrl, seed=5)
    b = simulate(TURBINE, sc, ctrl, seed=5)
    c = simulate(TURBINE, sc, ctrl, seed=6)
    for f in ("omega_g", "beta", "beta_meas", "v_eff", "tower_x", "P_g"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.ise_omega_g == b.ise_omega_g and a.ise_beta_dot == b.ise_beta_dot
    assert np.abs(a.v_eff - c.v_eff).max() > 0.1
    # the scenario's own seed is the default
    d = simulate(TURBINE, Scenario(duration=30.0, seed=5), ctrl)
    assert np.array_equal(a.omega_g, d.omega_g)


def test_divergence_is_a_result_with_time_and_reason():
    # no generator torque and the blades held at fine pitch: the rotor runs away
    r = simulate(TURBINE, Scenario(duration=200.0), constant(0.0, 0.0))
    assert r.status == "diverged"
    assert "overspeed" in r.reason
    assert 0.0 < r.t_end < 200.0
    assert r.t[-1] <= r.t_end + 1e-9
    assert np.all(r.omega_g <= 1.5 * TURBINE.generator.rated_speed)
    # leaving the Cp surface: wind so strong that lambda drops below the table
    r2 = simulate(TURBINE, calm(21.5, 30.0).model_copy(update={"wind": Wind(mean={"kind": "piecewise_linear", "times": [0.0, 5.0], "speeds": [21.5, 59.0]}, turbulence_intensity=0.0)}), constant(0.3, 0.0))
    assert r2.status == "diverged" and r2.t_end < 30.0


def test_result_shapes_and_decimation():
    r = simulate(TURBINE, Scenario(duration=10.0), pi_for(TURBINE, 21.5), decimation=10)
    assert r.t.shape == (100,) and r.beta.shape == (100, 3) and r.beta_ref.shape == (100, 3)
    assert r.t[1] - r.t[0] == pytest.approx(0.1)
    assert r.kernel_time > 0 and r.wall_time >= r.kernel_time
    assert r.theta_f_true[0] == pytest.approx(TURBINE.pitch.natural_frequency_fault_free**2)
    with pytest.raises(ValueError, match="decimation"):
        simulate(TURBINE, Scenario(duration=1.0), pi_for(TURBINE, 21.5), decimation=0)


def test_blade_slamming_into_the_end_stop_stays_on_the_cp_surface():
    """A pitch driven into the -2 deg stop at the full slew rate stops there.

    Regression: the pitch interpolant inside a step (for the aerodynamics at
    the Gauss points) overshot the stop after the rate jump to zero, and the
    run ended as "diverged: pitch angle left the Cp surface's range".
    """
    lo = TURBINE.pitch.min_angle
    r = simulate(QUIET_TURBINE, calm(18.0, 2.5), constant(np.radians(-10.0), TURBINE.generator.rated_torque),
                 decimation=1)
    assert r.status == "ok", r.reason
    assert r.beta.min() >= lo - 1e-12
    assert np.isclose(r.beta[-1], lo).all()  # it reached the stop and stayed there


def test_kept_wind_and_noise_are_the_fresh_ones_and_the_callers_own(monkeypatch):
    """kernel._wind_and_noise (issue 17): a second run with the same wind model, seed and length gets
    the kept wind and noise, equal bit for bit to drawing them again; the caller's arrays are copies
    (changing them changes nothing kept), a run bigger than the bound is not kept, and a run with
    them kept is the same run, series and metrics, as one with nothing kept."""
    from wtftc.sim import kernel

    sc = Scenario(duration=20.0, seed=5, air_content=AirContent(value_pct=15.0))
    other = sc.model_copy(update={"air_content": AirContent(value_pct=7.0)})  # same wind and noise
    monkeypatch.setattr(kernel, "_INPUTS_KEPT", type(kernel._INPUTS_KEPT)())
    fresh = prepare(TURBINE, sc, seed=11)
    assert len(kernel._INPUTS_KEPT) == 1
    kept = prepare(TURBINE, other, seed=11)
    for name in ("v_mean", "v_hub", "v_rotor"):
        assert np.array_equal(getattr(fresh.wind, name), getattr(kept.wind, name))
        assert not np.shares_memory(getattr(fresh.wind, name), getattr(kept.wind, name))
    assert np.array_equal(fresh.noise, kept.noise) and not np.shares_memory(fresh.noise, kept.noise)
    assert not np.array_equal(fresh.alpha, kept.alpha)  # the fault timeline is the scenario's own
    kept.noise[:] = 0.0
    kept.wind.v_rotor[:] = 0.0
    again = prepare(TURBINE, sc, seed=11)
    assert np.array_equal(again.noise, fresh.noise) and np.array_equal(again.wind.v_rotor, fresh.wind.v_rotor)
    assert not np.array_equal(prepare(TURBINE, sc, seed=12).noise, fresh.noise)  # another seed: its own
    ctrl = pi_for(TURBINE, float(fresh.wind.v_rotor[0]))
    a = simulate(TURBINE, sc, ctrl, seed=11, decimation=1)  # kept
    kernel._INPUTS_KEPT.clear()
    b = simulate(TURBINE, sc, ctrl, seed=11, decimation=1)  # drawn again
    assert a.ise_omega_g == b.ise_omega_g and np.array_equal(a.omega_g, b.omega_g)
    assert np.array_equal(a.beta, b.beta)
    kernel._INPUTS_KEPT.clear()
    monkeypatch.setattr(kernel, "INPUTS_KEPT_BYTES", 4 * fresh.noise.nbytes)  # this run is over a quarter
    prepare(TURBINE, sc, seed=11)
    assert len(kernel._INPUTS_KEPT) == 0
