# Issue 7: what diagnosis errors cost. AFTC (real fault estimator), PFTC and
# the reference PI under each diagnosis-error scenario, plus the Table I
# cases and the incipient fault, normalised like Table I (to the AFTC at
# 7 %; brackets: to the AFTC at 15 %). PI and PFTC ignore diagnosis_error.
name: diagnosis
description: "Issue 7: AFTC, PFTC and PI under diagnosis errors (bias, delay, stuck, false alarm) and the incipient fault"
turbine: sloth2010
controllers: [aftc, aftc_oracle, pftc, reference]   # aftc_oracle: same synthesis, true theta_f (the error is then applied to the truth)
scenarios: [nominal7, fault15, incipient, diag_step, diag_bias, diag_delay, diag_stuck, diag_false_alarm]   # diag_step: diag_delay without the error
seeds: 1
root_seed: 2010                    # same as table1
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/diagnosis
