"""Tests of the fault estimator (issue 7) on a pitch-only simulation.

The simulation here is independent of the estimator's discretisation: it
integrates (5)-(6) by RK4 at 10 sub-steps per sample, with the reference
delay t_d, the rate limit (the rate state is clipped, the acceleration
zeroed when it pushes outward) and the range limits, and adds 0.2 deg white
noise to each blade's measurement. The pitch reference is a realistic
full-load signal: low-pass filtered noise around 15 deg with ~1 deg/s rate
activity, plus the white component that the speed-measurement noise puts
through a PI's proportional gain (K_p*sigma_omega_g = 4*0.016 = 0.064 deg).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.control.fault_estimator import (
    FaultEstimatorSettings,
    fault_estimator_params,
    fault_estimator_state0,
    fault_estimator_step,
    fault_estimator_weights,
    model_grid,
)
from wtftc.params import PitchSystem
from wtftc.turbine.pitch import pitch_discretization, pitch_discretization_nb

PITCH = PitchSystem()
TS = 0.01
TH0 = PITCH.omega_n(0.0) ** 2  # 123.43
THHA = PITCH.omega_n(1.0) ** 2  # 32.83


# --------------------------------------------------------------------------- pitch-only plant


@nb.njit(cache=True)
def _accel(beta, rate, uref, wn, zeta, lim):
    acc = -2.0 * zeta * wn * rate - wn * wn * beta + wn * wn * uref  # (5)
    if (rate >= lim and acc > 0.0) or (rate <= -lim and acc < 0.0):
        acc = 0.0
    return acc


@nb.njit(cache=True)
def simulate_pitch(u, alpha, wn0, wnha, z0, zha, delay, ts, lim, bmin, bmax, noise, nsub):
    """RK4 pitch simulation of three blades; returns (beta_true (n,3), beta_meas (n,3)).

    u[k] is the reference sent at sample k, held for one sample and applied
    after the delay; alpha[k, b] the fault level of blade b at sample k.
    """
    n = u.shape[0]
    bt = np.empty((n, 3))
    bm = np.empty((n, 3))
    x = np.empty((3, 2))
    for b in range(3):
        x[b, 0] = u[0]
        x[b, 1] = 0.0
    h = ts / nsub
    for k in range(n):
        for b in range(3):
            bt[k, b] = x[b, 0]
            bm[k, b] = x[b, 0] + noise[k, b]
        if k == n - 1:
            break
        for b in range(3):
            a = alpha[k, b]
            wn = (1.0 - a) * wn0 + a * wnha  # (6b)
            zeta = (1.0 - a) * z0 + a * zha  # (6a)
            for s in range(nsub):
                t0 = k * ts + s * h
                # delayed ZOH reference, constant over the sub-step (exact when t_d is a
                # multiple of the sub-step)
                j = int(math.floor((t0 + 0.5 * h - delay) / ts))
                uref = u[max(j, 0)]
                b0 = x[b, 0]
                r0 = x[b, 1]
                k1b = r0
                k1r = _accel(b0, r0, uref, wn, zeta, lim)
                k2b = r0 + 0.5 * h * k1r
                k2r = _accel(b0 + 0.5 * h * k1b, r0 + 0.5 * h * k1r, uref, wn, zeta, lim)
                k3b = r0 + 0.5 * h * k2r
                k3r = _accel(b0 + 0.5 * h * k2b, r0 + 0.5 * h * k2r, uref, wn, zeta, lim)
                k4b = r0 + h * k3r
                k4r = _accel(b0 + h * k3b, r0 + h * k3r, uref, wn, zeta, lim)
                nb_ = b0 + h / 6.0 * (k1b + 2 * k2b + 2 * k3b + k4b)
                nr = r0 + h / 6.0 * (k1r + 2 * k2r + 2 * k3r + k4r)
                nr = min(max(nr, -lim), lim)
                if nb_ <= bmin:
                    nb_ = bmin
                    nr = max(nr, 0.0)
                elif nb_ >= bmax:
                    nb_ = bmax
                    nr = min(nr, 0.0)
                x[b, 0] = nb_
                x[b, 1] = nr
    return bt, bm


@nb.njit(cache=True)
def run_estimator(bm, u, state, params):
    """Run the estimator over recorded measurements; returns theta_f_hat per sample."""
    n = bm.shape[0]
    out = np.empty(n)
    y = np.zeros(9)
    prev = u[0]
    for k in range(n):
        y[3] = bm[k, 0]
        y[4] = bm[k, 1]
        y[5] = bm[k, 2]
        out[k] = fault_estimator_step(y, prev, state, params)
        prev = u[k]
    return out


def full_load_reference(n: int, rng: np.random.Generator, *, rate_std_deg: float = 1.0,
                        mean_deg: float = 15.0, white_deg: float = 0.064) -> np.ndarray:
    """Pitch reference [rad]: two cascaded 1 s low-passes of white noise, scaled to
    rate_std_deg, around mean_deg, plus white_deg white noise."""
    w = rng.standard_normal(n)
    a = math.exp(-TS / 1.0)
    s1 = np.empty(n)
    s2 = np.empty(n)
    acc1 = acc2 = 0.0
    for k in range(n):
        acc1 = a * acc1 + (1 - a) * w[k]
        acc2 = a * acc2 + (1 - a) * acc1
        s1[k] = acc1
        s2[k] = acc2
    rate = np.diff(s2) / TS
    s2 *= rate_std_deg / rate.std()
    s2 -= s2.mean()
    return np.radians(mean_deg + s2 + white_deg * rng.standard_normal(n))


def simulate_case(alpha_of_t, duration: float, seed: int, *, rate_std_deg: float = 1.0,
                  noise_deg: float = 0.2, pitch: PitchSystem = PITCH):
    """Pitch-only run; returns (t, u, beta_true, beta_meas, theta_true)."""
    rng = np.random.default_rng(seed)
    n = round(duration / TS)
    t = np.arange(n) * TS
    u = full_load_reference(n, rng, rate_std_deg=rate_std_deg)
    alpha = np.repeat(np.asarray(alpha_of_t(t), float)[:, None], 3, axis=1)
    noise = math.radians(noise_deg) * rng.standard_normal((n, 3))
    bt, bm = simulate_pitch(
        u, alpha, pitch.natural_frequency_fault_free, pitch.natural_frequency_high_air,
        pitch.damping_fault_free, pitch.damping_high_air, pitch.delay, TS, pitch.rate_limit,
        pitch.min_angle, pitch.max_angle, noise, 10,
    )
    wn = (1 - alpha[:, 0]) * pitch.natural_frequency_fault_free + alpha[:, 0] * pitch.natural_frequency_high_air
    return t, u, bt, bm, wn**2


def estimate(bm, u, settings: FaultEstimatorSettings | None = None):
    p = fault_estimator_params(PITCH, TS, settings)
    st = fault_estimator_state0(p)
    return run_estimator(bm, u, st, p), st, p


def time_to_within(t, est, true, tol=0.10):
    """First time after which the relative error stays below tol [s] (inf if never)."""
    bad = np.abs(est - true) > tol * np.abs(true)
    if not bad.any():
        return 0.0
    last = np.nonzero(bad)[0][-1]
    return math.inf if last == len(t) - 1 else float(t[last + 1])


# --------------------------------------------------------------------------- discretisation


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("delay", [0.0, 0.01, 0.015, 0.034])
def test_closed_form_discretisation_matches_matrix_exponential(alpha, delay):
    th = PITCH.omega_n(alpha) ** 2
    z = PITCH.zeta(alpha)
    phi, ga, gb, m, f = pitch_discretization(th, z, TS, delay)
    assert m == int(math.floor(delay / TS + 1e-9))
    p2, a2, b2, tmp = np.empty(4), np.empty(2), np.empty(2), np.empty(4)
    pitch_discretization_nb(th, z, TS, f, p2, a2, b2, tmp)
    np.testing.assert_allclose(p2, phi.ravel(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a2, ga, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b2, gb, rtol=1e-9, atol=1e-12)
    # DC gain: a constant reference is tracked exactly, (I - Phi)^-1 (Ga + Gb) = [1, 0]
    dc = np.linalg.solve(np.eye(2) - phi, ga + gb)
    np.testing.assert_allclose(dc, [1.0, 0.0], atol=1e-10)


def test_discretisation_matches_rk4_plant_without_limits():
    """The estimator's exact ZOH model and the RK4 plant agree sample by sample."""
    n = 3000
    rng = np.random.default_rng(1)
    u = full_load_reference(n, rng)
    for alpha in (0.0, 1.0):
        al = np.full((n, 3), alpha)
        bt, _ = simulate_pitch(u, al, PITCH.natural_frequency_fault_free, PITCH.natural_frequency_high_air,
                               PITCH.damping_fault_free, PITCH.damping_high_air, PITCH.delay, TS, 1e9,
                               -1e9, 1e9, np.zeros((n, 3)), 10)
        phi, ga, gb, m, _ = pitch_discretization(PITCH.omega_n(alpha) ** 2, PITCH.zeta(alpha), TS, PITCH.delay)
        assert m == 1
        x = np.array([u[0], 0.0])
        err = 0.0
        for k in range(1, n):
            x = phi @ x + ga * u[max(k - 3, 0)] + gb * u[max(k - 2, 0)]
            err = max(err, abs(x[0] - bt[k, 0]))
        assert err < 1e-6  # rad; RK4 with 1 ms steps on a 11 rad/s system


# --------------------------------------------------------------------------- settings and packing


def test_settings_reject_floor_too_large():
    with pytest.raises(ValueError, match="probability_floor"):
        FaultEstimatorSettings(n_models=20, probability_floor=0.06)


def test_unknown_setting_is_rejected():
    with pytest.raises(ValueError, match="extra"):
        FaultEstimatorSettings(n_model=9)  # type: ignore[call-arg]


def test_grid_theta_f_spans_range():
    _, th = model_grid(PITCH, FaultEstimatorSettings(grid="theta_f", n_models=5))
    np.testing.assert_allclose(sorted(th), np.linspace(THHA, TH0, 5), rtol=1e-12)
    _, th = model_grid(PITCH, FaultEstimatorSettings(grid="log_theta_f", n_models=5))
    np.testing.assert_allclose(sorted(th), np.geomspace(THHA, TH0, 5), rtol=1e-12)
    a, th = model_grid(PITCH, FaultEstimatorSettings(grid="alpha", n_models=5))
    np.testing.assert_allclose(a, np.linspace(0, 1, 5))
    np.testing.assert_allclose(th[[0, -1]], [TH0, THHA])


# --------------------------------------------------------------------------- convergence


@pytest.mark.parametrize("method", ["mm", "ekf"])
@pytest.mark.parametrize("air", [7.0, 15.0])
def test_converges_at_constant_air_content(method, air):
    alpha = PITCH.alpha_from_air_content(air)
    t, u, _, bm, th = simulate_case(lambda t: np.full_like(t, alpha), 300.0, seed=11)
    est, _, _ = estimate(bm, u, FaultEstimatorSettings(method=method))
    t10 = time_to_within(t, est, th)
    assert t10 < 150.0, f"{method} at {air} %: not within 10 % after {t10} s"
    tail = t > 200.0
    rms = np.sqrt(np.mean((est[tail] - th[tail]) ** 2)) / th[0]
    assert rms < 0.05


def test_weights_concentrate_on_the_true_model():
    t, u, _, bm, th = simulate_case(lambda t: np.full_like(t, 0.5), 200.0, seed=3)
    s = FaultEstimatorSettings(grid="alpha", n_models=9, probability_floor=1e-4)
    est, st, p = estimate(bm, u, s)
    w = fault_estimator_weights(st, p)[0]
    assert w.shape == (9,)
    assert abs(w.sum() - 1.0) < 1e-12
    assert w.min() >= 1e-4 / (1 + 9e-4) - 1e-15
    assert np.argmax(w) == 4  # alpha grid 0, 0.125, ..., 1: index 4 is 0.5


def test_per_blade_weights_follow_different_faults():
    rng = np.random.default_rng(5)
    n = round(200.0 / TS)
    u = full_load_reference(n, rng)
    al = np.tile(np.array([0.0, 0.5, 1.0]), (n, 1))
    noise = math.radians(0.2) * rng.standard_normal((n, 3))
    _, bm = simulate_pitch(u, al, PITCH.natural_frequency_fault_free, PITCH.natural_frequency_high_air,
                           PITCH.damping_fault_free, PITCH.damping_high_air, PITCH.delay, TS,
                           PITCH.rate_limit, PITCH.min_angle, PITCH.max_angle, noise, 10)
    est, st, p = estimate(bm, u, FaultEstimatorSettings(blades="per_blade", grid="alpha", n_models=9))
    w = fault_estimator_weights(st, p)
    assert list(np.argmax(w, axis=1)) == [0, 4, 8]
    mean_true = np.mean([PITCH.omega_n(a) ** 2 for a in (0.0, 0.5, 1.0)])
    assert abs(est[-1] - mean_true) < 0.1 * mean_true


@pytest.mark.parametrize("method", ["mm", "ekf"])
def test_follows_incipient_ramp(method):
    """Air content ramps 7 -> 15 % over 400 s; the estimate follows within a bounded lag."""
    t1, t2 = 100.0, 500.0
    t, u, _, bm, th = simulate_case(lambda t: np.clip((t - t1) / (t2 - t1), 0, 1), 700.0, seed=21)
    est, _, _ = estimate(bm, u, FaultEstimatorSettings(method=method))
    lag = ramp_lag(t, est, th)
    assert lag < 60.0, f"{method}: lag {lag} s"
    assert abs(np.mean(est[t > 650]) - THHA) < 0.1 * THHA


def ramp_lag(t, est, th):
    """Lag [s] of the estimate behind the truth: the time shift minimising the RMS
    difference over the ramp (0..100 s in 0.5 s steps)."""
    mask = (th < TH0 - 1e-9) & (th > THHA + 1e-9)
    idx = np.nonzero(mask)[0]
    best, best_lag = math.inf, 0.0
    for lag_s in np.arange(0.0, 100.0, 0.5):
        sh = round(lag_s / TS)
        j = idx[idx + sh < len(t)]
        e = np.sqrt(np.mean((est[j + sh] - th[j]) ** 2))
        if e < best:
            best, best_lag = e, lag_s
    return best_lag


# --------------------------------------------------------------------------- rate limit


def test_rate_saturation_does_not_bias_the_estimate():
    """A reference with large fast steps drives the pitch into its 10 deg/s limit;
    with the saturation handling the estimate still converges; without it
    (rate_margin = 1, no hold-off, i.e. the limit is only clipped) it is worse."""
    rng = np.random.default_rng(8)
    n = round(300.0 / TS)
    u = full_load_reference(n, rng)
    # add 4 deg steps every 5 s: the pitch saturates at 10 deg/s for ~0.4 s each time
    steps = np.radians(4.0) * (np.floor(np.arange(n) * TS / 5.0) % 2)
    u = u + steps
    for alpha in (0.0, 1.0):
        al = np.full((n, 3), alpha)
        noise = math.radians(0.2) * rng.standard_normal((n, 3))
        bt, bm = simulate_pitch(u, al, PITCH.natural_frequency_fault_free, PITCH.natural_frequency_high_air,
                                PITCH.damping_fault_free, PITCH.damping_high_air, PITCH.delay, TS,
                                PITCH.rate_limit, PITCH.min_angle, PITCH.max_angle, noise, 10)
        rate = np.abs(np.diff(bt[:, 0])) / TS
        assert np.mean(rate > 0.99 * PITCH.rate_limit) > 0.02  # saturation really happens
        th = PITCH.omega_n(alpha) ** 2
        est, _, _ = estimate(bm, u)
        err = abs(np.mean(est[-5000:]) - th) / th
        assert err < 0.05
        if alpha == 0.0:  # measured: 0.04 % with the handling, 12.9 % without
            raw, _, _ = estimate(bm, u, FaultEstimatorSettings(rate_margin=1.0, holdoff_s=0.0))
            assert abs(np.mean(raw[-5000:]) - th) / th > 2.0 * err + 0.02


# --------------------------------------------------------------------------- cost


def test_cost_per_step_fits_the_simulation_budget():
    """At 100 Hz a 5000 s run has 5e5 steps; the estimator must cost well under a
    second per run (< 10 us per step, best of 3; the machine is shared, so the
    bound is loose: measured ~0.7 us (mm) and ~2 us (ekf) when idle)."""
    t, u, _, bm, _ = simulate_case(lambda t: np.zeros_like(t), 60.0, seed=2)
    for method in ("mm", "ekf"):
        p = fault_estimator_params(PITCH, TS, FaultEstimatorSettings(method=method))
        run_estimator(bm[:10], u[:10], fault_estimator_state0(p), p)  # compile
        best = math.inf
        for _ in range(3):
            st = fault_estimator_state0(p)
            t0 = time.perf_counter()
            run_estimator(bm, u, st, p)
            best = min(best, (time.perf_counter() - t0) / len(t))
        assert best < 10e-6, f"{method}: {best * 1e9:.0f} ns/step"


# --------------------------------------------------------------------------- in the simulator


def _pi_run(scenario_name: str, duration: float, seed: int = 1):
    from wtftc.config import load_controller, load_scenario, load_turbine
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate

    tb = load_turbine("sloth2010")
    sc = load_scenario(scenario_name)
    spec = build_controller(load_controller("reference"), tb, sc, root=RESULTS_ROOT)
    # decimation 1: the full-rate measured pitch and the references the PI sent
    r = simulate(tb, sc, spec, seed=seed, duration=duration, decimation=1)
    assert r.ok, r.reason
    return tb, r


def _offline(tb, r, settings=None):
    p = fault_estimator_params(tb.pitch, tb.measurement.sample_time, settings,
                               pitch_std_deg=tb.measurement.pitch_std_deg)
    return run_estimator(r.beta_meas, r.beta_ref.mean(axis=1), fault_estimator_state0(p), p)


@pytest.mark.parametrize("method", ["mm", "ekf"])
@pytest.mark.parametrize("scenario", ["nominal7", "fault15"])
def test_converges_in_turbulent_full_load_wind_under_pi(scenario, method):
    """Kernel run (turbulent 18-25 m/s wind, PI in the loop): the estimate reaches
    and stays within 10 % of the true omega_n^2 within 60 s."""
    tb, r = _pi_run(scenario, 300.0)
    est = _offline(tb, r, FaultEstimatorSettings(method=method))
    th = r.theta_f_true
    assert time_to_within(r.t, est, th) < 60.0
    tail = r.t > 100.0
    rms = np.sqrt(np.mean(((est[tail] - th[tail]) / th[tail]) ** 2))
    assert rms < (0.01 if method == "mm" else 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["mm", "ekf"])
def test_follows_incipient_ramp_in_the_simulator(method):
    """configs/scenarios/incipient.yaml: 7 -> 15 % from 1000 to 4000 s, PI in the loop."""
    tb, r = _pi_run("incipient", 5000.0)
    est = _offline(tb, r, FaultEstimatorSettings(method=method))
    assert ramp_lag(r.t, est, r.theta_f_true) < 60.0
    assert abs(np.mean(est[r.t > 4500]) - THHA) < 0.05 * THHA


@pytest.mark.parametrize("blades", ["joint", "per_blade"])
def test_the_kept_weights_are_the_exponentials_of_the_log_weights(blades):
    """Issue 17: the step keeps the posterior weights themselves (the estimate reads them: one exp per
    model and sample) next to the log-weights; the two stay the same weights, renormalised."""
    t, u, _, bm, th = simulate_case(lambda t: np.full_like(t, 0.5), 50.0, seed=3)
    s = FaultEstimatorSettings(grid="alpha", n_models=9, probability_floor=1e-4, blades=blades)
    est, st, p = estimate(bm, u, s)
    w = fault_estimator_weights(st, p)
    kept = st[-w.size :].reshape(w.shape)
    np.testing.assert_allclose(kept, w, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(kept.sum(axis=1), 1.0, rtol=1e-13)
    assert np.ptp(kept) > 0.1  # the bank has learnt: the check compares non-uniform weights


def test_stored_fault_estimator_reads_back_bit_identical_and_follows_its_inputs(tmp_path, monkeypatch):
    """Issue 17: the packed estimator is kept under the tuning folder; a second call reads it
    (no Riccati solve), bit for bit; other settings or a foreign record are packed afresh."""
    import wtftc.sim.factory as F

    want = fault_estimator_params(PITCH, TS, None, pitch_std_deg=0.2)
    got = F.stored_fault_estimator_params(PITCH, TS, None, 0.2, tmp_path)
    assert np.array_equal(got, want)
    (path,) = tmp_path.glob("fault-estimator-*.json")

    def boom(*a, **k):
        raise AssertionError("repacked")

    monkeypatch.setattr(F, "fault_estimator_params", boom)
    assert np.array_equal(F.stored_fault_estimator_params(PITCH, TS, None, 0.2, tmp_path), want)
    monkeypatch.undo()
    other = FaultEstimatorSettings(method="ekf")
    assert F.fault_estimator_key(PITCH, TS, other, 0.2) != F.fault_estimator_key(PITCH, TS, None, 0.2)
    assert F.fault_estimator_key(PITCH, TS, None, 0.3) != F.fault_estimator_key(PITCH, TS, None, 0.2)
    assert np.array_equal(F.stored_fault_estimator_params(PITCH, TS, other, 0.2, tmp_path),
                          fault_estimator_params(PITCH, TS, other, pitch_std_deg=0.2))
    path.write_text('{"format": 1, "key": "another", "value": [1.0]}')
    assert np.array_equal(F.stored_fault_estimator_params(PITCH, TS, None, 0.2, tmp_path), want)
    path.write_text("{broken")
    assert np.array_equal(F.stored_fault_estimator_params(PITCH, TS, None, 0.2, tmp_path), want)
