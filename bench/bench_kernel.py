"""Kernel speed (issue 3): one 5000 s PI run, the solve_ivp reference, cold start.

    python -m bench.bench_kernel          (or via ``make bench``)

- ``kernel 5000 s PI``: kernel time of one 5000 s run with the reference PI
  (full plant: turbulence, shear, shadow, tower, noise), after a warm-up run;
  median of N; ratio = real-time factor (simulated s per kernel s).
- ``kernel 5000 s PI vs reference`` (issue 17): the same runs in fresh processes,
  this checkout against the code of :data:`bench._reference.REF_COMMIT`, measured in
  this run; ratio = reference/today; target <= 0.3 s. The next row is the same against
  the previous release (:data:`bench._reference.PREV_COMMIT`).
- ``solve_ivp reference``: the same model and inputs integrated by
  :func:`wtftc.sim.reference.reference_simulate`, timed on a shorter span and
  scaled to 5000 s (its cost is linear in the span: one restart per sample);
  ratio = reference time / kernel time, both measured in this run.
- ``cold start``: a fresh Python process that imports the kernel and runs a
  1 s simulation, with the numba cache already warm (median of N processes,
  after one warming process); ratio = none.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

N_KERNEL = 3
TARGET_PI_S = 0.3  # issue 17 (issue 3: 0.5 s)
REF_SPAN = 20.0
N_COLD = 3


def _setup():
    import numpy as np

    from wtftc.config import load_controller
    from wtftc.control.pi import reference_pi
    from wtftc.params import Scenario, Turbine
    from wtftc.turbine.aero import load_surface
    from wtftc.turbine.operating_point import operating_point

    t = Turbine()
    op = operating_point(21.5, t, load_surface(t.aerodynamics))
    cfg = load_controller("benchmark_pi")  # the benchmark gains
    pi = reference_pi(kp=cfg.kp, ki=cfg.ki, rated_generator_speed=t.generator.rated_speed,
                      beta_min_deg=t.pitch.min_angle_deg, beta_max_deg=t.pitch.max_angle_deg,
                      generator_torque=t.generator.rated_torque, beta0_deg=float(np.degrees(op.beta)))
    return t, Scenario(duration=5000.0, seed=1), pi


def run() -> list[dict]:
    from wtftc.sim.kernel import simulate
    from wtftc.sim.reference import reference_simulate

    t, sc, pi = _setup()
    simulate(t, sc, pi, duration=10.0)  # warm-up (JIT cache load)
    runs = [simulate(t, sc, pi) for _ in range(N_KERNEL)]
    k = statistics.median(r.kernel_time for r in runs)
    k_cpu = statistics.median(r.info["kernel_cpu_time"] for r in runs)
    w = statistics.median(r.wall_time for r in runs)
    reference_simulate(t, sc, pi, duration=0.5)  # compile its right-hand side
    ref = reference_simulate(t, sc, pi, duration=REF_SPAN)
    ref_5000 = ref.wall_time * sc.duration / REF_SPAN
    k_span = simulate(t, sc, pi, duration=REF_SPAN).kernel_time

    code = (
        "import time; t0 = time.perf_counter()\n"
        "from bench.bench_kernel import _setup\n"
        "from wtftc.sim.kernel import simulate\n"
        "t, sc, pi = _setup(); simulate(t, sc, pi, duration=1.0)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)  # make sure the cache is warm
    cold = []
    for _ in range(N_COLD):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        cold.append(time.perf_counter() - t0)
    from bench._reference import PREV_COMMIT, REF_COMMIT, ROOT, reference_tree, row, timed

    today = timed(ROOT, "pi", N_KERNEL)
    ref_run = timed(reference_tree(), "pi", N_KERNEL)
    prev_run = timed(reference_tree(PREV_COMMIT), "pi", N_KERNEL)
    side = row("kernel 5000 s PI vs reference (fresh processes)", N_KERNEL, today, ref_run, TARGET_PI_S,
               f"reference {REF_COMMIT[:7]}")
    side_prev = row("  PI vs the previous release (fresh processes)", N_KERNEL, today, prev_run, TARGET_PI_S,
                    f"release {PREV_COMMIT[:7]}")
    return [
        side,
        side_prev,
        {"what": "kernel 5000 s PI (kernel time)", "n": N_KERNEL, "median_s": k, "ratio": sc.duration / k,
         "note": f"real-time factor; CPU time {k_cpu:.3f} s; whole call {w:.3f} s; issue 3 target <= 0.5 s"},
        {"what": f"solve_ivp reference (timed {REF_SPAN:g} s, scaled to 5000 s)", "n": 1, "median_s": ref_5000,
         "ratio": ref_5000 / k,
         "note": f"ratio = reference/kernel; same {REF_SPAN:g} s span: {ref.wall_time / k_span:.0f}x; target >= 200x"},
        {"what": "cold process start + 1 s run, warm JIT cache", "n": N_COLD, "median_s": statistics.median(cold),
         "ratio": "", "note": "target < 2 s"},
    ]


if __name__ == "__main__":
    from bench.run import main

    raise SystemExit(main(["kernel"]))
