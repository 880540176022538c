# pftc_gf3 with a zero-order-hold discretisation at run time (issue 11): the same synthesised controller.
name: pftc_gf3_zoh
type: lpv
fault_tolerance: passive
synthesis_of: pftc_gf3
runtime:
  discretization: zoh
