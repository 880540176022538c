# AFTC with the true theta_f (oracle diagnosis), issue 7. The SAME synthesised
# controller as aftc (results/controllers/aftc.h5, aftc's cache key; no second
# synthesis): only the run-time source of theta_f changes. The wind stays
# estimated, so the comparison with aftc isolates the fault estimator.
name: aftc_oracle
type: lpv
fault_tolerance: active
synthesis_of: aftc                 # reuse aftc's synthesis; only `runtime` may be set here
runtime:
  wind_source: estimator
  fault_source: oracle             # y[Y_THETA_F_TRUE]; the estimator still runs (unused)
  discretization: tustin
