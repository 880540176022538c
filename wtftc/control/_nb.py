"""Small numba helpers shared by the controllers' kernel step functions."""

from __future__ import annotations

import numba as nb

__all__ = ["interp"]


@nb.njit(cache=True)
def interp(x, xp, fp):
    """Piecewise-linear interpolation, held flat outside ``xp`` (increasing) [units of fp]."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:  # bisection
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - xp[lo]) / (xp[lo + 1] - xp[lo])
    return fp[lo] + w * (fp[lo + 1] - fp[lo])
