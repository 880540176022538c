"""LPV kernel speed (issue 17): 5000 s AFTC and PFTC runs, side by side with the reference step.

    python -m bench.bench_lpv          (or via ``make bench``)

Each controller runs twice in this process, on the same plant, wind, noise and
seed: with the run-time step of today (Tustin through S(theta) = M' -
(h/2)P(theta), one solve per sample, :func:`wtftc.control.lpv_runtime.tustin_at`)
and with the kept reference, the pre-issue-17 step that rebuilds (24) and the
Tustin inverse at every sample (``lpv_params(explicit_realization=True)``, the
``H_EXPLICIT`` header slot). median_s is today's kernel time (median of N after
a warm-up), ratio = reference/today measured in the same run; the note gives
both, the target, and the relative change of int e^2 between the two.

The controllers come from ``results/controllers/`` of this checkout (synthesised
first if missing or stale: ``make synthesize``).
"""

from __future__ import annotations

import statistics
from pathlib import Path

N_RUNS = 3
RESULTS_ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 1.0  # issue 17: <= 1.0 s kernel time per 5000 s LPV run


def _specs(name: str):
    import dataclasses

    from wtftc.config import load_controller, load_scenario
    from wtftc.control.lpv_runtime import H_EXPLICIT
    from wtftc.params import Turbine
    from wtftc.sim.factory import build_controller

    turbine = Turbine()
    sc = load_scenario("nominal7")
    spec = build_controller(load_controller(name), turbine, sc, root=RESULTS_ROOT)
    ref_params = spec.params.copy()
    ref_params[H_EXPLICIT] = 1.0
    return turbine, sc, spec, dataclasses.replace(spec, params=ref_params)


def _time(turbine, sc, spec):
    from wtftc.sim.kernel import simulate

    simulate(turbine, sc, spec, duration=10.0, seed=1)  # warm-up (JIT cache load)
    runs = [simulate(turbine, sc, spec, duration=5000.0, seed=1) for _ in range(N_RUNS)]
    return statistics.median(r.kernel_time for r in runs), runs[0]


def run() -> list[dict]:
    rows = []
    for name in ("aftc", "pftc"):
        turbine, sc, fast, ref = _specs(name)
        t_fast, r_fast = _time(turbine, sc, fast)
        t_ref, r_ref = _time(turbine, sc, ref)
        rel = abs(r_fast.ise_omega_g - r_ref.ise_omega_g) / abs(r_ref.ise_omega_g)
        rows.append({
            "what": f"kernel 5000 s {name.upper()} (nominal7, kernel time)", "n": N_RUNS, "median_s": t_fast,
            "ratio": t_ref / t_fast,
            "note": (f"reference (explicit (24) + Tustin per sample) {t_ref:.3f} s in this run; "
                     f"target <= {TARGET_S:g} s: {'met' if t_fast <= TARGET_S else 'NOT met'}; "
                     f"int e^2 {r_fast.ise_omega_g:.6g} vs {r_ref.ise_omega_g:.6g} (rel {rel:.1e})"),
        })
    return rows


if __name__ == "__main__":
    from bench.run import main

    raise SystemExit(main(["lpv"]))
