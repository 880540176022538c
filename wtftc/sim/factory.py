"""Build a kernel-ready controller from its configuration.

:func:`build_controller` turns a controller config (a
:class:`wtftc.config.ReferenceControllerConfig` or
:class:`wtftc.config.LPVControllerConfig`) into the
:class:`~wtftc.control.interface.ControllerSpec` the simulation kernel runs, for
one turbine and one scenario (the scenario's initial mean wind sets the
initial integrator / scheduling state).

Dispatch is on ``cfg.type`` through :data:`BUILDERS`:

- ``"reference"``: the benchmark's PI (:mod:`wtftc.control.pi`), optionally
  gain-scheduled;
- ``"lpv"``: the AFTC / PFTC (:mod:`wtftc.control.lpv_runtime`): the
  synthesised controller ``<root>/results/controllers/<name>.h5``, synthesised
  first if it is missing or stale (:func:`wtftc.cache.ensure_controller`);
- ``"rosco"``: NREL's ROSCO, its compiled library in the loop
  (:mod:`wtftc.control.rosco`, issue 18); it keeps its own torque law.

``root``, the results root (the folder that holds ``results/``), is always
passed in: no builder writes relative to the current folder.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from wtftc.config import synthesis_config
from wtftc.control import lpv_runtime as lr
from wtftc.control.diagnosis_errors import diagnosis_error_params, diagnosis_error_state0
from wtftc.control.fault_estimator import fault_estimator_params, fault_estimator_state0
from wtftc.control.interface import KIND_LPV, ControllerSpec
from wtftc.control.lpv_runtime import lpv_params
from wtftc.control.pi import reference_pi_from_config
from wtftc.control.pi_tuning import tuning_cache_dir
from wtftc.control.torque import torque_params
from wtftc.control.wind_estimator import WS_V_HAT, wind_estimator_params, wind_estimator_state0
from wtftc.errors import ConfigError
from wtftc.params import Scenario, Turbine
from wtftc.turbine.aero import load_surface

__all__ = ["build_controller", "initial_mean_wind", "surface_for", "BUILDERS"]


def surface_for(turbine: Turbine):
    """The Cp surface of ``turbine`` (``load_surface`` loads each model once per process)."""
    return load_surface(turbine.aerodynamics)


def initial_mean_wind(scenario: Scenario) -> float:
    """Mean wind at t = 0 of a scenario [m/s]."""
    m = scenario.wind.mean
    if m.kind == "constant":
        return float(m.speed)
    if m.kind == "piecewise_linear":
        return float(m.speeds[0])
    data = np.loadtxt(m.file, delimiter=",", comments="#", ndmin=2, max_rows=None)
    if data.shape[1] < 2 or data.shape[0] < 1:
        raise ConfigError([f"{m.file}: mean wind CSV needs columns time_s, speed_m_s"])
    return float(data[0, 1])


def _build_reference(cfg: Any, turbine: Turbine, scenario: Scenario, root: Path) -> ControllerSpec:
    spec = reference_pi_from_config(
        cfg, turbine, surface_for(turbine), initial_wind=initial_mean_wind(scenario),
        tuning_cache=tuning_cache_dir(root),
    )
    spec.info.update({"type": "reference"})
    return spec


_FAULT_ESTIMATORS: dict[tuple, np.ndarray] = {}
#: The package files the packed fault estimator depends on: an edit there repacks
FAULT_ESTIMATOR_SOURCES = ("control/fault_estimator.py", "control/fault_estimator_settings.py", "turbine",
                           "params.py", "discretize.py")
_FE_FORMAT = 1


def fault_estimator_key(pitch, sample_time: float, settings, pitch_std_deg) -> str:
    """Content address [hex] of :func:`fault_estimator_params` for these arguments and the code."""
    from wtftc._store import code_digest, content_key

    return content_key(f"format {_FE_FORMAT}", pitch.model_dump_json(), repr(float(sample_time)),
                       "null" if settings is None else settings.model_dump_json(),
                       "null" if pitch_std_deg is None else repr(float(pitch_std_deg)),
                       code_digest(FAULT_ESTIMATOR_SOURCES))


def stored_fault_estimator_params(pitch, sample_time: float, settings, pitch_std_deg, cache_dir: Path) -> np.ndarray:
    """:func:`fault_estimator_params`, kept in ``cache_dir/fault-estimator-<key>.json`` (:mod:`wtftc._store`).

    Packing solves 32 discrete Riccati equations (~0.2 s, and scipy.linalg's import); the stored
    floats read back bit-identical (issue 17). A missing, unreadable or foreign record is
    recomputed and rewritten."""
    from wtftc._store import kept

    def packed(v) -> np.ndarray:
        arr = np.asarray(v, dtype=np.float64)
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"not a packed estimator: shape {arr.shape}")
        return arr

    key = fault_estimator_key(pitch, sample_time, settings, pitch_std_deg)
    return kept(Path(cache_dir) / f"fault-estimator-{key}.json", key, _FE_FORMAT,
                lambda: fault_estimator_params(pitch, sample_time, settings, pitch_std_deg=pitch_std_deg),
                packed, lambda arr: [float(x) for x in arr])


def _fault_estimator_params(pitch, sample_time: float, settings, pitch_std_deg, cache_dir: Path) -> np.ndarray:
    """:func:`stored_fault_estimator_params`, once per process for the same arguments (a copy each call).

    A study builds the AFTC once per scenario with the same pitch system, sample time and
    settings (issue 17)."""
    key = (pitch.model_dump_json(), float(sample_time), None if settings is None else settings.model_dump_json(),
           None if pitch_std_deg is None else float(pitch_std_deg))
    if key not in _FAULT_ESTIMATORS:
        _FAULT_ESTIMATORS[key] = stored_fault_estimator_params(pitch, sample_time, settings, pitch_std_deg, cache_dir)
    return _FAULT_ESTIMATORS[key].copy()


#: LPV controllers read in this process (issue 17), by synthesis config, turbine and results root:
#: (EnsureResult, LoadedController, identity of the two files). A study builds each LPV controller
#: once per scenario, and the cache check and the HDF5 read took ~21 of the ~24 ms of a build. An
#: entry counts only while both files keep their identity (:func:`_file_identity`), so a controller
#: synthesised or repaired since is read and checked again. At most :data:`LOADED_KEPT` entries.
_LOADED: OrderedDict[tuple, tuple] = OrderedDict()
LOADED_KEPT = 64


def _file_identity(path: Path) -> tuple:
    """(resolved path, inode, size [B], mtime [ns]): a file replaced (atomic rename) or rewritten differs."""
    st = path.stat()
    return str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns


def _ensured_controller(synth: Any, turbine: Turbine, root: Path):
    """(EnsureResult, LoadedController) of ``synth`` on ``turbine``: :func:`wtftc.cache.ensure_controller`
    and :func:`wtftc.lpv.controller.load_controller`, once per process while the files are unchanged."""
    # the cache service and the file reader import the SDP stack (cvxpy): only an LPV run needs it
    from wtftc.cache import ensure_controller
    from wtftc.lpv.controller import load_controller
    from wtftc.lpv.verify import verify_file

    key = (synth.model_dump_json(), turbine.model_dump_json(), str(Path(root).resolve()))
    hit = _LOADED.get(key)
    if hit is not None:
        res, ctrl, ident = hit
        try:
            if ident == (_file_identity(res.path), _file_identity(res.entry)):
                _LOADED.move_to_end(key)
                return res, ctrl
        except OSError:  # a file gone: check (and rebuild) below
            pass
    res = ensure_controller(synth, turbine, root=root, verify_fn=lambda p: verify_file(p))
    ctrl = load_controller(res.path)
    _LOADED[key] = (res, ctrl, (_file_identity(res.path), _file_identity(res.entry)))
    _LOADED.move_to_end(key)
    while len(_LOADED) > LOADED_KEPT:
        _LOADED.popitem(last=False)
    return res, ctrl


def _build_lpv(cfg: Any, turbine: Turbine, scenario: Scenario, root: Path) -> ControllerSpec:
    """Kernel spec for an LPV controller config: loads (or synthesises) ``root/results/controllers/NAME.h5``.

    With ``synthesis_of: BASE`` the synthesised controller of BASE is used
    (``results/controllers/BASE.h5``, BASE's cache key) with ``cfg.runtime``.
    For the AFTC the fault estimator is always packed and the scenario's
    ``diagnosis_error`` (if any) is applied to the scheduled theta_f.
    """
    synth = synthesis_config(cfg)
    res, ctrl = _ensured_controller(synth, turbine, root)
    rt = cfg.runtime
    active = cfg.fault_tolerance != "passive"
    if not active:  # PFTC: no fault information reaches the controller (issue 6)
        rt = rt.model_copy(update={"fault_source": "fault_free"})
    wp = fp = dp = None
    v0 = initial_mean_wind(scenario)
    if rt.wind_source == "estimator":
        wp = wind_estimator_params(turbine, surface_for(turbine), v_range=ctrl.parameters[0].range)
    if active:  # the estimator runs whatever the source (docs/diagnosis.md)
        fp = _fault_estimator_params(turbine.pitch, turbine.measurement.sample_time, rt.fault_estimator,
                                     turbine.measurement.pitch_std_deg, tuning_cache_dir(root))
    err = getattr(scenario, "diagnosis_error", None)
    if active and err is not None and err.kind != "none":
        dp = diagnosis_error_params(err, turbine.pitch, turbine.measurement.sample_time)
    p = turbine.pitch
    params, n = lpv_params(
        ctrl, wind_source=rt.wind_source, fault_source=rt.fault_source, discretization=rt.discretization,
        beta_limits=(p.min_angle, p.max_angle), wind_params=wp, fault_params=fp, diagnosis_params=dp,
        offset_time_constant=rt.offset_time_constant_s,
    )
    f0 = ctrl.parameters[1].range[1]  # fault-free omega_n,0^2 until the first sample
    extra = np.zeros(lr.N_S_EXTRA)
    extra[lr.S_BETA_REF] = np.interp(v0, ctrl.trajectory["v"], ctrl.trajectory["beta"])
    extra[lr.S_V_OFF] = v0
    extra[lr.S_THETA_F] = f0
    extra[lr.S_LATCH] = 0.0
    parts = [np.zeros(n), extra]
    off = n + lr.N_S_EXTRA
    if wp is not None:
        ws = wind_estimator_state0(wp, v0)
        params[lr.H_WIND_STATE], params[lr.H_WIND_STATE_LEN] = off, ws.size
        parts.append(ws)
        off += ws.size
    if fp is not None:
        fs = fault_estimator_state0(fp)
        params[lr.H_FAULT_STATE], params[lr.H_FAULT_STATE_LEN] = off, fs.size
        parts.append(fs)
        off += fs.size
    if dp is not None:
        ds = diagnosis_error_state0(dp)
        params[lr.H_DIAG_STATE], params[lr.H_DIAG_STATE_LEN] = off, ds.size
        parts.append(ds)
        off += ds.size
    # the per-sample work area of the S-form step (issue 17: no allocation per sample)
    params[lr.H_SCRATCH] = off
    n_w = lr.scratch_len.py_func(n)  # the compiled function's Python body: planning dispatches no numba code
    parts.append(np.zeros(n_w))
    off += n_w
    state0 = np.concatenate([np.asarray(x, float) for x in parts])
    return ControllerSpec(
        name=cfg.name, kind=KIND_LPV, params=params, state0=state0,
        info={"type": "lpv", "gamma": ctrl.gamma, "file": str(res.path), "synthesis_of": synth.name,
              "wind_source": rt.wind_source, "fault_source": rt.fault_source, "discretization": rt.discretization,
              "diagnosis_error": "none" if dp is None else err.kind, "theta_f_index": n + lr.S_THETA_F,
              # state entries the kernel stores with the series (issue 16): the wind estimate
              # and the omega_n^2 scheduled on (AFTC only)
              "record": {**({"v_hat": int(params[lr.H_WIND_STATE]) + WS_V_HAT} if wp is not None else {}),
                         **({"theta_f_hat": n + lr.S_THETA_F} if rt.fault_source != "fault_free" else {})}},
    )


def _build_rosco(cfg: Any, turbine: Turbine, scenario: Scenario, root: Path) -> ControllerSpec:  # noqa: ARG001
    """ROSCO's compiled controller through the Bladed interface (issue 18, :mod:`wtftc.control.rosco`)."""
    from wtftc.control.rosco import build_rosco_controller

    return build_rosco_controller(cfg, turbine, scenario)


#: Builders by ``cfg.type``: ``builder(cfg, turbine, scenario, root)``.
BUILDERS: dict[str, Callable[[Any, Turbine, Scenario, Path], ControllerSpec]] = {
    "reference": _build_reference,
    "lpv": _build_lpv,
    "rosco": _build_rosco,
}
#: Types that run their own generator-torque law (the turbine's is not applied).
OWN_TORQUE_LAW = frozenset({"rosco"})


def build_controller(cfg: Any, turbine: Turbine, scenario: Scenario, *, root: Path) -> ControllerSpec:
    """Kernel-ready controller for ``cfg`` on ``turbine`` in ``scenario``.

    Parameters
    ----------
    cfg : ReferenceControllerConfig or LPVControllerConfig
        A validated controller config (``cfg.type`` selects the builder).
    turbine : wtftc.params.Turbine
    scenario : wtftc.params.Scenario
    root : Path
        The results root: an LPV controller is read from (or synthesised into)
        ``root/results/controllers/``.

    Raises
    ------
    ConfigError
        Unknown controller type.
    """
    kind = getattr(cfg, "type", None)
    try:
        builder = BUILDERS[kind]
    except KeyError:
        raise ConfigError(
            [f"controller '{getattr(cfg, 'name', '?')}': type: unknown controller type "
             f"'{kind}' (expected one of {', '.join(sorted(BUILDERS))})"]
        ) from None
    spec = builder(cfg, turbine, scenario, Path(root))
    if kind in OWN_TORQUE_LAW:
        return spec
    # every pitch controller runs with the turbine's torque law (partial load, issue 14)
    return replace(spec, torque_params=torque_params(turbine, surface_for(turbine), cache_dir=tuning_cache_dir(root)))
