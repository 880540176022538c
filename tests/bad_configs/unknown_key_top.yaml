# unknown key at the top level of a scenario
name: typo_top
duration: 100.0
air_contnet:
  value_pct: 7.0
