"""The diagnosis inside the LPV run-time (issue 7).

- ``lpv_step`` runs the fault estimator at every sample (also with the oracle
  source) and applies the scenario's ``diagnosis_error`` to whichever theta_f
  source is configured; the scenario reaches the controller through
  ``build_lpv_controller``. The theta_f the controller scheduled on is read
  from its state (index ``spec.info["theta_f_index"]``; the kernel does not
  record it).
- ``synthesis_of``: ``aftc_oracle`` reuses the synthesis (cache entry) of ``aftc``.

The AFTC is synthesised once (cached under ``results/controllers``) if absent.
"""

from __future__ import annotations

import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.cache import cache_key
from wtftc.config import load_controller, load_scenario, load_turbine, synthesis_config
from wtftc.control.interface import (
    N_U,
    N_Y,
    Y_BETA1,
    Y_OMEGA_G,
    Y_OMEGA_R,
    Y_THETA_F_TRUE,
    Y_TS,
    Y_V_TRUE,
)
from wtftc.control.lpv_runtime import lpv_step
from wtftc.errors import ConfigError
from wtftc.params import DiagnosisError
from wtftc.sim.factory import build_controller
from wtftc.turbine.aero import load_surface
from wtftc.turbine.operating_point import operating_point

TURBINE = load_turbine("sloth2010")
PITCH = TURBINE.pitch
TH0 = PITCH.omega_n(0.0) ** 2  # fault-free (7 %) omega_n^2
THHA = PITCH.omega_n(1.0) ** 2  # 15 %


def _scenario(err: DiagnosisError | None):
    sc = load_scenario("nominal7")
    return sc if err is None else sc.model_copy(update={"diagnosis_error": err})


def _run_steps(spec, n: int, theta_true, v: float = 20.0):
    """Call lpv_step n times at the steady operating point; return the scheduled theta_f per
    sample and the final state. ``theta_true`` is a scalar or an array of n values."""
    op = operating_point(v, TURBINE, load_surface(TURBINE.aerodynamics))
    state = spec.state0.copy()
    y = np.zeros(N_Y)
    y[Y_OMEGA_R], y[Y_OMEGA_G], y[Y_V_TRUE], y[Y_TS] = op.omega_r, op.omega_g, v, 0.01
    y[Y_BETA1 : Y_BETA1 + 3] = op.beta
    u = np.zeros(N_U)
    th = np.broadcast_to(np.asarray(theta_true, float), (n,))
    seen = np.empty(n)
    k_theta = spec.info["theta_f_index"]
    for k in range(n):
        y[Y_THETA_F_TRUE] = th[k]
        lpv_step(k * 0.01, y, state, spec.params, u)
        seen[k] = state[k_theta]
    return seen, state


@pytest.fixture(scope="module")
def aftc():
    return load_controller("aftc")


@pytest.fixture(scope="module")
def oracle():
    return load_controller("aftc_oracle")


def test_oracle_config_reuses_the_aftc_synthesis(aftc, oracle):
    assert oracle.runtime.fault_source == "oracle"
    assert synthesis_config(oracle) == aftc
    assert synthesis_config(aftc) is aftc
    assert cache_key(synthesis_config(oracle), TURBINE) == cache_key(aftc, TURBINE)
    assert "synthesis_of" not in aftc.model_dump()  # the field does not move existing cache keys


def test_synthesis_of_rejects_synthesis_settings(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: bad\ntype: lpv\nfault_tolerance: active\nsynthesis_of: aftc\nweights: {k_S: 2.0}\n")
    with pytest.raises(ConfigError, match="remove weights"):
        load_controller(p)
    p.write_text("name: aftc\ntype: lpv\nfault_tolerance: active\nsynthesis_of: aftc\n")
    with pytest.raises(ConfigError, match="another controller"):
        load_controller(p)
    p.write_text("name: bad\ntype: lpv\nfault_tolerance: passive\nsynthesis_of: aftc\n")
    with pytest.raises(ConfigError, match="fault_tolerance 'passive' differs"):
        synthesis_config(load_controller(p))
    p.write_text("name: bad\ntype: lpv\nfault_tolerance: active\nsynthesis_of: reference\n")
    with pytest.raises(ConfigError, match="not an LPV controller"):
        synthesis_config(load_controller(p))


def test_oracle_spec_uses_the_aftc_file(aftc, oracle):
    a = build_controller(aftc, TURBINE, _scenario(None), root=RESULTS_ROOT)
    o = build_controller(oracle, TURBINE, _scenario(None), root=RESULTS_ROOT)
    assert o.info["file"] == a.info["file"] and o.info["synthesis_of"] == "aftc"
    assert o.info["fault_source"] == "oracle" and a.info["fault_source"] == "estimator"
    assert o.params.shape == a.params.shape  # the fault estimator is packed with the oracle too
    assert o.params[3] == 0.0 and a.params[3] == 1.0


def test_no_error_oracle_and_the_estimator_runs(oracle):
    spec = build_controller(oracle, TURBINE, _scenario(None), root=RESULTS_ROOT)
    assert spec.info["diagnosis_error"] == "none"
    seen, state = _run_steps(spec, 200, TH0)
    np.testing.assert_array_equal(seen, TH0)
    fo, fl = int(spec.params[24]), int(spec.params[25])
    assert fl > 0 and not np.array_equal(state[fo : fo + fl], spec.state0[fo : fo + fl])  # it ran


@pytest.mark.parametrize("name", ["aftc_oracle", "aftc"])
def test_false_alarm_reaches_the_controller(name):
    cfg = load_controller(name)  # oracle, estimator source (a runtime copy would change the cache key)
    err = DiagnosisError(kind="false_alarm", reported_air_content_pct=15.0, t_s=1.0)
    spec = build_controller(cfg, TURBINE, _scenario(err), root=RESULTS_ROOT)
    assert spec.info["diagnosis_error"] == "false_alarm"
    seen, _ = _run_steps(spec, 200, TH0)
    clean, _ = _run_steps(build_controller(cfg, TURBINE, _scenario(None), root=RESULTS_ROOT), 200, TH0)
    np.testing.assert_allclose(seen[100:], THHA, rtol=1e-12)  # from t_s = 1 s on: 15 % reported
    np.testing.assert_array_equal(seen[:100], clean[:100])  # before t_s: the source itself
    assert np.all(np.abs(clean[100:] - THHA) > 1.0)
    if cfg.runtime.fault_source == "oracle":
        np.testing.assert_array_equal(clean, TH0)


def test_bias_stuck_and_delay_reach_the_controller(oracle):
    bias = build_controller(oracle, TURBINE, _scenario(DiagnosisError(kind="bias", bias_fraction=-0.5)), root=RESULTS_ROOT)
    seen, _ = _run_steps(bias, 50, TH0)
    np.testing.assert_allclose(seen, 0.5 * TH0)  # 61.7, inside the synthesis range
    stuck = build_controller(oracle, TURBINE, _scenario(DiagnosisError(kind="stuck", stuck_at="fault_free")), root=RESULTS_ROOT)
    seen, _ = _run_steps(stuck, 50, THHA)
    np.testing.assert_array_equal(seen, TH0)  # the truth is 15 %; the controller sees fault-free
    delay = build_controller(oracle, TURBINE, _scenario(DiagnosisError(kind="delay", delay_s=0.5)), root=RESULTS_ROOT)
    seen, _ = _run_steps(delay, 150, THHA)
    np.testing.assert_array_equal(seen[:50], TH0)  # 50 samples late, fault-free before
    np.testing.assert_array_equal(seen[50:], THHA)


def test_diagnosis_error_changes_the_closed_loop(oracle):
    """Through the kernel: a false alarm at 5 s leaves the first 5 s unchanged and then moves
    the pitch reference (the controller schedules on 15 % while the oil is at 7 %)."""
    from wtftc.sim.kernel import simulate

    err = DiagnosisError(kind="false_alarm", reported_air_content_pct=15.0, t_s=5.0)
    runs = []
    for e in (None, err):
        sc = _scenario(e)
        r = simulate(TURBINE, sc, build_controller(oracle, TURBINE, sc, root=RESULTS_ROOT), seed=3, duration=15.0, decimation=1)
        assert r.status == "ok"
        runs.append(r)
    a, b = runs
    before, after = a.t < 4.99, a.t > 5.5
    np.testing.assert_array_equal(a.beta_ref[before], b.beta_ref[before])
    assert np.max(np.abs(a.beta_ref[after] - b.beta_ref[after])) > 1e-4  # [rad]
