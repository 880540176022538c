# Fault-free pitch system: 7 % air in the oil (alpha = 0), full-load wind 18-25 m/s
name: nominal7
description: "Fault-free pitch system: 7 % air in the oil (alpha = 0), full-load wind 18-25 m/s"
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
  value_pct: 7.0                    # air in the pitch oil [%]
