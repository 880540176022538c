# unknown key: a typo in a nested key
name: typo
drive_train:
  rotor_inertai: 55e6
