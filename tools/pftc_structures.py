"""The PFTC's gamma_n for the four Lyapunov structures (X, Y each constant or affine), issue 12.

The same spec as the shipped ``pftc`` (its weights, gamma_f, method and solver), only
``lyapunov`` changes; no conditioning re-solve, so gamma_n is the tight optimum of each.
Writes ``<out>/structures.md`` and ``structures.csv`` and prints the table.

    .venv/bin/python tools/pftc_structures.py [--controller pftc] [--out results/pftc_structures]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import pandas as pd
from tabulate import tabulate

from wtftc.lpv.cli_support import pftc_plant_for
from wtftc.lpv.pftc import synthesize_pftc
from wtftc.lpv.settings import LPVLyapunov


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="pftc")
    ap.add_argument("--out", type=Path, default=Path("results/pftc_structures"))
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    cfg, plant, d_n = pftc_plant_for(args.controller)
    tight = cfg.solver.model_copy(update={"conditioning_resolve": False})
    rows = []
    for X in ("constant", "affine"):
        for Y in ("affine", "constant"):
            t0 = time.perf_counter()
            print(f"X {X}, Y {Y}: solving ...", file=sys.stderr, flush=True)
            res = synthesize_pftc(plant, LPVLyapunov(X=X, Y=Y), tight, cfg.passive, delta_nominal=d_n)
            two = res.two_step_gamma_n
            rows.append({"X": X, "Y": Y, "status": res.status, "gamma_n": res.gamma_n, "gamma_f": res.gamma_f,
                         "two_step_gamma_n": two, "start": "robust" if any("robust" in s.kind for s in res.steps)
                         else "reliable", "solves": len(res.steps), "wall_time_s": time.perf_counter() - t0,
                         "theta_dot_at_run_time": X == Y == "affine", "message": res.message})
            print(f"  {rows[-1]}", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "structures.csv", index=False)
    md = tabulate(df.drop(columns=["message"]), headers="keys", tablefmt="github", showindex=False, floatfmt=".4g")
    (args.out / "structures.md").write_text(
        f"# PFTC ({args.controller}) for the four Lyapunov structures\n\n"
        f"gamma_f = {cfg.passive.gamma_f:g}, method {cfg.passive.method}, solver {cfg.solver.name}, "
        "no conditioning re-solve.\n\n" + md + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
