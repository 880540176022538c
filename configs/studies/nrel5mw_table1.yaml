# Issue 18: Table I on the NREL 5 MW reference turbine (Jonkman et al. 2009). The AFTC, the PFTC and
# the rule-tuned PI come from the same pipeline, weights and tuning rule as on the paper's turbine
# (aftc.yaml, pftc.yaml, reference.yaml, synthesised / tuned for nrel5mw: results/controllers/
# NAME@nrel5mw.h5), plus NREL's ROSCO 2.10.6 with its own NREL 5 MW DISCON.IN. 5000 s at 7 % and 15 %
# air; the mean wind tops at 23 m/s (the Cp data ends at 30 deg pitch; see the scenarios and
# docs/nrel5mw.md). Normalised to the AFTC at 7 % (brackets: to the AFTC at 15 %).
name: nrel5mw_table1
description: "Table I on the NREL 5 MW: AFTC, PFTC, rule-tuned PI and ROSCO at 7 % and 15 % air"
turbine: nrel5mw
controllers: [aftc, pftc, pftc_gf3, reference, rosco]   # pftc: paper-ratio design (issue 12); pftc_gf3: the PFTC before it
scenarios: [nrel5mw_nominal7, nrel5mw_fault15]
seeds: 1
root_seed: 2010
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nrel5mw_nominal7}
secondary_normalize: {controller: aftc, scenario: nrel5mw_fault15}
decimation: 10
output_dir: results/nrel5mw_table1
