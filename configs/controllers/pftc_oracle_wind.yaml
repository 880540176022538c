# The shipped pftc scheduled on the TRUE rotor-effective wind (oracle) instead of the wind
# estimate, with tustin at run time. The SAME synthesised controller (pftc's cache entry): only
# runtime changes. Issue 11 diagnosis: is the PFTC's Tustin/ZOH spread at 15 % the estimator's?
name: pftc_oracle_wind
type: lpv
fault_tolerance: passive
synthesis_of: pftc
runtime:
  wind_source: oracle
  discretization: tustin
