# The public benchmark's PI gains (Odgaard, Stoustrup & Kinnaert 2009):
# Kp = 4 deg/(rad/s), Ki = 1 deg/(rad/s)/s, tuned for another turbine. Kept as
# a named controller for comparison (it was Table I's reference row before
# issue 14); on our plant it crosses over at 4.1-7.1 rad/s and misses the
# reference rule's margins above ~20 m/s at 7 % (`wtftc tune --controller benchmark_pi`).
name: benchmark_pi
type: reference
tuning:
  rule: fixed
kp: 4.0                            # [deg/(rad/s)], benchmark
ki: 1.0                            # [deg/(rad/s)/s], benchmark
scheduled: false
