# not a finite number
name: inf
drive_train:
  torsion_stiffness: .inf
