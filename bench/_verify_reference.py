"""Kept references for the verify benchmark (issue 17): the code as it was before, for side-by-side timing.

``hinf_norm_from_scratch`` is :func:`wtftc.lpv.verify.hinf_norm` before the sweep bracket
(bisection from 2*lower). ``sweep_peak_loop`` is the frequency-by-frequency sweep
(``tests/test_verify_sweep.py`` pins the batched one to it).
"""

from __future__ import annotations

import numpy as np


def hinf_norm_from_scratch(A, B, C, D, rtol: float = 1e-6, lower: float = 0.0) -> tuple[float, float]:
    from wtftc.lpv.verify import _has_imag_eig, balance

    A, B, C = balance(A, B, C)
    lo = float(np.linalg.svd(D, compute_uv=False).max()) if D.size else 0.0
    lo = max(lo, lower)
    for w in (0.0, 1e-2, 1e-1, 1.0, 10.0, 100.0):
        G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        lo = max(lo, float(np.linalg.svd(G, compute_uv=False).max()))
    hi = max(2.0 * lo, 1e-12)
    for _ in range(200):
        if not _has_imag_eig(A, B, C, D, hi):
            break
        hi *= 2.0
    else:
        return lo, float("inf")
    lo = max(lo, 1e-300)
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _has_imag_eig(A, B, C, D, mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def sweep_peak_loop(A, B, C, D, w=None) -> float:
    if w is None:
        w = np.logspace(-4, 4, 2000)
    ev, V = np.linalg.eig(A)
    Bm = np.linalg.inv(V) @ B
    Cm = C @ V
    peak = 0.0
    for wi in w:
        G = (Cm / (1j * wi - ev)) @ Bm + D
        peak = max(peak, float(np.linalg.svd(G, compute_uv=False)[0]))
    return peak
