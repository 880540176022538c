# missing required key: an LPV controller must say active or passive
name: nofault
type: lpv
weights:
  k_S: 0.1
