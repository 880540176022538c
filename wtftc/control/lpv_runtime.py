"""Run-time LPV controller (AFTC and PFTC) for the simulation kernel.

Placeholder owned by the AFTC work: ``lpv_step`` has the kernel signature of
:mod:`wtftc.sim.interface` and will evaluate (22)-(24) at the scheduled
parameters, discretised at the sample rate.
"""

from __future__ import annotations

import numba as nb


@nb.njit(cache=True)
def lpv_step(t, y, state, params, u):  # pragma: no cover - replaced by the AFTC issue
    """Kernel step for an LPV controller (not yet implemented)."""
    raise NotImplementedError("the LPV run-time controller is not implemented yet")
