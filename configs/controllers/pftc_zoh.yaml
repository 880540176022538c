# The shipped pftc with a zero-order-hold discretisation at run time instead of Tustin
# (issue 11: an implementable controller must not depend on this choice). The SAME
# synthesised controller (pftc's cache entry; no second synthesis): only runtime changes.
name: pftc_zoh
type: lpv
fault_tolerance: passive
synthesis_of: pftc
runtime:
  discretization: zoh
