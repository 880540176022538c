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
import shutil
import warnings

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
    res = synthesize_pftc(plant, LyapunovStructure(), SynthesisSettings(), PassiveSettings(gamma_f=GAMMA_F),
                          delta_nominal=1.0)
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
