"""How much of each Table I metric comes from time below rated wind (issue 14).

Turbulent dips below rated happen inside the 18-25 m/s runs; there the pitch
sits at its lower limit and no pitch controller can act on the speed error.
From the stored series of each case (10 Hz at the default decimation):

- below rated: samples whose rotor-effective wind ``v_eff`` is under the rated
  wind v_rated (the lowest steady wind whose full-load pitch is at or above
  beta_min, :func:`rated_wind`). The wind is the plant's, so the same samples
  count for every controller of a seed;
- at the lower pitch limit: samples whose mean pitch is within 0.05 deg of
  beta_min (the controller's own partial-load time: what no pitch action can
  improve; it depends on the controller);
- int e^2 ~ sum of (omega_g - omega_g,nom)^2*dt, and int beta_dot^2 ~ sum of
  ((beta_mean[k+1] - beta_mean[k])/dt)^2*dt [deg^2/s], over all samples and over
  the below-rated ones; the share is their ratio. The totals are also given
  against the kernel's exact 100 Hz metrics (``series_vs_kernel``): the
  10 Hz pitch-rate estimate misses the fast part, so only the shares are used.

The report also gives Table I's ratios over full-load time only: the
kernel's exact integral times the series' full-load fraction, normalised
like Table I.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtftc.params import Turbine

__all__ = ["rated_wind", "rated_wind_key", "CaseShare", "case_share", "share_table", "shares_markdown"]


def rated_wind(turbine: Turbine, surface, *, cache_dir: Path | None = None) -> float:
    """Rated wind [m/s]: the lowest steady wind with a full-load point at pitch >= beta_min (bisection).

    The bisection runs until its bracket is two adjacent floats, so the result is the smallest
    float at which the full-load test holds; it takes about 55 operating points (~0.5 s).
    ``cache_dir``: where the result is kept (``rated-wind-<key>.json``, :func:`rated_wind_key`);
    the stored float reads back bit-identical, so each ``wtftc table`` does not bisect again.
    """
    if cache_dir is not None:
        from wtftc._store import exact_float, kept

        key = rated_wind_key(turbine, surface)
        return kept(Path(cache_dir) / f"rated-wind-{key}.json", key, _RATED_FORMAT,
                    lambda: rated_wind(turbine, surface), exact_float)
    from wtftc.turbine.operating_point import operating_point

    def full_load(v: float) -> bool:
        try:
            return operating_point(v, turbine, surface).beta >= turbine.pitch.min_angle
        except ValueError:
            return False

    lo, hi = 5.0, 25.0
    if not full_load(hi):
        raise ValueError("no full-load operating point at 25 m/s")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):  # adjacent floats: every further step would leave them as they are
            break
        if full_load(mid):
            hi = mid
        else:
            lo = mid
    return hi


#: The package files the rated wind depends on (the operating point, the parameter classes).
RATED_SOURCES = ("below_rated.py", "turbine", "params.py")
_RATED_FORMAT = 1


def rated_wind_key(turbine: Turbine, surface) -> str:
    """Content address [hex] of :func:`rated_wind`'s result: turbine, surface data and code."""
    from wtftc._store import turbine_surface_key

    return turbine_surface_key(_RATED_FORMAT, RATED_SOURCES, turbine, surface)


@dataclass(frozen=True)
class CaseShare:
    """Below-rated shares of one case (fractions in [0, 1]; integrals from the stored series)."""

    case_id: str
    scenario: str
    controller: str
    seed_index: int
    time_share: float
    e2_share: float
    bd2_share: float
    e2_full_load: float  # [rad^2/s] kernel int e^2 times the series' full-load fraction
    bd2_full_load: float  # [deg^2/s] likewise for int beta_dot^2
    e2_series_vs_kernel: float  # series total / kernel ise_omega_g [-]
    bd2_series_vs_kernel: float
    pmin_time_share: float  # samples at the lower pitch limit
    pmin_e2_share: float
    pmin_bd2_share: float


def case_share(path: Path, v_rated: float, rated_speed: float, min_angle: float) -> CaseShare:
    """:class:`CaseShare` of one case file ``cases/<id>.h5`` (``min_angle`` = beta_min [rad])."""
    import h5py

    with h5py.File(path, "r") as f:
        t = f["t"][:]
        wg = f["omega_g"][:]
        beta = f["beta"][:].mean(axis=1)
        v = f["v_eff"][:]
        a = dict(f.attrs)
    dt = float(np.median(np.diff(t)))
    e2 = (wg - rated_speed) ** 2 * dt
    bd = np.degrees(np.diff(beta)) / dt
    bd2 = np.concatenate([bd**2 * dt, [0.0]])
    below = v < v_rated
    at_min = beta <= min_angle + np.radians(0.05)
    E, B = float(e2.sum()), float(bd2.sum())
    return CaseShare(
        case_id=str(a["case_id"]), scenario=str(a["scenario"]), controller=str(a["controller"]),
        seed_index=int(a["seed_index"]), time_share=float(below.mean()),
        e2_share=float(e2[below].sum() / E) if E > 0 else math.nan,
        bd2_share=float(bd2[below].sum() / B) if B > 0 else math.nan,
        # the kernel's exact 100 Hz integral times the series' full-load fraction
        e2_full_load=float(a["ise_omega_g"]) * float(e2[~below].sum() / E) if E > 0 else math.nan,
        bd2_full_load=float(a["ise_beta_dot"]) * float(bd2[~below].sum() / B) if B > 0 else math.nan,
        e2_series_vs_kernel=E / float(a["ise_omega_g"]), bd2_series_vs_kernel=B / float(a["ise_beta_dot"]),
        pmin_time_share=float(at_min.mean()),
        pmin_e2_share=float(e2[at_min].sum() / E) if E > 0 else math.nan,
        pmin_bd2_share=float(bd2[at_min].sum() / B) if B > 0 else math.nan,
    )


def share_table(results: Path, turbine: Turbine, surface, normalize: tuple[str, str], *,
                cache_dir: Path | None = None) -> list[dict]:
    """One row per (scenario, controller): shares averaged over seeds and full-load-only Table I ratios.

    ``cache_dir``: where the rated wind is kept (:func:`rated_wind`)."""
    v_rated = rated_wind(turbine, surface, cache_dir=cache_dir)
    shares = [case_share(p, v_rated, turbine.generator.rated_speed, turbine.pitch.min_angle)
              for p in sorted((results / "cases").glob("*.h5"))]
    if not shares:
        return []
    ref = [s for s in shares if (s.controller, s.scenario) == normalize]
    ref_e = {s.seed_index: s.e2_full_load for s in ref}
    ref_b = {s.seed_index: s.bd2_full_load for s in ref}
    rows = []
    keys = sorted({(s.scenario, s.controller) for s in shares})
    for sc, c in keys:
        g = [s for s in shares if (s.scenario, s.controller) == (sc, c)]
        ratio_e = [s.e2_full_load / ref_e[s.seed_index] for s in g if s.seed_index in ref_e]
        ratio_b = [s.bd2_full_load / ref_b[s.seed_index] for s in g if s.seed_index in ref_b]
        rows.append({
            "scenario": sc, "controller": c, "seeds": len(g), "v_rated_m_s": v_rated,
            "time_below_pct": 100 * float(np.mean([s.time_share for s in g])),
            "e2_below_pct": 100 * float(np.mean([s.e2_share for s in g])),
            "e2_below_pct_max": 100 * float(np.max([s.e2_share for s in g])),
            "bd2_below_pct": 100 * float(np.mean([s.bd2_share for s in g])),
            "e2_full_load_ratio": float(np.mean(ratio_e)) if ratio_e else math.nan,
            "bd2_full_load_ratio": float(np.mean(ratio_b)) if ratio_b else math.nan,
            "e2_series_vs_kernel": float(np.mean([s.e2_series_vs_kernel for s in g])),
            "pmin_time_pct": 100 * float(np.mean([s.pmin_time_share for s in g])),
            "pmin_e2_pct": 100 * float(np.mean([s.pmin_e2_share for s in g])),
            "pmin_e2_pct_max": 100 * float(np.max([s.pmin_e2_share for s in g])),
            "pmin_bd2_pct": 100 * float(np.mean([s.pmin_bd2_share for s in g])),
            "bd2_series_vs_kernel": float(np.mean([s.bd2_series_vs_kernel for s in g])),
        })
    return rows


def shares_markdown(rows: list[dict], normalize: tuple[str, str]) -> str:
    """Markdown table of :func:`share_table` rows."""
    if not rows:
        return ""
    v = rows[0]["v_rated_m_s"]
    out = [
        f"Below rated (rotor-effective wind < v_rated = {v:.2f} m/s), from the stored 10 Hz series; mean over seeds "
        f"(max over seeds for int e^2). Full-load-only ratios: the below-rated samples removed, normalised to "
        f"{normalize[0]} at {normalize[1]}.",
        "",
        "Pitch at beta_min: samples with the mean pitch within 0.05 deg of its lower limit (controller-dependent).",
        "",
        "| scenario | controller | time below | share of int e^2 (max) | share of int beta_dot^2 | "
        "time at beta_min | its share of int e^2 (max) | of int beta_dot^2 | "
        "full-load int e^2 | full-load int beta_dot^2 | seeds |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scenario']} | {r['controller']} | {r['time_below_pct']:.3f} % | {r['e2_below_pct']:.2f} % "
            f"({r['e2_below_pct_max']:.2f} %) | {r['bd2_below_pct']:.3f} % | {r['pmin_time_pct']:.3f} % | "
            f"{r['pmin_e2_pct']:.2f} % ({r['pmin_e2_pct_max']:.2f} %) | {r['pmin_bd2_pct']:.3f} % | "
            f"{r['e2_full_load_ratio']:.2f} | {r['bd2_full_load_ratio']:.2f} | {r['seeds']} |"
        )
    return "\n".join(out) + "\n"
