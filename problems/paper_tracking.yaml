# The dry tracking problem of Mahboobin, Cham & Piazza (2010), paper §2, eq. 3.
# [paper] = taken from the paper; [ours] = our choice where the paper is silent or used another method.
name: paper_tracking
description: >
  Track the eight joint rotations and both feet's shear and normal GRF over 0-190 ms after heel
  contact of the leading leg with 7 joint moments x 20 nodes (140 parameters), linear interpolation.

tracking:
  rotations: [pelvis_tilt, lumbar_extension, hip_flexion_l, hip_flexion_r,
              knee_angle_l, knee_angle_r, ankle_angle_l, ankle_angle_r]   # [paper] the 8 rotations of eq. 3
  rotation_scale_deg: 2.0      # [ours] errors are divided by these scales before squaring; the
  shear_scale_N: 15.0          # [ours] scales are our RMSE targets, so each channel weighs the same
  normal_scale_N: 25.0         # [ours] (the paper hand-tuned weights 8e4-1.2e5 and 0.08-5.12)
  shear_scale_fraction_bw: 0.0210674   # [ours] ... as fractions of body weight (15 / 712 N, 25 / 712 N), so
  normal_scale_fraction_bw: 0.0351124  # [ours] the weights travel across subjects; they override the N values.
  # Before the initial-state fit's leading-leg speeds (below) the landing foot loaded ~10 ms late and 25 N gave
  # 23.5 / 24.0 N normal-GRF RMSE (real trial, left / right window); a 15 N scale then reached 13.1 / 14.9 N but
  # pushed the trailing ankle over its 2 deg target (2.04 deg). With the fit, 25 N gives 12.0 / 14.9 N.
  rotation_weight: {pelvis_tilt: 2.0, lumbar_extension: 2.0, ankle_angle_r: 2.0, ankle_angle_l: 2.0}
  grf_weight: {shear_l: 4.0, shear_r: 4.0}    # [ours] the paper hand-tuned its weights too
  pelvis_translation_weight: 0.0   # [ours] the initial state is pinned to the data instead
  moment_rate_weight: 0.3      # [ours] regularisation of dM/dt (scale 1000 N m/s)
  # Issue 12 (benchmarks/moments_vs_id.py): the solved moments are exactly rnea of the solved motion + contact
  # (<= 2e-5 N m), so they differ from OpenSim's ID only through the motion and the GRF; a larger weight damps
  # the leg's ringing after heel contact. Real trial with the initial-state fit above, left / right window:
  # 0.01 -> leading hip vs ID 23.3 / 22.4 N m, normal-GRF RMSE 13.5 / 14.3 N; 0.3 -> 20.0 / 20.4 N m,
  # 12.0 / 14.9 N; 0.5 -> 19.7 / 20.2, 11.0 / 15.0; 1.0 -> 19.1 / 19.7, 10.5 / 15.2 N (worst rotation
  # 1.63-1.72 / 1.06-1.16 deg, critical mu 0.13 / 0.13-0.14 throughout).
  # A factor 3 on the leading hip only ({"hip_flexion_{leading}": 3}) gives 19.05 / 19.98 N m at 12.0 / 14.97 N:
  # inside both limits by hundredths, tuned to this trial, so not the default.
  moment_rate_joint_factor: {}   # [ours] optional per-joint factors, e.g. {"hip_flexion_{leading}": 3}
  moment_weight: 0.0           # [ours] optional (1/T) int sum (u / moment_scale_Nm)^2 dt (goals.MomentMagnitude); 0 = off
  moment_scale_Nm: 100.0
  # [ours] optional CoP goal (slipocp/goals.py TrackCoP): (F_y,sim / BW)(x_cop,sim - x_cop,exp) / cop_scale_m per
  # foot, only where the plate carries > cop_threshold_fraction_bw. Off by default: on the real left window
  # (old placement) it took the CoP error 5.0 -> 2.9 cm at weight 1 but an ankle past the 2 deg rotation RMSE
  # limit (2.2 deg); the landing-foot hold + the fitted heel placement reach 1.2 cm (left) / 0.8 cm (right)
  # without it, within the limits (issue 12 item 2).
  cop_weight: 0.0
  cop_scale_m: 0.01            # [ours] 1 cm CoP offset at 1 BW costs one unit, like 2 deg or 25 N
  cop_threshold_fraction_bw: 0.10   # [ours] also the gate of summary.json's cop_error

controls:
  joints: [hip_flexion_l, hip_flexion_r, knee_angle_l, knee_angle_r,
           ankle_angle_l, ankle_angle_r, lumbar_extension]   # [paper] 7 joint moments
  nodes: 20                    # [paper] 20 values evenly spaced over 0-0.19 s
  interpolation: linear        # [paper] (Pandy et al. 1995)
  bound_Nm: 400.0              # [ours]

mesh:
  intervals: 50                # [ours] collocation mesh, finer than the control grid
  scheme: radau                # [ours] Radau IIA, 2 stages, L-stable (stiff friction); or radau3 (3 stages).
                               # trapezoidal / hermite_simpson are withdrawn (wrong answers on stiff contact)

smoothing:                     # [ours] smoothed contact for the optimiser only
  force_width_N: 0.5          # N per element (clamp F_V >= 0)
  depth_width_m: 5.0e-4
  friction_width_N: 5.0        # N per element (friction saturation)
  continuation: [1.0]

homotopy:
  pelvis_residuals: true       # [ours] first stage with pelvis residual forces, then removed
  residual_weight: 1.0
  residual_scale_N: 10.0
  coarse_intervals: 20
  rescue_swarm_iterations: 40  # [ours] swarm rescue when the first solve is not converged (0 = off)
  final_start: forward         # [ours] final mesh from a forward simulation of the coarse moments (or interpolate)
  final_duals: false           # [ours] warm-start the final mesh from the coarse multipliers too (fewer iterations, no CPU gain)
  coarse_tol: 0.0              # [ours] IPOPT tol of the stages before the final one (0 = ipopt.tol)

initial_state:                 # [paper §2] preliminary fit of the t = 0 state to the measured GRF
  fit: [pelvis_ty, pelvis_tilt, pelvis_tx, "mtp_angle_{trailing}", "speed:pelvis_tx", "speed:pelvis_ty",
        "speed:ankle_angle_{trailing}", "speed:hip_flexion_{leading}", "speed:knee_angle_{leading}"]
  # [ours] the leading hip and knee speeds (issue 12): the smoothed IK still moves the landing heel forward at
  # 0.47 m/s at heel contact (real trial, left), the plate's shear (4 N at 22 N normal) says it sticks; a
  # fit without them saturates the heel's friction and settles on 3 N of the 22 N, and the solve then loads
  # the foot ~10 ms late. With them (and the fit's sticking pre-fit, guess._fit_with_sticking) all four GRF
  # components match at t = 0 and the real trial's worst normal-GRF RMSE drops 23.5 -> 12.0 N (left window)
  # and 24.0 -> 14.9 N (right), simulated braking RCOF 0.162 / 0.176 -> 0.156 / 0.165 (measured 0.152 / 0.163)
  regularization: 0.1
  # [ours] hold the landing foot at its IK x (pelvis_tx takes up the shift): without it the pelvis-tilt offset
  # that matches the trailing foot's GRF swings the landing foot 2.3 cm forward (left window; 1.2 cm right),
  # and the foot then loads that much anterior of the plate all window (issue 12 item 2)
  leading_foot_x_scale_m: 0.002

acceptance:                    # [ours] a dry run is 'converged' only if IPOPT succeeded AND the forward
  consistency_rotation_rms_deg: 1.0       # simulation (exact contact, solved moments) reproduces the
  consistency_grf_rms_fraction_bw: 0.10   # collocation within these RMS limits (every rotation / GRF channel)

weight_tuning:                 # [paper] weights raised between runs on the channel that differs most
  rounds: 0                    # [ours] off by default; `slipocp solve --tune-weights [K]`
  factor: 2.0

ipopt:
  max_iter: 1000
  tol: 1.0e-6
  linear_solver: mumps
  hessian: exact
  print_level: 0

slip:
  mu_start: 1.0                # [paper] from mu = 1.0 ...
  mu_step: 0.01                # [paper] ... in decrements of 0.01
  mu_floor: 0.05               # [ours]
  critical_knee_rmse_deg: 5.0  # [ours] between the paper's Table 1 groups (~3 vs ~7.4 deg), see slipocp.analysis.critical_mu
  onset_threshold_deg: 1.0     # [ours]

swarm:
  particles: 30                # [paper]
  iterations: 5000             # [paper] one optimisation run = 5000 swarm iterations
  nelder_mead_every: 50        # [paper]
  nelder_mead_particles: 5     # [paper] global best + 5 random particles
  seed: 1

recovery:                      # [ours] beyond the paper: active slip recovery (slipocp recover, slipocp/recover.py)
  # corrective moments dU added to the dry moments after the reaction latency; the least
  # int sum dU^2 dt that meets the no-fall criterion; every limit is relative to the dry replay
  # (mu = 1, same moments, exact contact) at the same instant, so a non-slip needs dU = 0
  joints: ["hip_flexion_{leading}", "knee_angle_{leading}"]   # Cham & Redfern (2001b): leading hip + knee
  latencies_s: [0.05, 0.10, 0.15, 0.20]   # reaction latencies of the map (on the 10 ms moment-node grid)
  mu_points: 6                 # map mu values: from the critical mu (sweep) down to mu_floor
  mu_floor: 0.05
  horizon_s: 0.30              # criterion at 300 ms; beyond the 190 ms window the dry moments are held
  slip_max_m: 0.10             # path: extra forward heel travel (slips > ~10 cm end in falls, see recover.py)
  pelvis_drop_max_m: 0.05      # path: pelvis height loss vs dry
  slip_velocity_max_m_s: 0.10  # terminal: extra forward heel velocity, mean over the last 20 ms (slip arrested)
  xcom_margin_m: 0.05          # terminal: extrapolated CoM - leading heel, no further behind dry than this
  collocation_margin: 0.8      # the collocation aims at 80 % of each limit; the exact forward run judges
  bound_Nm: 250.0              # admissible |dU| per joint
  mesh_step_s: 0.005           # collocation mesh step (Radau IIA, 2 stages; 10 ms stayed infeasible for 75+ iterations)
  max_iter: 400                # IPOPT per attempt (a converged real-trial cell took 140-500); a last iterate at the
                               # limit is still judged forward (effort = upper bound)
  refine_max_iter: 800         # a cell still at solver trouble: one more solve from its own last iterate
  smoothing_factor: 0.1        # contact smoothing widths x this (the dry 5 N friction width exceeds mu F_V per element)
  retries: 1                   # re-solves with the limits shifted by the forward run's excess over the collocation
