"""The API and the linear analysis on the synthesised AFTC (from the project cache).

Checks the python-control views against the synthesis' own closed loop, the
certificate (sigma_max <= gamma on the grid), the PI loop margins against an
independent numpy computation, and v_hat / theta_f_hat in runs and case files.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest
from _doctest_help import run_doctests
from _simhelp import RESULTS_ROOT

import wtftc
from wtftc.cache import cache_key, ensure_controller
from wtftc.config import default_turbine, load_controller
from wtftc.lpv.verify import closed_loop, verify_file
from wtftc.turbine.aero import load_surface


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A folder with results/controllers/aftc.h5 (and its cache entry), as after wtftc synthesize.

    The shipped AFTC from the project's own cache (synthesised and verified there on first use, as
    every other LPV test uses it), copied: one AFTC synthesis per test run, not one per module."""
    tb = default_turbine()
    cfg = load_controller("aftc")
    res = ensure_controller(cfg, tb, root=RESULTS_ROOT, verify_fn=lambda p: verify_file(p))
    d = tmp_path_factory.mktemp("aftc")
    key = cache_key(cfg, tb)
    path = d / "results" / "controllers" / "aftc.h5"
    (path.parent / "cache").mkdir(parents=True)
    shutil.copy(res.entry, path)
    shutil.copy(res.entry, path.parent / "cache" / f"{key}.h5")
    return d


def _wtftc(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=900)


def test_to_statespace_doctest(root):
    import wtftc.api

    failed, attempted = run_doctests(wtftc.api, only="to_statespace",
                                     globs={"wtftc": wtftc, "aftc_path": root / "results/controllers/aftc.h5"})
    assert attempted == 4 and failed == 0


def test_statespace_views_match_the_synthesis_closed_loop(root):
    import control

    c = wtftc.read_controller(root / "results" / "controllers" / "aftc.h5")
    assert repr(c).startswith("Controller('aftc', gamma=") and len(repr(c)) < 300
    p = {"theta_op": 21.0, "theta_f": 60.0}
    Ks, Ksi = c.to_statespace(p, units="synthesis"), c.to_statespace(p, units="SI")
    w = np.logspace(-2, 2, 7)
    Ty = np.diag(np.asarray(c.scaling["T_y"], float).ravel())
    Tu = np.diag(np.asarray(c.scaling["T_u"], float).ravel())
    for wk in w:
        gs = np.asarray(Ks(1j * wk)).reshape(1, 3)
        gsi = np.asarray(Ksi(1j * wk)).reshape(1, 3)
        assert np.allclose(gsi, Tu @ gs @ np.linalg.inv(Ty), rtol=1e-10, atol=0)
    # closing the plant view with the controller view (u = K y) is the synthesis' closed loop
    # (lower LFT in the frequency domain: T_zw = P11 + P12 K (I - P22 K)^-1 P21, u = K y)
    P = c.plant_statespace(p)
    nw, nz = len(c.scaling["w_names"]), len(c.scaling["z_names"])
    assert P.input_labels[:nw] == list(c.scaling["w_names"]) and P.output_labels[nz:] == Ks.input_labels
    ref = control.ss(*closed_loop(c.generalized_plant(p), c.controller(p)))
    for wk in w:
        g = np.asarray(P(1j * wk))
        k = np.asarray(Ks(1j * wk)).reshape(1, 3)
        t = g[:nz, :nw] + g[:nz, nw:] @ k @ np.linalg.solve(np.eye(3) - g[nz:, nw:] @ k, g[nz:, :nw])
        assert np.allclose(np.asarray(ref(1j * wk)), t, rtol=1e-7, atol=1e-12)
    with pytest.raises(ValueError, match="units"):
        c.to_statespace(p, units="si")
    with pytest.raises(KeyError, match="theta_op"):
        c.to_statespace({"theta_f": 60.0})
    with pytest.raises(ValueError, match="outside the design range"):
        c.plant_statespace({"theta_op": 21.0, "theta_f": 200.0})


def test_sigma_over_the_grid_stays_below_gamma(root):
    from wtftc.analysis import sigma_grid

    c = wtftc.read_controller(root / "results" / "controllers" / "aftc.h5")
    g = sigma_grid(c, np.logspace(-3, 3, 300), n_grid=3)
    assert len(g["points"]) == 9 and g["stable"].all()
    # the certificate bounds the peak; the peak is not trivially small (a loose check could not fail)
    assert (g["peak"] <= g["gamma"] * (1 + 1e-6)).all()
    assert g["peak"].max() > 0.8 * c.gamma


def test_pi_margins_match_an_independent_loop_computation():
    """The PI loop of wtftc.analysis against a direct numpy evaluation of -K(jw) P(jw)."""
    from wtftc.analysis import analysis_controllers, margins_table
    from wtftc.lpv.model import physical_matrices
    from wtftc.lpv.settings import LPVWeights
    from wtftc.turbine.operating_point import operating_point

    tb = wtftc.load_study("table1").turbine
    # the benchmark's fixed gains (Kp = 4, Ki = 1); this test once read them from `reference`, whose
    # rule-tuned gains the analysis then ignored (issue 18: it analyses the gains the simulation runs)
    cfg = load_controller("benchmark_pi")
    surf = load_surface(tb.aerodynamics)
    entries = [e for e in analysis_controllers(["benchmark_pi"], root=RESULTS_ROOT)]
    df = margins_table(entries, tb, winds=[18.0, 25.0])
    for air, v in ((7.0, 18.0), (15.0, 25.0)):
        op = operating_point(v, tb, surf)
        a = tb.pitch.alpha_from_air_content(air)
        wn, ze = tb.pitch.omega_n(a), tb.pitch.zeta(a)
        A, _, B2, _, C2, *_ = physical_matrices(tb, LPVWeights(), op.dTa_domega_r, op.dTa_dbeta, op.dTa_dv,
                                                wn * wn, 2 * ze * wn)
        w = np.logspace(-1, 1.5, 20000)
        Pg = np.array([(C2[0] @ np.linalg.solve(1j * x * np.eye(9) - A, B2))[0] for x in w])
        K = math.radians(1.0) * (cfg.kp + cfg.ki / (1j * w))  # deg/(rad/s) -> rad/(rad/s)
        L = -K * Pg
        i = np.argmin(np.abs(np.abs(L) - 1.0))
        pm = 180.0 + np.degrees(np.angle(L[i]))
        pm = (pm + 180.0) % 360.0 - 180.0
        row = df[(df.air_content_pct == air) & (df.wind_m_s == v)].iloc[0]
        assert row.pm_deg == pytest.approx(pm, abs=0.2), (air, v)
        assert row.w_pm == pytest.approx(w[i], rel=2e-3)
    # the benchmark PI at 15 % and 25 m/s: an unstable loop (the limit cycle of Table I); stable at 7 %
    assert not df[(df.air_content_pct == 15.0) & (df.wind_m_s == 25.0)].stable.iloc[0]
    assert df[df.air_content_pct == 7.0].stable.all()


def test_margins_of_the_rule_tuned_pi_are_the_tuning_rules():
    """wtftc.analysis analyses the gains the simulation runs: for tuning.rule margins, the tuned ones.

    Oracle: pi_tuning's own margins at 7 %, 18 m/s. The two loop models differ (the tuning's has the
    100 Hz hold; measured: 10.24 vs 10.66 dB, 64.4 vs 65.3 deg), so 0.6 dB / 1.5 deg; the config's
    default kp = 4 instead of the rule's 3.04 would shift the gain margin by 20 log10(4/3.04) = 2.4 dB.
    """
    from wtftc.analysis import analysis_controllers, margins_table
    from wtftc.control.pi_tuning import pi_gains

    tb = wtftc.load_study("table1").turbine
    g = pi_gains(load_controller("reference"), tb, load_surface(tb.aerodynamics))
    assert g.kp != 4.0  # the rule's gains, not the config's default kp
    m = next(x for x in g.table if x.air_content_pct == 7.0 and x.v == 18.0)
    df = margins_table(analysis_controllers(["reference"], root=RESULTS_ROOT), tb, winds=[18.0])
    row = df[df.air_content_pct == 7.0].iloc[0]
    assert row.gm_db == pytest.approx(m.gain_margin_db, abs=0.6)
    assert row.pm_deg == pytest.approx(m.phase_margin_deg, abs=1.5)


def test_aftc_runs_record_v_hat_and_theta_f_hat(root, monkeypatch):
    monkeypatch.chdir(root)
    r = wtftc.simulate("nominal7", "aftc", duration=30.0, seed=0)
    assert r.status == "ok" and r.v_hat is not None and r.theta_f_hat is not None
    assert r.v_hat.shape == r.t.shape == r.theta_f_hat.shape
    late = r.t > 10.0
    assert np.mean(np.abs(r.v_hat[late] - r.v_eff[late])) < 1.5  # the estimate tracks the wind [m/s]
    lo, hi = 5.73**2, 11.11**2
    assert np.all((r.theta_f_hat >= lo - 1e-9) & (r.theta_f_hat <= hi + 1e-9))  # clipped to the box
    assert abs(np.median(r.theta_f_hat[late]) - r.theta_f_true[0]) < 0.1 * (hi - lo)  # near 7 % air
    df = r.to_pandas()
    assert df.attrs["units"]["v_hat"] == "m/s" and df.attrs["units"]["theta_f_hat"] == "rad^2/s^2"
    # the case file of the CLI holds them too, with units
    out = _wtftc("simulate", "--scenario", "nominal7", "--controller", "aftc", "--duration", "30", "-j", "1",
                 "--out", "results/vhat", cwd=root)
    assert out.returncode == 0, out.stderr
    with h5py.File(root / "results" / "vhat" / "cases" / "nominal7-30s__aftc__s000.h5", "r") as f:
        assert f["v_hat"].attrs["units"] == "m/s" and f["theta_f_hat"].attrs["units"] == "rad^2/s^2"
        assert np.array_equal(f["v_hat"][()], r.v_hat) and np.array_equal(f["theta_f_hat"][()], r.theta_f_hat)


def test_plot_linear_commands(root):
    r = _wtftc("plot", "margins", "--controller", "aftc,reference", cwd=root)
    assert r.returncode == 0, r.stderr
    a = root / "results" / "analysis"
    assert (a / "margins.png").stat().st_size > 20000 and (a / "margins.pdf").exists()
    import pandas as pd

    df = pd.read_csv(a / "margins.csv")
    assert set(df.controller) == {"aftc", "reference"} and set(df.air_content_pct) == {7.0, 15.0}
    assert df[df.controller == "aftc"].stable.all()
    r = _wtftc("plot", "sigma", "--grid", "3", cwd=root)
    assert r.returncode == 0, r.stderr
    assert "peak" in r.stderr and (a / "sigma.png").stat().st_size > 20000
    r = _wtftc("plot", "bode", "--controller", "reference", "--wind", "22", cwd=root)
    assert r.returncode == 0 and (a / "bode.png").exists(), r.stderr
    r = _wtftc("plot", "sigma", "--controller", "reference", cwd=root)
    assert r.returncode == 1 and "needs synthesised LPV controllers" in r.stderr
    r = _wtftc("plot", "sigma", "--controller", "pftc", cwd=root)
    assert r.returncode == 1 and "wtftc synthesize --controller pftc" in r.stderr
