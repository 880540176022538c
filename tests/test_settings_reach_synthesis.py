"""No LPV key is validated and then dropped (issue 11, "one source of truth for settings").

For every documented key of an LPV controller config (walked from the schema,
:func:`wtftc.config.schema_rows`, which also generates ``docs/config.md``), the
key is changed to another valid value and the test checks that

- synthesis keys change the synthesis: every SDP that ``design_controller``
  would hand to the solver (a structural hash of each cvxpy problem: its
  expression trees, variables and constants, plus the solver name and
  options) or the controller file written from the design (model, scaling,
  trajectory); and the cache key changes with them;
- ``runtime.*`` keys change the packed run-time controller that the kernel
  receives (``build_lpv_controller``: parameter vector, initial state, info).

Nothing is solved: a stand-in for ``solve_problem`` records each problem and
fills its variables with fixed numbers (status ``optimal``), so the real
code paths of the AFTC and of the PFTC procedure run to the end in seconds.

Keys that legitimately change nothing are listed in ``EXEMPT`` (every config)
or ``NOT_APPLICABLE`` (one kind of controller), each with its reason; keys
that act only when another key enables them are walked with that key set
(``ENABLED_BY``).
"""

from __future__ import annotations

import hashlib
import json
import types
import typing
import zlib
from functools import cache
from pathlib import Path

import cvxpy as cp
import h5py
import numpy as np
import pytest
import scipy.sparse as sp
from _simhelp import RESULTS_ROOT

from wtftc import cache as wcache
from wtftc.config import (
    LPVControllerConfig,
    _controller_checks,
    load_controller,
    load_scenario,
    load_turbine,
    schema_rows,
)
from wtftc.lpv import pftc as lpv_pftc
from wtftc.lpv import synthesis as lpv_synthesis
from wtftc.lpv.design import SynthesisFailed, design_controller
from wtftc.lpv.store import write_controller
from wtftc.turbine.aero import load_surface

TURBINE = load_turbine("sloth2010")
SURFACE = load_surface(TURBINE.aerodynamics)
KEYS = [row[0] for row in schema_rows(LPVControllerConfig)]

#: keys that change neither the problem nor the run-time controller, for any LPV config
EXEMPT = {
    "name": "a label; it names the cache file, not the problem",
    "type": "the discriminator of the controller union; 'lpv' is its only value",
    "synthesis_of": "no synthesis of its own: the named controller's (tests/test_diagnosis_runtime.py)",
}

#: keys that one kind of controller does not use (documented in docs/config.md and docs/pftc.md)
NOT_APPLICABLE = {
    "active": {
        "passive.": "the PFTC procedure only (configs/controllers/aftc.yaml: 'used by the PFTC only')",
    },
    "passive": {
        "runtime.fault_source": "no fault information reaches the PFTC (the factory sets fault_source to fault_free)",
        "runtime.fault_estimator.": "the PFTC packs no fault estimator",
        "scheduling.fault_rate": "must be [0, 0] for the PFTC (a validation error otherwise)",
    },
}

#: key -> settings that make it act (applied to the base and the changed config alike)
ENABLED_BY = {
    "solver.conditioning_slack": {"solver.conditioning_resolve": True},
    "solver.conditioning_norm_bound": {"solver.conditioning_resolve": True},
    "solver.conditioning_trace_weight": {"solver.conditioning_resolve": True},
    "solver.pole_centre_rad_s": {"solver.pole_radius_rad_s": 150.0},
    "passive.centre": {"passive.step1": "necessary"},
    "passive.centre_slack": {"passive.step1": "necessary", "passive.centre": True},
    "passive.centre_bound": {"passive.step1": "necessary", "passive.centre": True},
    "passive.refine_tol": {"passive.method": "alternating", "passive.refine_iterations": 2,
                        "passive.sequential_start": "reliable"},
    "passive.refine_iterations": {"passive.method": "alternating", "passive.refine_iterations": 2,
                        "passive.sequential_start": "reliable"},
    "passive.method": {"passive.method": "alternating", "passive.refine_iterations": 2,
                        "passive.sequential_start": "reliable"},
    "passive.sequential_start": {"passive.method": "sequential", "passive.refine_iterations": 2},
    "runtime.fault_estimator.random_walk": {"runtime.fault_estimator.method": "ekf"},
    "runtime.fault_estimator.ekf_initial_std": {"runtime.fault_estimator.method": "ekf"},
}

#: changed values where the generic rule (below) has nothing to go on
VALUES = {
    "weights.omega_3p": 6.0,  # None means 3*omega_r,nom = 5.1 rad/s; the unit-slip check wants 2..20 rad/s
    "runtime.fault_estimator.measurement_std_deg": 0.3,  # None means the turbine's pitch_std_deg, 0.2 deg
    "solver.pole_radius_rad_s": 120.0,  # shipped 150 rad/s (None would switch the pole region off)
    "passive.method": "sequential",  # from the enabling alternating (two_step would need 0 iterations)
    "passive.start_gap_tol": 1e-2,  # shipped 1e-3 in pftc (None: the solver's 1e-6)
}


# --------------------------------------------------------------------------- changing one key


def _field(key: str):
    model: type = LPVControllerConfig
    *path, last = key.split(".")
    for part in path:
        model = model.model_fields[part].annotation
    return model.model_fields[last]


def _bounds_ok(value, info) -> bool:
    for m in info.metadata:
        for attr, ok in (("gt", lambda b: value > b), ("ge", lambda b: value >= b),
                         ("lt", lambda b: value < b), ("le", lambda b: value <= b)):
            b = getattr(m, attr, None)
            if b is not None and not ok(b):
                return False
    return True


def changed_value(key: str, value):
    """Another valid value of ``key``, from its type and bounds."""
    if key in VALUES:
        return VALUES[key]
    info = _field(key)
    ann = info.annotation
    args = typing.get_args(ann)
    if typing.get_origin(ann) is typing.Literal:
        return next(a for a in args if a != value)
    if ann is bool:
        return not value
    if ann is int:
        return value + 1 if _bounds_ok(value + 1, info) else value - 1
    if ann is float:
        for new in (value * 3.0, value / 3.0, value + 1.0):
            if new != value and _bounds_ok(new, info):
                return new
    if isinstance(value, tuple) and len(value) == 2:
        lo, hi = value
        d = 0.1 * max(hi - lo, 1.0)
        return (lo - d, hi + d)
    if isinstance(value, dict):
        return {**value, "max_iter": 321}
    if typing.get_origin(ann) in (typing.Union, types.UnionType) and value is None:
        raise AssertionError(f"{key}: add a changed value for this optional key to VALUES")
    raise AssertionError(f"{key}: no rule to change a {ann} (got {value!r}); extend changed_value")


def _set(data: dict, key: str, value) -> dict:
    data = json.loads(json.dumps(data))
    node = data
    *path, last = key.split(".")
    for part in path:
        node = node[part]
    node[last] = list(value) if isinstance(value, tuple) else value
    return data


def _get(cfg, key: str):
    node = cfg
    for part in key.split("."):
        node = getattr(node, part)
    return node


def with_settings(cfg: LPVControllerConfig, updates: dict) -> LPVControllerConfig:
    data = cfg.model_dump(mode="json")
    for k, v in updates.items():
        data = _set(data, k, v)
    out = LPVControllerConfig.model_validate(data)
    problems = _controller_checks(out, {}, (), "<walk>")
    assert not problems, problems
    return out


# --------------------------------------------------------------------------- fingerprints


def _expr_digest(e, h) -> None:
    h.update(type(e).__name__.encode())
    h.update(repr(getattr(e, "shape", ())).encode())
    if isinstance(e, cp.Variable):
        h.update(e.name().encode())
        return
    if isinstance(e, (cp.Constant, cp.Parameter)):
        v = e.value
        v = v.toarray() if sp.issparse(v) else np.asarray(v, dtype=float)
        h.update(np.ascontiguousarray(v).tobytes())
        return
    if hasattr(e, "get_data"):
        h.update(repr(e.get_data()).encode())
    for a in e.args:
        _expr_digest(a, h)


def problem_digest(prob: cp.Problem) -> str:
    """Structural hash of a cvxpy problem: objective, every constraint, variables and constants."""
    h = hashlib.sha256()
    _expr_digest(prob.objective, h)
    for c in prob.constraints:
        h.update(type(c).__name__.encode())
        for a in c.args:
            _expr_digest(a, h)
    return h.hexdigest()


def _fake_value(v: cp.Variable, k: int):
    """Fixed numbers for a variable after 'solve' number k (deterministic, by name)."""
    name = v.name()
    if name == "gamma":
        return 0.5 * (1.0 - 0.002 * k)  # a 0.2 % improvement per solve (passive.refine_tol)
    if name in ("t", "rho"):
        return 0.1 if name == "t" else 10.0
    if v.attributes.get("symmetric"):
        n = v.shape[0]
        scale = {"X0": 2.0, "Y0": 1.0}.get(name, 0.1)
        return scale * np.eye(n)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    return 0.1 * rng.standard_normal(v.shape)


class FakeSolver:
    """Stands in for ``solve_problem``: records each problem, fills its variables, reports optimal."""

    def __init__(self):
        self.log: list[str] = []

    def __call__(self, built, settings):
        solver, opts = lpv_synthesis._solver_args(settings)
        name = solver if isinstance(solver, str) else solver.name()  # ipm: a cvxpy solver instance
        self.log.append(problem_digest(built.problem) + name + json.dumps(opts, sort_keys=True, default=str))
        for v in built.problem.variables():
            v.value = _fake_value(v, len(self.log))
        n = int(sum(v.size for v in built.problem.variables()))
        return lpv_synthesis.SolveInfo("optimal", settings.name, 1, 0.0, 0.0, 0.0, n)


def dry_design(cfg: LPVControllerConfig, path):
    """Run ``design_controller`` with the stand-in solver; (problem log, file digest or failure)."""
    fake = FakeSolver()
    mp = pytest.MonkeyPatch()
    mp.setattr(lpv_synthesis, "solve_problem", fake)
    mp.setattr(lpv_pftc, "solve_problem", fake)
    try:
        design = design_controller(cfg, TURBINE, SURFACE)
    except SynthesisFailed as exc:
        return fake.log, f"failed: {exc}"
    finally:
        mp.undo()
    write_controller(path, design, key="walk")
    with h5py.File(path, "r") as f:
        return fake.log, str(f.attrs["content_sha256"])


def runtime_digest(cfg: LPVControllerConfig, h5) -> str:
    """Digest of the kernel-ready controller spec built from the (dry-run) file ``h5``."""
    from collections import OrderedDict

    import wtftc.sim.factory as factory
    from wtftc.sim.factory import build_controller

    mp = pytest.MonkeyPatch()
    mp.setattr(wcache, "ensure_controller", lambda *a, **k: types.SimpleNamespace(path=h5, entry=h5))
    # the controllers read in this process (factory._LOADED, keyed on the synthesis config) would serve
    # another dry-run file of the same synthesis: this build reads h5
    mp.setattr(factory, "_LOADED", OrderedDict())
    try:
        spec = build_controller(cfg, TURBINE, load_scenario("nominal7"), root=RESULTS_ROOT)
    finally:
        mp.undo()
    h = hashlib.sha256(np.ascontiguousarray(spec.params).tobytes())
    h.update(np.ascontiguousarray(spec.state0).tobytes())
    h.update(json.dumps(spec.info, sort_keys=True, default=str).encode())
    return h.hexdigest()


@cache
def _base(name: str, updates: str, tmp: str):
    cfg = with_settings(load_controller(name), json.loads(updates))
    path = Path(tmp) / f"base-{hashlib.sha1((name + updates).encode()).hexdigest()[:8]}.h5"
    log, file_digest = dry_design(cfg, path)
    return cfg, log, file_digest, path


@cache
def _base_runtime(name: str, updates: str, tmp: str) -> str:
    cfg, _, _, path = _base(name, updates, tmp)
    return runtime_digest(cfg, path)


# --------------------------------------------------------------------------- the walk


def _cases():
    out = []
    for name in ("aftc", "pftc"):
        kind = load_controller(name).fault_tolerance
        for key in KEYS:
            if key in EXEMPT or any(key.startswith(p) for p in NOT_APPLICABLE[kind]):
                continue
            out.append(pytest.param(name, key, id=f"{name}:{key}"))
    return out


def test_every_exemption_names_a_documented_key():
    for key in list(EXEMPT) + list(ENABLED_BY) + list(VALUES) + [k for d in ENABLED_BY.values() for k in d]:
        assert key in KEYS, key
    for prefixes in NOT_APPLICABLE.values():
        for p in prefixes:
            assert any(k.startswith(p) for k in KEYS), p


@pytest.mark.parametrize(("name", "key"), _cases())
def test_changing_the_key_changes_the_problem_or_the_runtime_controller(name, key, tmp_path_factory):
    tmp = str(tmp_path_factory.getbasetemp())
    updates = json.dumps(ENABLED_BY.get(key, {}), sort_keys=True)
    base, log0, file0, h5_0 = _base(name, updates, tmp)
    old = _get(base, key)
    cfg = with_settings(base, {key: changed_value(key, old)})
    assert _get(cfg, key) != old
    if key.startswith("runtime."):
        assert runtime_digest(cfg, h5_0) != _base_runtime(name, updates, tmp), (
            f"{name}: {key} changed from {old!r} but the run-time controller did not")
        return
    log1, file1 = dry_design(cfg, tmp_path_factory.mktemp("walk") / "c.h5")
    assert (log1, file1) != (log0, file0), (
        f"{name}: {key} changed from {old!r} but neither the SDPs nor the controller file did: "
        "a validated key that never reaches the synthesis")
    assert wcache.cache_key(cfg, TURBINE) != wcache.cache_key(base, TURBINE), f"{key} is not in the cache key"


def test_the_dry_run_sees_every_solve_of_the_shipped_designs(tmp_path):
    """The stand-in solver records every SDP of the AFTC and of the PFTC procedure, each a different one."""
    aftc, pftc = load_controller("aftc"), load_controller("pftc")
    log_a, _ = dry_design(aftc, tmp_path / "a.h5")
    log_p, _ = dry_design(pftc, tmp_path / "p.h5")
    assert len(log_a) == 1 + int(aftc.solver.conditioning_resolve)  # gamma-optimal solve (+ re-solve)
    p = pftc.passive
    n_step1 = 2 + int(p.step1 == "relaxation") + int(p.step1 == "necessary" and p.centre)  # (20), (21), ...
    n_cond = 2 * int(pftc.solver.conditioning_resolve)  # the re-solve with Y fixed, then with X fixed
    assert n_step1 + 1 + n_cond <= len(log_p) <= n_step1 + 1 + p.refine_iterations + n_cond  # step 2, refinements
    assert len(set(log_p)) == len(log_p)


def test_cache_key_follows_the_contents_of_a_cp_file(tmp_path):
    """A turbine's cp_model path is hashed by content: an edited Cp file is another controller."""
    cp_file = tmp_path / "Cp_Ct_Cq.txt"
    cp_file.write_text("table 1\n")
    tb = TURBINE.model_copy(update={"aerodynamics": TURBINE.aerodynamics.model_copy(update={"cp_model": str(cp_file)})})
    cfg = load_controller("aftc")
    k1 = wcache.cache_key(cfg, tb)
    assert wcache.cache_key(cfg, tb) == k1
    cp_file.write_text("table 2\n")
    assert wcache.cache_key(cfg, tb) != k1
