"""Reference PI pitch controller (the benchmark's full-load baseline).

Collective pitch from the generator-speed error, with constant generator
torque (paper Sec. IV; Odgaard et al. 2009):

    e      = omega_g,meas - omega_g,nom                 [rad/s]
    I_k    = clip(I_{k-1} + K_i*T_s*e_k, beta_min, beta_max)   [deg]
    beta_r = clip(K_p*e_k + I_k, beta_min, beta_max)    [deg]

The integrator clamp is the anti-windup. Gains are in deg/(rad/s) and
deg/(rad/s)/s as in the benchmark (K_p = 4, K_i = 1).

Parameter vector layout (``params``), all float64:

    0 K_p [deg/(rad/s)]        1 K_i [deg/(rad s)]
    2 omega_g,nom [rad/s]      3 beta_min [deg]      4 beta_max [deg]
    5 T_g,ref [N m]            6 scheduled (0 or 1)
    7 n_sched (number of schedule points, 0 if unscheduled)
    8 .. 8+n_sched-1          schedule pitch breakpoints beta [deg]
    8+n_sched .. 8+2n_sched-1 gain factors at those breakpoints [-]

When scheduled, both gains are multiplied by the factor interpolated at the
current integrator pitch (industry practice: gains scale with
1/|dT_a/dbeta| along the operating trajectory). :func:`gain_schedule`
tabulates the factor f(v) = dT_a/dbeta(v_ref) / dT_a/dbeta(v) against the
steady pitch beta_op(v), so the loop gain K_p*dT_a/dbeta stays what it is at
v_ref (default 18 m/s, where the unscheduled gains apply unchanged).

State vector (``state0``): ``[I]`` the integrator [deg].

References
----------
.. [1] P. F. Odgaard, J. Stoustrup, M. Kinnaert, "Fault tolerant control of
   wind turbines - a benchmark model", 2009, Sec. 4 (baseline controller).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from wtftc.control._nb import interp
from wtftc.control.interface import KIND_PI, U_T_G, Y_OMEGA_G, Y_TS, ControllerSpec

__all__ = ["pi_step", "reference_pi", "gain_schedule", "reference_pi_from_config", "start_pitch"]


@nb.njit(cache=True)
def pi_step(t, y, state, params, u):
    """Kernel step of the reference PI; see the module docstring for layouts."""
    kp = params[0]
    ki = params[1]
    w_nom = params[2]
    b_lo = params[3]
    b_hi = params[4]
    ts = y[Y_TS]
    if params[6] > 0.5:
        n = int(params[7])
        f = interp(state[0], params[8 : 8 + n], params[8 + n : 8 + 2 * n])
        kp = kp * f
        ki = ki * f
    e = y[Y_OMEGA_G] - w_nom  # generator speed error [rad/s]
    integ = state[0] + ki * ts * e
    integ = min(max(integ, b_lo), b_hi)  # anti-windup clamp [deg]
    state[0] = integ
    b = min(max(kp * e + integ, b_lo), b_hi)  # [deg]
    br = b * math.pi / 180.0
    u[0] = br
    u[1] = br
    u[2] = br
    u[U_T_G] = params[5]


def reference_pi(
    *,
    kp: float,
    ki: float,
    rated_generator_speed: float,
    beta_min_deg: float,
    beta_max_deg: float,
    generator_torque: float,
    beta0_deg: float = 0.0,
    schedule_beta_deg: np.ndarray | None = None,
    schedule_factor: np.ndarray | None = None,
    name: str = "reference",
) -> ControllerSpec:
    """Build the kernel spec of the reference PI.

    Every value comes from the caller (the config, the turbine): no default is
    written here a second time (:func:`reference_pi_from_config`).

    Parameters
    ----------
    kp, ki : float
        Proportional [deg/(rad/s)] and integral [deg/(rad/s)/s] gains.
    rated_generator_speed : float
        Speed reference omega_g,nom [rad/s].
    beta_min_deg, beta_max_deg : float
        Output and integrator clamp [deg].
    generator_torque : float
        Constant full-load torque reference [N m].
    beta0_deg : float
        Initial integrator value [deg] (the steady pitch at the initial wind).
    schedule_beta_deg, schedule_factor : numpy.ndarray, optional
        Gain schedule: factor [-] against pitch [deg]. None: unscheduled.
    """
    if schedule_beta_deg is None:
        sched = np.zeros(0)
        flag, n = 0.0, 0
    else:
        sb = np.asarray(schedule_beta_deg, float)
        sf = np.asarray(schedule_factor, float)
        if sb.shape != sf.shape or sb.ndim != 1 or sb.size < 2 or np.any(np.diff(sb) <= 0):
            raise ValueError("schedule needs increasing pitch breakpoints and matching factors")
        sched = np.concatenate([sb, sf])
        flag, n = 1.0, sb.size
    p = np.concatenate(
        [[kp, ki, rated_generator_speed, beta_min_deg, beta_max_deg, generator_torque, flag, n], sched]
    ).astype(np.float64)
    return ControllerSpec(
        name=name,
        kind=KIND_PI,
        params=p,
        state0=np.array([beta0_deg], dtype=np.float64),
        info={"kp": kp, "ki": ki, "scheduled": bool(flag)},
    )


def gain_schedule(
    turbine, surface, *, reference_wind: float = 18.0, winds: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Gain-scheduling table of the PI along the steady full-load trajectory.

    Parameters
    ----------
    turbine : wtftc.params.Turbine
    surface : wtftc.turbine.aero.CpSurface
    reference_wind : float
        v_ref [m/s] where the factor is 1 (the nominal gains apply).
    winds : numpy.ndarray, optional
        Wind grid [m/s] of the table (default 12 to 30 m/s, 0.5 m/s steps;
        points whose steady pitch is not increasing are dropped).

    Returns
    -------
    beta_deg : numpy.ndarray
        Steady pitch beta_op(v) [deg], increasing.
    factor : numpy.ndarray
        dT_a/dbeta(v_ref) / dT_a/dbeta(v) [-] at those pitches.
    """
    from wtftc.turbine.operating_point import operating_point, operating_trajectory

    v = np.arange(12.0, 30.0001, 0.5) if winds is None else np.asarray(winds, float)
    ok_v = []
    for vi in v:  # drop winds without a full-load operating point (below rated)
        try:
            operating_point(float(vi), turbine, surface)
        except ValueError:
            continue
        ok_v.append(vi)
    traj = operating_trajectory(np.asarray(ok_v), turbine, surface)
    beta = np.degrees(np.asarray(traj["beta"], float))
    dtdb = np.asarray(traj["dTa_dbeta"], float)
    ref = operating_point(float(reference_wind), turbine, surface).dTa_dbeta
    ok = np.isfinite(beta) & np.isfinite(dtdb) & (dtdb < 0)
    beta, dtdb = beta[ok], dtdb[ok]
    keep = np.concatenate([[True], np.diff(beta) > 1e-6])
    keep = keep & (np.maximum.accumulate(beta) == beta)
    beta, dtdb = beta[keep], dtdb[keep]
    if beta.size < 2:
        raise ValueError("gain schedule: fewer than two valid points on the operating trajectory")
    return beta, ref / dtdb


#: Sources of :func:`start_pitch`'s result (the operating point and the turbine model), in its record's key.
START_PITCH_SOURCES = ("control/pi.py", "turbine", "params.py")
_START_FORMAT = 1
_START_PITCHES: dict[str, float] = {}  # by start_pitch_key: held per process once read or computed


def start_pitch_key(initial_wind: float, turbine, surface) -> str:
    """Content address [hex] of :func:`start_pitch`'s result: the wind, turbine, surface data and code."""
    from wtftc._store import turbine_surface_key

    return turbine_surface_key(_START_FORMAT, START_PITCH_SOURCES, turbine, surface, repr(float(initial_wind)))


def start_pitch(initial_wind: float, turbine, surface, *, cache_dir=None) -> float:
    """The reference PI's starting pitch [rad]: the steady full-load pitch at ``initial_wind`` [m/s],
    at least beta_min; beta_min below rated (no full-load point, issue 14).

    ``cache_dir``: where the result is kept (``start-pitch-<key>.json``, :func:`start_pitch_key`,
    :mod:`wtftc._store`); the float reads back bit-identical, so planning stored cases evaluates
    no Cp (issue 17: a re-run of a stored study then dispatches no compiled code).
    """
    if cache_dir is not None:
        from pathlib import Path

        from wtftc._store import exact_float, kept

        key = start_pitch_key(initial_wind, turbine, surface)
        if key not in _START_PITCHES:  # once per process (as the PI tunings), then from the stored record
            _START_PITCHES[key] = kept(Path(cache_dir) / f"start-pitch-{key}.json", key, _START_FORMAT,
                                       lambda: start_pitch(initial_wind, turbine, surface), exact_float)
        return _START_PITCHES[key]
    from wtftc.turbine.operating_point import operating_point

    try:
        op = operating_point(float(initial_wind), turbine, surface)
        return float(max(op.beta, turbine.pitch.min_angle))
    except ValueError:  # below rated: the pitch starts at its lower limit (issue 14)
        return float(turbine.pitch.min_angle)


def reference_pi_from_config(cfg, turbine, surface, *, initial_wind: float, tuning_cache=None) -> ControllerSpec:
    """The reference PI of a :class:`wtftc.config.ReferenceControllerConfig`.

    Parameters
    ----------
    cfg : ReferenceControllerConfig
        ``kp`` [deg/(rad/s)], ``ki`` [deg/(rad/s)/s] or ``tuning`` (the rule that
        computes them, :mod:`wtftc.control.pi_tuning`), ``scheduled``,
        ``schedule_reference_wind_m_s`` [m/s]. The gains and their margins go
        into ``spec.info`` (recorded with every case).
    turbine : wtftc.params.Turbine
    surface : wtftc.turbine.aero.CpSurface
    initial_wind : float
        Mean wind at t = 0 [m/s]; the integrator starts at its steady pitch.
    tuning_cache : pathlib.Path, optional
        Folder of stored tunings (:func:`wtftc.control.pi_tuning.pi_gains`); None: per process only.
    """
    beta0 = start_pitch(initial_wind, turbine, surface, cache_dir=tuning_cache)
    t_g = turbine.generator.rated_torque  # the constant full-load torque (the torque law overrides it)
    sb = sf = None
    if cfg.scheduled:
        # the schedule spans the winds the tuning rule checked (held flat outside): extrapolating
        # 1/|dT_a/dbeta| toward rated multiplied the gains ~2.5x at 13 m/s and limit-cycled (issue 14)
        lo, hi = cfg.tuning.wind_range_m_s
        n = max(int(round((hi - lo) / cfg.tuning.wind_step_m_s)), 1)
        sb, sf = gain_schedule(turbine, surface, reference_wind=cfg.schedule_reference_wind_m_s,
                               winds=np.linspace(lo, hi, n + 1))
    from wtftc.control.pi_tuning import pi_gains

    tuned = pi_gains(cfg, turbine, surface, cache_dir=tuning_cache)  # the rule's gains (or the fixed ones) and their margins
    p = turbine.pitch
    spec = reference_pi(
        kp=tuned.kp,
        ki=tuned.ki,
        rated_generator_speed=turbine.generator.rated_speed,
        beta_min_deg=p.min_angle_deg,
        beta_max_deg=p.max_angle_deg,
        generator_torque=float(t_g),
        beta0_deg=math.degrees(beta0),
        schedule_beta_deg=sb,
        schedule_factor=sf,
        name=cfg.name,
    )
    spec.info.update(tuned.info())
    return spec
