"""Synthesised AFTC: independent verification, cache integrity, the load_controller API.

One AFTC synthesis (about 30 s on 2 cores) is shared by the module. The verify tests
show each certificate check failing on a deliberately wrong input (gamma lowered by
1 %, a sign-flipped B^) and the implementability checks on both sides of their limit.
"""

import shutil
import warnings

import h5py
import numpy as np
import pytest

import wtftc
from wtftc.cache import built_for, cache_key, ensure_controller
from wtftc.config import default_turbine
from wtftc.config import load_controller as load_cfg
from wtftc.lpv import store
from wtftc.lpv.design import SynthesisFailed, design_controller
from wtftc.lpv.realize import discretize
from wtftc.lpv.store import CacheError, CacheWarning, check_file, write_controller
from wtftc.lpv.verify import COND_LIMIT, closed_loop, verify_file
from wtftc.turbine.aero import load_surface


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    tb = default_turbine()
    cfg = load_cfg("aftc")
    design = design_controller(cfg, tb, load_surface(tb.aerodynamics))
    path = tmp_path_factory.mktemp("ctrl") / "aftc.h5"
    write_controller(path, design, key=cache_key(cfg, tb), built_for=built_for(cfg, tb))
    return cfg, tb, design, path


def _check(rep, name):
    (c,) = [c for c in rep["checks"] if c["check"] == name]
    return c


def _with_gamma(src, dst, factor):
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:  # a deliberate edit: re-sign it (content_sha256 covers the attributes)
        f.attrs["gamma"] = factor * float(f.attrs["gamma"])
        f.attrs["content_sha256"] = store._digest(f)
    return dst


def test_verify_passes_on_the_synthesized_aftc(synthesized):
    _, _, design, path = synthesized
    assert design.result.status in ("optimal", "optimal_inaccurate")
    rep = verify_file(path, n_grid=5, tightness=False)  # CI; 15 x 15 with tightness in the slow test
    assert rep["passed"], rep["checks"]


@pytest.mark.slow
def test_verify_full_grid_and_tightness(synthesized):
    rep = verify_file(synthesized[3], n_grid=15, tightness=True)
    assert rep["passed"], rep["checks"]


def test_verify_fails_on_a_deliberately_broken_controller(synthesized, tmp_path):
    bad = tmp_path / "broken.h5"
    shutil.copy(synthesized[3], bad)
    with h5py.File(bad, "r+") as f:
        f["solution"]["Bh0"][...] = -5.0 * f["solution"]["Bh0"][()]  # wrong sign/size of the feedback
        from wtftc.lpv.store import _digest

        f.attrs["content_sha256"] = _digest(f)  # a consistent file, just a bad controller
    rep = verify_file(bad, n_grid=3, tightness=False)
    assert not rep["passed"]


def test_load_controller_api_and_lower_lft_matches_verify(synthesized):
    c = wtftc.load_controller(synthesized[3])
    names = [q.name for q in c.parameters]
    assert names == ["theta_op", "theta_f"] and all(q.measured for q in c.parameters)
    assert c.parameters[0].range == (18.0, 25.0) and c.parameters[0].rate == (-2.0, 2.0)
    p = {"theta_op": 20.0, "theta_f": 100.0}
    P = c.generalized_plant(p)
    K = c.controller(p)
    Acl, *_ = closed_loop(P, K)
    assert np.linalg.eigvals(Acl).real.max() < 0
    assert c.gamma_at(p) == c.gamma
    rep = verify_file(synthesized[3], n_grid=2, tightness=False)
    assert all(r["hinf"] <= c.gamma * (1 + 1e-6) for r in rep["points"])


def test_cache_detects_corrupt_truncated_and_mismatched_files(synthesized, tmp_path):
    cfg, tb, _, path = synthesized
    key = cache_key(cfg, tb)
    check_file(path, key)
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(CacheError):
        check_file(trunc)
    corrupt = tmp_path / "corrupt.h5"
    shutil.copy(path, corrupt)
    with h5py.File(corrupt, "r+") as f:
        f["solution"]["X0"][0, 0] += 1.0
    with pytest.raises(CacheError, match="checksum"):
        check_file(corrupt)
    with pytest.raises(CacheError, match="another config"):
        check_file(path, "0" * 24)


def test_ensure_controller_reuses_a_valid_entry_and_rebuilds_a_corrupt_one(synthesized, tmp_path, monkeypatch):
    cfg, tb, design, path = synthesized
    key = cache_key(cfg, tb)
    cdir = tmp_path / "results" / "controllers" / "cache"
    cdir.mkdir(parents=True)
    shutil.copy(path, cdir / f"{key}.h5")
    calls = []

    def fake_design(cfg_, tb_, surf_, **_kw):
        calls.append(1)
        return design

    monkeypatch.setattr("wtftc.lpv.design.design_controller", fake_design)
    res = ensure_controller(cfg, tb, root=tmp_path)
    assert not res.built and calls == [] and res.path.exists()
    (cdir / f"{key}.h5").write_bytes(b"not hdf5")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ensure_controller(cfg, tb, root=tmp_path)
    assert res.built and calls == [1]
    assert any(issubclass(w.category, CacheWarning) for w in caught)
    check_file(res.entry, key)


def test_infeasible_specification_gives_a_clear_error_and_caches_nothing(tmp_path):
    tb = default_turbine()
    cfg = load_cfg("aftc")
    # (19b) needs eig(X*Y) >= 1, impossible with ||X||, ||Y|| <= 0.1
    cfg = cfg.model_copy(update={"solver": cfg.solver.model_copy(update={"norm_bound": 0.1})})
    # Clarabel reports this one as 'solver_error', CVXOPT as 'infeasible': both must give the clear error
    with pytest.raises(SynthesisFailed, match="controller 'aftc'.*solver status.*likely cause.*Nothing was cached"):
        ensure_controller(cfg, tb, root=tmp_path)
    cache = tmp_path / "results" / "controllers"
    assert not (cache / "aftc.h5").exists()
    assert not any((cache / "cache").glob("*.h5"))


def test_tightness_checks_the_gamma_solves_problem_and_can_fail(synthesized, tmp_path):
    """pole_region_solves: final (aftc.yaml): gamma_opt is the optimum without the disk, so the tightness
    re-solve leaves the disk out. With gamma_opt raised by 1 %, gamma_opt*(1 - 1e-3) is feasible: FAIL."""
    from wtftc.lpv.controller import load_controller as load_file
    from wtftc.lpv.verify import gamma_solve_has_disk

    path = synthesized[3]
    assert not gamma_solve_has_disk(load_file(path))
    high = tmp_path / "high.h5"
    shutil.copy(path, high)
    with h5py.File(high, "r+") as f:
        f.attrs["gamma_opt"] = 1.01 * float(f.attrs["gamma_opt"])
        f.attrs["content_sha256"] = store._digest(f)
    rep = verify_file(high, n_grid=2, tightness=True)
    assert not _check(rep, "tightness")["passed"] and _check(rep, "tightness")["value"] > 0


def test_lmi_check_alone_rejects_gamma_lowered_by_one_percent(synthesized, tmp_path):
    """Issue 11: (19a) with the stored matrices and gamma*0.99 must fail; at the stored gamma it holds."""
    path = synthesized[3]
    ok = verify_file(path, n_grid=2, tightness=False)
    assert _check(ok, "lmi19a")["passed"] and _check(ok, "lmi19b")["passed"]
    assert _check(ok, "lmi19a")["value"] < 0  # a strict certificate, not a tolerance
    low = verify_file(_with_gamma(path, tmp_path / "low.h5", 0.99), n_grid=2, tightness=False)
    assert low["gamma"] == pytest.approx(0.99 * ok["gamma"], rel=1e-12)
    assert not _check(low, "lmi19a")["passed"] and not low["passed"]
    # the LMI check alone: the frozen-grid norms are still below 0.99*gamma
    assert all(_check(low, k)["passed"] for k in ("stability", "hinf", "hinf_sweep", "lmi19b"))
    # same answer through the API's gamma_scale
    scaled = verify_file(path, n_grid=2, tightness=False, gamma_scale=0.99)
    assert _check(scaled, "lmi19a")["value"] == pytest.approx(_check(low, "lmi19a")["value"], rel=1e-9)


def test_stability_reports_the_loop_mode_not_the_weight_pole(synthesized):
    c = wtftc.load_controller(synthesized[3])
    eps_s = float(c.weights["eps_S"])
    rep = verify_file(synthesized[3], n_grid=3, tightness=False)
    st = _check(rep, "stability")
    assert rep["loop_states"] == ["omega_r", "omega_g", "theta_delta", "beta", "beta_dot", "u_d", "x_t", "x_t_dot"]
    # all modes: the slowest is the W_S weight pole at -eps_S, which no controller moves
    assert max(r["max_re"] for r in rep["points"]) == pytest.approx(-eps_s, rel=1e-6)
    assert st["value"] == max(r["max_re_loop"] for r in rep["points"])
    assert st["passed"] and st["value"] < 0 and abs(st["value"] + eps_s) > 1e-6


def test_implementability_checks_on_both_sides_of_their_limits(synthesized):
    path = synthesized[3]
    c = wtftc.load_controller(path)
    rep = verify_file(path, n_grid=2, tightness=False, sample_time=0.01, discretization="tustin")
    fast = _check(rep, "ctrl_poles")["value"]
    # independent: the realised controller's poles, cond(I - X*Y), the Tustin poles at the 4 corners
    pts = [dict(zip(("theta_op", "theta_f"), (r["theta_op"], r["theta_f"]), strict=True)) for r in rep["points"]]
    ref_fast, ref_cond, ref_neg = 0.0, 0.0, 0
    for p in pts:
        K = c.controller(p)
        ref_fast = max(ref_fast, float(np.abs(np.linalg.eigvals(K[0])).max()))
        th, _ = c._split(p)
        X = c.solution["X0"] + sum(t * Xi for t, Xi in zip(th, c.solution["X"], strict=True))
        Y = c.solution["Y0"] + sum(t * Yi for t, Yi in zip(th, c.solution["Y"], strict=True))
        ref_cond = max(ref_cond, float(np.linalg.cond(np.eye(c.plant.n) - X @ Y)))
        z = np.linalg.eigvals(discretize(*K, 0.01, "tustin")[0])
        ref_neg += int(np.any((np.abs(z.imag) == 0) & (z.real < 0)))
    assert fast == pytest.approx(ref_fast, rel=1e-12)
    # cond ~4e10 amplifies the rounding of X*Y (summation order) by cond*u ~ 1e-5
    assert _check(rep, "cond_IXY")["value"] == pytest.approx(ref_cond, rel=1e-4)
    assert _check(rep, "cond_IXY")["passed"] == (ref_cond <= COND_LIMIT)
    assert sum(r["z_negative_real"] > 0 for r in rep["points"]) == ref_neg
    assert _check(rep, "discrete_poles")["passed"] == (ref_neg == 0)
    # the pole limit pi/(2h) follows h: just below and just above the fastest pole
    for factor, expect in ((0.9, False), (1.1, True)):
        h = np.pi / (2 * factor * fast)
        r = verify_file(path, n_grid=2, tightness=False, sample_time=h, discretization="zoh")
        assert _check(r, "ctrl_poles")["passed"] is expect
        assert r["sampling"] == {"sample_time": h, "discretization": "zoh", "source": r["sampling"]["source"]}
    assert rep["implementable"] == all(_check(rep, k)["passed"] for k in ("cond_IXY", "ctrl_poles", "discrete_poles"))


def test_verify_cli_exits_1_on_a_failed_check_with_progress(synthesized, tmp_path):
    from typer.testing import CliRunner

    from wtftc import cli

    low = _with_gamma(synthesized[3], tmp_path / "low.h5", 0.99)
    res = CliRunner().invoke(cli.app, ["verify", str(low), "--grid", "2", "--no-tightness"])
    assert res.exit_code == 1, res.output
    assert "internal error" not in res.output and "Traceback" not in res.output
    assert "lmi19a" in res.stdout and "verify: FAILED" in res.stdout and "certificate FAILED" in res.stdout
    assert "4/4 grid points" in res.output  # progress lines (no terminal: plain log lines on stderr)
    calls = []
    verify_file(synthesized[3], n_grid=2, tightness=False, progress=lambda *a: calls.append(a))
    assert calls == [("grid", i, 4) for i in range(1, 5)]
