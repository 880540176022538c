# wrong type: a word where a number is expected
name: wrongtype
drive_train:
  rotor_inertia: heavy
