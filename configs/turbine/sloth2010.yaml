# The paper's turbine: Sloth, Esbensen & Stoustrup (ACC 2010), Sec. II-F.
# A "realistic but fictitious" 4.8 MW turbine. Values not in the paper come
# from the benchmark (Odgaard et al. 2009) or are our choice; see docs/config.md.
# SI units unless the key name says otherwise.
name: sloth2010
aerodynamics:
  air_density: 1.225          # rho [kg/m^3], II-F
  rotor_area: 10387.0         # A [m^2], II-F (R = 57.5 m)
  cp_model: wtftc             # the project's smooth Cp/Ct surface
drive_train:
  rotor_inertia: 55e6         # J_r [kg m^2], II-F
  generator_inertia: 390.0    # J_g [kg m^2], II-F
  torsion_stiffness: 2.7e9    # K_dt [N m/rad], II-F
  torsion_damping: 945e3      # B_dt [N m s/rad], II-F
  rotor_friction: 27.8e3      # B_r [N m s/rad], II-F
  generator_friction: 3.034   # B_g [N m s/rad], II-F
  gear_ratio: 95.0            # N_g [-], II-F
  efficiency: 1.0             # eta_dt [-]; the paper has no drive-train loss
pitch:
  natural_frequency_fault_free: 11.11   # omega_n,0 [rad/s], II-F
  damping_fault_free: 0.6               # zeta_0 [-], II-F
  natural_frequency_high_air: 5.73      # omega_n,ha [rad/s], II-F
  damping_high_air: 0.45                # zeta_ha [-], II-F
  delay: 0.01                           # t_d [s], II-F
  rate_limit_deg_s: 10.0                # [deg/s], II-F ("[-10, -10]" typo read as +-10)
  min_angle_deg: -2.0                   # [deg], benchmark
  max_angle_deg: 90.0                   # [deg], benchmark
  air_content_fault_free_pct: 7.0       # air at alpha = 0 [%], II-C
  air_content_high_air_pct: 15.0        # air at alpha = 1 [%], II-C
converter:
  time_constant: 0.01         # tau_g [s], II-F
  delay: 0.02                 # t_g,d [s], II-F
  rate_limit: 50e6            # |dT_g/dt| [N m/s], II-F
  max_torque: 60e3            # [N m], our choice (~1.9 x rated torque)
generator:
  efficiency: 0.92            # eta_g [-], II-F
  rated_speed: 162.0          # omega_g,nom [rad/s], benchmark
  rated_power: 4.8e6          # P_g,nom [W], benchmark
tower:
  enabled: true
  first_mode_frequency_hz: 0.32   # our choice (NREL 5 MW tower)
  damping_ratio: 0.01             # our choice
  modal_mass: 4.4e5               # [kg], our choice
  hub_height: 87.0                # [m], benchmark
  radius: 2.2                     # tower radius a [m], benchmark
  blade_distance: 4.7             # blade-tower distance k [m], benchmark
measurement:
  sample_rate_hz: 100.0           # II-E
  torque_std: 90.0                # [N m], II-E
  pitch_std_deg: 0.2              # [deg], II-E
  generator_speed_std: 0.016      # [rad/s], II-E
  rotor_speed_std: 0.025          # [rad/s], II-E
  enabled: true
