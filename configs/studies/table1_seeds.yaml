# Table I over five seeds (not in the paper, which shows one run per case).
# Paper Table I: three controllers at 7 % and 15 % air, 5000 s each,
# normalised to the AFTC at 7 % (brackets: to the AFTC at 15 %).
name: table1_seeds
description: "Table I over 5 seeds (mean +- 95 % CI): is AFTC vs PFTC more than seed noise?"
turbine: sloth2010
controllers: [aftc, pftc, pftc_gf3, pftc_robust, aftc_rigid, pftc_rigid, reference, benchmark_pi]   # the PFTC designs of
                                   # issue 12 (wtftc table --gamma: certified gamma next to these metrics); *_rigid: the
                                   # paper's rigid design model (issue 11); benchmark_pi: Kp = 4, Ki = 1 (issue 14)
scenarios: [nominal7, fault15]
seeds: 5                           # five wind/noise realisations: 95 % CIs on every ratio
root_seed: 2010                    # recorded with the results
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10                     # store 10 Hz of the 100 Hz run
output_dir: results/table1_seeds
