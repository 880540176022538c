# Issue 11: Tustin vs ZOH at run time over five seeds, paired by seed, at 15 % air (the end
# where the reliable PFTC's spec is loose). One seed can hide the spread: with the shipped
# pftc the Table I seed moved by -2.9 % and the other four by -9 % to +72 % (docs/pftc.md).
# The oracle-wind pair schedules the same controller on the true wind (no wind estimator).
# Paired changes: python tools/tustin_zoh_pairs.py results/discretization_seeds
name: discretization_seeds
description: "Tustin vs ZOH over 5 seeds at 15 % air, paired by seed (AFTC, PFTC, PFTC on the true wind)"
turbine: sloth2010
controllers: [aftc, aftc_zoh, pftc, pftc_zoh, pftc_oracle_wind, pftc_oracle_wind_zoh, pftc_robust, pftc_robust_zoh]
scenarios: [fault15]
seeds: 5
root_seed: 2010
duration: 5000.0                   # [s]
normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/discretization_seeds
