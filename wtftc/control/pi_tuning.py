"""Tuning rule of the reference PI: the largest gains that keep stated stability margins.

The paper's PI is "tuned for the fault-free system" with unpublished gains
(Sec. IV). Ours come from a rule anyone can state and check (issue 14):

    Ki = r*Kp with r = ``tuning.ki_over_kp`` [1/s] fixed (default 1/4, the
    benchmark's ratio: K_p = 4, K_i = 1); Kp [deg/(rad/s)] is the largest
    value on a scan (then bisected) for which, at the air content
    ``tuning.air_content_pct`` (7 %: the fault-free system) and at every wind
    of ``tuning.wind_range_m_s`` in steps of ``tuning.wind_step_m_s``, the
    loop below is closed-loop stable with GM >= ``gain_margin_db`` and
    PM >= ``phase_margin_deg``.

The loop is the frozen linearisation at the steady full-load point at v
(:func:`wtftc.turbine.operating_point.operating_point`, exact partial
derivatives, not the LPV model's affine fits) of the plant the kernel
simulates:

    P(s) = omega_g(s)/beta_ref(s) = c (sI - A)^-1 b * exp(-s*(t_d + T_s/2))

- drive train (2)-(4) with the aerodynamic stiffness dT_a/domega_r and the
  pitch sensitivity dT_a/dbeta of (1) (states 0-2 of
  :func:`wtftc.lpv.model.physical_matrices`);
- the pitch actuator (5) at the rule's air content: omega_n^2 and
  2*zeta*omega_n exactly from (6a)-(6b) (not the LPV fit);
- the pitch delay t_d and the zero-order hold of the 100 Hz controller
  (T_s/2) as an exact delay;
- the converter (7): at full load the torque law gives the constant rated
  torque (:mod:`wtftc.control.torque`, region 3), so dT_g/domega_g = 0 and the
  converter is not in the pitch loop; the model carries its path with the
  law's slope, which is zero here.

The tower (not in the paper's model, nor in the LPV design model) is left out.

The controller is C(s) = (pi/180)*(Kp + Ki/s) [rad/(rad/s)] on the speed
error; dT_a/dbeta < 0, so the loop is L(s) = -C(s)*P(s). Scheduled (the
``reference_scheduled`` variant): the gains at v are multiplied by
dT_a/dbeta(v_ref)/dT_a/dbeta(v) as at run time, and the same rule picks Kp at
v_ref.

Margins come from a frequency sweep of the exact response (crossings
refined by Brent's method); closed-loop stability from the eigenvalues of the
loop with a 4th-order Pade delay. ``tests/test_pi_tuning.py`` checks both
against python-control.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wtftc.params import Turbine

__all__ = ["PlantLoop", "LoopMargins", "TuningResult", "plant_loop", "loop_margins", "tune_reference_pi",
           "schedule_factor_at", "pade", "pi_gains", "margins_table", "tuning_key", "tuning_cache_dir",
           "TUNING_SOURCES"]

_W = np.logspace(-3, 3, 6001)  # frequency grid of the sweep [rad/s]


@dataclass(frozen=True)
class PlantLoop:
    """Frozen plant beta_ref [rad] -> omega_g [rad/s]: x' = A x + b u(t - delay), y = c x.

    Attributes: ``A`` (5 x 5: omega_r, omega_g, theta_Delta, beta, beta_dot), ``b``, ``c``,
    ``delay`` [s] (t_d + T_s/2), ``v`` [m/s], ``air_content_pct`` [%], ``dTa_dbeta`` [N m/rad].
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    delay: float
    v: float
    air_content_pct: float
    dTa_dbeta: float

    @functools.cached_property
    def _modal(self) -> tuple[np.ndarray, np.ndarray]:
        lam, V = np.linalg.eig(self.A)
        return lam, (self.c @ V) * np.linalg.solve(V, self.b)

    @functools.cached_property
    def grid_response(self) -> np.ndarray:
        """P(jw) on the sweep grid ``_W``."""
        return self.response(_W)

    def response(self, w: np.ndarray) -> np.ndarray:
        """P(jw) [(rad/s)/rad] at the frequencies w [rad/s], exact delay."""
        w = np.atleast_1d(np.asarray(w, float))
        lam, r = self._modal
        g = r @ (1.0 / (1j * w[None, :] - lam[:, None]))
        return g * np.exp(-1j * w * self.delay)


@dataclass(frozen=True)
class LoopMargins:
    """Margins of L = -C*P at one wind and air content.

    ``gain_margin_db`` [dB] (inf: no phase crossover), ``phase_margin_deg`` [deg],
    ``crossover_rad_s`` (gain crossover) and ``phase_crossover_rad_s`` [rad/s],
    ``stable`` (closed loop, Pade delay), ``kp`` [deg/(rad/s)], ``ki`` [deg/(rad/s)/s].
    """

    v: float
    air_content_pct: float
    kp: float
    ki: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_rad_s: float
    phase_crossover_rad_s: float
    stable: bool

    def meets(self, gm_db: float, pm_deg: float) -> bool:
        """True if stable and both margins reach their targets."""
        return self.stable and self.gain_margin_db >= gm_db and self.phase_margin_deg >= pm_deg


@dataclass(frozen=True)
class TuningResult:
    """Gains chosen by the rule and the margins behind them.

    ``kp`` [deg/(rad/s)], ``ki`` [deg/(rad/s)/s] (at v_ref when scheduled), ``rule`` (text),
    ``worst`` (the binding margins over the rule's winds), ``binding`` ('gain margin' or
    'phase margin'), ``table`` (margins at the report points: 7 % and 15 %, 18/21.5/25 m/s).
    """

    kp: float
    ki: float
    rule: str
    worst: LoopMargins
    binding: str
    table: list[LoopMargins] = field(default_factory=list)

    def info(self) -> dict:
        """JSON-ready summary recorded with the results (case file attrs)."""
        return {
            "tuning_rule": self.rule,
            "kp": self.kp,
            "ki": self.ki,
            "binding": self.binding,
            "worst_7pct": _m_dict(self.worst),
            "margins": [_m_dict(m) for m in self.table],
        }


def _m_dict(m: LoopMargins) -> dict:
    return {
        "v_m_s": m.v, "air_content_pct": m.air_content_pct, "gm_db": round(m.gain_margin_db, 3),
        "pm_deg": round(m.phase_margin_deg, 3), "wc_rad_s": round(m.crossover_rad_s, 4), "stable": m.stable,
    }


def plant_loop(turbine: Turbine, surface, v: float, air_content_pct: float) -> PlantLoop:
    """The frozen plant at wind v [m/s] and air content [%] (module docstring)."""
    from wtftc.lpv.model import physical_matrices
    from wtftc.lpv.settings import LPVWeights
    from wtftc.turbine.operating_point import operating_point

    op = operating_point(float(v), turbine, surface)
    p = turbine.pitch
    al = p.alpha_from_air_content(air_content_pct)
    wn, ze = p.omega_n(al), p.zeta(al)  # (6b), (6a)
    A9 = physical_matrices(turbine, LPVWeights(), op.dTa_domega_r, op.dTa_dbeta, op.dTa_dv, wn * wn, 2.0 * ze * wn)[0]
    A = A9[:5, :5].copy()
    b = A9[:5, 5].copy()  # the pitch reference enters (5) through omega_n^2 (the lag state is replaced by the delay)
    c = np.zeros(5)
    c[1] = 1.0
    # converter path: dT_g/domega_g of the torque law at rated speed (zero in region 3), through (7)
    slope = _torque_slope(turbine, surface)
    A[1, 1] -= slope / turbine.drive_train.generator_inertia
    delay = p.delay + 0.5 * turbine.measurement.sample_time
    return PlantLoop(A=A, b=b, c=c, delay=delay, v=float(v), air_content_pct=float(air_content_pct),
                     dTa_dbeta=op.dTa_dbeta)


def _torque_slope(turbine: Turbine, surface) -> float:
    """dT_g/domega_g [N m s/rad] of the torque law at rated speed (region 3: 0)."""
    from wtftc.control.torque import TQ_W3, torque_params

    tq = torque_params(turbine, surface)
    if tq.size == 0 or turbine.generator.rated_speed >= tq[TQ_W3]:
        return 0.0
    raise ValueError("the torque law is not flat at rated speed: the transition ends above omega_g,nom")


def pade(tau: float, order: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """State-space (A, B, C, D) of the order-n Pade approximant of exp(-s*tau)."""
    if tau <= 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    n = order
    c = [math.factorial(2 * n - k) * math.factorial(n) / (math.factorial(2 * n) * math.factorial(k)
                                                         * math.factorial(n - k)) for k in range(n + 1)]
    num = np.array([c[k] * (-tau) ** k for k in range(n + 1)])[::-1]  # highest power first
    den = np.array([c[k] * tau**k for k in range(n + 1)])[::-1]
    num, den = num / den[0], den / den[0]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    d = num[0]
    C = (num[1:] - d * den[1:]).reshape(1, n)
    return A, B, C, float(d)


def _closed_loop_stable(loop: PlantLoop, kp_rad: float, ki_rad: float) -> bool:
    """All closed-loop eigenvalues in Re < 0 (delay as a 4th-order Pade approximant).

    beta_ref = Kp*e + Ki*xi, xi' = e, e = omega_g (deviation): states [x (plant), z (delay), xi].
    """
    Ad, Bd, Cd, Dd = pade(loop.delay)
    n, m = loop.A.shape[0], Ad.shape[0]
    N = n + m + 1
    K = np.zeros(N)  # u = K @ state
    K[:n] = kp_rad * loop.c
    K[-1] = ki_rad
    M = np.zeros((N, N))
    M[:n, :n] = loop.A
    if m:
        M[:n, n : n + m] = np.outer(loop.b, Cd[0])
        M[n : n + m, n : n + m] = Ad
        M[n : n + m, :] += np.outer(Bd[:, 0], K)
    M[:n, :] += Dd * np.outer(loop.b, K)  # x' = A x + b*(Cd z + Dd u)
    M[-1, :n] = loop.c  # xi' = e
    return bool(np.all(np.linalg.eigvals(M).real < 0.0))


def loop_margins(loop: PlantLoop, kp: float, ki: float) -> LoopMargins:
    """Gain and phase margins of L = -C*P for Kp [deg/(rad/s)], Ki [deg/(rad/s)/s]."""
    # imported here: a stored tuning (the simulate path) needs no scipy.optimize
    from scipy.optimize import brentq

    kpr, kir = math.radians(kp), math.radians(ki)

    def L(w):
        w = np.asarray(w, float)
        return -(kpr + kir / (1j * w)) * loop.response(w)

    lw = -(kpr + kir / (1j * _W)) * loop.grid_response
    mag = np.abs(lw)
    # gain crossovers: |L| = 1
    pms, wcs = [], []
    s = np.log(mag)
    for i in np.nonzero(np.sign(s[:-1]) != np.sign(s[1:]))[0]:
        wc = brentq(lambda x: math.log(abs(L(x)[0])), _W[i], _W[i + 1], xtol=1e-12)
        pms.append(180.0 - abs(math.degrees(np.angle(L(wc)[0]))))  # angular distance from -180 deg
        wcs.append(wc)
    # phase crossovers: Im L = 0 with Re L < 0
    gms, wps = [], []
    im = lw.imag
    for i in np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (lw.real[:-1] < 0))[0]:
        wp = brentq(lambda x: float(L(x)[0].imag), _W[i], _W[i + 1], xtol=1e-12)
        lv = L(wp)[0]
        if lv.real < 0:
            gms.append(-20.0 * math.log10(abs(lv)))
            wps.append(wp)
    if pms:
        j = int(np.argmin(pms))
        pm, wc = pms[j], wcs[j]
    else:
        pm, wc = math.inf, math.nan
    if gms:
        j = int(np.argmin(gms))
        gm, wp = gms[j], wps[j]
    else:
        gm, wp = math.inf, math.nan
    return LoopMargins(v=loop.v, air_content_pct=loop.air_content_pct, kp=kp, ki=ki, gain_margin_db=gm,
                       phase_margin_deg=pm, crossover_rad_s=wc, phase_crossover_rad_s=wp,
                       stable=_closed_loop_stable(loop, kpr, kir))


def schedule_factor_at(turbine: Turbine, surface, v: float, reference_wind: float) -> float:
    """Gain factor dT_a/dbeta(v_ref)/dT_a/dbeta(v) [-] of the scheduled PI at wind v [m/s]."""
    from wtftc.turbine.operating_point import operating_point

    return operating_point(reference_wind, turbine, surface).dTa_dbeta / operating_point(v, turbine, surface).dTa_dbeta


def _winds(tuning) -> np.ndarray:
    lo, hi = tuning.wind_range_m_s
    n = int(round((hi - lo) / tuning.wind_step_m_s))
    return np.linspace(lo, hi, max(n, 1) + 1)


def _binding(ms: list[LoopMargins]) -> LoopMargins:
    """The loop with the smallest margin (GM and PM each taken at their worst wind)."""
    gm = min(ms, key=lambda m: m.gain_margin_db)
    pm = min(ms, key=lambda m: m.phase_margin_deg)
    return LoopMargins(v=gm.v if gm.gain_margin_db < math.inf else pm.v, air_content_pct=gm.air_content_pct,
                       kp=gm.kp, ki=gm.ki, gain_margin_db=gm.gain_margin_db, phase_margin_deg=pm.phase_margin_deg,
                       crossover_rad_s=max(m.crossover_rad_s for m in ms),
                       phase_crossover_rad_s=gm.phase_crossover_rad_s, stable=all(m.stable for m in ms))


def tune_reference_pi(
    tuning, turbine: Turbine, surface, *, scheduled: bool = False, reference_wind: float = 18.0,
    report_winds: tuple[float, ...] = (18.0, 21.5, 25.0), report_air: tuple[float, ...] = (7.0, 15.0),
) -> TuningResult:
    """Apply the margins rule (module docstring) to ``tuning`` (a :class:`wtftc.config.PITuning`).

    Returns the gains [deg/(rad/s)], [deg/(rad/s)/s] (at v_ref when ``scheduled``)
    and the margins at the report points. Raises ValueError when even the
    smallest Kp of the search range misses the targets.
    """
    gm_t, pm_t, r = tuning.gain_margin_db, tuning.phase_margin_deg, tuning.ki_over_kp
    winds = _winds(tuning)
    loops = [plant_loop(turbine, surface, float(v), tuning.air_content_pct) for v in winds]
    fac = [schedule_factor_at(turbine, surface, float(v), reference_wind) if scheduled else 1.0 for v in winds]

    def ok(kp: float) -> bool:
        return _binding_or_unstable(loops, fac, kp, r).meets(gm_t, pm_t)

    lo_k, hi_k = tuning.kp_search_deg_per_rad_s
    scan = np.geomspace(lo_k, hi_k, 61)
    if not ok(float(scan[0])):
        raise ValueError(
            f"tuning: no Kp in [{lo_k:g}, {hi_k:g}] deg/(rad/s) meets GM >= {gm_t:g} dB and PM >= {pm_t:g} deg"
        )
    j = 0
    while j + 1 < scan.size and ok(float(scan[j + 1])):
        j += 1
    if j + 1 == scan.size:
        kp = float(scan[-1])
    else:
        a, b = float(scan[j]), float(scan[j + 1])
        for _ in range(40):  # bisection to 1e-9 relative
            mid = math.sqrt(a * b)
            if ok(mid):
                a = mid
            else:
                b = mid
            if b / a - 1.0 < 1e-9:
                break
        kp = a
    worst = _binding_or_unstable(loops, fac, kp, r)
    binding = "gain margin" if worst.gain_margin_db - gm_t < worst.phase_margin_deg - pm_t else "phase margin"
    table = margins_table(turbine, surface, kp, kp * r, scheduled=scheduled, reference_wind=reference_wind,
                          winds=report_winds, air=report_air)
    rule = (
        f"margins: largest Kp with Ki = {r:g}*Kp and GM >= {gm_t:g} dB, PM >= {pm_t:g} deg at "
        f"{tuning.air_content_pct:g} % air over {winds[0]:g}..{winds[-1]:g} m/s"
        + (f" (scheduled on dT_a/dbeta, gains at {reference_wind:g} m/s)" if scheduled else "")
    )
    return TuningResult(kp=kp, ki=kp * r, rule=rule, worst=worst, binding=binding, table=table)


def _binding_or_unstable(loops, fac, kp: float, r: float) -> LoopMargins:
    ms = [loop_margins(lp, kp * f, kp * r * f) for lp, f in zip(loops, fac, strict=True)]
    return _binding(ms)


def margins_table(
    turbine: Turbine, surface, kp: float, ki: float, *, scheduled: bool = False, reference_wind: float = 18.0,
    winds: tuple[float, ...] = (18.0, 21.5, 25.0), air: tuple[float, ...] = (7.0, 15.0),
) -> list[LoopMargins]:
    """Margins of the PI (Kp [deg/(rad/s)], Ki [deg/(rad/s)/s], scheduled gains at each wind) at each air x wind."""
    out = []
    for a in air:
        for v in winds:
            f = schedule_factor_at(turbine, surface, v, reference_wind) if scheduled else 1.0
            out.append(loop_margins(plant_loop(turbine, surface, v, a), kp * f, ki * f))
    return out


def pi_gains(cfg, turbine: Turbine, surface, *, cache_dir: Path | None = None) -> TuningResult:
    """The gains of a :class:`wtftc.config.ReferenceControllerConfig` and their margins.

    ``tuning.rule: margins``: computed by :func:`tune_reference_pi`; ``fixed``:
    ``kp``, ``ki`` as given, with the same margins (worst over the rule's winds
    at its air content, and the report table). Cached per process, and in
    ``cache_dir`` if given (one JSON file per :func:`tuning_key`, which changes
    with the config, the turbine, the Cp/Ct surface's data and the code the
    result depends on; the stored floats read back bit-identical). An unreadable
    or foreign file there is recomputed and rewritten.
    """
    key = tuning_key(cfg, turbine, surface)
    if key not in _CACHE:
        res = _read_cached(cache_dir, key) if cache_dir is not None else None
        if res is None:
            res = _pi_gains(cfg, turbine, surface)
            if cache_dir is not None:
                _write_cached(cache_dir, key, res)
        _CACHE[key] = res
    return _CACHE[key]


_CACHE: dict[str, TuningResult] = {}


def tuning_cache_dir(root: Path) -> Path:
    """Where :func:`pi_gains` keeps the tunings of results root ``root``: ``results/controllers/tuning``."""
    return Path(root) / "results" / "controllers" / "tuning"

#: The package files the tuning result depends on (the loop model, the operating point, the
#: torque law, the pitch model, the parameter classes): an edit there re-tunes.
TUNING_SOURCES = ("control/pi_tuning.py", "control/torque.py", "lpv/model.py", "lpv/settings.py", "turbine",
                  "params.py", "discretize.py")
_TUNING_FORMAT = 1


def _code_digest() -> str:
    """sha256 of :data:`TUNING_SOURCES` (:func:`wtftc._store.code_digest`, cached there)."""
    from wtftc._store import code_digest

    return code_digest(TUNING_SOURCES)


def tuning_key(cfg, turbine: Turbine, surface) -> str:
    """Content address [hex] of a tuning: config (without its name), turbine, surface data, code."""
    from wtftc._store import content_key

    return content_key(f"format {_TUNING_FORMAT}", cfg.model_dump_json(exclude={"name"}), turbine.model_dump_json(),
                       repr((surface.lambda_range, surface.beta_range)), _code_digest(),
                       data=np.ascontiguousarray(surface.packed, dtype=np.float64).tobytes())


def _read_cached(cache_dir: Path, key: str) -> TuningResult | None:
    try:
        doc = json.loads((Path(cache_dir) / f"{key}.json").read_text())
        if doc.get("key") != key or doc.get("format") != _TUNING_FORMAT:
            return None
        r = doc["result"]
        return TuningResult(kp=float(r["kp"]), ki=float(r["ki"]), rule=str(r["rule"]),
                            worst=LoopMargins(**r["worst"]), binding=str(r["binding"]),
                            table=[LoopMargins(**m) for m in r["table"]])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write_cached(cache_dir: Path, key: str, res: TuningResult) -> None:
    """Atomic write (:func:`wtftc._store.write_json`); a folder that cannot be written is no error."""
    from wtftc._store import write_json

    write_json(Path(cache_dir) / f"{key}.json", {"format": _TUNING_FORMAT, "key": key, "result": dataclasses.asdict(res)})


def _pi_gains(cfg, turbine: Turbine, surface) -> TuningResult:
    tu = cfg.tuning
    v_ref = cfg.schedule_reference_wind_m_s
    if tu.rule == "margins":
        return tune_reference_pi(tu, turbine, surface, scheduled=cfg.scheduled, reference_wind=v_ref)
    winds = _winds(tu)
    loops = [plant_loop(turbine, surface, float(v), tu.air_content_pct) for v in winds]
    ms = []
    for lp in loops:
        f = schedule_factor_at(turbine, surface, lp.v, v_ref) if cfg.scheduled else 1.0
        ms.append(loop_margins(lp, cfg.kp * f, cfg.ki * f))
    worst = _binding(ms)
    binding = "gain margin" if worst.gain_margin_db - tu.gain_margin_db < worst.phase_margin_deg - tu.phase_margin_deg \
        else "phase margin"
    table = margins_table(turbine, surface, cfg.kp, cfg.ki, scheduled=cfg.scheduled, reference_wind=v_ref)
    rule = f"fixed: Kp = {cfg.kp:g}, Ki = {cfg.ki:g} as configured" + (
        f" (scheduled on dT_a/dbeta, gains at {v_ref:g} m/s)" if cfg.scheduled else "")
    return TuningResult(kp=cfg.kp, ki=cfg.ki, rule=rule, worst=worst, binding=binding, table=table)
