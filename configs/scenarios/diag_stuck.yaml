# Diagnosis error (issue 7): stuck diagnosis. The air content ramps from 7 %
# to 15 % (1000 s to 4000 s, as in incipient.yaml) while the estimate the
# AFTC sees stays frozen at the fault-free omega_n,0^2.
name: diag_stuck
description: "Diagnosis error: incipient 7 -> 15 % ramp (1000-4000 s), estimate stuck at fault-free"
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
  kind: ramp
  before_pct: 7.0                  # [%] until t1_s
  value_pct: 15.0                  # [%] from t2_s on
  t1_s: 1000.0                     # ramp start [s], our choice
  t2_s: 4000.0                     # ramp end [s], our choice
diagnosis_error:
  kind: stuck
  stuck_at: fault_free             # frozen at omega_n,0^2 = 11.11^2 rad^2/s^2
  t_s: 0.0                         # from the start [s]
