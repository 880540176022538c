# unit slip: rated generator speed in rpm under a rad/s key
name: rpm
generator:
  rated_speed: 1547.0
