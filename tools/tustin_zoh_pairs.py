"""Tustin against ZOH at run time, paired by seed (issue 11), from a study's metrics.csv.

    python tools/tustin_zoh_pairs.py results/discretization_seeds [--markdown]

For every controller NAME with a NAME_zoh partner in the same scenario, prints
the change ZOH/Tustin - 1 of int e^2 and int beta_dot^2 per seed, with the
mean, the sample standard deviation and the range. Issue 11's outcome is a
change within 3 %; a spread over seeds that straddles it is reported, not
averaged away.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

METRICS = (("ise_omega_g", "int e^2"), ("ise_beta_dot", "int beta_dot^2"))


def pairs(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per (scenario, controller, metric): per-seed changes [%] of its ``_zoh`` partner."""
    ok = metrics[metrics["status"] == "ok"]
    rows = []
    for (sc, ctrl), g in ok.groupby(["scenario", "controller"]):
        if ctrl.endswith("_zoh"):
            continue
        z = ok[(ok["scenario"] == sc) & (ok["controller"] == f"{ctrl}_zoh")]
        if z.empty:
            continue
        a = g.set_index("seed_index")
        b = z.set_index("seed_index")
        seeds = sorted(set(a.index) & set(b.index))
        for key, label in METRICS:
            ch = np.array([100.0 * (b.loc[s, key] / a.loc[s, key] - 1.0) for s in seeds])
            rows.append({
                "scenario": sc, "controller": ctrl, "metric": label, "seeds": len(seeds),
                "per_seed_pct": " ".join(f"{x:+.2f}" for x in ch), "mean_pct": ch.mean(),
                "sd_pct": ch.std(ddof=1) if len(ch) > 1 else float("nan"),
                "min_pct": ch.min(), "max_pct": ch.max(), "within_3pct": bool(np.all(np.abs(ch) <= 3.0)),
            })
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="a study's results folder (holding metrics.csv)")
    ap.add_argument("--markdown", action="store_true", help="a markdown table instead of plain text")
    args = ap.parse_args(argv)
    path = args.results / "metrics.csv"
    if not path.is_file():
        print(f"tustin_zoh_pairs: {path}: no metrics.csv (run `wtftc simulate --study ...` first)", file=sys.stderr)
        return 2
    df = pairs(pd.read_csv(path))
    if df.empty:
        print(f"tustin_zoh_pairs: {path}: no NAME / NAME_zoh pairs", file=sys.stderr)
        return 2
    if args.markdown:
        print("| scenario | controller | metric | ZOH vs Tustin per seed [%] | mean | sd | all within 3 % |")
        print("|---|---|---|---|---|---|---|")
        for r in df.itertuples():
            print(f"| {r.scenario} | {r.controller} | {r.metric} | {r.per_seed_pct} | {r.mean_pct:+.2f} | "
                  f"{r.sd_pct:.2f} | {'yes' if r.within_3pct else 'no'} |")
    else:
        print(df.to_string(index=False, float_format=lambda x: f"{x:+.2f}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
