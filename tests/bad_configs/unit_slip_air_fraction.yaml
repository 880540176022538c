# unit slip: air content as a fraction under a percent key
name: frac
duration: 100.0
air_content:
  kind: constant
  value_pct: 0.15
