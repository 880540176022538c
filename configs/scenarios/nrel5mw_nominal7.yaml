# nominal7 on the NREL 5 MW (issue 18): the same scenario (7 % air, 5000 s, TI 12 %, seed, shear, tower
# shadow) with the mean-wind triangle topped at 23 m/s instead of 25 m/s. Why: ROSCO's Cp_Ct_Cq.NREL5MW.txt,
# the NREL 5 MW's aerodynamic data, stops at 30 deg pitch; with 12 % turbulence on a 25 m/s mean the
# rotor-effective wind passes ~31 m/s and the full-load pitch passes 30 deg (measured: ROSCO on fault15
# left the table at t = 2380 s, pitch 30.0 deg). Extrapolating Cp beyond the data would be a model of our
# own. See docs/nrel5mw.md.
name: nrel5mw_nominal7
preset: nominal7
description: "nominal7 on the NREL 5 MW: 7 % air, full-load wind 18-23 m/s (the Cp data ends at 30 deg pitch)"
wind:
  mean:
    kind: piecewise_linear
    times: [0.0, 2500.0, 5000.0]   # [s]
    speeds: [18.0, 23.0, 18.0]     # [m/s]
