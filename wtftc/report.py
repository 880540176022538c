"""Tables and figures from stored results (paper Table I, Fig. 5, air-content sweep).

Everything here reads ``results/<study>/metrics.csv`` and the per-case HDF5
files; nothing re-simulates.

Normalisation (paper Table I). Each metric of a case is divided by the same
metric of the normalising case (default: the AFTC at 7 %) *with the same seed
index*; the seeds share their wind and noise across controllers and air
contents (common random numbers, :func:`wtftc.sim.runner.case_seed`), so the
ratio is paired. The table gives the mean ratio over the seeds and, with two
or more seeds, the half-width of its 95 % confidence interval (Student t). The
secondary normalisation (the paper's parentheses) uses the AFTC at 15 %.

If the normalising controller is missing from the results (e.g. before the
LPV controllers exist), the table is normalised to the first available
controller at the same scenario (the reference PI), the paper's values are
re-normalised to the same case so the two columns stay comparable, and
:attr:`Table1.notes` says so.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, Table I and Fig. 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from wtftc.plots import controller_role

__all__ = [
    "PAPER_TABLE1",
    "Table1",
    "controller_role",
    "load_metrics",
    "build_table1",
    "write_table1",
    "plot_fig5",
    "plot_air_content_sweep",
    "plot_timeseries",
    "load_series",
    "StudyLocation",
    "study_location",
    "plot_study",
]

#: Paper Table I, normalised to the AFTC at 7 %: (air %, role) -> (int e^2, int beta_dot^2).
PAPER_TABLE1: dict[tuple[float, str], tuple[float, float]] = {
    (7.0, "aftc"): (1.00, 1.00),
    (7.0, "pftc"): (1.18, 0.94),
    (7.0, "reference"): (1.59, 1.17),
    (15.0, "aftc"): (1.19, 1.10),
    (15.0, "pftc"): (1.29, 1.14),
    (15.0, "reference"): (1.79, 10.71),
}
_ROLE_ORDER = {"aftc": 0, "pftc": 1, "reference": 2}
_METRICS = (("ise_omega_g", "speed_error"), ("ise_beta_dot", "pitch_rate"))


def load_metrics(study_dir: Path) -> pd.DataFrame:
    """``metrics.csv`` of a study folder."""
    from wtftc.errors import UsageError

    path = Path(study_dir) / "metrics.csv"
    if not path.exists():
        raise FileNotFoundError(2, "no results (run wtftc simulate first)", str(path))
    try:
        df = pd.read_csv(path, dtype={"seed": str, "root_entropy": str, "reason": str})
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise UsageError(f"{path}:1: not a metrics table written by wtftc ({type(exc).__name__}: "
                         f"{str(exc)[:120]}); delete it and re-run `wtftc simulate` (it is rebuilt "
                         "from the case files)") from None
    need = ("case_id", "scenario", "controller", "status")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise UsageError(f"{path}:1: not a metrics table written by wtftc (missing column(s) "
                         f"{', '.join(missing)}); delete it and re-run `wtftc simulate`")
    for c in ("air_content_pct", "ise_omega_g", "ise_beta_dot"):
        if c in df.columns and len(df) and not pd.api.types.is_numeric_dtype(df[c]):
            raise UsageError(f"{path}: column {c}: not numeric (got e.g. {df[c].iloc[0]!r}); delete it "
                             "and re-run `wtftc simulate`")
    return df


def _ci95(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    if x.size < 2:
        return math.nan
    # the Student t quantile, what scipy.stats.t.ppf calls: scipy.stats takes ~1 s to import
    from scipy.special import stdtrit

    return float(stdtrit(x.size - 1, 0.975) * np.std(x, ddof=1) / math.sqrt(x.size))


@dataclass
class Table1:
    """The normalised table and how it was normalised."""

    frame: pd.DataFrame
    normalized_to: tuple[str, str]  # (controller, scenario)
    secondary_to: tuple[str, str] | None
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        """The table as Markdown: ours, with the paper's value in brackets."""
        lines = [
            "| air content | controller | int e^2 (ours) | paper | int beta_dot^2 (ours) | paper | seeds |",
            "|---|---|---|---|---|---|---|",
        ]
        for _, r in self.frame.iterrows():
            cells = []
            for m in ("speed_error", "pitch_rate"):
                cells.append(_fmt(r[f"{m}_norm"], r[f"{m}_ci95"], r.get(f"{m}_norm2")))
                cells.append(_fmt(r[f"paper_{m}_norm"], math.nan, r.get(f"paper_{m}_norm2")))
            lines.append(
                f"| {r['air_content_pct']:g} % | {r['controller']} | {cells[0]} | {cells[1]} | "
                f"{cells[2]} | {cells[3]} | {int(r['n_seeds'])} |"
            )
        c, s = self.normalized_to
        head = [f"Normalised to {c} at {s}"]
        if self.secondary_to:
            head.append(f"(parentheses: to {self.secondary_to[0]} at {self.secondary_to[1]})")
        out = " ".join(head) + "; mean +- 95 % CI over seeds (paired by seed).\n\n" + "\n".join(lines) + "\n"
        if self.notes:
            out += "\n" + "\n".join(f"- {n}" for n in self.notes) + "\n"
        return out


def _fmt(v: float, ci: float, v2: float | None) -> str:
    if v is None or not np.isfinite(v):
        return "-"
    s = f"{v:.2f}"
    if ci is not None and np.isfinite(ci):
        s += f" +- {ci:.2f}"
    if v2 is not None and np.isfinite(v2):
        s += f" ({v2:.2f})"
    return s


def _pick_ref(df: pd.DataFrame, want: tuple[str, str], notes: list[str], label: str) -> tuple[str, str] | None:
    c, s = want
    if ((df.controller == c) & (df.scenario == s)).any():
        return c, s
    if not (df.scenario == s).any():
        notes.append(f"{label}: scenario '{s}' has no results; not normalised")
        return None
    avail = sorted(df[df.scenario == s].controller.unique(), key=lambda n: _ROLE_ORDER.get(controller_role(n) or "", 9))
    alt = avail[0]
    notes.append(f"{label}: controller '{c}' has no results at {s}; normalised to '{alt}' at {s} instead")
    return alt, s


def build_table1(
    df: pd.DataFrame,
    *,
    normalize: tuple[str, str] = ("aftc", "nominal7"),
    secondary: tuple[str, str] | None = ("aftc", "fault15"),
) -> Table1:
    """Normalised Table I from a metrics frame (see the module docstring).

    Parameters
    ----------
    df : pandas.DataFrame
        ``metrics.csv`` rows.
    normalize, secondary : (controller, scenario)
        The cases set to 1.00 (secondary: the paper's parentheses).
    """
    notes: list[str] = []
    ok = df[df.status.isin(["ok", "diverged"])].copy()
    bad = df[~df.status.isin(["ok", "diverged"])]
    if len(bad):
        notes.append(f"{len(bad)} failed case(s) left out: {', '.join(bad.case_id.astype(str))}")
    if (ok.status == "diverged").any():
        notes.append(f"{int((ok.status == 'diverged').sum())} diverged case(s) included up to their end time")
    if ok.empty:
        raise ValueError("no finished cases to tabulate")
    ref = _pick_ref(ok, normalize, notes, "normalisation")
    ref2 = _pick_ref(ok, secondary, notes, "secondary normalisation") if secondary else None
    ref_role = controller_role(ref[0]) if ref else None
    ref_air = float(ok[ok.scenario == ref[1]].air_content_pct.iloc[0]) if ref else math.nan
    ref2_role = controller_role(ref2[0]) if ref2 else None
    ref2_air = float(ok[ok.scenario == ref2[1]].air_content_pct.iloc[0]) if ref2 else math.nan

    def by_seed(c: str, s: str, col: str) -> pd.Series:
        sub = ok[(ok.controller == c) & (ok.scenario == s)]
        return sub.groupby("seed_index")[col].mean()

    recs = []
    for (s, c), sub in ok.groupby(["scenario", "controller"], sort=False):
        air = float(sub.air_content_pct.iloc[0])
        role = controller_role(c, str(sub.controller_type.iloc[0]) if "controller_type" in sub else None)
        rec = {
            "air_content_pct": air,
            "scenario": s,
            "controller": c,
            "role": role or "",
            "n_seeds": int(sub.seed_index.nunique()),
            "n_diverged": int((sub.status == "diverged").sum()),
        }
        for col, label in _METRICS:
            vals = sub.groupby("seed_index")[col].mean()
            rec[f"{col}_mean"] = float(vals.mean())
            for tag, r in (("", ref), ("2", ref2)):
                if r is None:
                    rec[f"{label}_norm{tag}"] = math.nan
                    if tag == "":
                        rec[f"{label}_ci95"] = math.nan
                    continue
                base = by_seed(r[0], r[1], col)
                ratio = (vals / base).dropna().to_numpy(float)
                rec[f"{label}_norm{tag}"] = float(np.mean(ratio)) if ratio.size else math.nan
                if tag == "":
                    rec[f"{label}_ci95"] = _ci95(ratio)
            for tag, rr, ra in (("", ref_role, ref_air), ("2", ref2_role, ref2_air)):
                p = PAPER_TABLE1.get((air, role)) if role else None
                pb = PAPER_TABLE1.get((ra, rr)) if rr else None
                i = 0 if label == "speed_error" else 1
                rec[f"paper_{label}_norm{tag}"] = p[i] / pb[i] if (p and pb) else math.nan
        recs.append(rec)
    frame = pd.DataFrame(recs)
    frame["_o"] = frame.role.map(lambda r: _ROLE_ORDER.get(r, 9))
    frame = frame.sort_values(["air_content_pct", "_o", "controller"]).drop(columns="_o").reset_index(drop=True)
    if ref and ref_role != "aftc":
        notes.append("paper columns re-normalised to the same case as ours")
    missing = sorted({"aftc", "pftc", "reference"} - set(frame.role))
    if missing:
        notes.append(f"controllers without results: {', '.join(missing)}")
    cols = [
        "air_content_pct", "controller", "speed_error_norm", "pitch_rate_norm",
        "paper_speed_error_norm", "paper_pitch_rate_norm",
        "speed_error_ci95", "pitch_rate_ci95", "speed_error_norm2", "pitch_rate_norm2",
        "paper_speed_error_norm2", "paper_pitch_rate_norm2",
        "ise_omega_g_mean", "ise_beta_dot_mean", "n_seeds", "n_diverged", "scenario", "role",
    ]
    return Table1(frame[cols], ref or ("", ""), ref2, notes)


def write_table1(tab: Table1, study_dir: Path) -> tuple[Path, Path]:
    """Write ``table1.md`` and ``table1.csv`` into the study folder."""
    from wtftc.sim.runner import _atomic_write

    d = Path(study_dir)
    md, csv = d / "table1.md", d / "table1.csv"
    _atomic_write(md, tab.markdown().encode())
    _atomic_write(csv, tab.frame.to_csv(index=False, float_format="%.6g").encode())
    return md, csv


def load_series(study_dir: Path, case_id: str, names: tuple[str, ...] = ("t", "omega_g", "beta", "beta_ref", "v_eff")) -> dict[str, np.ndarray]:
    """Time series of one stored case (missing names are left out)."""
    import h5py

    path = Path(study_dir) / "cases" / f"{case_id}.h5"
    with h5py.File(path, "r") as f:
        return {n: f[n][...] for n in names if n in f}


def _first_seed_cases(df: pd.DataFrame) -> pd.DataFrame:
    ok = df[df.status.isin(["ok", "diverged"])]
    return ok[ok.seed_index == ok.seed_index.min()]


def plot_fig5(study_dir: Path, *, t_max: float = 50.0, rated_speed: float = 162.0, out: Path | None = None) -> list[Path]:
    """Paper Fig. 5: first ``t_max`` s of omega_g and beta, each controller, 7 % and 15 %.

    Paper style (:func:`wtftc.plots.plot_fig5_paper`: one column wide, 8 pt,
    display names, the AFTC drawn on top). Writes ``fig5.png`` and
    ``fig5.pdf`` (or ``out`` with both suffixes).
    """
    from wtftc.plots import plot_fig5_paper

    d = Path(study_dir)
    return plot_fig5_paper(d, _first_seed_cases(load_metrics(d)), t_max=t_max, rated_speed=rated_speed,
                           out=out, load_series=load_series)


def plot_air_content_sweep(study_dir: Path, tab: Table1 | None = None, *, out: Path | None = None) -> Path:
    """Both normalised metrics against air content (paper style), and the table of its numbers.

    Writes ``air_content_sweep.png``/``.pdf`` (:func:`wtftc.plots.plot_sweep_paper`:
    all controllers on a log axis, the LPV controllers on a linear one, 95 % CI
    error bars with n stated) and, next to the figure, ``<name>.csv`` and
    ``<name>.md`` with the plotted values. Returns the PNG path.
    """
    from wtftc.plots import plot_sweep_paper, sweep_markdown, sweep_table
    from wtftc.sim.runner import _atomic_write

    d = Path(study_dir)
    if tab is None:
        tab = build_table1(load_metrics(d))
    p = Path(out) if out else d / "air_content_sweep.png"
    p = p if p.suffix else p / "air_content_sweep.png"
    paths = plot_sweep_paper(tab, out=p)
    table = sweep_table(tab.frame, int(tab.frame.n_seeds.max()))
    base = paths[0].with_suffix("")
    _atomic_write(base.with_suffix(".csv"), table.to_csv(index=False, float_format="%.6g").encode())
    _atomic_write(base.with_suffix(".md"), sweep_markdown(table, tab.normalized_to).encode())
    return paths[0]


def plot_timeseries(study_dir: Path, case_id: str, *, t_max: float | None = None, rated_speed: float = 162.0, out: Path | None = None) -> Path:
    """omega_g, pitch and wind of one stored case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = Path(study_dir)
    s = load_series(d, case_id)
    k = np.ones_like(s["t"], bool) if t_max is None else s["t"] <= t_max
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(s["t"][k], s["omega_g"][k] - rated_speed, lw=0.8)
    axes[0].set_ylabel("omega_g - omega_g,nom [rad/s]")
    b = np.degrees(s["beta"][k])
    axes[1].plot(s["t"][k], b, lw=0.8)
    if "beta_ref" in s:
        axes[1].plot(s["t"][k], np.degrees(s["beta_ref"][k])[:, 0], "k--", lw=0.6, label="beta_ref")
        axes[1].legend(fontsize=8)
    axes[1].set_ylabel("beta [deg]")
    if "v_eff" in s:
        axes[2].plot(s["t"][k], s["v_eff"][k], lw=0.8)
    axes[2].set_ylabel("v_eff [m/s]")
    axes[2].set_xlabel("t [s]")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(case_id)
    fig.tight_layout()
    p = Path(out) if out else d / f"{case_id}.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    return p


@dataclass(frozen=True)
class StudyLocation:
    """Where a study's results are and how its table is normalised."""

    path: Path
    normalize: tuple[str, str]
    secondary: tuple[str, str] | None
    rated_speed: float


def study_location(study: str | Path) -> StudyLocation:
    """Results folder and normalisation of a study name/YAML, or of a results folder.

    A folder that holds a ``metrics.csv`` is used as it is (normalised to the
    AFTC at the 7 % scenario, secondary to the AFTC at the 15 % one, as
    found in the file).
    """
    p = Path(study)
    if p.is_dir() and (p / "metrics.csv").exists():
        df = load_metrics(p)
        s7 = df[df.air_content_pct == df.air_content_pct.min()].scenario.iloc[0]
        s15 = df[df.air_content_pct == df.air_content_pct.max()].scenario.iloc[0]
        return StudyLocation(p, ("aftc", s7), ("aftc", s15) if s15 != s7 else None, 162.0)
    from wtftc.config import load_study

    st = load_study(str(study))
    n = (st.normalize.controller, st.normalize.scenario)
    s2 = st.secondary_normalize
    return StudyLocation(
        Path(st.output_dir), n, (s2.controller, s2.scenario) if s2 else None, st.turbine.generator.rated_speed
    )


def plot_study(what: str, study: str | Path, *, out: Path | None = None) -> list[Path]:
    """Draw ``fig5``, ``sweep`` (air_content_sweep.png) or ``timeseries`` from stored results."""
    loc = study_location(study)
    if what == "fig5":
        return plot_fig5(loc.path, rated_speed=loc.rated_speed, out=out)
    if what == "sweep":
        tab = build_table1(load_metrics(loc.path), normalize=loc.normalize, secondary=loc.secondary)
        return [plot_air_content_sweep(loc.path, tab, out=out)]
    if what == "timeseries":
        df = _first_seed_cases(load_metrics(loc.path))
        folder = Path(out) if out else loc.path / "timeseries"
        folder.mkdir(parents=True, exist_ok=True)
        return [
            plot_timeseries(loc.path, cid, t_max=50.0, rated_speed=loc.rated_speed, out=folder / f"{cid}.png")
            for cid in df.case_id
        ]
    raise ValueError(f"unknown plot '{what}' (expected fig5, sweep or timeseries)")


# --------------------------------------------------------------------------- issue 14: PI notes


def pi_notes(study_dir: Path, tab: Table1) -> list[str]:
    """Notes for Table I's PI rows: each PI's gains, tuning rule and margins, and claim 3.

    Read from the ``controller_info_json`` attribute of the first case file of each
    PI controller (``type: reference``), where :func:`wtftc.control.pi.reference_pi_from_config`
    recorded them.
    """
    import json

    import h5py

    notes: list[str] = []
    seen: set[str] = set()
    for p in sorted((Path(study_dir) / "cases").glob("*.h5")):
        with h5py.File(p, "r") as f:
            if str(f.attrs.get("controller_type")) != "reference":
                continue
            name = str(f.attrs["controller"])
            if name in seen:
                continue
            seen.add(name)
            info = json.loads(f.attrs["controller_info_json"])
        if "margins" not in info:
            continue
        by_air: dict[float, list[str]] = {}
        for m in info["margins"]:
            by_air.setdefault(m["air_content_pct"], []).append(
                f"{m['v_m_s']:g} m/s {m['gm_db']:.1f} dB/{m['pm_deg']:.0f} deg" + ("" if m["stable"] else " UNSTABLE")
            )
        marg = "; ".join(f"at {a:g} %: " + ", ".join(v) for a, v in sorted(by_air.items()))
        extra = (" Extra row, not in the paper: the public benchmark's gains (Odgaard et al. 2009); its paper "
                 "columns repeat the paper's PI.") if name == "benchmark_pi" else ""
        notes.append(f"{name}: Kp = {info['kp']:.3f} deg/(rad/s), Ki = {info['ki']:.3f} deg/(rad/s)/s "
                     f"({info['tuning_rule']}); linearised GM/PM {marg}.{extra}")
    fr = tab.frame
    for name in sorted(seen):
        g = fr[fr.controller == name]
        if len(g.air_content_pct.unique()) < 2:
            continue
        lo, hi = g[g.air_content_pct == g.air_content_pct.min()], g[g.air_content_pct == g.air_content_pct.max()]
        e = float(hi.speed_error_norm.iloc[0] / lo.speed_error_norm.iloc[0])
        b = float(hi.pitch_rate_norm.iloc[0] / lo.pitch_rate_norm.iloc[0])
        notes.append(f"claim 3 (the PI degrades badly at 15 %), {name}: 15 % / 7 % = {e:.2f}x int e^2 and {b:.2f}x "
                     f"int beta_dot^2 (paper's PI: {1.79 / 1.59:.2f}x and {10.71 / 1.17:.2f}x)")
    return notes


def gamma_metrics_table(df: pd.DataFrame, gammas: dict[str, dict]) -> pd.DataFrame:
    """Certified H-infinity bounds next to the nonlinear metrics, per controller (issue 12).

    ``df``: a study's metrics (:func:`load_metrics`); ``gammas``: controller name ->
    {"gamma_n", "gamma_f", "method"} of its synthesised file (LPV controllers only;
    others get no bound). One row per controller: gamma_n and gamma_f [-], and at each
    air content the mean and 95 % CI over seeds of int e^2 [rad^2/s] and int beta_dot^2
    [deg^2/s] with the number of seeds.
    """
    ok = df[df["status"] == "ok"] if "status" in df.columns else df
    rows = []
    for c in dict.fromkeys(ok["controller"]):
        g = gammas.get(c, {})
        row = {"controller": c, "gamma_n": g.get("gamma_n", math.nan), "gamma_f": g.get("gamma_f", math.nan),
               "method": g.get("method", "")}
        for air, sub in ok[ok["controller"] == c].groupby("air_content_pct"):
            for m, col in (("e2", "ise_omega_g"), ("bd2", "ise_beta_dot")):
                x = sub[col].to_numpy(dtype=float)
                row[f"{m}_{air:g}"] = float(np.mean(x))
                row[f"{m}_{air:g}_ci95"] = _ci95(x)
            row[f"n_{air:g}"] = int(len(sub))
        rows.append(row)
    return pd.DataFrame(rows)


def gamma_metrics_markdown(tab: pd.DataFrame) -> str:
    """:func:`gamma_metrics_table` as Markdown."""
    airs = sorted({float(k.split("_")[1]) for k in tab.columns if k.startswith("e2_") and not k.endswith("ci95")})

    def cell(r, key):
        v, ci = r.get(key, math.nan), r.get(f"{key}_ci95", math.nan)
        if not np.isfinite(v):
            return ""
        return f"{v:.4g}" + (f" +- {ci:.2g}" if np.isfinite(ci) else "")

    head = ["controller", "gamma_n", "gamma_f", "method"]
    for a in airs:
        head += [f"int e^2, {a:g} %", f"int beta_dot^2, {a:g} %"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in tab.iterrows():
        cells = [r["controller"], "" if not np.isfinite(r["gamma_n"]) else f"{r['gamma_n']:.4f}",
                 "" if not np.isfinite(r["gamma_f"]) else f"{r['gamma_f']:.4f}", r["method"]]
        for a in airs:
            cells += [cell(r, f"e2_{a:g}"), cell(r, f"bd2_{a:g}")]
        lines.append("| " + " | ".join(cells) + " |")
    n = sorted({int(r[k]) for _, r in tab.iterrows() for k in tab.columns if k.startswith("n_") and np.isfinite(r[k])})
    return ("Certified bounds [-] and 5000 s metrics (mean +- 95 % CI over "
            f"{'/'.join(map(str, n))} seeds; int e^2 [rad^2/s], int beta_dot^2 [deg^2/s]).\n\n"
            + "\n".join(lines) + "\n")
