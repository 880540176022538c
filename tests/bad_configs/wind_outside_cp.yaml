# out of range: mean wind beyond the Cp surface validity
name: storm
duration: 100.0
wind:
  mean:
    kind: piecewise_linear
    times: [0.0, 100.0]
    speeds: [18.0, 45.0]
