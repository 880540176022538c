# outside the fault model: (6) is defined for 7..15 % air (alpha in [0, 1]); 40 % used to run as 15 %
name: air40
duration: 100.0
air_content:
  kind: constant
  value_pct: 40.0
