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

__all__ = ["plot_cp_surface"]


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
