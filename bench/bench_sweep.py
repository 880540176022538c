"""Sweep throughput (issue 8): cases per minute at -j1 and -j2, and the speed-up.

    .venv/bin/python -m bench.bench_sweep [--cases 20] [--duration 5000] [--table1]

Runs the same study (reference PI and its scheduled variant, nominal7 and
fault15, N seeds) through the in-process executor (-j1) and a warmed local
pool (-j2), each into a fresh folder, and reports cases/min, the speed-up and
whether the metrics are bit-identical. The pool's start-up (spawn + JIT cache
load) is included in its time, as a user sees it. ``--table1`` also times
``wtftc simulate --study table1`` + ``table`` + ``plot`` from a warm cache
(finished cases on disk), which is what ``make table1`` costs on a re-run.
``cached_rerun_rows`` times a re-run of ``simulate --study table1`` with every
case stored against the kept reference (issue 17's shortcuts switched off).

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

#: The results root: the checkout, whose results/controllers/ holds the synthesised controllers.
RESULTS_ROOT = Path(__file__).resolve().parent.parent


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
                      root_entropy=2010, duration=duration, out_dir=out, root=RESULTS_ROOT)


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


def measure(n_cases: int = 40, duration: float = 5000.0) -> dict:
    """Throughput at -j1 and -j2 on the same cases, measured side by side [s, cases/min]."""
    res: dict = {"duration_s": duration}
    with tempfile.TemporaryDirectory() as d:
        # warm the numba cache in this process first (not part of either timing)
        _timed(Path(d) / "warm", 4, 1.0, 1)
        t1, n1, r1 = _timed(Path(d) / "j1", n_cases, duration, 1)
        t2, n2, r2 = _timed(Path(d) / "j2", n_cases, duration, 2)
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
    return res


def table1_warm_seconds() -> float:
    """Wall time of the table1 pipeline (simulate, table, fig5) into a fresh folder [s].

    Warm cache: the controllers are synthesised and the JIT is compiled; every
    case is simulated anew. Runs ``wtftc`` as a user would, at the default -j.
    """
    import yaml

    from wtftc.config import resolve

    exe = Path(sys.executable).with_name("wtftc")
    with tempfile.TemporaryDirectory() as d:
        cfg = yaml.safe_load(Path(resolve("study", "table1")).read_text())
        cfg["output_dir"] = str(Path(d) / "table1")
        study = Path(d) / "table1.yaml"
        study.write_text(yaml.safe_dump(cfg))
        subprocess.run([str(exe), "synthesize", "--controller", "all"], capture_output=True, check=True)
        t0 = time.perf_counter()
        for cmd in (["simulate", "--study", str(study)], ["table", "--study", str(study)],
                    ["plot", "fig5", "--study", str(study)]):
            r = subprocess.run([str(exe), *cmd], capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(f"wtftc {' '.join(cmd)} failed: {r.stderr.strip()[-300:]}")
        return time.perf_counter() - t0


#: The same re-run with each issue-17 shortcut switched off (the kept reference): the PI tuned
#: again and the torque law's optimal gain computed (no stored tunings or gains), the SDP modules
#: imported as cache.py did at the top (cvxpy), every controller checksum recomputed, the fault
#: estimator packed at each LPV build (nothing stored).
_REFERENCE_PATCHES = """
import itertools
import wtftc.lpv.design  # cache.py imported it (and cvxpy) at the top before issue 17
import wtftc.sim.factory as F
import wtftc.lpv.store as S
from wtftc.control.fault_estimator import fault_estimator_params
_n = itertools.count()
F.tuning_cache_dir = lambda root: None
S._stat_key = lambda path: next(_n)
F._fault_estimator_params = lambda pitch, h, st, std, d: fault_estimator_params(pitch, h, st, pitch_std_deg=std)
"""

_RERUN = """
import sys, time
t0 = time.perf_counter()
{patches}
from wtftc import cli
try:
    cli.app(["simulate", "--study", "{study}"], standalone_mode=False)
except SystemExit as e:
    assert not e.code, e.code
print("WALL", time.perf_counter() - t0, "cvxpy" in sys.modules)
"""


def cached_rerun_rows(study: str = "table1", repeats: int = 3) -> list[dict]:
    """``wtftc simulate --study STUDY`` with every case stored: today vs the kept reference, alternating.

    Each run is a fresh interpreter (python -c, the CLI in-process; interpreter start-up
    excluded, the same for both). Needs ``results/STUDY`` complete in the checkout.
    """
    import statistics

    from wtftc.sim.sweep import folder_status

    out = RESULTS_ROOT / "results" / study
    if not out.exists() or not folder_status(out).complete:
        return [{"what": f"cached re-run of simulate --study {study}", "n": "", "median_s": "", "ratio": "",
                 "note": f"skipped: run 'wtftc simulate --study {study}' in {RESULTS_ROOT} first"}]
    times: dict[str, list[float]] = {"today": [], "reference": []}
    cvx = {}
    for _ in range(repeats):
        for name, patches in (("reference", _REFERENCE_PATCHES), ("today", "")):
            code = _RERUN.format(patches=patches, study=study)
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=RESULTS_ROOT)
            line = [ln for ln in r.stdout.splitlines() if ln.startswith("WALL")]
            if r.returncode != 0 or not line or "0 run" not in r.stderr + r.stdout:
                raise RuntimeError(f"cached re-run ({name}) failed or ran cases: {(r.stderr + r.stdout)[-400:]}")
            times[name].append(float(line[0].split()[1]))
            cvx[name] = line[0].split()[2]
    med = {k: statistics.median(v) for k, v in times.items()}
    return [{"what": f"cached re-run of simulate --study {study}", "n": repeats, "median_s": med["today"],
             "ratio": med["reference"] / med["today"],
             "note": f"reference {med['reference']:.2f} s (PI re-tuned, cvxpy imported, checksums and estimator "
                     f"recomputed); cvxpy imported today: {cvx['today']}; target <= 1.5 s"}]


def run() -> list[dict]:
    """Rows for ``make bench`` (bench/run.py)."""
    m = measure()
    n = m["cases"]
    rows = [
        {"what": f"sweep -j1, {n} x {m['duration_s']:.0f} s PI cases", "n": 1, "median_s": m["j1_seconds"],
         "ratio": 1.0, "note": f"{m['j1_cases_per_min']} cases/min; mean kernel {m['mean_kernel_time_s']} s"},
        {"what": f"sweep -j2, same {n} cases", "n": 1, "median_s": m["j2_seconds"], "ratio": m["speedup"],
         "note": f"{m['j2_cases_per_min']} cases/min; speed-up {m['speedup']}x; bit-identical: {m['bit_identical']}; "
                 f"100 cases at -j2 ~ {100 * m['j2_seconds'] / n:.0f} s"},
    ]
    t = table1_warm_seconds()
    rows.append({"what": "table1 pipeline, warm cache (simulate + table + fig5)", "n": 1, "median_s": round(t, 2),
                 "ratio": None, "note": "10 cases x 5000 s, default -j; target < 120 s"})
    return rows + cached_rerun_rows()


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40, help="cases per run (rounded up to a multiple of 4)")
    ap.add_argument("--duration", type=float, default=5000.0, help="simulated time per case [s]")
    ap.add_argument("--table1", action="store_true", help="also time the table1 pipeline from a warm cache")
    args = ap.parse_args(argv)
    res = measure(args.cases, args.duration)
    if args.table1:
        res["table1_warm_seconds"] = round(table1_warm_seconds(), 2)
    print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
