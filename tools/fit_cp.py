"""Fit the project's own smooth Cp surface to the benchmark table.

Reads ``cp_table_odgaard2009.csv`` (rows lambda, columns pitch [deg]) from the
shared reference data, fits a tensor-product cubic P-spline (knots at the grid
points, second-difference penalty: a smoothing fit, C2 everywhere), derives the
thrust coefficient from momentum theory, and writes only the spline knots and
coefficients to ``wtftc/data/cp_wtftc.npz``. The table itself is never copied.

Usage::

    python tools/fit_cp.py [--data ../shared/data/cp_table_odgaard2009.csv]

Ct model (the benchmark has no Ct table): the axial induction a of
one-dimensional momentum theory, Cp = 4a(1-a)^2, is solved on the table grid
for the root in [-0.5, 1/3] (the windmill branch; negative Cp at high pitch
gives a < 0, a small reverse thrust), and Ct = 4a(1-a) (Glauert-free: in full
load a stays below 0.1, where momentum theory holds). The Ct grid is then
fitted with the same spline basis as Cp, so one evaluator returns both.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wtftc.turbine.aero import fit_spline_surface, momentum_ct  # noqa: E402

DEFAULT_DATA = ROOT.parent / "shared" / "data" / "cp_table_odgaard2009.csv"
OUT = ROOT / "wtftc" / "data" / "cp_wtftc.npz"

# Penalty weight of the P-spline: 1e-4 keeps the fit within the table's
# resolution (~1e-3: the table is lambda*Cq with Cq rounded) while damping
# wiggles between the 5-deg pitch points.
SMOOTHING = 1e-4


def read_table(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Benchmark Cp table: lambda [-], beta [deg], Cp (n_lambda, n_beta) [-]."""
    with open(path) as f:
        head = f.readline()
    lam = np.array(head.split("lambda=")[1].split(";")[0].split(), float)
    beta = np.array(head.split("deg=")[1].split(), float)
    cp = np.loadtxt(path, delimiter=",", comments="#")
    if cp.shape != (lam.size, beta.size):
        raise ValueError(f"{path}: table shape {cp.shape} does not match its axes")
    return lam, beta, cp


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--smoothing", type=float, default=SMOOTHING,
                    help="weight of the second-difference penalty")
    a = ap.parse_args(argv)
    lam, beta_deg, cp = read_table(a.data)
    beta = np.radians(beta_deg)
    ct = momentum_ct(cp)
    tx, ty, ccp, cct = fit_spline_surface(lam, beta, cp, ct, smoothing=a.smoothing)
    np.savez(
        a.out,
        tx=tx, ty=ty, c_cp=ccp, c_ct=cct,
        lambda_range=np.array([lam[0], lam[-1]]),
        beta_range=np.array([beta[0], beta[-1]]),
        smoothing=np.array(a.smoothing),
        source=np.array(f"fitted by tools/fit_cp.py to {a.data.name}"),
    )
    # fit report
    from wtftc.turbine.aero import CpSurface
    from wtftc.turbine.aero import cp as cp_eval

    s = CpSurface.from_npz(a.out, name="wtftc")
    L, B = np.meshgrid(lam, beta, indexing="ij")
    err = cp_eval(L, B, s) - cp
    sel = (L >= 4) & (L <= 12) & (B >= 0) & (B <= math.radians(30) + 1e-12)
    print(f"wrote {a.out}: {tx.size}+{ty.size} knots, {ccp.size} coefficients per surface")
    print(f"Cp error lambda 4..12, beta 0..30 deg: max {np.abs(err[sel]).max():.4f}, "
          f"rms {np.sqrt(np.mean(err[sel] ** 2)):.4f}; whole table max {np.abs(err).max():.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
