# Air-content sweep between the paper's two points: 7, 9, 11, 13, 15 %.
name: airsweep
description: "Air-content sweep 7-15 % for the three controllers"
turbine: sloth2010
controllers: [aftc, pftc, reference]
scenarios: [nominal7, air09, air11, air13, fault15]
seeds: 3
root_seed: 2010
duration: 5000.0                   # [s]
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: {controller: aftc, scenario: fault15}
decimation: 10
output_dir: results/airsweep
