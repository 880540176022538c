"""``verify_file`` on a passive (PFTC) controller file: gamma(Delta), the Delta term, the step-2 tightness.

The file holds a small synthetic PFTC (3 states, theta measured, Delta unmeasured;
the plant of ``tests/test_pftc.py`` with both boxes [-1, 1]) solved by the two-step
procedure in a few seconds, inside the real file container (the PFTC config's model
supplies the parameter ranges and the scaling attributes). So the passive branch of
every verify check runs end to end without the turbine PFTC synthesis.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from wtftc.cache import built_for, cache_key
from wtftc.config import default_turbine
from wtftc.config import load_controller as load_cfg
from wtftc.lpv import store
from wtftc.lpv.design import Design, model_from_config
from wtftc.lpv.pftc import PassiveSettings, synthesize_pftc
from wtftc.lpv.store import write_controller
from wtftc.lpv.synthesis import AffinePlant, LyapunovStructure, SynthesisSettings
from wtftc.lpv.verify import verify_file
from wtftc.turbine.aero import load_surface

warnings.filterwarnings("ignore", message="Solution may be inaccurate")
GAMMA_F = 3.0


def small_passive_plant() -> AffinePlant:
    """x1: plant, x2: actuator with bandwidth 2 - 0.3*Delta, x3: input lag; Delta in [-1, 1] as a file stores it."""
    A0 = np.array([[-0.5, 1.0, 0.0], [0.0, -2.0, 2.0], [0.0, 0.0, -10.0]])
    A_th = np.array([[0.3, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    A_d = np.array([[0.0, 0.0, 0.0], [0.0, 0.3, -0.3], [0.0, 0.0, 0.0]])
    B1 = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    B1_th = np.array([[0.2, 0.0], [0.0, 0.0], [0.0, 0.0]])
    return AffinePlant(
        A0, B1, np.array([[0.0], [0.0], [10.0]]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        np.array([[1.0, 0.0, 0.0]]), np.zeros((2, 2)), np.array([[0.0], [0.3]]), np.array([[0.0, 0.1]]),
        A_theta=(A_th,), B1_theta=(B1_th,), C1_theta=(np.zeros((2, 3)),), D11_theta=(np.zeros((2, 2)),),
        A_delta=(A_d,), theta_box=((-1.0, 1.0),), theta_rate=((-0.5, 0.5),), delta_box=((-1.0, 1.0),),
    )


@pytest.fixture(scope="module")
def pftc_file(tmp_path_factory):
    tb = default_turbine()
    cfg = load_cfg("pftc")
    model = model_from_config(cfg, tb, load_surface(tb.aerodynamics))
    plant = small_passive_plant()
    # Clarabel, not the default ipm: this small plant's two-step design turns on the centred step-1 X.
    # ipm's centre (objective -0.5502383 against Clarabel's -0.5502363) leaves a fixed-X step that neither
    # solver finishes (ipm: no point feasible to half the margin; Clarabel: solver_error, rescaled:
    # infeasible_inaccurate), so there would be no file to verify; with Clarabel's the step is optimal.
    res = synthesize_pftc(plant, LyapunovStructure(), SynthesisSettings(name="clarabel"),
                          PassiveSettings(gamma_f=GAMMA_F), delta_nominal=1.0)
    assert res.has_solution, res.status
    f_lo, f_hi = model.ranges[1]
    result = dataclasses.replace(res.final_result, gamma=res.gamma_n, gamma_opt=res.gamma_n)
    attrs = {"gamma_f": res.gamma_f, "pftc_robust": False, "delta_nominal": f_hi, "delta_fault": f_lo,
             "pftc": json.dumps(res.summary(), default=str)}
    design = Design("pftc", "passive", dataclasses.replace(model, plant=plant), result, attrs)
    path = tmp_path_factory.mktemp("pftc") / "small_pftc.h5"
    write_controller(path, design, key=cache_key(cfg, tb), built_for=built_for(cfg, tb))
    return path, res


def _check(rep, name):
    (c,) = [c for c in rep["checks"] if c["check"] == name]
    return c


def test_verify_certifies_the_passive_file_with_gamma_of_delta(pftc_file):
    path, res = pftc_file
    rep = verify_file(path, n_grid=5, tightness=True)
    assert rep["passed"], [c for c in rep["checks"] if not c["passed"]]
    g = [r["gamma_at"] for r in rep["points"]]
    assert min(g) == pytest.approx(res.gamma_n) and max(g) == pytest.approx(GAMMA_F)  # gamma(Delta) between
    assert _check(rep, "lmi19a")["value"] < 0
    assert "t* < m" in _check(rep, "tightness")["limit"] and _check(rep, "tightness")["passed"]


def test_passive_lmi_check_rejects_gamma_lowered_by_one_percent(pftc_file, tmp_path):
    path, _ = pftc_file
    low = tmp_path / "low.h5"
    shutil.copy(path, low)
    with h5py.File(low, "r+") as f:  # gamma_n and gamma_f both lowered by 1 %
        f.attrs["gamma"] = 0.99 * float(f.attrs["gamma"])
        f.attrs["gamma_f"] = 0.99 * float(f.attrs["gamma_f"])
        f.attrs["content_sha256"] = store._digest(f)  # a deliberate edit: re-sign it
    rep = verify_file(low, n_grid=5, tightness=False)
    assert not _check(rep, "lmi19a")["passed"] and not rep["passed"]


def test_passive_delta_term_is_in_the_checked_19a(pftc_file, monkeypatch):
    """Without Y*(A^Delta)'*X in phi21 the same file no longer passes (19a): the term is really checked."""
    import wtftc.lpv.verify as V

    path, _ = pftc_file
    orig = V._lmi19a_numpy
    monkeypatch.setattr(V, "_lmi19a_numpy", lambda P, sol, th, thd, g, A_lin=None: orig(P, sol, th, thd, g, None))
    rep = verify_file(path, n_grid=5, tightness=False)
    assert not _check(rep, "lmi19a")["passed"]


def test_reduced_tightness_equals_the_full_relaxation(pftc_file):
    """The tightness re-solve with each relaxation matrix on its coefficient's support (the default)
    reaches the optimum of the full N x N relaxation (the reference, ``reduce=False``), and is smaller."""
    import wtftc.lpv.verify as V
    from wtftc.lpv.controller import load_controller

    path, res = pftc_file
    ctrl = load_controller(path)
    g = float(ctrl.attrs["gamma_opt"]) * (1 - 1e-3)
    t_red, b_red, st_red = V._tightness(ctrl, g, "clarabel", {})
    t_full, b_full, st_full = V._tightness(ctrl, g, "clarabel", {}, reduce=False)
    assert st_red.startswith("optimal") and st_full.startswith("optimal")
    assert t_red == pytest.approx(t_full, rel=1e-4, abs=1e-7)
    assert b_red == pytest.approx(b_full, rel=1e-4, abs=1e-7)  # the dual bounds on t* too


def test_relaxation_support_of_the_theta_squared_coefficient():
    """F_ii with X constant lives on the Y rows (and the z rows when C1 depends on theta)."""
    from wtftc.lpv.verify import lmi_19c, relaxation_support

    rng = np.random.default_rng(1)
    n, nw, nz = 3, 2, 2
    Yi = rng.standard_normal((n, n))
    Ai, B1i = rng.standard_normal((n, n)), rng.standard_normal((n, nw))
    F = lmi_19c(np.zeros((n, n)), Yi + Yi.T, Ai, B1i, np.zeros((nz, n)), nw, nz)
    assert relaxation_support(F).tolist() == [3, 4, 5]
    F = lmi_19c(np.zeros((n, n)), Yi + Yi.T, Ai, B1i, np.ones((nz, n)), nw, nz)
    assert relaxation_support(F).tolist() == [3, 4, 5, 8, 9]
    Xi = rng.standard_normal((n, n))
    F = lmi_19c(Xi + Xi.T, np.zeros((n, n)), Ai, B1i, np.ones((nz, n)), nw, nz)
    assert relaxation_support(F).tolist() == [0, 1, 2, 6, 7]


def test_tightness_fails_when_the_stored_gamma_opt_is_not_the_optimum(pftc_file, tmp_path):
    """A file claiming gamma_opt 5 % above what the LMIs reach: the re-solve finds margin there."""
    path, _ = pftc_file
    high = tmp_path / "high.h5"
    shutil.copy(path, high)
    with h5py.File(high, "r+") as f:
        f.attrs["gamma_opt"] = 1.05 * float(f.attrs["gamma_opt"])
        f.attrs["content_sha256"] = store._digest(f)  # a deliberate edit: re-sign it
    rep = verify_file(high, n_grid=2, tightness=True)
    c = _check(rep, "tightness")
    assert not c["passed"] and c["value"] > float(rep["tolerances"]["margin"]) and not rep["passed"]


def test_cached_simulate_path_does_not_import_cvxpy(pftc_file, tmp_path):
    """A re-run of a stored study, and building an LPV controller from a stored file, import no SDP code
    (nor scipy.optimize: the PI tuning and the torque law's optimal gain are stored, issue 17), and
    dispatch no compiled (numba) function.

    The small PFTC file doubles as a stored controller: copied into the cache of a fresh
    results root under its key, ``pftc`` is a cache hit there (no synthesis). The study itself
    (the reference PI, 2 s) is run once, then re-run: every case is stored, the PI's tuning too.
    """
    path, _ = pftc_file
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}  # this checkout's wtftc
    with h5py.File(path, "r") as f:
        key = str(f.attrs["cache_key"])
    cache = tmp_path / "results" / "controllers" / "cache"
    cache.mkdir(parents=True)
    shutil.copy(path, cache / f"{key}.h5")
    (tmp_path / "mini.yaml").write_text(
        "name: mini\nturbine: sloth2010\ncontrollers: [reference]\nscenarios: [nominal7]\nseeds: 1\n"
        "root_seed: 2010\nduration: 2.0\nnormalize: {controller: reference, scenario: nominal7}\n"
        "secondary_normalize: null\ndecimation: 10\noutput_dir: results/mini\n")
    first = subprocess.run([sys.executable, "-m", "wtftc.cli", "simulate", "--study", "mini.yaml", "-j", "1"],
                           capture_output=True, text=True, cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr[-2000:]
    code = (
        "import sys\nfrom pathlib import Path\nfrom wtftc import cli\n"
        "try:\n    cli.app(['simulate', '--study', 'mini.yaml', '-j', '1'], standalone_mode=False)\n"
        "except SystemExit as e:\n    assert not e.code, e.code\n"
        "from wtftc.config import default_turbine, load_controller, load_scenario\n"
        "from wtftc.sim.factory import build_controller\n"
        "spec = build_controller(load_controller('pftc'), default_turbine(), load_scenario('nominal7'), root=Path('.'))\n"
        "assert spec.name == 'pftc'\n"
        "print('SDP:', sorted(m for m in ('cvxpy', 'clarabel', 'wtftc.lpv.synthesis', 'wtftc.lpv.design',"
        " 'scipy.optimize') if m in sys.modules))\n"
        "import gc\nfrom numba.core.registry import CPUDispatcher\n"
        "print('JIT:', sorted(o.py_func.__qualname__ for o in gc.get_objects()"
        " if isinstance(o, CPUDispatcher) and o.signatures))\n"
    )
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "1 already done" in again.stderr + again.stdout, again.stderr[-2000:]
    assert "SDP: []" in again.stdout, again.stdout
    # nor any compiled code (numba's first dispatch in a process costs ~0.3 s): the PI's starting pitch
    # is stored (pi.start_pitch) and the LPV work area's length comes from scratch_len's Python body
    assert "JIT: []" in again.stdout, again.stdout


def test_checksum_memo_still_catches_a_file_changed_after_a_check(pftc_file, tmp_path):
    """check_file recomputes the digest once per file state: an edit after a passed check is still caught."""
    from wtftc.lpv.store import CacheError, check_file

    path, _ = pftc_file
    f2 = tmp_path / "edited.h5"
    shutil.copy(path, f2)
    check_file(f2)
    check_file(f2)  # the memo
    with h5py.File(f2, "r+") as f:  # an edit that is not re-signed
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) and o.dtype.kind == "f"
                     and o.size else None)
        f[names[0]][...] = f[names[0]][()] + 1.0
    with pytest.raises(CacheError, match="checksum"):
        check_file(f2)


def test_the_dual_bound_bounds_the_optimum_from_above():
    """solve_with_dual_bound: Clarabel's dual objective in the problem's terms, the objective's constant
    included; max t s.t. diag(1 - t, 2 - t) >= 0 has t* = 1, so max t + 3 has 4."""
    import cvxpy as cp

    from wtftc.lpv.verify import solve_with_dual_bound

    for const in (0.0, 3.0):
        t = cp.Variable()
        prob = cp.Problem(cp.Maximize(t + const), [cp.bmat([[1 - t, 0], [0, 2 - t]]) >> 0])
        bound = solve_with_dual_bound(prob, "clarabel", {})
        assert prob.status == "optimal"
        assert bound == pytest.approx(1.0 + const, abs=1e-6)
        assert bound >= prob.value - 1e-8  # at or above the primal value (weak duality)
    t = cp.Variable()
    prob = cp.Problem(cp.Maximize(t), [cp.bmat([[1 - t, 0], [0, 2 - t]]) >> 0])
    assert np.isnan(solve_with_dual_bound(prob, "cvxopt", {}))  # no bound from that solver


def test_tightness_checks_the_dual_bound_not_the_primal_t(pftc_file, monkeypatch):
    """A re-solve that stopped at a primal t below m but whose dual bound is above m proves nothing:
    the check fails, on the bound."""
    import wtftc.lpv.verify as V

    path, _ = pftc_file
    monkeypatch.setattr(V, "_tightness", lambda *a, **k: V.TightnessSolve(-1.0, 0.5, "optimal_inaccurate"))
    c = _check(verify_file(path, n_grid=2, tightness=True), "tightness")
    assert not c["passed"] and c["value"] == 0.5 and "dual bound" in c["detail"]
    monkeypatch.setattr(V, "_tightness", lambda *a, **k: V.TightnessSolve(-1.0, -0.5, "optimal"))
    c = _check(verify_file(path, n_grid=2, tightness=True), "tightness")
    assert c["passed"] and c["value"] == -0.5
