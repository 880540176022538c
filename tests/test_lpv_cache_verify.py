"""Synthesised AFTC: independent verification, cache integrity, the load_controller API.

One AFTC synthesis (about 30 s on 2 cores) is shared by the module.
"""

import shutil
import warnings

import h5py
import numpy as np
import pytest

import wtftc
from wtftc.cache import (
    CacheError,
    CacheWarning,
    cache_key,
    check_file,
    ensure_controller,
    write_controller,
)
from wtftc.config import load_controller as load_cfg
from wtftc.lpv.cli_support import default_turbine
from wtftc.lpv.design import SynthesisFailed, design_controller
from wtftc.lpv.verify import closed_loop, verify_file
from wtftc.turbine.aero import load_surface


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    tb = default_turbine()
    cfg = load_cfg("aftc")
    design = design_controller(cfg, tb, load_surface(tb.aerodynamics))
    path = tmp_path_factory.mktemp("ctrl") / "aftc.h5"
    write_controller(path, design, key=cache_key(cfg, tb))
    return cfg, tb, design, path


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
        from wtftc.cache import _digest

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

    def fake_design(cfg_, tb_, surf_):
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
