# PFTC: passive fault-tolerant LPV controller, scheduled on the estimated wind only; the fault is unmeasured (paper Sec. III-D).
# The default PFTC: designed at the paper's ratio gamma_f / gamma_AFTC = 1.8 (issue 12).
# weights, scheduling, model, lyapunov, solver and scaling are IDENTICAL to aftc.yaml (paper: same performance
# specification for a direct comparison); tests/test_pftc.py::test_pftc_spec_equals_aftc_spec checks it
name: pftc
type: lpv
fault_tolerance: passive
weights:                           # paper Fig. 4, (25)-(27); values: docs/design-notes.md 3-4
  k_S: 1.0                         # W_S = k_S/(s + eps_S) [-]; LPV engineer: crossover ~2.5 rad/s, PM 56 deg, GM 12 dB (docs/lpv.md)
  eps_S: 0.01                      # [rad/s]
  k_M: 0.2                         # W_M gain [1/deg] on beta_ref; LPV engineer (docs/lpv.md)
  omega_3p: null                   # [rad/s]; null = 3 * omega_r,nom
  disturbance_gain_m_s: 1.0        # W_D gain [m/s]
  noise_omega_g: 0.016             # [rad/s]; the sensor std (paper II-E), docs/design-notes.md 3
  noise_omega_r: 0.025             # [rad/s]
  noise_beta_deg: 0.2              # [deg]
scheduling:                        # paper Sec. III-A
  wind_range_m_s: [18.0, 25.0]     # [m/s]
  wind_rate_m_s2: [-2.0, 2.0]      # [m/s^2]
  fault_range: [32.8329, 123.4321] # omega_n^2 [rad^2/s^2] = [5.73^2, 11.11^2]
  fault_rate: [0.0, 0.0]           # [rad^2/s^3]
model:                             # the design model (docs/lpv.md, "Design model")
  tower: turbine                   # with the turbine's fore-aft tower mode (0.32 Hz, 1 % damping), which our plant
                                   # has and the paper's model lacks; rigid = the paper's model (aftc_rigid, pftc_rigid)
lyapunov: {X: constant, Y: affine} # paper Sec. III: X constant, Y affine works best
solver:
  name: ipm
  options: {}
  norm_bound: 1.0e4
  pole_radius_rad_s: 150.0          # closed-loop poles in |s| < 150 rad/s: below half the 100 Hz Nyquist rate,
                                    # pi/(2*0.01 s) = 157 rad/s, so the controller can run at 100 Hz (docs/lpv.md)
  conditioning_resolve: true        # then re-solve at gamma = 1.03*gamma_opt for a well-conditioned I - X*Y
  conditioning_slack: 0.03          # [-] the gamma back-off of that re-solve
  pole_region_solves: final         # the disk in that re-solve only; the gamma solves run without it (the disk's
                                    # LMIs are 70 % of a solve's time; docs/lpv.md, Implementability)
scaling:                           # per-unit state scaling, docs/design-notes.md 4
  omega_r: 0.01                    # [rad/s]
  omega_g: 1.0                     # [rad/s]
  theta_delta: 4.0e-5              # [rad]
  beta_deg: 1.0                    # [deg]
  beta_dot_deg_s: 5.0              # [deg/s]
  weight_states: 1.0               # [-]
runtime:
  wind_source: estimator
  fault_source: estimator
  discretization: tustin
passive:                           # used by the PFTC only (docs/pftc.md, "Shared spec" and "Paper ratio")
  gamma_f: 1.41                    # [-] the paper's ratio: gamma_f = 1.8 x gamma_AFTC rounded down to 0.01 (paper:
                                   # 1 / 0.556 = 1.8; our AFTC certifies 0.7888, so 1.8 x 0.7888 = 1.42 -> 1.41; on the
                                   # rigid model 0.7790 -> 1.40, pftc_rigid); tests/test_pftc_paper_ratio.py
                                   # checks the ratio against the shipped AFTC. The old gamma_f = 3 design is pftc_gf3
  init: Y                          # fix Y from step 1 ((21)/relaxation)
  step1: relaxation                # step-1 matrix from the convex relaxation of (19) (X*A^Delta*Y free)
  method: sequential               # convex-concave steps after step 2, each certified (docs/pftc.md)
  sequential_start: robust         # from the robust two-step design directly: on the rigid model at gamma_f = 1.40
                                   # the reliable step 2 is proven infeasible (CVXOPT's certificate; `sequential_start:
                                   # reliable` tries it first, then takes this same path, 2 solves later); not
                                   # re-checked on the tower model
  start_gap_tol: 1.0e-3             # the robust start's three solves end at a 1e-3 gap: they only give the reliable
                                   # steps a start (feasibility stays at 1e-8); docs/pftc.md
  refine_iterations: 8             # solves after step 2 at most
  refine_tol: 0.01                 # stop when gamma_n improves by less than 1 %
  sequential_tau: 1.0e-3           # Young's weight / ||A^Delta||: measured (rigid model), one robust step from 2.39: tau 1 -> 2.34,
                                   # 1e-1 -> 2.23, 1e-2 -> 1.99, 1e-3 -> 1.48, 1e-4 solver error (docs/pftc.md)
  robust: false
