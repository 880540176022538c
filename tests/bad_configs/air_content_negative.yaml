# out of range: negative air content
name: airneg
duration: 100.0
air_content:
  kind: constant
  value_pct: -5.0
