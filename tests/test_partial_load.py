"""The whole operating region (issue 14): torque law, constant winds 5-40 m/s, hand-over at rated."""

from __future__ import annotations

import numpy as np
import pytest
from _simhelp import QUIET, RESULTS_ROOT, SURF, TURBINE

from wtftc.config import load_controller
from wtftc.control.torque import (
    TQ_TRATED,
    TQ_W2,
    TQ_W3,
    gain_key,
    optimal_gain,
    steady_state,
    stored_optimal_gain,
    torque_law,
    torque_params,
)
from wtftc.params import AirContent, MeanWind, Scenario, TorqueControl, Wind
from wtftc.sim.factory import build_controller
from wtftc.sim.kernel import simulate
from wtftc.turbine.aero import cp_ct_grad


def test_torque_law_regions_are_continuous_and_flat_at_rated():
    p = torque_params(TURBINE, SURF)
    k = p[1]
    w2, w3 = p[TQ_W2], p[TQ_W3]
    assert torque_law(0.5 * w2, p) == pytest.approx(k * (0.5 * w2) ** 2)  # region 2: K*omega_g^2
    for w in (w2, w3):  # continuous at both region boundaries
        assert torque_law(w - 1e-9, p) == pytest.approx(torque_law(w + 1e-9, p), abs=1e-3)
    assert torque_law(TURBINE.generator.rated_speed, p) == p[TQ_TRATED]  # region 3: constant (paper)
    assert torque_law(1.2 * TURBINE.generator.rated_speed, p) == p[TQ_TRATED]


def test_optimal_gain_is_the_cp_maximum_at_beta_min():
    k, lam, cp_max = optimal_gain(TURBINE, SURF)
    b = TURBINE.pitch.min_angle
    for d in (-0.05, 0.05):  # a maximum of Cp along lambda at beta_min
        assert float(cp_ct_grad(lam + d, b, SURF)[0]) < cp_max
    a, dt = TURBINE.aerodynamics, TURBINE.drive_train
    assert k == pytest.approx(a.air_density * a.rotor_area * a.radius**3 * cp_max / (2 * lam**3 * dt.gear_ratio**3))


def test_stored_optimal_gain_reads_back_bit_identical(tmp_path, monkeypatch):
    """Issue 17: the gain is kept under the tuning folder; a second call reads it (no optimisation)."""
    import wtftc.control.torque as tq

    want = optimal_gain(TURBINE, SURF)
    assert stored_optimal_gain(TURBINE, SURF, tmp_path) == want
    (path,) = tmp_path.glob("optimal-gain-*.json")
    assert gain_key(TURBINE, SURF) in path.name

    def boom(*a, **k):
        raise AssertionError("recomputed")

    monkeypatch.setattr(tq, "optimal_gain", boom)
    assert stored_optimal_gain(TURBINE, SURF, tmp_path) == want  # bit for bit, from the file
    p = torque_params(TURBINE, SURF, cache_dir=tmp_path)
    monkeypatch.undo()
    assert np.array_equal(p, torque_params(TURBINE, SURF))


def test_stored_optimal_gain_follows_the_turbine_and_survives_bad_files(tmp_path):
    other = TURBINE.model_copy(update={"aerodynamics": TURBINE.aerodynamics.model_copy(
        update={"air_density": 1.1 * TURBINE.aerodynamics.air_density})})
    assert gain_key(other, SURF) != gain_key(TURBINE, SURF)
    assert stored_optimal_gain(other, SURF, tmp_path) == optimal_gain(other, SURF)
    assert stored_optimal_gain(TURBINE, SURF, tmp_path) == optimal_gain(TURBINE, SURF)
    assert len(list(tmp_path.glob("optimal-gain-*.json"))) == 2
    path = tmp_path / f"optimal-gain-{gain_key(TURBINE, SURF)}.json"
    path.write_text('{"format": 1, "key": "someone else", "gain": [1, 2, 3]}')
    assert stored_optimal_gain(TURBINE, SURF, tmp_path) == optimal_gain(TURBINE, SURF)  # recomputed
    path.write_text("not json")
    assert stored_optimal_gain(TURBINE, SURF, tmp_path) == optimal_gain(TURBINE, SURF)
    blocked = tmp_path / "file"
    blocked.write_text("")  # a file where the folder should be: computed, no error
    assert stored_optimal_gain(TURBINE, SURF, blocked / "sub") == optimal_gain(TURBINE, SURF)


def _const(v: float, duration: float, ti: float = 0.12) -> Scenario:
    return Scenario(name=f"const{v:g}", duration=duration, wind=Wind(mean=MeanWind(kind="constant", speed=v),
                    turbulence_intensity=ti), air_content=AirContent(value_pct=7.0))


@pytest.mark.parametrize("v", [5.0, 8.0, 12.0, 40.0])
def test_constant_wind_runs_with_the_reference_pi(v):
    sc = _const(v, 60.0)
    r = simulate(TURBINE, sc, build_controller(load_controller("reference"), TURBINE, sc, root=RESULTS_ROOT), seed=1)
    assert r.status == "ok", r.reason
    if v < 12.0:  # partial load: pitch at its lower limit, torque below rated
        assert np.allclose(r.beta, TURBINE.pitch.min_angle)
        assert r.T_g.max() < TURBINE.generator.rated_torque
    if v == 40.0:  # full load: rated torque, speed regulated
        assert np.all(r.T_g == pytest.approx(TURBINE.generator.rated_torque, rel=1e-3))
        assert abs(r.omega_g.mean() / TURBINE.generator.rated_speed - 1.0) < 0.01


def test_partial_load_steady_state_holds_optimal_lambda_without_turbulence():
    sc = _const(8.0, 60.0, ti=0.0).model_copy(
        update={"wind": Wind(mean=MeanWind(kind="constant", speed=8.0), turbulence_intensity=0.0, shear=False,
                             tower_shadow=False)})
    ss = steady_state(8.0, QUIET, SURF)
    r = simulate(QUIET, sc, build_controller(load_controller("reference"), QUIET, sc, root=RESULTS_ROOT), seed=1)
    assert r.status == "ok"
    assert np.abs(r.omega_g - ss.omega_g).max() < 0.05  # [rad/s] the initial state is the equilibrium
    _, lam, _ = optimal_gain(QUIET, SURF)
    lam_run = r.omega_r[-1] * QUIET.aerodynamics.radius / 8.0
    assert lam_run == pytest.approx(ss.omega_r * QUIET.aerodynamics.radius / 8.0, rel=1e-3)
    # the paper's large rotor friction (B_r = 27.8e3 N m s/rad, not in K) puts it 1.3 % below the optimum
    assert lam_run == pytest.approx(lam, rel=0.03)


def test_cli_simulate_constant_5_m_s(tmp_path):
    from typer.testing import CliRunner

    from wtftc.cli import app

    scen = tmp_path / "const5.yaml"
    scen.write_text("name: const5\nduration: 60.0\nwind:\n  mean: {kind: constant, speed: 5.0}\n")
    res = CliRunner().invoke(app, ["simulate", "--scenario", str(scen), "--controller", "reference",
                                   "--duration", "60", "--out", str(tmp_path / "out"), "-j", "1"])
    assert res.exit_code == 0, res.output
    assert "1 run, 0 already done, 0 diverged, 0 failed" in res.stdout


def _ramp() -> Scenario:
    """9 -> 16 -> 9 m/s in 600 s, no turbulence: crosses rated (~12.5 m/s) twice."""
    return Scenario(name="ramp", duration=600.0, air_content=AirContent(value_pct=7.0), wind=Wind(
        mean=MeanWind(kind="piecewise_linear", times=[0.0, 300.0, 600.0], speeds=[9.0, 16.0, 9.0]),
        turbulence_intensity=0.0, shear=False, tower_shadow=False))


def _jumps(turbine, name):
    sc = _ramp()
    r = simulate(turbine, sc, build_controller(load_controller(name), turbine, sc, root=RESULTS_ROOT), seed=1, decimation=1)
    assert r.status == "ok"
    db = np.abs(np.diff(np.degrees(r.beta_ref[:, 0])))
    dtg = np.abs(np.diff(r.T_g))
    return r, db, dtg


@pytest.mark.parametrize("name", ["reference", "reference_scheduled", "benchmark_pi"])
def test_pi_hands_over_at_rated_without_a_bump(name):
    r, db, dtg = _jumps(QUIET, name)
    # no noise, no turbulence: a bump would be a jump of the reference between two 100 Hz
    # samples; the actuator's own rate limit is 10 deg/s = 0.1 deg per sample
    assert db.max() < 0.05  # [deg per sample]
    assert dtg.max() < 0.001 * TURBINE.generator.rated_torque  # [N m per sample]
    assert r.beta.min() >= TURBINE.pitch.min_angle - 1e-12 and r.omega_g.max() < 1.05 * TURBINE.generator.rated_speed


def test_abrupt_torque_switch_is_caught_as_a_bump():
    # the check above can fail: a torque law that switches to rated torque within 0.01 % of speed
    tq = TorqueControl(transition_start_fraction=0.8, transition_end_fraction=0.8001)
    _, _, dtg = _jumps(QUIET.model_copy(update={"torque_control": tq}), "reference")
    assert dtg.max() > 0.001 * TURBINE.generator.rated_torque


def test_lpv_hands_over_at_rated_without_a_bump():
    """AFTC on the ramp (with sensor noise: the controller's cache entry is for the noisy turbine).

    Before the partial-load latch (lpv_runtime, issue 14), 18 samples jumped by more than
    0.5 deg (max 1.75) as the pitch took over; now the hand-over is below the noise level of
    full load (there ~0.35 deg per sample).
    """
    from wtftc.lpv.design import SynthesisFailed

    try:
        build_controller(load_controller("aftc"), TURBINE, _ramp(), root=RESULTS_ROOT)
    except SynthesisFailed as exc:  # no verified AFTC can be synthesised in this checkout
        pytest.skip(f"AFTC not available: {exc}")
    r, db, _ = _jumps(TURBINE, "aftc")
    t = r.t[1:]
    over = (t > 150.0) & (t < 200.0)  # the upward crossing of rated
    full = (t > 200.0) & (t < 400.0)
    assert db[over].max() <= db[full].max()
    assert np.degrees(np.abs(np.diff(r.beta[:, 0]))).max() / 0.01 < 5.0  # [deg/s], rate limit 10


def test_torque_law_settings_do_not_change_the_lpv_cache_key():
    from wtftc.cache import cache_key

    cfg = load_controller("aftc")
    other = TURBINE.model_copy(update={"torque_control": TorqueControl(partial_load=False)})
    assert cache_key(cfg, other) == cache_key(cfg, TURBINE)
    stiffer = TURBINE.model_copy(update={"drive_train": TURBINE.drive_train.model_copy(update={"torsion_stiffness": 3e9})})
    assert cache_key(cfg, stiffer) != cache_key(cfg, TURBINE)
