# Issue 11: Tustin vs ZOH at run time over five seeds, paired by seed, at 15 % air (the end
# where the reliable PFTC's spec is loose). One seed can hide the spread: on the paper's rigid
# design model (aftc_rigid, pftc_rigid) the Table I seed moved pftc_rigid by -0.6 % and the other
# four by -6.6 % to +80 %: the plant's fore-aft tower mode, which that model lacks (docs/lpv.md,
# "Design model"). The shipped controllers carry the tower mode in their design model.
# Paired changes: python tools/tustin_zoh_pairs.py results/discretization_seeds
name: discretization_seeds
description: "Tustin vs ZOH over 5 seeds at 15 % air, paired by seed (shipped controllers and the rigid-model ones)"
turbine: sloth2010
controllers: [aftc, aftc_zoh, pftc, pftc_zoh, pftc_robust, pftc_robust_zoh, pftc_gf3, pftc_gf3_zoh, aftc_rigid, aftc_rigid_zoh, pftc_rigid, pftc_rigid_zoh]
scenarios: [fault15]
seeds: 5
root_seed: 2010
duration: 5000.0                   # [s]
normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/discretization_seeds
