# several problems: all are reported at once
name: many
drive_train:
  rotor_inertia: -1
  gear_ratoi: 95
pitch:
  rate_limit_deg_s: fast
