"""Sweep throughput (issue 8): cases per minute at -j1 and -j2, and the speed-up.

    .venv/bin/python -m bench.bench_sweep [--cases 20] [--duration 5000] [--table1]

Runs the same study (reference PI and its scheduled variant, nominal7 and
fault15, N seeds) through the in-process executor (-j1) and a warmed local
pool (-j2), each into a fresh folder, and reports cases/min, the speed-up and
whether the metrics are bit-identical. The pool's start-up (spawn + JIT cache
load) is included in its time, as a user sees it. ``--table1`` also times
``wtftc simulate --study table1`` + ``table`` + ``plot`` from a warm cache
(finished cases on disk), which is what ``make table1`` costs on a re-run.

Prints one JSON object (the library never prints; this is a script).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _plan(out: Path, n_cases: int, duration: float):
    from wtftc.config import ReferenceControllerConfig, load_scenario
    from wtftc.params import Turbine
    from wtftc.sim.sweep import plan_sweep

    ctrl = {
        "reference": ReferenceControllerConfig(),
        "reference_scheduled": ReferenceControllerConfig(name="reference_scheduled", scheduled=True),
    }
    scen = {"nominal7": load_scenario("nominal7"), "fault15": load_scenario("fault15")}
    seeds = max(1, math.ceil(n_cases / 4))
    return plan_sweep(study="bench", turbine=Turbine(), scenarios=scen, controllers=ctrl, seeds=seeds,
                      root_entropy=2010, duration=duration, out_dir=out)


def _timed(out: Path, n_cases: int, duration: float, jobs: int) -> tuple[float, int, list[dict]]:
    from wtftc.sim.executors import make_executor
    from wtftc.sim.sweep import run_sweep

    plan = _plan(out, n_cases, duration)
    t0 = time.perf_counter()
    ex = make_executor("local", jobs=jobs)
    try:
        summary = run_sweep(plan, ex)
    finally:
        ex.close()
    return time.perf_counter() - t0, summary.ran, summary.rows


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20, help="cases per run (rounded up to a multiple of 4)")
    ap.add_argument("--duration", type=float, default=5000.0, help="simulated time per case [s]")
    ap.add_argument("--table1", action="store_true", help="also time the table1 pipeline from a warm cache")
    args = ap.parse_args(argv)
    res: dict = {"duration_s": args.duration}
    with tempfile.TemporaryDirectory() as d:
        # warm the numba cache in this process first (not part of either timing)
        _timed(Path(d) / "warm", 4, 1.0, 1)
        t1, n1, r1 = _timed(Path(d) / "j1", args.cases, args.duration, 1)
        t2, n2, r2 = _timed(Path(d) / "j2", args.cases, args.duration, 2)
    keys = ("case_id", "ise_omega_g", "ise_beta_dot", "pitch_travel")
    same = [{k: r[k] for k in keys} for r in r1] == [{k: r[k] for k in keys} for r in r2]
    res.update(
        cases=n1,
        j1_seconds=round(t1, 2),
        j2_seconds=round(t2, 2),
        j1_cases_per_min=round(60 * n1 / t1, 1),
        j2_cases_per_min=round(60 * n2 / t2, 1),
        speedup=round(t1 / t2, 2),
        bit_identical=same,
        mean_kernel_time_s=round(sum(r["kernel_time"] for r in r1) / n1, 3),
    )
    if args.table1:
        exe = Path(sys.executable).with_name("wtftc")
        t0 = time.perf_counter()
        for cmd in (["simulate", "--study", "table1"], ["table", "--study", "table1"],
                    ["plot", "fig5", "--study", "table1"], ["plot", "sweep", "--study", "table1"]):
            r = subprocess.run([str(exe), *cmd], capture_output=True, text=True)
            if r.returncode != 0:
                res["table1_error"] = f"{' '.join(cmd)}: {r.stderr.strip().splitlines()[-1:]}"
                break
        else:
            res["table1_warm_seconds"] = round(time.perf_counter() - t0, 2)
    print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
