"""AFTC synthesis wall time (target <= 15 s), compile vs solve, problem size.

Builds the model from ``configs/controllers/aftc.yaml`` and solves Theorem 2
once with the configured solver (no conditioning re-solve, no verification),
and once with the second solver (CVXOPT) side by side, so the ratio is
measured in one run.
"""

from __future__ import annotations

import time
import warnings


def _one(cfg, tb, surf, solver):
    from wtftc.lpv.design import model_from_config
    from wtftc.lpv.synthesis import build_problem, solve_problem

    t0 = time.perf_counter()
    model = model_from_config(cfg, tb, surf)
    t_model = time.perf_counter() - t0
    st = cfg.solver.model_copy(update={"name": solver, "conditioning_resolve": False})
    t0 = time.perf_counter()
    built = build_problem(model.plant, cfg.lyapunov, st)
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
    for solver in (cfg.solver.name, "cvxopt" if cfg.solver.name != "cvxopt" else "clarabel"):
        t_model, t_build, info, built = _one(cfg, tb, surf, solver)
        total = t_model + t_build + info.wall_time
        base = base or total
        sizes = sorted(set(built.lmi_sizes))
        rows.append({
            "what": f"AFTC synthesis ({solver})", "n": 1, "median_s": total, "ratio": total / base,
            "note": (f"status {info.status}; model {t_model:.2f} s, build {t_build:.2f} s, cvxpy compile "
                     f"{info.compile_time:.2f} s, solver {info.solve_time:.2f} s, iters {info.iterations}; "
                     f"{info.n_scalar_variables} scalar vars; {built.n_lmi} LMIs of sizes {sizes}; target <= 15 s"),
        })
    return rows + pftc_rows()


def pftc_rows() -> list[dict]:
    """One benchmark row: the PFTC two-step wall time, with the compile/solve split in the note."""
    from wtftc.config import load_controller, load_turbine
    from wtftc.lpv.design import model_from_config
    from wtftc.lpv.pftc import passive_plant, synthesize_pftc
    from wtftc.turbine.aero import load_surface

    cfg = load_controller("pftc")
    turbine = load_turbine("sloth2010")
    model = model_from_config(cfg, turbine, load_surface(turbine.aerodynamics))
    plant = passive_plant(model.plant, 1)
    passive = cfg.passive.model_copy(update={"refine_iterations": 0})
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = synthesize_pftc(plant, cfg.lyapunov, cfg.solver, passive, delta_nominal=1.0)
    wall = time.perf_counter() - t0
    steps = ", ".join(f"{s.kind} {s.status}" for s in res.steps)
    note = (f"gamma_n {res.gamma_n:.4f} (lower bound {res.gamma_lower:.4f}, gamma_f {res.gamma_f:g}, step1 {res.passive.step1}, init {res.passive.init}); compile {res.compile_time:.1f} s, "
            f"solver {res.solve_time:.1f} s; {steps}; target <= 30 s")
    return [{"what": "PFTC two-step synthesis (pftc config, AFTC spec)", "n": 1, "median_s": wall, "ratio": wall / 30.0,
             "note": note}]


if __name__ == "__main__":  # pragma: no cover
    for r in run():
        print(r)
