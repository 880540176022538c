# The paper's turbine with the public benchmark's drive-train friction and
# efficiency (Odgaard, Stoustrup & Kinnaert 2009, benchmark code). These
# values shift the steady state a lot (docs/design-notes.md section 1).
name: odgaard2009
preset: sloth2010
drive_train:
  torsion_damping: 775.49     # B_dt [N m s/rad], benchmark
  rotor_friction: 7.11        # B_r [N m s/rad], benchmark
  generator_friction: 45.6    # B_g [N m s/rad], benchmark
  efficiency: 0.97            # eta_dt [-], benchmark
