"""Figures. ``plot_cp_surface`` draws the Cp surface in use, like paper Fig. 1.

Other figure functions are added by their features (report, sweeps).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from wtftc.params import Turbine
from wtftc.turbine.aero import CpSurface, cp
from wtftc.turbine.operating_point import operating_trajectory

__all__ = [
    "plot_cp_surface", "PAPER_RC", "DISPLAY_NAMES", "COLUMN_WIDTH_IN", "PAGE_WIDTH_IN", "display_name",
    "line_style", "draw_order", "paper_style", "plot_fig5_paper", "plot_sweep_paper", "sweep_table",
    "sweep_markdown", "plot_run", "plot_sigma", "plot_margins", "plot_bode",
]


def plot_cp_surface(
    surface: CpSurface,
    turbine: Turbine,
    path: str | Path,
    *,
    wind_range: tuple[float, float] = (18.0, 25.0),
) -> Path:
    """Draw Cp(lambda, beta) as a 3-D surface with the full-load trajectory marked.

    Parameters
    ----------
    surface : CpSurface
        The surface in use (:func:`wtftc.turbine.aero.load_surface`).
    turbine : Turbine
        Gives the rated speed, torque and rotor radius for the trajectory.
    path : str or Path
        Output image (format from the suffix: .png, .pdf, .svg).
    wind_range : tuple
        Wind speeds [m/s] of the marked operating trajectory.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = surface.lambda_range
    b_lo, b_hi = surface.beta_range
    lam = np.linspace(max(lo, 1.0), min(hi, 13.0), 121)
    beta = np.linspace(b_lo, min(b_hi, math.radians(30.0)), 121)
    L, B = np.meshgrid(lam, beta, indexing="ij")
    C = np.clip(cp(L, B, surface), 0.0, None)
    v = np.linspace(wind_range[0], wind_range[1], 29)
    tr = operating_trajectory(v, turbine, surface)
    lam_op = tr["omega_r"] * turbine.aerodynamics.radius / v
    cp_op = cp(lam_op, tr["beta"], surface)

    fig = plt.figure(figsize=(12.0, 5.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(L, np.degrees(B), C, cmap="viridis", linewidth=0, antialiased=True, alpha=0.85)
    ax.plot(lam_op, np.degrees(tr["beta"]), cp_op + 0.005, color="red", lw=2.5,
            label=f"operating trajectory {wind_range[0]:g}-{wind_range[1]:g} m/s")
    ax.scatter(lam_op[[0, -1]], np.degrees(tr["beta"][[0, -1]]), cp_op[[0, -1]] + 0.005, color="red", s=20)
    ax.set_xlabel(r"tip-speed ratio $\lambda$ [-]")
    ax.set_ylabel(r"pitch angle $\beta$ [deg]")
    ax.set_zlabel(r"$C_p$ [-]")
    ax.set_title(f"Power coefficient ({surface.name})")
    ax.view_init(elev=28, azim=-130)
    ax.legend(loc="upper left")
    # the same surface as contours, where the trajectory is not hidden
    ax2 = fig.add_subplot(1, 2, 2)
    cs = ax2.contourf(L, np.degrees(B), C, levels=np.linspace(0.0, max(C.max(), 0.05), 19), cmap="viridis")
    ax2.contour(L, np.degrees(B), C, levels=cs.levels[::3], colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax2, label=r"$C_p$ [-]")
    ax2.plot(lam_op, np.degrees(tr["beta"]), color="red", lw=2.5)
    for i in (0, len(v) // 2, len(v) - 1):
        ax2.annotate(f"{v[i]:g} m/s", (lam_op[i], np.degrees(tr["beta"][i])), color="red",
                     xytext=(6, 4), textcoords="offset points")
    ax2.set_xlabel(r"tip-speed ratio $\lambda$ [-]")
    ax2.set_ylabel(r"pitch angle $\beta$ [deg]")
    ax2.set_title("operating trajectory: rated speed, constant torque")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


# --------------------------------------------------------------------------- paper style (issue 16)

#: Width of one column of a two-column paper (IEEE/ACC) [in].
COLUMN_WIDTH_IN = 3.5
#: Width of a figure across both columns [in].
PAGE_WIDTH_IN = 7.16

#: matplotlib settings of the paper style: 8 pt text, 7 pt ticks and legends, thin lines,
#: math text in the Computer Modern style, vector-friendly PDF fonts.
PAPER_RC: dict[str, object] = {
    "font.size": 8.0,
    "axes.titlesize": 8.0,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 7.0,
    "legend.frameon": False,
    "legend.handlelength": 2.6,
    "lines.linewidth": 0.9,
    "axes.linewidth": 0.5,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.35,
    "xtick.major.width": 0.5,
    "ytick.major.width": 0.5,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "mathtext.fontset": "cm",
    "font.family": "serif",
    "font.serif": ["DejaVu Serif"],
    "pdf.fonttype": 42,
    "savefig.dpi": 300,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.02,
}

#: Display names of the shipped controllers (others are shown by their config name).
DISPLAY_NAMES: dict[str, str] = {
    "aftc": "AFTC",
    "aftc_oracle": "AFTC (oracle)",
    "pftc": "PFTC",
    "reference": "PI (reference)",
    "reference_scheduled": "PI (gain-scheduled)",
    "benchmark_pi": "PI (benchmark)",
}

# role -> (colour, dashes, line width, z-order, marker). Drawn PI first and the AFTC last,
# on top: the AFTC is a thin solid dark line over a wider, lighter dashed PFTC, so both
# stay visible where they coincide.
_LINE_STYLES: dict[str, tuple[str, tuple, float, int, str]] = {
    "aftc": ("#1f3b73", (), 0.8, 4, "o"),
    "pftc": ("#e08a1e", (4.0, 1.6), 1.5, 3, "s"),
    "aftc_oracle": ("#8fb8de", (3.0, 1.2), 1.8, 3, "D"),
    "reference": ("#b2182b", (1.2, 1.2), 0.9, 2, "^"),
    "reference_scheduled": ("#7b3294", (5.0, 1.5, 1.2, 1.5), 0.9, 2, "v"),
}
_OTHER_COLOURS = ("#1b7837", "#666666", "#35978f", "#8c510a")


def display_name(name: str) -> str:
    """How a controller is labelled in figures (``aftc`` -> ``AFTC``)."""
    return DISPLAY_NAMES.get(str(name), str(name))


def line_style(name: str, role: str | None = None, index: int | None = None) -> dict:
    """Keyword arguments for ``plot`` of a controller's line (paper style).

    The shipped controllers have fixed styles; another controller gets a
    colour of its own (by ``index``, default: from a hash of its name) so that it
    never looks like a shipped one.
    """
    import zlib

    key = str(name)
    if key in _LINE_STYLES:
        c, dashes, lw, z, m = _LINE_STYLES[key]
    else:
        index = zlib.crc32(key.encode()) if index is None else index
        c, dashes, lw, z, m = _OTHER_COLOURS[index % len(_OTHER_COLOURS)], (2.0, 1.0), 0.9, 1, "D"
    kw = {"color": c, "lw": lw, "zorder": z, "marker": m, "label": display_name(name)}
    if dashes:
        kw["dashes"] = dashes
    return kw


def draw_order(names) -> list[str]:
    """Controllers in drawing order: lowest z-order (PIs) first, the AFTC last (on top)."""
    return sorted(names, key=lambda n: (line_style(n)["zorder"], str(n)))


def _role(name: str) -> str | None:
    from wtftc.report import controller_role

    return controller_role(name)


def paper_style():
    """Context manager applying :data:`PAPER_RC` (``with paper_style(): ...``)."""
    import logging

    import matplotlib

    # fontTools (embedding TrueType fonts in the PDF) logs harmless timestamp warnings
    logging.getLogger("fontTools").setLevel(logging.ERROR)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.rc_context(PAPER_RC)


def _save(fig, base: Path, suffixes=(".png", ".pdf")) -> list[Path]:
    import matplotlib.pyplot as plt

    base = Path(base)
    base = base.with_suffix("") if base.suffix in (".png", ".pdf", ".svg") else base
    base.parent.mkdir(parents=True, exist_ok=True)
    paths = [base.with_suffix(s) for s in suffixes]
    for p in paths:
        fig.savefig(p)
    plt.close(fig)
    return paths


def _no_marker(kw: dict) -> dict:
    return {k: v for k, v in kw.items() if k != "marker"}


def plot_fig5_paper(study_dir: Path, cases, *, t_max: float = 50.0, rated_speed: float = 162.0,
                    out: Path | None = None, load_series=None) -> list[Path]:
    """Paper Fig. 5 in the paper style: omega_g - omega_g,nom and the blade-mean pitch, first t_max s.

    ``cases`` is a DataFrame of first-seed cases (columns case_id, controller,
    air_content_pct, seed_index). One column per air content, one column width
    wide; controllers by display name, the AFTC drawn on top.
    """
    import matplotlib.pyplot as plt

    airs = sorted(cases.air_content_pct.unique())
    if not airs:
        raise ValueError("no finished cases to plot")
    with paper_style():
        fig, axes = plt.subplots(2, len(airs), figsize=(COLUMN_WIDTH_IN, 3.3), sharex=True, sharey="row",
                                 squeeze=False)
        for j, air in enumerate(airs):
            sub = cases[cases.air_content_pct == air]
            for name in draw_order(sub.controller.unique()):
                cid = sub[sub.controller == name].case_id.iloc[0]
                s = load_series(Path(study_dir), cid)
                k = s["t"] <= t_max
                kw = _no_marker(line_style(name, _role(name)))
                axes[0, j].plot(s["t"][k], s["omega_g"][k] - rated_speed, **kw)
                beta = np.degrees(s["beta"][k])
                axes[1, j].plot(s["t"][k], beta.mean(axis=1) if beta.ndim == 2 else beta, **kw)
            axes[0, j].set_title(f"air content {air:g} %")
            axes[1, j].set_xlabel(r"$t$ [s]")
            for a in axes[:, j]:
                a.grid(True)
                a.set_xlim(0.0, t_max)
        axes[0, 0].set_ylabel(r"$\omega_g - \omega_{g,\mathrm{nom}}$ [rad/s]")
        axes[1, 0].set_ylabel(r"$\bar\beta$ [deg]")
        h, lab = axes[0, 0].get_legend_handles_labels()
        order = np.argsort([_legend_rank(x) for x in lab])
        fig.legend([h[i] for i in order], [lab[i] for i in order], loc="lower center", ncol=len(lab),
                   bbox_to_anchor=(0.5, 1.0), columnspacing=1.0)
        fig.tight_layout(pad=0.3, h_pad=0.4, w_pad=0.4)
        base = Path(out) if out else Path(study_dir) / "fig5"
        return _save(fig, base)


def _legend_rank(label: str) -> int:
    order = [display_name(n) for n in ("aftc", "aftc_oracle", "pftc", "reference", "reference_scheduled")]
    return order.index(label) if label in order else len(order)


def sweep_table(tab_frame, n_seeds: int):
    """The sweep's numbers as a table (the figure's data): one row per air content and controller."""
    cols = ["air_content_pct", "controller", "speed_error_norm", "speed_error_ci95", "pitch_rate_norm",
            "pitch_rate_ci95", "ise_omega_g_mean", "ise_beta_dot_mean", "n_seeds", "n_diverged"]
    f = tab_frame[cols].copy()
    f.insert(2, "display_name", f.controller.map(display_name))
    return f.sort_values(["controller", "air_content_pct"]).reset_index(drop=True)


def sweep_markdown(table, normalized_to: tuple[str, str]) -> str:
    """Markdown of :func:`sweep_table` (mean +- half-width of the 95 % CI over the seeds)."""
    n = sorted(set(int(x) for x in table.n_seeds))
    c, s = normalized_to
    lines = [f"Normalised to {display_name(c)} at {s}; mean +- 95 % CI over seeds (paired by seed, "
             f"n = {', '.join(map(str, n))}).", "",
             "| air content [%] | controller | int e^2 [-] | int beta_dot^2 [-] | int e^2 [rad^2/s] | "
             "int beta_dot^2 [deg^2/s] | n |", "|---|---|---|---|---|---|---|"]

    def f(v, ci):
        if not np.isfinite(v):
            return "-"
        txt = f"{v:.3f}" if abs(v) < 100 else f"{v:.4g}"
        if np.isfinite(ci):
            txt += f" +- {ci:.3f}" if abs(ci) < 100 else f" +- {ci:.3g}"
        return txt

    for _, r in table.iterrows():
        lines.append(f"| {r.air_content_pct:g} | {r.display_name} | {f(r.speed_error_norm, r.speed_error_ci95)} | "
                     f"{f(r.pitch_rate_norm, r.pitch_rate_ci95)} | {r.ise_omega_g_mean:.4g} | "
                     f"{r.ise_beta_dot_mean:.4g} | {int(r.n_seeds)} |")
    return "\n".join(lines) + "\n"


def plot_sweep_paper(tab, *, out: Path) -> list[Path]:
    """Both normalised metrics against air content (paper style), with a linear LPV-only panel.

    Top row: every controller on a log axis (the reference PI reaches x1000);
    bottom row: the LPV controllers only, on a linear axis, where the AFTC-PFTC
    differences are visible. Error bars: the 95 % confidence interval of the
    paired ratio over the seeds (stated in the figure with n).
    """
    import matplotlib.pyplot as plt

    f = tab.frame
    lpv = [c for c in f.controller.unique() if (_role(c) or "") in ("aftc", "pftc")]
    n = sorted(set(int(x) for x in f.n_seeds))
    c0, s0 = tab.normalized_to
    with paper_style():
        fig, axes = plt.subplots(2, 2, figsize=(PAGE_WIDTH_IN * 0.62, 3.6), sharex=True)
        metrics = (("speed_error", r"$\int e^2\,dt$ (normalised) [-]"),
                   ("pitch_rate", r"$\int \dot{\beta}^{\,2}\,dt$ (normalised) [-]"))
        ref_air = f.loc[f.scenario == s0, "air_content_pct"]
        ref_txt = f"{display_name(c0)} at {ref_air.iloc[0]:g} % air" if len(ref_air) else f"{display_name(c0)} at {s0}"
        for row, names in ((0, list(f.controller.unique())), (1, lpv)):
            for col, (m, label) in enumerate(metrics):
                a = axes[row, col]
                for name in draw_order(names):
                    sub = f[f.controller == name].sort_values("air_content_pct")
                    kw = line_style(name, _role(name))
                    a.errorbar(sub.air_content_pct, sub[f"{m}_norm"], yerr=sub[f"{m}_ci95"].fillna(0.0),
                               capsize=2, ms=3, elinewidth=0.6, capthick=0.6, **kw)
                    div = sub.n_diverged > 0
                    if div.any():
                        a.plot(sub.air_content_pct[div], sub[f"{m}_norm"][div], "kx", ms=5, mew=1, zorder=6)
                a.grid(True)
                if row == 0:
                    a.set_yscale("log")
                    a.set_title("all controllers (log)")
                else:
                    a.set_title("LPV controllers (linear)")
                    a.set_xlabel("air content in the pitch oil [%]")
                a.set_ylabel(label)
        h, lab = axes[0, 0].get_legend_handles_labels()
        order = np.argsort([_legend_rank(x) for x in lab])
        ci = (f"normalised to {ref_txt} (= 1); error bars: 95 % CI of the paired ratio, "
              f"n = {', '.join(map(str, n))} seeds")
        fig.legend([h[i] for i in order], [lab[i] for i in order] + [], loc="lower center", ncol=len(lab),
                   bbox_to_anchor=(0.5, 1.0), columnspacing=1.0, title=ci, title_fontsize=7)
        if (f.n_diverged > 0).any():
            fig.text(0.5, -0.01, "x: diverged run(s), integral up to the end time", ha="center", va="top",
                     fontsize=7)
        fig.tight_layout(pad=0.3, h_pad=0.5, w_pad=0.8)
        return _save(fig, out)


def plot_run(result, *, t_max: float | None = None, title: str | None = None, path=None):
    """Generator speed, pitch (and reference) and wind of one run; returns the figure.

    The wind panel adds the LPV controller's estimate ``v_hat`` and a twin axis
    with the scheduled ``theta_f_hat`` against the true omega_n^2 when the run
    has them.
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t
    k = np.ones_like(t, bool) if t_max is None else t <= t_max
    leg = {"frameon": True, "framealpha": 0.85, "edgecolor": "none", "handlelength": 1.8}
    with plt.rc_context({**PAPER_RC, "lines.linewidth": 0.6}):
        fig, axes = plt.subplots(3, 1, figsize=(COLUMN_WIDTH_IN, 3.9), sharex=True)
        axes[0].plot(t[k], result.omega_g[k], color="#1f3b73")
        axes[0].set_ylabel(r"$\omega_g$ [rad/s]")
        b = np.degrees(np.asarray(result.beta)[k])
        axes[1].plot(t[k], b.mean(axis=1) if b.ndim == 2 else b, color="#1f3b73", label=r"$\bar\beta$")
        if result.beta_ref is not None:
            br = np.degrees(np.asarray(result.beta_ref)[k])
            axes[1].plot(t[k], br[:, 0] if br.ndim == 2 else br, color="#e08a1e", dashes=(3, 1.5), lw=0.7,
                         label=r"$\beta_\mathrm{ref}$")
        axes[1].set_ylabel(r"$\beta$ [deg]")
        axes[1].legend(loc="upper right", ncol=2, **leg)
        axes[2].plot(t[k], result.v_eff[k], color="#1f3b73", label=r"$v_\mathrm{eff}$")
        if getattr(result, "v_hat", None) is not None:
            axes[2].plot(t[k], result.v_hat[k], color="#e08a1e", dashes=(3, 1.5), lw=0.7,
                         label=r"$\hat v$")
        axes[2].set_ylabel(r"$v$ [m/s]")
        axes[2].set_xlabel(r"$t$ [s]")
        if getattr(result, "theta_f_hat", None) is not None:
            tw = axes[2].twinx()
            tw.plot(t[k], result.theta_f_true[k], color="#b2182b", lw=0.7, label=r"$\omega_n^2$")
            tw.plot(t[k], result.theta_f_hat[k], color="#b2182b", dashes=(1.2, 1.2), lw=0.7,
                    label=r"$\hat\theta_f$")
            tw.set_ylabel(r"$\omega_n^2$ [rad$^2$/s$^2$]")
            tw.legend(loc="lower right", ncol=2, **leg)
        axes[2].legend(loc="upper left", ncol=2, **leg)
        for a in axes:
            a.grid(True)
        if title:
            axes[0].set_title(title)
        fig.tight_layout(pad=0.3)
        if path is not None:
            out = Path(path)
            out.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(out)
    return fig


# --------------------------------------------------------------------------- linear analysis (issue 16)


_PARAM_TEX = {"theta_op": r"$\theta_\mathrm{op}$", "theta_f": r"$\theta_f$"}


def plot_sigma(grids: dict[str, dict], *, out: Path) -> list[Path]:
    """Closed-loop sigma_max(T_zw(j omega)) over the scheduling grid, one panel per controller.

    ``grids``: controller name -> :func:`wtftc.analysis.sigma_grid` result. Each
    grid point is one thin line; the certified bound gamma (its largest value
    over the grid, with gamma(Delta) of a PFTC at both ends) is a horizontal line.
    """
    import matplotlib.pyplot as plt

    names = list(grids)
    with paper_style():
        fig, axes = plt.subplots(1, len(names), figsize=(COLUMN_WIDTH_IN * (1.0 if len(names) == 1 else 2.0),
                                                         2.4), sharey=True, squeeze=False)
        for a, name in zip(axes[0], names, strict=True):
            g = grids[name]
            col = line_style(name, _role(name))["color"]
            for i, sv in enumerate(g["sigma"]):
                a.loglog(g["omega"], sv, color=col, lw=0.4, alpha=0.6,
                         label=f"{len(g['points'])} grid points" if i == 0 else None)
            gam = np.unique(np.round(g["gamma"], 6))
            for i, gv in enumerate((gam.min(), gam.max()) if gam.size > 1 else (gam[0],)):
                a.axhline(gv, color="k", lw=0.8, dashes=(4, 2) if i else (),
                          label=(rf"$\gamma = {gv:.3g}$" if gam.size == 1 else
                                 (rf"$\gamma_n = {gv:.3g}$" if i == 0 else rf"$\gamma_f = {gv:.3g}$")))
            pk = g["points"][int(np.argmax(g["peak"]))]
            where = ", ".join(rf"{_PARAM_TEX.get(k, k)} = {v:.3g}" for k, v in pk.items())
            a.set_title(f"{display_name(name)}: peak {g['peak'].max():.3g} at\n{where}")
            a.set_xlabel(r"$\omega$ [rad/s]")
            a.set_ylim(top=1.3 * float(gam.max()))
            a.grid(True, which="both")
            a.legend(loc="lower left")
            if not g["stable"].all():
                a.text(0.5, 0.5, f"{int((~g['stable']).sum())} unstable grid points", transform=a.transAxes,
                       ha="center", color="r")
        axes[0, 0].set_ylabel(r"$\bar\sigma(T_{zw}(j\omega))$ [-]")
        fig.tight_layout(pad=0.3)
        return _save(fig, out)


def plot_margins(df, *, out: Path) -> list[Path]:
    """Gain margin [dB] and phase margin [deg] against wind speed, at each air content, every controller.

    ``df``: :func:`wtftc.analysis.margins_table`. Points where the closed loop
    is unstable are marked with a cross (their margins are those of an
    unstable loop).
    """
    import matplotlib.pyplot as plt

    airs = sorted(df.air_content_pct.unique())
    with paper_style():
        fig, axes = plt.subplots(2, len(airs), figsize=(PAGE_WIDTH_IN * 0.62, 3.4), sharex=True, sharey="row",
                                 squeeze=False)
        for j, air in enumerate(airs):
            sub = df[df.air_content_pct == air]
            for name in draw_order(sub.controller.unique()):
                s = sub[sub.controller == name].sort_values("wind_m_s")
                kw = line_style(name, _role(name))
                kw.update(ms=2.5)
                gm = np.where(np.isfinite(s.gm_db), s.gm_db, np.nan)
                axes[0, j].plot(s.wind_m_s, gm, **kw)
                axes[1, j].plot(s.wind_m_s, s.pm_deg, **kw)
                bad = ~s.stable.astype(bool)
                if bad.any():
                    axes[0, j].plot(s.wind_m_s[bad], gm[bad.to_numpy()], "kx", ms=4, mew=0.8, zorder=7)
                    axes[1, j].plot(s.wind_m_s[bad], s.pm_deg[bad], "kx", ms=4, mew=0.8, zorder=7)
            axes[0, j].set_title(f"air content {air:g} %")
            axes[1, j].set_xlabel(r"wind speed $v$ [m/s]")
            for a in axes[:, j]:
                a.grid(True)
                a.axhline(0.0, color="k", lw=0.5)
        axes[0, 0].set_ylabel("gain margin [dB]")
        axes[1, 0].set_ylabel("phase margin [deg]")
        h, lab = axes[0, 0].get_legend_handles_labels()
        order = np.argsort([_legend_rank(x) for x in lab])
        note = "loop broken at the pitch reference; x: closed loop unstable"
        fig.legend([h[i] for i in order], [lab[i] for i in order], loc="lower center", ncol=min(len(lab), 5),
                   bbox_to_anchor=(0.5, 1.0), columnspacing=1.0, title=note, title_fontsize=7)
        fig.tight_layout(pad=0.3)
        return _save(fig, out)


def plot_bode(responses: dict[str, dict], omega, *, v: float, out: Path) -> list[Path]:
    """Bode plot of the loop gain L(j omega) = -K P at wind ``v``, each controller, each air content.

    ``responses``: controller -> {air content [%] -> complex L(j omega)}.
    """
    import matplotlib.pyplot as plt

    airs = sorted({a for r in responses.values() for a in r})
    with paper_style():
        fig, axes = plt.subplots(2, len(airs), figsize=(PAGE_WIDTH_IN * 0.62, 3.4), sharex=True, sharey="row",
                                 squeeze=False)
        for j, air in enumerate(airs):
            for name in draw_order(responses):
                L = responses[name].get(air)
                if L is None:
                    continue
                kw = _no_marker(line_style(name, _role(name)))
                axes[0, j].semilogx(omega, 20 * np.log10(np.abs(L)), **kw)
                axes[1, j].semilogx(omega, np.degrees(np.unwrap(np.angle(L))), **kw)
            axes[0, j].set_title(f"air content {air:g} %, $v$ = {v:g} m/s")
            axes[1, j].set_xlabel(r"$\omega$ [rad/s]")
            axes[0, j].axhline(0.0, color="k", lw=0.5)
            axes[1, j].axhline(-180.0, color="k", lw=0.5)
            for a in axes[:, j]:
                a.grid(True, which="both")
        axes[0, 0].set_ylabel(r"$|L(j\omega)|$ [dB]")
        axes[1, 0].set_ylabel(r"$\angle L(j\omega)$ [deg]")
        h, lab = axes[0, 0].get_legend_handles_labels()
        order = np.argsort([_legend_rank(x) for x in lab])
        fig.legend([h[i] for i in order], [lab[i] for i in order], loc="lower center", ncol=min(len(lab), 5),
                   bbox_to_anchor=(0.5, 1.0), columnspacing=1.0,
                   title=r"loop gain $L = -KP$, broken at the pitch reference", title_fontsize=7)
        fig.tight_layout(pad=0.3)
        return _save(fig, out)


_VERDICT_STYLE = {
    "certified": dict(marker="o", color="tab:green"),
    "infeasible": dict(marker="x", color="tab:red"),
    "inconclusive": dict(marker="s", color="tab:orange", mfc="none"),
    "numerical": dict(marker="^", color="tab:gray", mfc="none"),
}


def plot_bracket(bracket, *, out: Path, title: str = "", iterations=None) -> list[Path]:
    """The gamma_f bracket (:func:`wtftc.lpv.pftc.bracket_gamma_f`): gamma_n against gamma_f by verdict.

    The shaded band left of the robust relaxation bound is proven infeasible; the
    line gamma_n = gamma_f is the spec's limit. ``iterations``, optional: a list of
    (label, [gamma_n per solve]) drawn in a second panel (gamma_n against iterations).
    """
    import matplotlib.pyplot as plt

    with paper_style():
        ncol = 2 if iterations else 1
        fig, axes = plt.subplots(1, ncol, figsize=(COLUMN_WIDTH_IN * ncol, 2.6), squeeze=False)
        a = axes[0, 0]
        pts = bracket.points
        gf = np.array([p.gamma_f for p in pts])
        top = max(gf.max(), np.nanmax([p.gamma_n for p in pts] + [1.0])) * 1.1
        if np.isfinite(bracket.robust_lower):
            a.axvspan(0, bracket.robust_lower, color="tab:red", alpha=0.12, lw=0,
                      label=f"proven infeasible (< {bracket.robust_lower:.3g})")
        a.plot([0, top], [0, top], color="k", lw=0.6, dashes=(3, 2), label=r"$\gamma_n = \gamma_f$")
        for v, st in _VERDICT_STYLE.items():
            sel = [p for p in pts if p.verdict == v]
            if not sel:
                continue
            y = [p.gamma_n if np.isfinite(p.gamma_n) else p.gamma_lower for p in sel]
            a.plot([p.gamma_f for p in sel], y, ls="none", ms=5, label=v, **st)
        a.set_xlim(0, top)
        a.set_ylim(0, top)
        a.set_xlabel(r"$\gamma_f$ [-]")
        a.set_ylabel(r"$\gamma_n$ (or its lower bound) [-]")
        a.set_title(title)
        a.legend(loc="upper left", fontsize="small")
        a.grid(True)
        if iterations:
            b = axes[0, 1]
            for label, gs in iterations:
                b.plot(range(len(gs)), gs, marker=".", label=label)
            b.set_xlabel("solve after step 1")
            b.set_ylabel(r"$\gamma_n$ [-]")
            b.grid(True)
            b.legend(fontsize="small")
        fig.tight_layout(pad=0.3)
        return _save(fig, out)
