# Issue 14: the whole operating region. Constant mean winds below rated (5, 8 m/s),
# near rated (12 m/s, rated is 12.29 m/s) and at the top of the range (40 m/s), with
# turbulence (TI 12 %), for the PIs and the AFTC. Every controller runs with the
# partial-load torque law (turbine.torque_control). Case names: nominal7@<v>.
name: constant_winds
description: "Issue 14: constant mean winds 5, 8, 12, 40 m/s (partial load to storm) for the PIs and the AFTC"
turbine: sloth2010
controllers: [aftc, reference, benchmark_pi]
scenarios: [nominal7]
mean_wind_levels_m_s: [5.0, 8.0, 12.0, 40.0]
seeds: 1
root_seed: 2010
duration: 600.0                    # [s]
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: null
decimation: 10
output_dir: results/constant_winds
