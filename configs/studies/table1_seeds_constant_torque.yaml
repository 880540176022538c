# Table I over 5 seeds WITHOUT the partial-load torque law (issue 14): the generator
# torque is the constant rated torque at every speed, as in the paper (full load only)
# and in this tool before issue 14. Same seeds and cases as table1_seeds, so the two
# studies show what the partial-load controller changes, above all in the turbulent
# dips below rated (`wtftc table --study ...` prints the below-rated shares).
name: table1_seeds_constant_torque
description: "Table I over 5 seeds with constant torque at every speed (no partial-load law): the issue 14 comparison"
turbine:
  preset: sloth2010
  torque_control:
    partial_load: false            # constant rated torque below rated too (paper, full load only)
controllers: [aftc, pftc, reference, benchmark_pi]
scenarios: [nominal7, fault15]
seeds: 5
root_seed: 2010                    # same as table1_seeds: the same wind and noise realisations
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/table1_seeds_constant_torque
