# pftc_rigid with a zero-order-hold discretisation at run time (issue 11): the same synthesised controller.
name: pftc_rigid_zoh
type: lpv
fault_tolerance: passive
synthesis_of: pftc_rigid
runtime:
  discretization: zoh
