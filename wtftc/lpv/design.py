"""From an LPV controller config to a synthesised controller (model + Theorem 2).

This wires :mod:`wtftc.lpv.model` and :mod:`wtftc.lpv.synthesis` together for
the AFTC (both parameters measured), and :mod:`wtftc.lpv.pftc` for the PFTC
(:func:`design_pftc`). It returns plain data that :mod:`wtftc.lpv.store`
writes; it never prints.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

from wtftc.errors import WtftcError
from wtftc.lpv.model import LPVModel, build_lpv_model
from wtftc.lpv.pftc import passive_plant, synthesize_pftc
from wtftc.lpv.synthesis import SynthesisResult, synthesize

__all__ = ["Design", "SynthesisFailed", "model_from_config", "design_controller", "design_pftc"]


class SynthesisFailed(WtftcError):
    """The SDP did not give a usable controller; nothing is cached."""


@dataclass
class Design:
    """A model and its synthesis result."""

    name: str
    fault_tolerance: str
    model: LPVModel
    result: SynthesisResult
    attrs: dict = field(default_factory=dict)  # extra HDF5 attrs (the PFTC's gamma_f, Delta vertices, record)


def model_from_config(cfg, turbine, surface) -> LPVModel:
    """The LPV model for an :class:`wtftc.config.LPVControllerConfig`: its own
    ``weights``, ``scaling``, ``scheduling`` and ``model`` blocks reach the model unchanged."""
    return build_lpv_model(turbine, surface, cfg.weights, cfg.scaling, cfg.scheduling, cfg.model)


def design_controller(cfg, turbine, surface, progress=None) -> Design:
    """Build the model and solve Theorem 2 for an active (AFTC) config.

    ``progress(step)``: the PFTC procedure's steps as they are solved (passive configs).

    Raises
    ------
    SynthesisFailed
        When the solver reports anything but optimal / optimal_inaccurate, with
        the controller name, the status and the likely cause.
    """
    if cfg.fault_tolerance == "passive":
        return design_pftc(cfg, turbine, surface, progress=progress)
    model = model_from_config(cfg, turbine, surface)
    result = synthesize(model.plant, cfg.lyapunov, cfg.solver)
    if not result.has_solution:
        s = result.solves[0]
        cause = {
            "infeasible": "the weights ask for more than any controller can give over the whole "
            "parameter box (try a smaller k_S or k_M, a larger eps_S, or a smaller range)",
            "infeasible_inaccurate": "probably infeasible; numerically hard (check the scaling block)",
            "solver_error": "numerical trouble in the solver (try solver.name: cvxopt, a smaller "
            "solver.norm_bound, or the scaling block)",
            "unbounded": "the problem is unbounded (a bug: gamma is bounded below by 0)",
        }.get(result.status, "see the solver message")
        raise SynthesisFailed(
            f"controller '{cfg.name}': synthesis failed with solver status '{result.status}' "
            f"({s.solver}); likely cause: {cause}. Nothing was cached."
        )
    return Design(cfg.name, cfg.fault_tolerance, model, result)


def design_pftc(cfg, turbine, surface, progress=None):
    """Build the model and run :func:`synthesize_pftc` for a passive config; a :class:`wtftc.lpv.design.Design`.

    theta_f (the model's second parameter, omega_n^2) becomes the unmeasured
    Delta; its fault-free end is the larger omega_n^2 (7 % air, docs/design-notes.md section 2).
    The returned design's ``attrs`` carry gamma_f, the physical Delta
    vertices and the procedure record for the cache file.

    Raises
    ------
    wtftc.lpv.design.SynthesisFailed
        When a step gives no solution, naming the controller, the step, the
        status and the likely cause. Nothing is cached.
    """
    model = model_from_config(cfg, turbine, surface)
    plant = passive_plant(model.plant, 1)
    f_lo, f_hi = model.ranges[1]
    nominal = 1.0  # normalised end of the larger omega_n^2 = fault-free
    passive = cfg.passive
    res = synthesize_pftc(plant, cfg.lyapunov, cfg.solver, passive, delta_nominal=nominal, progress=progress)
    if not res.has_solution:
        cause = {
            "infeasible": "the reliable specification asks for more than the controller can give: raise "
            "passive.gamma_f, try passive.robust: true, or lower k_S / k_M",
            "infeasible_inaccurate": "probably infeasible with the step-1 matrix; try passive.init: X, "
            "or a larger passive.gamma_f",
            "solver_error": "numerical trouble in the solver (try solver.name: cvxopt, or the scaling block)",
        }.get(res.status, "see the solver message")
        raise SynthesisFailed(
            f"controller '{cfg.name}': PFTC synthesis failed: {res.message} (solver status '{res.status}', "
            f"{res.settings.name}); likely cause: {cause}. Nothing was cached."
        )
    final = res.final_result
    result = dataclasses.replace(final, gamma=res.gamma_n)  # gamma_opt: the tight optimum of the last gamma solve
    attrs = {
        "gamma_f": res.gamma_f,
        "pftc_robust": bool(passive.robust),
        "delta_nominal": f_hi,
        "delta_fault": f_lo,
        "pftc": json.dumps(res.summary(), default=str),
    }
    return Design(cfg.name, cfg.fault_tolerance, dataclasses.replace(model, plant=plant), result, attrs)
