# duplicate key
name: dup
drive_train:
  rotor_inertia: 55e6
  gear_ratio: 95
  rotor_inertia: 56e6
