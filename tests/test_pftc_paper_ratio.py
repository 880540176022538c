"""The shipped PFTC is designed at the paper's specification (issue 12).

Paper: gamma_AFTC = 0.556 and the PFTC's faulty-end bound gamma_f = 1, a ratio
of 1.8. The shipped ``pftc`` must be certified with gamma_f <= 1.8 times the
shipped AFTC's certified gamma, with gamma_n <= gamma_f, by the sequential
method; ``pftc_gf3`` keeps the design shipped before (gamma_f = 3, two-step).
Both controllers come from the cache (synthesised and verified on first use).
"""

from __future__ import annotations

import json

import h5py
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.cache import ensure_controller
from wtftc.config import default_turbine, load_controller
from wtftc.lpv.verify import verify_file

PAPER_RATIO = 1.0 / 0.556  # paper Sec. IV: gamma_f = 1, gamma_AFTC = 0.556


@pytest.fixture(scope="module")
def shipped():
    tb = default_turbine()
    out = {}
    for name in ("aftc", "pftc"):
        res = ensure_controller(load_controller(name), tb, root=RESULTS_ROOT, verify_fn=lambda p: verify_file(p))
        with h5py.File(res.path, "r") as f:
            out[name] = {k: f.attrs[k] for k in f.attrs}
    return out


def test_the_default_pftc_is_at_the_paper_ratio(shipped):
    g_aftc = float(shipped["aftc"]["gamma"])
    p = shipped["pftc"]
    gamma_f, gamma_n = float(p["gamma_f"]), float(p["gamma"])
    assert gamma_f <= PAPER_RATIO * g_aftc * (1 + 1e-9), (gamma_f, g_aftc, gamma_f / g_aftc)
    assert gamma_n <= gamma_f, (gamma_n, gamma_f)
    record = json.loads(p["pftc"])
    assert record["method"] == "sequential" and record["status"] == "optimal", record["status"]
    seq = [s for s in record["steps"] if s["kind"].startswith("sequential") and s["status"] == "optimal"]
    assert seq, [s["kind"] for s in record["steps"]]


def test_the_shipped_pftc_lies_between_its_bounds(shipped):
    """The shipped pftc on the turbine model: gamma_n above the step-1 lower bound (the larger optimum of
    (20)/(21)), below gamma_f, and the file's gamma_f is the config's (the faulty-end bound gamma(Delta_f)).

    This read a fresh ``synthesize_pftc`` of the same config in tests/test_pftc.py before; it is the
    cached design itself (the same call, through ``design_pftc``), so the suite solves it once."""
    p = shipped["pftc"]
    record = json.loads(p["pftc"])
    gamma_f = load_controller("pftc").passive.gamma_f
    assert float(p["gamma_f"]) == gamma_f == record["gamma_f"]
    assert 0.0 < record["gamma_lower"] <= record["gamma_n"] < gamma_f, record
    assert record["gamma_lower"] == max(record["gamma_lower_X"], record["gamma_lower_Y"])
    # the certified gamma_n is the file's gamma (after the conditioning back-off), not the tight optimum
    assert float(p["gamma"]) == pytest.approx(record["gamma_n"], rel=1e-12)


def test_the_old_pftc_is_kept_as_a_named_variant():
    old, new = load_controller("pftc_gf3"), load_controller("pftc")
    assert old.passive.gamma_f == 3.0 and old.passive.method == "two_step"
    # the same spec otherwise: weights, scheduling, Lyapunov structure, solver, scaling
    for block in ("weights", "scheduling", "model", "lyapunov", "solver", "scaling"):
        assert getattr(old, block) == getattr(new, block), block
