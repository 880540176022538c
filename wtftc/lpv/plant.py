"""The affine LPV plant (11), its parameter-box vertices, and the parameter normalisation.

:class:`AffinePlant` and :func:`vertices` live here (numpy only), and
:mod:`wtftc.lpv.synthesis` imports them for its LMIs: readers of a controller
file (:mod:`wtftc.lpv.controller`, :mod:`wtftc.lpv.store`) and the simulate
path name the plant without importing the SDP module (and so cvxpy, ~2 s;
issue 17). The file is part of the controller hash (``lpv.store._SOURCES``).

The synthesis works in normalised parameters: a physical parameter p in its
range [lo, hi] maps to p_tilde = (p - centre)/half_width in [-1, 1]
(:func:`normalize`); the same map is packed for the run-time controller
(:mod:`wtftc.control.lpv_runtime`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["AffinePlant", "vertices", "normalize"]


@dataclass(frozen=True)
class AffinePlant:
    """The generalised plant (11) in synthesis coordinates.

    Parameters
    ----------
    A0, B1_0, B2, C1_0, C2, D11_0, D12, D21 : numpy.ndarray
        Constant parts. B2, C2, D12, D21 are constant by construction; D22 = 0.
    A_theta, B1_theta, C1_theta, D11_theta : tuple of numpy.ndarray
        Coefficients of the measured (normalised) parameters theta_i.
    A_delta : tuple of numpy.ndarray
        Coefficients of the unmeasured parameters Delta_j (empty for the AFTC).
    theta_box, theta_rate, delta_box : tuple of (float, float)
        Boxes of theta, theta_dot and Delta in normalised units.
    """

    A0: np.ndarray
    B1_0: np.ndarray
    B2: np.ndarray
    C1_0: np.ndarray
    C2: np.ndarray
    D11_0: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    A_theta: tuple[np.ndarray, ...] = ()
    B1_theta: tuple[np.ndarray, ...] = ()
    C1_theta: tuple[np.ndarray, ...] = ()
    D11_theta: tuple[np.ndarray, ...] = ()
    A_delta: tuple[np.ndarray, ...] = ()
    theta_box: tuple[tuple[float, float], ...] = ()
    theta_rate: tuple[tuple[float, float], ...] = ()
    delta_box: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        k = len(self.theta_box)
        for name in ("A_theta", "B1_theta", "C1_theta", "D11_theta", "theta_rate"):
            if len(getattr(self, name)) != k:
                raise ValueError(f"AffinePlant.{name} needs {k} entries (one per measured parameter)")
        if len(self.A_delta) != len(self.delta_box):
            raise ValueError("AffinePlant.A_delta and delta_box need one entry per unmeasured parameter")
        n = self.A0.shape[0]
        if self.B2.shape[0] != n or self.C2.shape[1] != n:
            raise ValueError("inconsistent plant dimensions")

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A0.shape[0]

    @property
    def nw(self) -> int:
        """Number of disturbance inputs w."""
        return self.B1_0.shape[1]

    @property
    def nu(self) -> int:
        """Number of control inputs u."""
        return self.B2.shape[1]

    @property
    def nz(self) -> int:
        """Number of performance outputs z."""
        return self.C1_0.shape[0]

    @property
    def ny(self) -> int:
        """Number of measurements y."""
        return self.C2.shape[0]

    @property
    def n_theta(self) -> int:
        """Number of measured parameters."""
        return len(self.theta_box)

    @property
    def n_delta(self) -> int:
        """Number of unmeasured parameters."""
        return len(self.delta_box)

    def A(self, theta: Sequence[float], delta: Sequence[float] = ()) -> np.ndarray:
        """A(theta, Delta) (12) [-]."""
        out = self.A0 + sum((t * Ai for t, Ai in zip(theta, self.A_theta, strict=True)), 0.0 * self.A0)
        for d, Aj in zip(delta, self.A_delta, strict=True):
            out = out + d * Aj
        return out

    def matrices(self, theta: Sequence[float], delta: Sequence[float] = ()) -> tuple[np.ndarray, ...]:
        """Frozen ``(A, B1, B2, C1, C2, D11, D12, D21)`` at (theta, Delta), (11)."""
        if len(delta) == 0 and self.n_delta:
            delta = (0.0,) * self.n_delta
        B1 = self.B1_0 + sum((t * M for t, M in zip(theta, self.B1_theta, strict=True)), 0.0 * self.B1_0)
        C1 = self.C1_0 + sum((t * M for t, M in zip(theta, self.C1_theta, strict=True)), 0.0 * self.C1_0)
        D11 = self.D11_0 + sum((t * M for t, M in zip(theta, self.D11_theta, strict=True)), 0.0 * self.D11_0)
        return self.A(theta, delta), B1, self.B2, C1, self.C2, D11, self.D12, self.D21


def vertices(box: Sequence[tuple[float, float]]) -> list[tuple[float, ...]]:
    """All corners of a box (a single empty corner for an empty box)."""
    return list(itertools.product(*[sorted(set(b)) for b in box]))


def normalize(value: float, lo: float, hi: float) -> float:
    """p_tilde = (p - (lo + hi)/2)/((hi - lo)/2) [-]: ``value`` in [lo, hi] maps to [-1, 1]."""
    return (float(value) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
