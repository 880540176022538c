# a step after the end of the run
name: late
duration: 100.0
air_content:
  kind: step
  before_pct: 7.0
  value_pct: 15.0
  t_s: 500.0
