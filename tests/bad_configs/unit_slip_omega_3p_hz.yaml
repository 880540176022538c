# unit slip: 3P frequency in Hz under a rad/s key
name: hz
type: lpv
fault_tolerance: active
weights:
  omega_3p: 0.81
