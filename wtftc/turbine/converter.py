"""Converter (generator torque) model, paper (7).

    T_g' = clip((T_g,ref(t - t_g,d) - T_g)/tau_g, -rate, rate),  T_g,ref in [0, T_max]     (7)

a first-order lag with a slew limit, solved exactly over a plant step
(:func:`converter_step`: ramp, then exponential). The delay t_g,d is a ring
buffer of whole plant steps in :mod:`wtftc.sim.kernel`.

References
----------
C. Sloth, T. Esbensen and J. Stoustrup, "Active and passive fault-tolerant
LPV control of wind turbines", ACC 2010, Sec. II-D.
"""

from __future__ import annotations

import math

import numba as nb

from wtftc import _jit  # noqa: F401  (numba cache folder)

__all__ = ["converter_step"]


@nb.njit(cache=True, inline='always')
def converter_step(tg, ref, tau, rate, h):
    """Exact step of (7) over h [s]: (T_g(h), mean of T_g over the step) [N m].

    T_g [N m] now, ref the (delayed, clipped) reference [N m], tau [s], rate [N m/s]:
    a ramp at the rate limit while |ref - T_g| > rate*tau, then the exponential.
    """
    e = ref - tg  # (7)
    sg = 1.0 if e >= 0.0 else -1.0
    ae = abs(e)
    if ae <= rate * tau:
        x = math.exp(-h / tau)
        return ref - e * x, ref - e * tau / h * (1.0 - x)
    t1 = (ae - rate * tau) / rate
    if t1 >= h:
        return tg + sg * rate * h, tg + sg * rate * h * 0.5
    tg1 = tg + sg * rate * t1
    h2 = h - t1
    x = math.exp(-h2 / tau)
    e1 = sg * rate * tau
    tg_end = ref - e1 * x
    integral = 0.5 * (tg + tg1) * t1 + ref * h2 - e1 * tau * (1.0 - x)
    return tg_end, integral / h
