# Diagnosis error (issue 7): biased estimate. The oil holds 15 % air, but the
# AFTC is told theta_f = 1.5 x the estimate (omega_n^2 32.8 -> 49.2 rad^2/s^2,
# i.e. it believes about 13 % air): it under-estimates the fault.
name: diag_bias
description: "Diagnosis error: 15 % air, estimate biased +50 % in omega_n^2 (reports ~13 % air)"
duration: 5000.0                   # [s], paper Sec. IV
seed: 0
wind:
  # Full-load wind, paper Sec. IV: "18 m/s to 25 m/s". The paper gives no
  # profile; our choice is a slow triangle 18 -> 25 -> 18 m/s over the 5000 s
  # run (uniform coverage of the range, both directions), plus turbulence.
  mean:
    kind: piecewise_linear
    times: [0.0, 2500.0, 5000.0]   # [s]
    speeds: [18.0, 25.0, 18.0]     # [m/s]
  turbulence_intensity: 0.12       # TI [-], benchmark
  length_scale: 600.0              # Kaimal L [m], benchmark
  shear_exponent: 0.1              # [-], benchmark
  tower_shadow: true
  shear: true
  rotor_admittance: true
air_content:
  kind: constant
  value_pct: 15.0                  # air in the pitch oil [%]
diagnosis_error:
  kind: bias
  bias_fraction: 0.5               # theta_f_hat*(1 + 0.5) [-], our choice
  t_s: 0.0                         # from the start [s]
