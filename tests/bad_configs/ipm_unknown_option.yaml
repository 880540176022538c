# a typo in an option of wtftc's own solver
name: badipm
type: lpv
fault_tolerance: active
solver:
  name: ipm
  options: {tol_fes: 1.0e-9}
