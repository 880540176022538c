"""First fore-aft tower mode: the linear model and the static deflection.

    m_t x'' + 2 zeta_t omega_t m_t x' + m_t omega_t^2 x = F        (thrust F [N])

The paper has no tower; it is our addition (data in :class:`wtftc.params.Tower`),
stepped exactly in :mod:`wtftc.sim.kernel` (first-order hold of the thrust),
and the tower-top velocity x' lowers the blades' relative wind.
"""

from __future__ import annotations

import numpy as np

from wtftc.params import Tower

__all__ = ["tower_matrices", "static_deflection"]


def tower_matrices(tw: Tower) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of the fore-aft mode; state [x [m], x' [m/s]], input thrust [N]."""
    w = tw.omega
    a = np.array([[0.0, 1.0], [-(w**2), -2.0 * tw.damping_ratio * w]])
    b = np.array([[0.0], [1.0 / tw.modal_mass]])
    return a, b


def static_deflection(tw: Tower, thrust: float) -> float:
    """Static tower-top deflection x [m] under the thrust F [N]: F/(m_t omega_t^2)."""
    return thrust / (tw.modal_mass * tw.omega**2)
