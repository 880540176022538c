"""From an LPV controller config to a synthesised controller (model + Theorem 2).

This wires :mod:`wtftc.lpv.model` and :mod:`wtftc.lpv.synthesis` together for
the AFTC (both parameters measured). It returns plain data that
:mod:`wtftc.cache` writes; it never prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from wtftc.errors import WtftcError
from wtftc.lpv.model import LPVModel, build_lpv_model
from wtftc.lpv.synthesis import SynthesisResult, synthesize

__all__ = ["Design", "SynthesisFailed", "model_from_config", "design_controller"]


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
    ``weights``, ``scaling`` and ``scheduling`` blocks reach the model unchanged."""
    return build_lpv_model(turbine, surface, cfg.weights, cfg.scaling, cfg.scheduling)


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
        from wtftc.lpv.pftc import design_pftc  # issue 6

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
