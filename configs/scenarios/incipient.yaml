# Incipient fault: air content ramps from 7 % to 15 % while the turbine runs.
name: incipient
description: "Incipient fault: air ramps 7 % -> 15 % from 1000 s to 4000 s, full-load wind 18-25 m/s"
duration: 5000.0                   # [s]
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
  kind: ramp
  before_pct: 7.0                  # [%] until t1_s
  value_pct: 15.0                  # [%] from t2_s on
  t1_s: 1000.0                     # ramp start [s], our choice
  t2_s: 4000.0                     # ramp end [s], our choice
