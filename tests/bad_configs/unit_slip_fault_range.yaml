# unit slip: fault range given as omega_n instead of omega_n^2
name: notsquared
type: lpv
fault_tolerance: passive
scheduling:
  wind_range_m_s: [18.0, 25.0]
  fault_range: [5.73, 11.11]
