# Issue 11: Table I's LPV rows with the run-time discretisation switched from Tustin to ZOH.
# An implementable controller (poles well below the Nyquist rate) gives the same metrics
# either way (outcome: within 3 %); the near-singular controllers before gave up to 2x.
name: discretization
description: "AFTC and PFTC, Tustin vs ZOH at run time, Table I seed and length"
turbine: sloth2010
controllers: [aftc, aftc_zoh, pftc, pftc_zoh, pftc_robust, pftc_robust_zoh]   # pftc_robust: issue 12
scenarios: [nominal7, fault15]
seeds: 1
root_seed: 2010                    # the Table I seed
duration: 5000.0                   # [s]
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/discretization
