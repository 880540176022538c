# Reference PI pitch controller on the generator-speed error (paper Sec. IV),
# tuned for the fault-free pitch system. The paper gives no gains; ours come
# from a stated rule (issue 14, wtftc/control/pi_tuning.py): Ki = Kp/4 and the
# largest Kp for which the linearised loop (drive train, pitch actuator at 7 %
# air with its delay and the 100 Hz hold; the converter is flat at full load)
# keeps GM >= 6 dB and PM >= 45 deg at every wind 18, 18.5, ..., 25 m/s.
# `wtftc tune` prints the gains and the margins at 7 % and 15 %.
name: reference
type: reference
tuning:
  rule: margins
  gain_margin_db: 6.0              # [dB]
  phase_margin_deg: 45.0           # [deg]
  ki_over_kp: 0.25                 # [1/s] fixed ratio: the benchmark's (K_p = 4, K_i = 1)
  air_content_pct: 7.0             # [%] the fault-free system
  wind_range_m_s: [18.0, 25.0]     # [m/s] full load, paper Sec. IV
  wind_step_m_s: 0.5               # [m/s]
scheduled: false
