# The NREL 5 MW reference turbine (issue 18): J. Jonkman, S. Butterfield,
# W. Musial, G. Scott, "Definition of a 5-MW Reference Wind Turbine for Offshore
# System Development", NREL/TP-500-38060, 2009 ("J09" below; Table 1-1 gross
# properties, Table 5-1 drivetrain, Table 6-1 tower, Sec. 7 baseline control).
# Cp/Ct: ROSCO 2.10.6's Cp_Ct_Cq.NREL5MW.txt (shipped in wtftc/data, a byte copy
# of the rosco wheel's Examples/Test_Cases/NREL-5MW file). Pitch actuator: the
# benchmark's hydraulic second-order model with the air-in-oil fault (paper
# II-C, II-F; Odgaard et al. 2009), as the paper's turbine, since J09's
# actuator has no fault model. SI units unless the key name says otherwise.
# See docs/nrel5mw.md.
name: nrel5mw
aerodynamics:
  air_density: 1.225          # rho [kg/m^3], J09 Sec. 7.1 (and ROSCO's DISCON.IN WE_RhoAir)
  rotor_area: 12468.98        # A = pi*63^2 [m^2], J09 Table 1-1 (rotor diameter 126 m; DISCON.IN WE_BladeRadius 63)
  cp_model: package:Cp_Ct_Cq.NREL5MW.txt   # ROSCO 2.10.6 rotor-performance table
drive_train:
  rotor_inertia: 38677040.6   # J_r [kg m^2] = J09 Sec. 7.3 drivetrain inertia cast to the LSS (43,702,538, = DISCON.IN
                              # WE_Jtot) minus N_g^2*J_g (97^2*534.116 = 5,025,497)
  generator_inertia: 534.116  # J_g [kg m^2], J09 Table 5-1 (about the HSS)
  torsion_stiffness: 867.637e6  # K_dt [N m/rad], J09 Table 5-1 (equivalent drive-shaft torsional spring)
  torsion_damping: 6.215e6    # B_dt [N m s/rad], J09 Table 5-1 (equivalent drive-shaft torsional damper)
  rotor_friction: 0.0         # B_r [N m s/rad]; J09 models no bearing friction
  generator_friction: 0.0     # B_g [N m s/rad]; J09 models no bearing friction
  gear_ratio: 97.0            # N_g [-], J09 Table 5-1
  efficiency: 1.0             # eta_dt [-]; J09 Table 5-1 puts all losses in the generator (ElastoDyn GBoxEff 100 %)
pitch:
  natural_frequency_fault_free: 11.11   # omega_n,0 [rad/s], paper II-F (benchmark actuator)
  damping_fault_free: 0.6               # zeta_0 [-], paper II-F
  natural_frequency_high_air: 5.73      # omega_n,ha [rad/s], paper II-F
  damping_high_air: 0.45                # zeta_ha [-], paper II-F
  delay: 0.01                           # t_d [s], paper II-F
  rate_limit_deg_s: 8.0                 # [deg/s], J09 Sec. 7.5 (maximum absolute blade pitch rate)
  min_angle_deg: 0.0                    # [deg], J09 Sec. 7 (fine pitch 0 deg; DISCON.IN PC_MinPit 0)
  max_angle_deg: 90.0                   # [deg], J09 Table 1-1 / benchmark (feather)
  air_content_fault_free_pct: 7.0       # air at alpha = 0 [%], paper II-C
  air_content_high_air_pct: 15.0        # air at alpha = 1 [%], paper II-C
converter:
  time_constant: 0.01         # tau_g [s], paper II-F (benchmark converter; J09 gives none)
  delay: 0.02                 # t_g,d [s], paper II-F
  rate_limit: 15.0e3          # |dT_g/dt| [N m/s], J09 Sec. 7.4 (maximum torque rate 15,000 N m/s)
  max_torque: 47402.91        # [N m], J09 Sec. 7.4 (torque saturation 10 % above rated; = DISCON.IN VS_MaxTq)
generator:
  efficiency: 0.944           # eta_g [-], J09 Table 1-1 / 5-1 (electrical generator efficiency 94.4 %)
  rated_speed: 122.9096       # omega_g,nom [rad/s] = 1173.7 rpm, J09 Table 5-1 (= DISCON.IN VS_RefSpd 122.90967)
  rated_power: 5.0e6          # P_g,nom [W], J09 Table 1-1 (electrical); rated torque P/(eta*omega) = 43,093.6 N m,
                              # J09 Table 5-1: 43,093.55 N m
tower:
  enabled: true
  first_mode_frequency_hz: 0.324  # f_t [Hz], J09 Table 6-2 (1st tower fore-aft mode, FAST: 0.3240 Hz)
  damping_ratio: 0.01             # [-], J09 Table 6-1 (structural damping ratio, all modes: 1 %)
  modal_mass: 4.37e5              # [kg]: rotor 110,000 + nacelle 240,000 (J09 Table 1-1) + 1/4 of the tower's
                                  # 347,460 (J09 Table 6-1); a first-mode approximation, our choice
  hub_height: 90.0                # [m], J09 Table 1-1
  radius: 1.935                   # tower radius a [m] at the top, J09 Table 6-1 (top diameter 3.87 m), tower shadow
  blade_distance: 5.0             # blade-tower distance k [m], J09 Table 1-1 (overhang 5 m)
measurement:                      # the paper's sensors (II-E), kept so the Table I comparison is like for like
  sample_rate_hz: 100.0           # II-E
  torque_std: 90.0                # [N m], II-E
  pitch_std_deg: 0.2              # [deg], II-E
  generator_speed_std: 0.016      # [rad/s], II-E
  rotor_speed_std: 0.025          # [rad/s], II-E
  enabled: true
