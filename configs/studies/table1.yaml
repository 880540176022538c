# Paper Table I: three controllers at 7 % and 15 % air, 5000 s each,
# normalised to the AFTC at 7 % (brackets: to the AFTC at 15 %).
name: table1
description: "Sloth et al. (2010) Table I: AFTC, PFTC and reference PI at 7 % and 15 % air"
turbine: sloth2010
controllers: [aftc, pftc, pftc_gf3, aftc_rigid, pftc_rigid, reference, benchmark_pi]   # pftc: at the paper's gamma_f ratio;
                                   # pftc_gf3: the PFTC shipped before issue 12 (gamma_f = 3); aftc_rigid, pftc_rigid: the
                                   # shipped pair before issue 11's tower mode (the paper's rigid design model);
                                   # benchmark_pi: the benchmark gains (Kp = 4, Ki = 1), issue 14
scenarios: [nominal7, fault15]
seeds: 1                           # the paper shows one run per case
root_seed: 2010                    # recorded with the results
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10                     # store 10 Hz of the 100 Hz run
output_dir: results/table1
