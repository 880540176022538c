"""The affine LPV plant (11), its parameter-box vertices, and the parameter normalisation.

:class:`AffinePlant` and :func:`vertices` are defined in
:mod:`wtftc.lpv.synthesis` beside the LMIs that use them and re-exported
here, so that readers of a controller file (:mod:`wtftc.lpv.controller`,
:mod:`wtftc.lpv.store`) name the plant without naming the SDP module.

The synthesis works in normalised parameters: a physical parameter p in its
range [lo, hi] maps to p_tilde = (p - centre)/half_width in [-1, 1]
(:func:`normalize`); the same map is packed for the run-time controller
(:mod:`wtftc.control.lpv_runtime`).
"""

from __future__ import annotations

from wtftc.lpv.synthesis import AffinePlant, vertices

__all__ = ["AffinePlant", "vertices", "normalize"]


def normalize(value: float, lo: float, hi: float) -> float:
    """p_tilde = (p - (lo + hi)/2)/((hi - lo)/2) [-]: ``value`` in [lo, hi] maps to [-1, 1]."""
    return (float(value) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
