# Diagnosis error (issue 7): false alarm. The oil stays at 7 % air, but from
# 500 s on the diagnosis reports the 15 % value (omega_n,ha^2 = 5.73^2).
name: diag_false_alarm
description: "Diagnosis error: 7 % air, diagnosis reports 15 % from 500 s"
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
  value_pct: 7.0                   # air in the pitch oil [%]
diagnosis_error:
  kind: false_alarm
  reported_air_content_pct: 15.0   # [%], paper II-C high-air value
  t_s: 500.0                       # [s], our choice
