# aftc_rigid with a zero-order-hold discretisation at run time (issue 11): the same synthesised controller.
name: aftc_rigid_zoh
type: lpv
fault_tolerance: active
synthesis_of: aftc_rigid
runtime:
  discretization: zoh
