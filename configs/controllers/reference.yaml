# Reference PI pitch controller on the generator-speed error (paper Sec. IV),
# tuned for the fault-free pitch system. Gains are ours: the paper gives none.
name: reference
type: reference
kp: 4.0                            # [deg/(rad/s)]
ki: 1.0                            # [deg/(rad/s)/s]
scheduled: false
schedule_reference_wind_m_s: 18.0  # [m/s], used only when scheduled
