# The shipped aftc with a zero-order-hold discretisation at run time instead of Tustin
# (issue 11: an implementable controller must not depend on this choice). The SAME
# synthesised controller (aftc's cache entry; no second synthesis): only runtime changes.
name: aftc_zoh
type: lpv
fault_tolerance: active
synthesis_of: aftc
runtime:
  discretization: zoh
