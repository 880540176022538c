# inconsistent timeline: a ramp that ends before it starts
name: backwards
duration: 100.0
air_content:
  kind: ramp
  before_pct: 7.0
  value_pct: 15.0
  t1_s: 80.0
  t2_s: 40.0
