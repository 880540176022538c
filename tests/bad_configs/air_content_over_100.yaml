# out of range: air content above 100 %
name: air150
duration: 100.0
air_content:
  kind: constant
  value_pct: 150
