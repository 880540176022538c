# Reference for diag_delay (issue 7): the same 7 -> 15 % air step at 1000 s
# with a correct diagnosis (no diagnosis_error), so the cost of the delay
# is diag_delay minus this case.
name: diag_step
description: "Reference for diag_delay: 7 -> 15 % air step at 1000 s, correct diagnosis"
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
  kind: step
  before_pct: 7.0                  # [%] before t_s
  value_pct: 15.0                  # [%] from t_s on
  t_s: 1000.0                      # [s], our choice
