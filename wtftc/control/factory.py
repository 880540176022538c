"""Build a kernel-ready controller from its configuration.

:func:`build_controller` turns a controller config (a
:class:`wtftc.config.ReferenceControllerConfig` or
:class:`wtftc.config.LPVControllerConfig`) into the
:class:`~wtftc.sim.interface.ControllerSpec` the simulation kernel runs, for
one turbine and one scenario (the scenario's initial mean wind sets the
initial integrator / scheduling state).

Dispatch is on ``cfg.type`` through :data:`BUILDERS`:

- ``"reference"``: the benchmark's PI (:mod:`wtftc.control.pi`), optionally
  gain-scheduled;
- ``"lpv"``: the AFTC / PFTC; :func:`_build_lpv` is the hook the LPV work
  fills (it loads ``results/controllers/<name>.h5``);
- ``"rosco"``: NREL's ROSCO, its compiled library in the loop
  (:mod:`wtftc.control.rosco`, issue 18); it keeps its own torque law.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from wtftc.errors import ConfigError, WtftcError
from wtftc.params import Scenario, Turbine
from wtftc.sim.interface import ControllerSpec

__all__ = ["build_controller", "initial_mean_wind", "surface_for", "BUILDERS"]


def surface_for(turbine: Turbine):
    """The Cp surface of ``turbine`` (``load_surface`` loads each model once per process)."""
    from wtftc.turbine.aero import load_surface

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


def _build_reference(cfg: Any, turbine: Turbine, scenario: Scenario) -> ControllerSpec:
    from wtftc.control.pi import reference_pi_from_config

    spec = reference_pi_from_config(
        cfg, turbine, surface_for(turbine), initial_wind=initial_mean_wind(scenario)
    )
    spec.info.update({"type": "reference"})
    return spec


def _build_lpv(cfg: Any, turbine: Turbine, scenario: Scenario) -> ControllerSpec:
    """Hook for the LPV controllers (AFTC / PFTC): filled by the LPV work.

    It must return a ``ControllerSpec`` with ``kind=KIND_LPV`` built from the
    synthesised controller ``results/controllers/<cfg.name>.h5`` and, for the
    estimator sources in ``cfg.runtime``, the packed estimator parameters
    (:func:`wtftc.control.wind_estimator.wind_estimator_params`, the fault
    estimator).
    """
    try:
        from wtftc.control.lpv_runtime import build_lpv_controller  # type: ignore[attr-defined]
    except ImportError:
        raise WtftcError(
            f"controller '{cfg.name}': LPV controllers are not available yet "
            "(wtftc.control.lpv_runtime.build_lpv_controller is missing; issue 5)"
        ) from None
    return build_lpv_controller(cfg, turbine, scenario)


def _build_rosco(cfg: Any, turbine: Turbine, scenario: Scenario) -> ControllerSpec:
    """ROSCO's compiled controller through the Bladed interface (issue 18, :mod:`wtftc.control.rosco`)."""
    from wtftc.control.rosco import build_rosco_controller

    return build_rosco_controller(cfg, turbine, scenario)


#: Builders by ``cfg.type``.
BUILDERS: dict[str, Callable[[Any, Turbine, Scenario], ControllerSpec]] = {
    "reference": _build_reference,
    "lpv": _build_lpv,
    "rosco": _build_rosco,
}
#: Types that run their own generator-torque law (the turbine's is not applied).
OWN_TORQUE_LAW = frozenset({"rosco"})


def build_controller(cfg: Any, turbine: Turbine, scenario: Scenario) -> ControllerSpec:
    """Kernel-ready controller for ``cfg`` on ``turbine`` in ``scenario``.

    Parameters
    ----------
    cfg : ReferenceControllerConfig or LPVControllerConfig
        A validated controller config (``cfg.type`` selects the builder).
    turbine : wtftc.params.Turbine
    scenario : wtftc.params.Scenario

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
    spec = builder(cfg, turbine, scenario)
    if kind in OWN_TORQUE_LAW:
        return spec
    # every pitch controller runs with the turbine's torque law (partial load, issue 14)
    from dataclasses import replace

    from wtftc.control.torque import torque_params

    return replace(spec, torque_params=torque_params(turbine, surface_for(turbine)))
