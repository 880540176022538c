# unit slip: a pitch rate limit in rad/s under a deg/s key
name: slip
pitch:
  rate_limit_deg_s: 0.17
