# Gain-scheduled variant of the reference PI (not in the paper): both gains are
# multiplied by dT_a/dbeta(v_ref) / dT_a/dbeta(v) along the operating trajectory
# (industry practice), so the loop crossover stays near its value at v_ref.
name: reference_scheduled
type: reference
kp: 4.0                            # [deg/(rad/s)] at v_ref
ki: 1.0                            # [deg/(rad/s)/s] at v_ref
scheduled: true
schedule_reference_wind_m_s: 18.0  # [m/s] v_ref: the low end of full load
