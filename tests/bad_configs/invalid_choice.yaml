# invalid choice
name: badchoice
type: lpv
fault_tolerance: active
runtime:
  discretization: bilinear
