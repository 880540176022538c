# Issue 18, a diagnostic: nrel5mw_table1 on the NREL 5 MW with a rigid tower (nrel5mw_rigid_tower), the
# LPV design model's assumption. Same controllers, scenarios, seeds and duration. docs/nrel5mw.md.
name: nrel5mw_table1_rigid_tower
description: "nrel5mw_table1 with a rigid tower (no fore-aft mode): AFTC, PFTC, rule-tuned PI and ROSCO"
turbine: nrel5mw_rigid_tower
controllers: [aftc, pftc, pftc_gf3, reference, rosco]   # pftc: paper-ratio design (issue 12); pftc_gf3: the PFTC before it
scenarios: [nrel5mw_nominal7, nrel5mw_fault15]
seeds: 1
root_seed: 2010
duration: 5000.0                   # [s], paper Sec. IV
normalize: {controller: aftc, scenario: nrel5mw_nominal7}
secondary_normalize: {controller: aftc, scenario: nrel5mw_fault15}
decimation: 10
output_dir: results/nrel5mw_table1_rigid_tower
