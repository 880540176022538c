# out of range: LPV scheduling wind range outside the Cp surface validity
name: lowwind
type: lpv
fault_tolerance: active
scheduling:
  wind_range_m_s: [2.0, 25.0]
