# out of range: negative inertia
name: neg
drive_train:
  rotor_inertia: -55e6
