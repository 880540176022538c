"""Tustin against ZOH at run time, paired by seed (issue 11), from a study's metrics.csv.

    python tools/tustin_zoh_pairs.py results/discretization_seeds [--markdown] [--plot PNG]

For every controller NAME with a NAME_zoh partner in the same scenario, prints
the change ZOH/Tustin - 1 of int e^2 and int beta_dot^2 per seed, with the
mean, the sample standard deviation and the range. Issue 11's outcome is a
change within 3 %; a spread over seeds that straddles it is reported, not
averaged away. ``--plot`` draws the per-seed int e^2 changes, one marker per seed,
and (when ``metrics.csv`` has ``std_tower_x``) the tower-top std under Tustin.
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


def plot(df: pd.DataFrame, metrics: pd.DataFrame, path: Path) -> Path:
    """Per-seed int e^2 changes (left) and the tower-top std under Tustin (right) -> ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = df[df["metric"] == "int e^2"].reset_index(drop=True)
    has_tower = "std_tower_x" in metrics.columns
    fig, axes = plt.subplots(1, 2 if has_tower else 1, figsize=(11 if has_tower else 6, 0.5 * len(d) + 1.6),
                             squeeze=False)
    ax = axes[0, 0]
    for i, r in d.iterrows():
        x = [float(v) for v in r["per_seed_pct"].split()]
        ax.plot(x, [i] * len(x), "o", color="C3" if not r["within_3pct"] else "C0", alpha=0.8)
    ax.axvspan(-3, 3, color="0.9", zorder=0, label="within 3 %")
    ax.set_yticks(range(len(d)), [f"{r.controller} ({r.scenario})" for r in d.itertuples()])
    ax.set_xlabel("int e^2: ZOH vs Tustin per seed [%]")
    ax.axvline(0, color="0.5", lw=0.8)
    ax.legend(loc="lower right")
    if has_tower:
        ok = metrics[metrics["status"] == "ok"]
        ax2 = axes[0, 1]
        for i, r in d.iterrows():
            g = ok[(ok["scenario"] == r["scenario"]) & (ok["controller"] == r["controller"])]
            ax2.plot(100.0 * g["std_tower_x"], [i] * len(g), "s", color="C2", alpha=0.8)
        ax2.set_yticks(range(len(d)), [""] * len(d))
        ax2.set_xlabel("tower-top std under Tustin [cm]")
        ax2.set_xlim(left=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="a study's results folder (holding metrics.csv)")
    ap.add_argument("--markdown", action="store_true", help="a markdown table instead of plain text")
    ap.add_argument("--plot", type=Path, default=None, help="also draw the per-seed changes to this PNG")
    args = ap.parse_args(argv)
    path = args.results / "metrics.csv"
    if not path.is_file():
        print(f"tustin_zoh_pairs: {path}: no metrics.csv (run `wtftc simulate --study ...` first)", file=sys.stderr)
        return 2
    metrics = pd.read_csv(path)
    df = pairs(metrics)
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
    if args.plot is not None:
        print(f"wrote {plot(df, metrics, args.plot)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
