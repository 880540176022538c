# Gain-scheduled variant of the reference PI (not in the paper): both gains are
# multiplied by dT_a/dbeta(v_ref) / dT_a/dbeta(v) along the operating trajectory
# (industry practice), so the loop crossover stays near its value at v_ref.
# The gains at v_ref follow the same rule as `reference` (issue 14): the largest
# Kp (Ki = Kp/4) for which the scheduled loop keeps GM >= 6 dB and PM >= 45 deg
# at 7 % air over 18..25 m/s.
name: reference_scheduled
type: reference
tuning:
  rule: margins
  gain_margin_db: 6.0              # [dB]
  phase_margin_deg: 45.0           # [deg]
  ki_over_kp: 0.25                 # [1/s]
  air_content_pct: 7.0             # [%]
  wind_range_m_s: [18.0, 25.0]     # [m/s]
  wind_step_m_s: 0.5               # [m/s]
scheduled: true
schedule_reference_wind_m_s: 18.0  # [m/s] v_ref: the low end of full load
