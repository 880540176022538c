"""AFTC synthesis wall time (target <= 5 s), compile vs solve, problem size; verification time.

Builds the model from ``configs/controllers/aftc.yaml`` and solves Theorem 2
once with the configured solver (no conditioning re-solve, no verification),
and once with the second solver (CVXOPT) side by side, so the ratio is
measured in one run.

``verify_rows`` (issue 17): ``wtftc verify`` of the stored AFTC file
(``results/controllers/aftc.h5``, 15 x 15 grid, tightness included), today's
code beside the code before issue 17's verify work (commit 4c435fc), kept as
references and measured in the same run: the tightness re-solve with full
N x N relaxation matrices (``reduce=False``) and the H-infinity bisection from
scratch (``bench/_verify_reference.py``). One more row times the batched
``sweep_peak`` against the frequency-by-frequency loop it replaced (the
issue's 5.2 s) on the same 225 closed loops.

``floor_rows`` (issue 17): Clarabel's time per iteration on the AFTC's gamma
solve, and on the same problem with the pole disk, against the dense linear
algebra one interior-point iteration of that formulation needs
(:func:`schur_floor_flops` at numpy's matrix-product rate measured in the same
run, :func:`gemm_rate`): the bound on what another solver of the same problem
could reach.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path


def _one(cfg, tb, surf, solver):
    """The gamma solve as the shipped config runs it (without the pole disk when pole_region_solves is final)."""
    from wtftc.lpv.design import model_from_config
    from wtftc.lpv.synthesis import build_problem, disk_in_every_solve, solve_problem

    t0 = time.perf_counter()
    model = model_from_config(cfg, tb, surf)
    t_model = time.perf_counter() - t0
    st = cfg.solver.model_copy(update={"name": solver, "conditioning_resolve": False})
    t0 = time.perf_counter()
    built = build_problem(model.plant, cfg.lyapunov, st, pole_region=disk_in_every_solve(cfg.solver))
    t_build = time.perf_counter() - t0
    info = solve_problem(built, st)
    return t_model, t_build, info, built


def run() -> list[dict]:
    from wtftc.config import default_turbine, load_controller
    from wtftc.turbine.aero import load_surface

    cfg = load_controller("aftc")
    tb = default_turbine()
    surf = load_surface(tb.aerodynamics)
    rows = []
    base = None
    clarabel_solve = None  # the gamma solve of the row below, when it ran Clarabel (floor_rows reuses it)
    for solver in [cfg.solver.name] + [x for x in ("clarabel", "cvxopt") if x != cfg.solver.name]:
        t_model, t_build, info, built = _one(cfg, tb, surf, solver)
        if solver == "clarabel":
            clarabel_solve = (built, info)
        total = t_model + t_build + info.wall_time
        base = base or total
        sizes = sorted(set(built.lmi_sizes))
        rows.append({
            "what": f"AFTC gamma solve ({solver})", "n": 1, "median_s": total, "ratio": total / base,
            "note": (f"status {info.status}; model {t_model:.2f} s, build {t_build:.2f} s, cvxpy compile "
                     f"{info.compile_time:.2f} s, solver {info.solve_time:.2f} s, iters {info.iterations}; "
                     f"{info.n_scalar_variables} scalar vars; {built.n_lmi} LMIs of sizes {sizes}; "
                     f"disk {'in' if built.pole_region else 'not in'} this solve; target <= 5 s (issue 17)"),
        })
    return (rows + floor_rows(cfg, tb, surf, clarabel_solve) + aftc_rows(cfg, tb, surf) + synthesize_rows(cfg, tb)
            + pftc_rows() + verify_rows())


def synthesize_rows(cfg, tb) -> list[dict]:
    """``wtftc synthesize --controller aftc --force`` as the CLI runs it (model, both solves, the HDF5 file and
    ``verify_file`` with its tightness re-solve; :func:`wtftc.cache.ensure_controller` into a temporary root),
    with the shipped solver and with Clarabel (the default before, the reference) in the same run."""
    import tempfile

    from wtftc.cache import ensure_controller
    from wtftc.lpv.verify import verify_file

    rows, times = [], {}
    for solver in (cfg.solver.name, "clarabel"):
        c = cfg.model_copy(update={"solver": cfg.solver.model_copy(update={"name": solver})})
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            res = ensure_controller(c, tb, root=Path(tmp), force=True, verify_fn=verify_file)
            times[solver] = time.perf_counter() - t0
        rows.append({
            "what": f"synthesize aftc --force, verify included ({solver})", "n": 1, "median_s": times[solver],
            "ratio": times[solver] / times[cfg.solver.name],
            "note": (f"built {res.built}, verify all_passed {res.verification['all_passed']}; "
                     + (f"target <= 12 s (issue 17): {'met' if times[solver] <= 12.0 else 'NOT met'}"
                        if solver == cfg.solver.name else "reference: Clarabel (the default before), same run")),
        })
    return rows


def schur_floor_flops(problem) -> tuple[int, list[tuple[int, int]], float]:
    """(variables m, [(LMI size n_j, variables it touches m_j)], flops) of one interior-point iteration's
    Schur complement for ``problem`` as Clarabel receives it (cvxpy's problem data).

    Forming the Schur complement of a PSD block, tr(A_k W A_l W) for every pair of the m_j variables it
    touches, costs about 2*(m_j*n_j^3 + m_j^2*n_j^2) flops (the products W*A_k*W, then the traces), and
    factorising it m^3/3: the dense linear algebra no primal-dual method on this formulation avoids.
    """
    import cvxpy as cp
    import numpy as np

    data, _, _ = problem.get_problem_data(cp.CLARABEL)
    A = data["A"].tocsr()
    dims = data["dims"]
    row = dims.zero + dims.nonneg + sum(dims.soc)  # cvxpy's cone order: zero, nonneg, soc, psd, exp, pow
    blocks, flops = [], 0.0
    for nj in dims.psd:
        d = nj * (nj + 1) // 2
        mj = int(np.unique(A[row:row + d].indices).size)
        row += d
        blocks.append((int(nj), mj))
        flops += 2.0 * (mj * nj**3 + mj**2 * nj**2)
    m = A.shape[1]
    return m, blocks, flops + m**3 / 3.0


def gemm_rate(n: int = 2000, reps: int = 3) -> float:
    """numpy's dense matrix-product rate on this machine now [flop/s] (best of ``reps``)."""
    import numpy as np

    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)), rng.random((n, n))
    a @ b
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best


def floor_rows(cfg, tb, surf, gamma_solve=None) -> list[dict]:
    """Clarabel's time per iteration against the dense floor of one iteration (:func:`schur_floor_flops`
    at :func:`gemm_rate`), for the AFTC's gamma solve and for the same problem with the pole disk (the
    conditioning re-solve's LMIs): how far a faster solver on this formulation could go (issue 17).

    ``gamma_solve``: (BuiltProblem, SolveInfo) of a Clarabel solve already made (:func:`run`'s first
    row); it stands for the problem of the same ``pole_region`` instead of solving it again."""
    from collections import Counter

    from wtftc.lpv.design import model_from_config
    from wtftc.lpv.synthesis import build_problem, solve_problem

    model = model_from_config(cfg, tb, surf)
    st = cfg.solver.model_copy(update={"name": "clarabel", "conditioning_resolve": False})
    rows = []
    for disk in (False, True):
        if gamma_solve is not None and gamma_solve[0].pole_region == disk:
            built, info = gamma_solve
        else:
            built = build_problem(model.plant, cfg.lyapunov, st, pole_region=disk)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                info = solve_problem(built, st)
        m, blocks, flops = schur_floor_flops(built.problem)
        rate = gemm_rate()
        per_iter = info.solve_time / max(info.iterations, 1)
        floor = flops / rate
        sizes = ", ".join(f"{c} x {n}x{n} ({mj} vars)" for (n, mj), c in sorted(Counter(blocks).items(), reverse=True))
        rows.append({
            "what": f"AFTC gamma solve{' with the pole disk' if disk else ''}: Clarabel per iteration vs the floor",
            "n": 1, "median_s": per_iter, "ratio": per_iter / floor,
            "note": (f"status {info.status}, {info.iterations} iterations, solver {info.solve_time:.2f} s; floor "
                     f"{floor:.3f} s per iteration ({flops:.3g} flop at numpy's {rate / 1e9:.0f} GFLOP/s), "
                     f"x {info.iterations} = {floor * info.iterations:.2f} s; {m} variables; PSD blocks {sizes}; "
                     "ratio = Clarabel / floor"),
        })
    return rows


def aftc_rows(cfg, tb, surf) -> list[dict]:
    """The AFTC synthesis as ``wtftc synthesize`` runs it (gamma solve and conditioning re-solve, no verify),
    beside the release before's procedure (``solver.pole_region_solves: all``: the disk in both solves)."""
    from wtftc.lpv.design import design_controller

    def timed(c):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = design_controller(c, tb, surf)
        return time.perf_counter() - t0, d.result

    t_new, r_new = timed(cfg)
    ref = cfg.model_copy(update={"solver": cfg.solver.model_copy(update={"pole_region_solves": "all"})})
    t_ref, r_ref = timed(ref)
    return [{
        "what": "AFTC synthesis, both solves (as wtftc synthesize)", "n": 1, "median_s": t_new, "ratio": t_ref / t_new,
        "note": (f"gamma {r_new.gamma:.6g} (gamma_opt {r_new.gamma_opt:.6g}), status {r_new.status}; "
                 f"the disk in both solves (reference, same run): {t_ref:.1f} s, gamma {r_ref.gamma:.6g} "
                 f"(gamma_opt {r_ref.gamma_opt:.6g})"),
    }]


AFTC_FILE = Path(__file__).resolve().parent.parent / "results" / "controllers" / "aftc.h5"


def _verify_split(path: Path, *, reference: bool) -> dict:
    """Wall times [s] of the grid checks and the tightness re-solve (today's code or the references)."""
    import functools
    import json

    import wtftc.lpv.verify as V
    from bench._verify_reference import hinf_norm_from_scratch
    from wtftc.lpv.controller import load_controller

    saved = V.hinf_norm
    if reference:
        V.hinf_norm = hinf_norm_from_scratch
    try:
        t0 = time.perf_counter()
        rep = V.verify_file(path, tightness=False)
        t_grid = time.perf_counter() - t0
    finally:
        V.hinf_norm = saved
    ctrl = load_controller(path)
    g_t = float(ctrl.attrs.get("gamma_opt", ctrl.gamma)) * (1 - 1e-3)
    fn = functools.partial(V._tightness, reduce=not reference)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ts = fn(ctrl, g_t, str(ctrl.attrs["solver"]), json.loads(ctrl.attrs.get("solver_options", "{}")))
    t_tight = time.perf_counter() - t0
    return {"grid": t_grid, "tightness": t_tight, "total": t_grid + t_tight, "tstar": ts.t, "bound": ts.bound,
            "status": ts.status,
            "passed": rep["passed"], "hinf": max(r["hinf"] for r in rep["points"])}


def verify_rows(path: Path = AFTC_FILE) -> list[dict]:
    """Rows: verify today vs the kept references, same file, same run (ratio = reference/today)."""
    if not path.exists():
        return [{"what": "verify aftc.h5", "n": "", "median_s": "", "ratio": "",
                 "note": f"skipped: {path} missing (wtftc synthesize --controller aftc)"}]
    ref = _verify_split(path, reference=True)
    new = _verify_split(path, reference=False)
    rows = []
    for part in ("grid", "tightness", "total"):
        rows.append({
            "what": f"verify aftc {part}" + (" (15 x 15 grid + tightness)" if part == "total" else ""),
            "n": 1, "median_s": new[part], "ratio": ref[part] / new[part],
            "note": f"reference {ref[part]:.2f} s" + (
                f"; t {new['tstar']:.3g}, dual bound {new['bound']:.3g} ({new['status']}) vs full relaxation "
                f"{ref['tstar']:.3g}, {ref['bound']:.3g} ({ref['status']})"
                if part == "tightness" else
                f"; max hinf {new['hinf']:.7g} vs {ref['hinf']:.7g}, passed {new['passed']}/{ref['passed']}"
                if part == "grid" else "; reference: previous hinf_norm and full N x N relaxations"),
        })
    return rows + [_sweep_row(path)]


def _sweep_row(path: Path) -> dict:
    """Batched sweep_peak vs the frequency-by-frequency loop on the 225 frozen closed loops of the file."""
    import itertools

    import numpy as np

    from bench._verify_reference import sweep_peak_loop
    from wtftc.lpv.controller import load_controller
    from wtftc.lpv.verify import closed_loop, sweep_peak

    ctrl = load_controller(path)
    axes = [np.linspace(q.range[0], q.range[1], 15) for q in ctrl.parameters]
    loops = []
    for pt in itertools.product(*axes):
        p = {q.name: float(x) for q, x in zip(ctrl.parameters, pt, strict=True)}
        loops.append(closed_loop(ctrl.generalized_plant(p), ctrl.controller(p)))
    t0 = time.perf_counter()
    ref = [sweep_peak_loop(*cl) for cl in loops]
    t_ref = time.perf_counter() - t0
    t0 = time.perf_counter()
    new = [sweep_peak(*cl) for cl in loops]
    t_new = time.perf_counter() - t0
    diff = max(abs(a - b) / b for a, b in zip(new, ref, strict=True))
    return {"what": f"verify sweep_peak, {len(loops)} closed loops x 2000 frequencies", "n": 1, "median_s": t_new,
            "ratio": t_ref / t_new, "note": f"loop reference {t_ref:.2f} s; max relative difference {diff:.1e}"}


def _pftc_design(name: str, solver_update: dict | None = None, **passive_update):
    from wtftc.config import load_controller, load_turbine
    from wtftc.lpv.design import design_pftc
    from wtftc.turbine.aero import load_surface

    cfg = load_controller(name)
    if passive_update:
        cfg = cfg.model_copy(update={"passive": cfg.passive.model_validate(
            {**cfg.passive.model_dump(), **passive_update})})
    if solver_update:
        cfg = cfg.model_copy(update={"solver": cfg.solver.model_validate(
            {**cfg.solver.model_dump(), **solver_update})})
    turbine = load_turbine("sloth2010")
    surface = load_surface(turbine.aerodynamics)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        design = design_pftc(cfg, turbine, surface)
    return time.perf_counter() - t0, design


def pftc_rows() -> list[dict]:
    """The PFTC syntheses as `wtftc synthesize` runs them (all solves, conditioning included; no verify).

    - ``pftc`` (paper ratio, sequential, ``sequential_start: robust``, the disk in the final solve,
      the robust start at a 1e-3 gap): issue 12's target <= 60 s; beside it, in the same run, the
      procedure of the release before (``solver.pole_region_solves: all``, ``passive.start_gap_tol:
      null``: the disk and the 1e-6 gap in every solve), the reference.
    - ``pftc_gf3`` (the paper's two-step method): issue 17's target <= 8 s.
    """
    import json

    rows = []
    t_new, d_new = _pftc_design("pftc")
    t_ref, d_ref = _pftc_design("pftc", {"pole_region_solves": "all"}, start_gap_tol=None)
    n_new = len(json.loads(d_new.attrs["pftc"])["steps"])
    n_ref = len(json.loads(d_ref.attrs["pftc"])["steps"])
    same = d_new.result.gamma == d_ref.result.gamma
    rows.append({
        "what": "PFTC synthesis, pftc (paper ratio, sequential, robust start)", "n": 1, "median_s": t_new,
        "ratio": t_ref / t_new,
        "note": (f"gamma_n {d_new.result.gamma:.6g} in {n_new} solves; the disk and a 1e-6 gap in every solve "
                 f"(reference, same run) {t_ref:.1f} s, {n_ref} solves, gamma_n {d_ref.result.gamma:.6g} "
                 f"({'identical' if same else 'another local design'}); "
                 f"target <= 60 s (issue 12): {'met' if t_new <= 60.0 else 'NOT met'}"),
    })
    t_gf3, d_gf3 = _pftc_design("pftc_gf3")
    t_gc, d_gc = _pftc_design("pftc_gf3", {"name": "clarabel"})
    n_gf3 = len(json.loads(d_gf3.attrs["pftc"])["steps"])
    n_gc = len(json.loads(d_gc.attrs["pftc"])["steps"])
    rows.append({
        "what": "PFTC synthesis, pftc_gf3 (two-step, gamma_f = 3)", "n": 1, "median_s": t_gf3, "ratio": t_gc / t_gf3,
        "note": (f"gamma_n {d_gf3.result.gamma:.6g} in {n_gf3} solves; with Clarabel (reference, same run) "
                 f"{t_gc:.1f} s, {n_gc} solves, gamma_n {d_gc.result.gamma:.6g}; target <= 8 s (issue 17): "
                 f"{'met' if t_gf3 <= 8.0 else 'NOT met'}"),
    })
    return rows


if __name__ == "__main__":  # pragma: no cover
    import sys

    for r in (verify_rows() if "--verify" in sys.argv else run()):
        print(r)
