"""Discretisation of linear time-invariant systems: the one place for the matrix exponential.

x' = A x + B u over a step h, with the input held (zero-order hold, ZOH) or
linear in time (first-order hold, FOH), by the augmented matrix exponential
(Van Loan 1978):

    expm([[A h, B h], [0, 0]])              = [[Phi, Gamma], [0, I]]                    (ZOH)
    expm([[A h, B h, 0], [0, 0, I h], [0, 0, 0]]) -> Phi, Gamma, int e^{A(h-tau)} B tau dtau   (FOH)

Two exponentials, kept apart on purpose and pinned together by
``tests/test_discretize.py``:

- :func:`expm_series`: scaling and squaring of a Taylor series, numpy only, so
  the simulation kernel's import stays free of scipy (a faster CLI start);
  the plant's drive train and tower (:mod:`wtftc.sim.kernel`);
- ``scipy.linalg.expm`` (Pade, the default of :func:`zoh`): the estimators'
  models (:mod:`wtftc.control.wind_estimator`,
  :mod:`wtftc.turbine.pitch`) and the controller's ZOH
  (:func:`wtftc.lpv.realize.discretize`).

The closed-form 2x2 exponentials of the pitch model (5) are in
:mod:`wtftc.turbine.pitch`; the compiled run-time twin of the controller's
discretisation is :func:`wtftc.control.lpv_runtime.discretize_nb`, pinned to
:func:`wtftc.lpv.realize.discretize` by ``tests/test_realize_twins.py``.

References
----------
C. F. Van Loan, "Computing integrals involving the matrix exponential",
IEEE Trans. Automatic Control 23(3), 1978.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["expm_series", "zoh", "foh"]


def expm_series(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small dense matrices) [-].

    29 terms after scaling to a 1-norm below 1/16; ``tests/test_discretize.py``
    checks it against ``scipy.linalg.expm``.
    """
    nrm = float(np.abs(m).sum(axis=0).max())
    sq = max(0, int(math.ceil(math.log2(nrm))) + 4) if nrm > 0 else 0
    a = m / 2.0**sq
    e = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 30):
        term = term @ a / k
        e = e + term
    for _ in range(sq):
        e = e @ e
    return e


def _scipy_expm(m: np.ndarray) -> np.ndarray:
    import scipy.linalg

    return scipy.linalg.expm(m)


def zoh(
    a: np.ndarray, b: np.ndarray, h: float, *, expm: Callable[[np.ndarray], np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact step for an input held over h [s]: (Phi, Gamma), x(h) = Phi x(0) + Gamma u.

    ``b`` is (n, m) or (n,) (then Gamma is (n,)); ``expm`` defaults to
    ``scipy.linalg.expm``.
    """
    vec = b.ndim == 1
    bm = b[:, None] if vec else b
    n, m = bm.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a * h
    big[:n, n:] = bm * h
    e = (expm or _scipy_expm)(big)
    return e[:n, :n], (e[:n, n] if vec else e[:n, n:])


def foh(
    a: np.ndarray, b: np.ndarray, h: float, *, expm: Callable[[np.ndarray], np.ndarray] = expm_series
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact step for an input u(tau) = u_mean + u_slope*(tau - h/2) over h [s]: (Phi, Gamma, Gamma_slope).

    x(h) = Phi x(0) + Gamma u_mean + Gamma_slope u_slope; ``expm`` defaults to
    :func:`expm_series` (the kernel's).
    """
    n, m = b.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * h
    big[:n, n : n + m] = b * h
    big[n : n + m, n + m :] = np.eye(m) * h
    e = expm(big)
    phi = e[:n, :n]
    gam = e[:n, n : n + m]
    g_tau = e[:n, n + m :]  # integral of e^{A(h-tau)} B tau dtau
    return np.ascontiguousarray(phi), np.ascontiguousarray(gam), np.ascontiguousarray(g_tau - 0.5 * h * gam)
