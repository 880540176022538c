"""Linear analysis with python-control: closed-loop gains, loop margins, Bode plots.

Three views of the pitch loop, each on the frozen (linearised) plant:

- :func:`sigma_grid`: the largest singular value of the closed loop
  T_zw(j omega) of the synthesis (generalised plant of Fig. 4 closed with the
  LPV controller, lower LFT, u = K y) over the scheduling grid; its peak is
  bounded by gamma (Theorem 2) for a valid certificate.
- :func:`loop_margins`: gain and phase margins of the pitch loop broken at the
  plant input (the collective pitch reference), against the wind speed, at a
  given air content, for the LPV controllers and the PIs.
- :func:`loop_frequency_response`: the loop gain L(j omega) for Bode plots.

The physical plant (:func:`physical_plant`) is the drive train, pitch and
input lag of (2)-(5) linearised at the exact operating point of each wind
speed (:func:`wtftc.turbine.operating_point.operating_point`, not the affine
fit of the synthesis model), with omega_n and zeta of the pitch actuator at
the air content by (6): u = beta_ref deviation [rad] ->
y = [omega_g, omega_r, beta] deviations [rad/s, rad/s, rad]. The weights of
Fig. 4 do not enter y and are dropped. The pitch delay t_d is the first-order
lag of the synthesis model (phase error below 0.3 deg at 5 rad/s for
t_d = 0.05 s against a pure delay).

Sign convention: every controller here is u = K(s) y (positive feedback, as
the run time applies it). For the PI, K = +(K_p + K_i/s)*pi/180 on omega_g: a
positive speed error raises the pitch, and dT_a/dbeta < 0 closes the loop
negatively through the plant. The loop gain in the usual negative-feedback
convention is L(s) = -K(s) P(s); the margins are those of L.

The PI loop here is assembled independently of any tuning rule module (e.g. a
margin-based PI tuning in :mod:`wtftc.control`); the two should agree and can
be pinned together by a test once both exist.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, (2)-(6), Fig. 4, Theorem 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "physical_plant",
    "controller_statespace",
    "LoopMargins",
    "loop_margins",
    "margins_table",
    "loop_frequency_response",
    "sigma_grid",
    "analysis_controllers",
]

_Y = ("omega_g", "omega_r", "beta")


def physical_plant(turbine, v: float, air_content_pct: float, surface=None):
    """Linearised pitch-to-measurement plant at wind ``v`` [m/s] and ``air_content_pct`` [%].

    Returns a ``control.StateSpace`` with input ``beta_ref`` [rad] and outputs
    ``omega_g`` [rad/s], ``omega_r`` [rad/s], ``beta`` [rad] (deviations from
    the operating point), states omega_r, omega_g, theta_delta, beta,
    beta_dot, u_d (the lagged pitch reference).
    """
    import control

    from wtftc.lpv.model import STATE_NAMES, physical_matrices
    from wtftc.lpv.settings import LPVWeights
    from wtftc.turbine.aero import load_surface
    from wtftc.turbine.operating_point import operating_point

    surface = surface if surface is not None else load_surface(turbine.aerodynamics)
    op = operating_point(float(v), turbine, surface)
    p = turbine.pitch
    alpha = p.alpha_from_air_content(float(air_content_pct))
    wn, ze = p.omega_n(alpha), p.zeta(alpha)
    A, _, B2, _, C2, *_ = physical_matrices(turbine, LPVWeights(), op.dTa_domega_r, op.dTa_dbeta, op.dTa_dv,
                                            wn * wn, 2.0 * ze * wn)
    k = 6  # the physical states; the weight states (W_D, W_S, W_M) do not reach y
    return control.ss(A[:k, :k], B2[:k], C2[:, :k], np.zeros((3, 1)), inputs=["beta_ref"], outputs=list(_Y),
                      states=list(STATE_NAMES[:k]), name="P_turbine")


def theta_f_at(turbine, air_content_pct: float) -> float:
    """omega_n^2 of the pitch actuator at an air content [rad^2/s^2], (6b)."""
    p = turbine.pitch
    return p.omega_n(p.alpha_from_air_content(float(air_content_pct))) ** 2


def _pi_statespace(cfg, turbine, v: float, surface):
    """The reference PI at wind v as u = K y (SI): beta_ref [rad] from omega_g [rad/s]."""
    import control

    from wtftc.turbine.operating_point import operating_point

    f = 1.0
    if getattr(cfg, "scheduled", False):
        from wtftc.control.pi import gain_schedule

        sb, sf = gain_schedule(turbine, surface, reference_wind=cfg.schedule_reference_wind_m_s)
        # the run time interpolates at the integrator pitch: at steady state, beta_op(v)
        f = float(np.interp(math.degrees(operating_point(float(v), turbine, surface).beta), sb, sf))
    from wtftc.control.pi_tuning import pi_gains

    g = pi_gains(cfg, turbine, surface)  # the gains the simulation runs: tuning.rule margins is tuned for this turbine
    d = math.pi / 180.0
    # beta_ref = (K_p + K_i/s) * (omega_g - omega_g,nom) [deg]: x' = e, u = K_i x + K_p e
    return control.ss([[0.0]], [[1.0, 0.0, 0.0]], [[f * g.ki * d]], [[f * g.kp * d, 0.0, 0.0]],
                      inputs=list(_Y), outputs=["beta_ref"], states=["x_I"], name=f"K_{cfg.name}")


def controller_statespace(entry: dict, turbine, v: float, air_content_pct: float, surface):
    """The controller of an :func:`analysis_controllers` entry at (v, air) as u = K y in SI."""
    if entry["type"] == "lpv":
        c = entry["controller"]
        p = {}
        for q in c.parameters:
            if q.name == "theta_op":
                p[q.name] = float(v)
            elif q.measured:  # theta_f: the AFTC schedules on the (here: perfect) diagnosis
                p[q.name] = theta_f_at(turbine, air_content_pct)
        return c.to_statespace(p, units="SI")
    return _pi_statespace(entry["config"], turbine, v, surface)


def analysis_controllers(names: list[str] | None = None, *, root: Path,
                         skipped: list[str] | None = None, turbine=None) -> list[dict]:
    """Controllers to analyse: each ``{"name", "type", "config", "controller" (LPV: Controller)}``.

    ``names=None``: every controller config on the search path; LPV configs that
    reuse another's synthesis (``synthesis_of``) are left out (same linear
    controller), and so are LPV controllers not synthesised yet (their names
    are appended to ``skipped``). LPV controllers are read from
    ``root/results/controllers/<name>.h5`` (``root``: the results root; for another
    ``turbine``: ``<name>@<turbine>.h5``); they are never synthesised here. A compiled
    controller (type ``rosco``) has no linear model: its entry has type
    ``rosco`` and the caller leaves it out.

    Raises
    ------
    wtftc.errors.WtftcError
        A *named* LPV controller has not been synthesised (run ``wtftc synthesize``).
    """
    from wtftc.api import read_controller
    from wtftc.cache import stable_path
    from wtftc.config import available, load_controller
    from wtftc.errors import WtftcError

    out = []
    for name in names or available("controller"):
        cfg = load_controller(name)
        if getattr(cfg, "type", None) == "lpv":
            if names is None and getattr(cfg, "synthesis_of", None):
                continue
            target = cfg.synthesis_of or cfg.name
            path = stable_path(target, root, turbine=turbine)
            if not path.exists():
                if names is None:
                    if skipped is not None:
                        skipped.append(cfg.name)
                    continue
                tb = "" if turbine is None else f" --turbine {turbine.name}"
                raise WtftcError(f"controller '{name}' is not synthesised: no {path} "
                                 f"(run: wtftc synthesize --controller {target}{tb})")
            out.append({"name": cfg.name, "type": "lpv", "config": cfg, "controller": read_controller(path)})
        else:
            out.append({"name": cfg.name, "type": str(getattr(cfg, "type", "reference")), "config": cfg,
                        "controller": None})
    return out


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop: gain margin [-] (and in dB), phase margin [deg], their frequencies [rad/s].

    ``stable`` is the closed loop's stability (all poles in the open left half
    plane); margins of an unstable loop are reported but mean little.
    ``gm`` is inf when the phase never crosses -180 deg.
    """

    gm: float
    pm_deg: float
    w_gm: float
    w_pm: float
    stable: bool
    max_pole_real: float

    @property
    def gm_db(self) -> float:
        """Gain margin [dB]."""
        return 20.0 * math.log10(self.gm) if self.gm > 0 and math.isfinite(self.gm) else math.inf


def loop_margins(K, P) -> LoopMargins:
    """Margins of the loop u = K y around P, broken at the plant input: L = -K P."""
    import control

    L = -(K * P)
    with np.errstate(all="ignore"):
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=False)
    cl = control.feedback(P, K, sign=1)
    poles = np.asarray(cl.poles())
    mr = float(poles.real.max()) if poles.size else -math.inf
    def f(x):
        return float(x) if x is not None and np.isfinite(x) else math.inf

    return LoopMargins(gm=f(gm), pm_deg=f(pm), w_gm=f(wpc), w_pm=f(wgc), stable=mr < 0.0, max_pole_real=mr)


def margins_table(entries: list[dict], turbine, *, winds=None, air_contents=(7.0, 15.0)):
    """Loop margins of every controller against wind speed and air content, as a DataFrame.

    Columns: controller, air_content_pct [%], wind_m_s [m/s], gm [-], gm_db [dB],
    pm_deg [deg], w_gm [rad/s], w_pm [rad/s] (crossover), stable, max_pole_real [1/s].
    """
    import pandas as pd

    from wtftc.turbine.aero import load_surface

    surface = load_surface(turbine.aerodynamics)
    winds = np.arange(18.0, 25.0001, 0.5) if winds is None else np.asarray(winds, float)
    rows = []
    for air in air_contents:
        for v in winds:
            P = physical_plant(turbine, float(v), float(air), surface)
            for e in entries:
                m = loop_margins(controller_statespace(e, turbine, float(v), float(air), surface), P)
                rows.append({"controller": e["name"], "air_content_pct": float(air), "wind_m_s": float(v),
                             "gm": m.gm, "gm_db": m.gm_db, "pm_deg": m.pm_deg, "w_gm": m.w_gm, "w_pm": m.w_pm,
                             "stable": m.stable, "max_pole_real": m.max_pole_real})
    df = pd.DataFrame(rows)
    df.attrs["units"] = {"air_content_pct": "%", "wind_m_s": "m/s", "gm": "1", "gm_db": "dB", "pm_deg": "deg",
                         "w_gm": "rad/s", "w_pm": "rad/s", "max_pole_real": "1/s"}
    return df


def loop_frequency_response(entry: dict, turbine, v: float, air_content_pct: float, omega) -> np.ndarray:
    """L(j omega) = -K P at (v, air) for the frequencies ``omega`` [rad/s] (complex array)."""
    import control

    from wtftc.turbine.aero import load_surface

    surface = load_surface(turbine.aerodynamics)
    P = physical_plant(turbine, v, air_content_pct, surface)
    L = -(controller_statespace(entry, turbine, v, air_content_pct, surface) * P)
    resp = control.frequency_response(L, np.asarray(omega, float))
    return np.asarray(resp.complex).reshape(-1)


def sigma_grid(controller, omega, *, n_grid: int = 5) -> dict[str, Any]:
    """sigma_max(T_zw(j omega)) of the synthesis closed loop on an n_grid x n_grid scheduling grid.

    Parameters
    ----------
    controller : wtftc.api.Controller
    omega : array of frequencies [rad/s]
    n_grid : int
        Points per parameter (corners included).

    Returns
    -------
    dict
        ``points`` (list of parameter dicts), ``sigma`` (n_points x n_omega),
        ``gamma`` (the bound at each point, :meth:`gamma_at`), ``peak`` (max
        over omega at each point), ``stable`` (closed-loop stability per point).
    """
    import control

    from wtftc.lpv.verify import closed_loop

    if n_grid < 2:
        raise ValueError(f"n_grid: expected >= 2 points per parameter (got {n_grid})")
    omega = np.asarray(omega, float)
    axes = [np.linspace(q.range[0], q.range[1], n_grid) for q in controller.parameters]
    grids = np.meshgrid(*axes, indexing="ij")
    points = [{q.name: float(g.flat[i]) for q, g in zip(controller.parameters, grids, strict=True)}
              for i in range(grids[0].size)]
    sig, gam, stable = [], [], []
    for p in points:
        P = controller.generalized_plant(p)
        K = controller.controller(p)  # uses the measured entries of p only (the PFTC: theta_op)
        Acl, Bcl, Ccl, Dcl = closed_loop(P, K)
        G = control.ss(Acl, Bcl, Ccl, Dcl)
        stable.append(bool(np.linalg.eigvals(Acl).real.max() < 0))
        sv = control.singular_values_response(G, omega)
        sig.append(np.asarray(sv.magnitude)[0].reshape(-1))
        gam.append(controller.gamma_at(p))
    sig = np.array(sig)
    return {"points": points, "omega": omega, "sigma": sig, "gamma": np.array(gam), "peak": sig.max(axis=1),
            "stable": np.array(stable)}
