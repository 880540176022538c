# The shipped pftc_robust with a zero-order-hold discretisation at run time instead of Tustin
# (issues 11, 12): the SAME synthesised controller (pftc_robust's cache entry); only runtime changes.
name: pftc_robust_zoh
type: lpv
fault_tolerance: passive
synthesis_of: pftc_robust
runtime:
  discretization: zoh
