"""LPV kernel speed (issue 17): 5000 s AFTC and PFTC runs, side by side with kept references.

    python -m bench.bench_lpv          (or via ``make bench``)

Each controller runs on the same plant, wind, noise and seed (nominal7, seed 1), each
case in a fresh process (:mod:`bench._reference`), N runs after a warm-up:

- today: the S-form step of this checkout (one LU solve of S(theta) = M' - (h/2)P(theta)
  per sample in the state's work area, no allocation; the fault estimator with one exp
  per model);
- reference: the same runs with the code of :data:`bench._reference.REF_COMMIT` (the
  code before this work: the S form with per-sample allocations), measured in this run;
- the previous release (:data:`bench._reference.PREV_COMMIT`: the loop and the controller
  steps with numba's reference counting, the B-spline Cp/Ct), measured in this run;
- the kept pre-issue-17 step (``H_EXPLICIT``: (24) and the Tustin inverse rebuilt at every
  sample), in this checkout, one run;
- the AFTC discretised by ZOH (``aftc_zoh``): today's step (the action of the exponential on
  the state, ``lpv_runtime._zoh_update``) against the explicit ZOH step (``H_EXPLICIT``: (24)
  and the augmented matrix exponential at every sample, as every release before), N runs each.
  No target (ZOH is the check of the discretisation, `make table1`'s `discretization` studies).

median_s is today's kernel time; ratio = reference/today (same run); the note gives
the reference, the CPU times, the target (<= 1.0 s) and the relative change of int e^2.

The controllers come from ``results/controllers/`` of this checkout (synthesised
first if missing or stale: ``make synthesize``).
"""

from __future__ import annotations

N_RUNS = 3
TARGET_S = 1.0  # issue 17: <= 1.0 s kernel time per 5000 s LPV run


def run() -> list[dict]:
    from bench._reference import PREV_COMMIT, REF_COMMIT, ROOT, reference_tree, row, timed

    ref_tree = reference_tree()
    prev_tree = reference_tree(PREV_COMMIT)
    rows = []
    for name in ("aftc", "pftc"):
        today = timed(ROOT, name, N_RUNS)
        ref = timed(ref_tree, name, N_RUNS)
        prev = timed(prev_tree, name, N_RUNS)
        rows.append(row(f"kernel 5000 s {name.upper()} (nominal7, kernel time)", N_RUNS, today, ref, TARGET_S,
                        f"reference {REF_COMMIT[:7]}"))
        rows.append(row(f"  {name.upper()} vs the previous release", N_RUNS, today, prev, TARGET_S,
                        f"release {PREV_COMMIT[:7]}"))
        expl = timed(ROOT, f"{name}:explicit", 1)
        rows.append(row(f"  {name.upper()} vs the explicit (24) step (H_EXPLICIT, pre-issue-17)", 1, today, expl,
                        TARGET_S, "explicit step"))
    zoh = timed(ROOT, "aftc_zoh", N_RUNS)
    zoh_ref = timed(ROOT, "aftc_zoh:explicit", N_RUNS)
    r = row("kernel 5000 s AFTC, ZOH (aftc_zoh; vs the explicit ZOH step)", N_RUNS, zoh, zoh_ref, float("inf"),
            "explicit ZOH step")
    r["note"] = r["note"].replace("; target <= inf s: met", "")
    rows.append(r)
    return rows


if __name__ == "__main__":
    from bench.run import main

    raise SystemExit(main(["lpv"]))
