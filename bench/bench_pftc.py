"""PFTC two-step synthesis wall time (issue 6, target <= 30 s).

One run of :func:`wtftc.lpv.pftc.synthesize_pftc` on the shipped ``pftc``
config. It covers both necessary conditions (20) and (21), the centring solve
and step 2 ((19) with X fixed), with no refinement. The note gives the split
between cvxpy compile time and solver time, the step statuses and gamma_n.

This lives in its own module because ``bench/bench_synthesis.py`` (owned by the
LPV engineer) did not exist yet. Move :func:`pftc_rows` there once it does.
"""

from __future__ import annotations

import time
import warnings


def pftc_rows() -> list[dict]:
    """One benchmark row: the PFTC two-step wall time, with the compile/solve split in the note."""
    from wtftc.config import load_controller, load_turbine
    from wtftc.lpv.design import model_from_config, settings_from_config
    from wtftc.lpv.pftc import passive_plant, passive_settings_from_config, synthesize_pftc
    from wtftc.lpv.synthesis import LyapunovStructure
    from wtftc.turbine.aero import load_surface

    cfg = load_controller("pftc")
    turbine = load_turbine("sloth2010")
    model = model_from_config(cfg, turbine, load_surface(turbine.aerodynamics))
    plant = passive_plant(model.plant, 1)
    passive = passive_settings_from_config(cfg).__class__(
        **{**passive_settings_from_config(cfg).__dict__, "refine_iterations": 0}
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = synthesize_pftc(plant, LyapunovStructure(cfg.lyapunov.X, cfg.lyapunov.Y), settings_from_config(cfg),
                              passive, delta_nominal=1.0)
    wall = time.perf_counter() - t0
    steps = ", ".join(f"{s.kind} {s.status}" for s in res.steps)
    note = (f"gamma_n {res.gamma_n:.4f} (lower bound {res.gamma_lower:.4f}); compile {res.compile_time:.1f} s, "
            f"solver {res.solve_time:.1f} s; {steps}; target <= 30 s")
    return [{"what": "PFTC two-step synthesis (pftc config)", "n": 1, "median_s": wall, "ratio": wall / 30.0,
             "note": note}]


def run() -> list[dict]:
    """Entry point for ``bench/run.py``."""
    return pftc_rows()
