# Subject 2 of Mahboobin, Cham & Piazza (2010), J. Biomech. 43:1532.
# [paper] = value from the paper; [ours] = our choice (the paper does not give it).
# The dry trial is SYNTHETIC (the paper's trials are not public): see trial.note.
name: subject2
description: Paper subject 2 (female, 22 yr), synthetic dry trial
sex: female             # [paper]
age_yr: 22               # [paper]
mass_kg: 55.0            # [paper]
height_m: 1.60           # [paper]
leading_leg: l           # [paper] the left (leading) foot slipped on glycerol

model:
  source: anthropometric # [paper] Anderson & Pandy (1999, 2001) segments, scaled to the subject

shoe:                    # hard-sole shoe (paper Fig. 2); dimensions [ours]
  length_m: 0.26
  ball_width_m: 0.092
  heel_width_m: 0.064

contact:                 # Neptune et al. (2000) elements, paper eqs. 1-2
  a0: 0.0684             # [paper]
  a1: 1450000.0          # [paper] subject 2
  a2: 2.2                # [paper]
  a3: -16000.0           # [paper]
  a4: 0.8                # [paper]
  a5: 1.5                # [paper]
  a6: 3000.0             # [paper]
  elements_per_foot: 72  # [paper] 2 cm apart, smaller shoe
  spacing_m: 0.02        # [paper]

passive:
  # Passive joint moments (slipocp/model/passive.py), in the dry solve and in every slip trial alike.
  # Hips, knees, ankles, lumbar: Anderson (1999, PhD thesis, Univ. of Texas at Austin) eq. 4.4,
  #   M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)) - c qdot, Table G.2 parameters
  #   [k1 N m, k2 1/rad, k3 N m, k4 1/rad, theta1 rad, theta2 rad] in OpenSim gait2392 signs (ours:
  #   hip flexion +, knee_angle negative in flexion, ankle dorsiflexion +, lumbar extension +), as
  #   transcribed by Falisse et al. (2019, J R Soc Interface 16:20190402; 3dpredictsim
  #   PassiveMomentsData.m) and by the Stanford HPL *_andersen1999.m scripts. [published]
  model: anderson1999      # 'range_limit' = the previous model (MTP springs + soft +10 deg knee limit only)
  hip: [-2.44, 5.05, 1.51, -21.88, -0.47, 1.81]      # theta1 -0.47 per HPL; Falisse has -0.6981 (-40 deg)
  knee: [-6.09, 33.94, 11.03, -11.33, -2.40, 0.13]   # extension term from +7.4 deg
  ankle: [-2.03, 38.11, 0.18, -12.12, -0.74, 0.52]
  lumbar: [-0.35, 30.72, 0.25, -20.36, -0.5235987755982988, 0.17]   # Falisse's trunk-extension row
  joint_damping_Nms_per_rad: 0.1   # [published] Falisse et al. 2019
  # Knee extension stop [ours, no source]: C^2 ramp from +2 deg over 1 deg, then 20 000 N m/rad,
  # so unloaded slips cannot hyperextend the knee (Anderson's knee term alone: ~65 N m at +11.5 deg).
  knee_stop_deg: 2.0
  knee_stop_transition_deg: 1.0
  knee_stop_stiffness_Nm_per_rad: 20000.0
  knee_stop_damping_Nms_per_rad: 5.0
  # MTP: linear spring-damper [ours]; the source's MTP row is not used (see slipocp/model/passive.py)
  mtp_stiffness_Nm_per_rad: 100.0   # [ours] 20 let the trailing toes collapse in a spike
  mtp_damping_Nms_per_rad: 1.0      # [ours]

trial:
  ik_file: data/subject2_dry_IK.mot
  grf_file: data/subject2_dry_grf.mot
  grf_columns:
    r: {force: ground_force_v, point: ground_force_p}
    l: {force: 1_ground_force_v, point: 1_ground_force_p}
  heel_contact_s: auto
  contact_threshold_N: 20.0
  window_s: 0.19         # [paper]
  truncate_s: 0.20       # [paper]
  resample_hz: 100.0     # [paper]
  belt_speed_m_s: 0.0    # overground walkway [paper]
  note: >
    SYNTHETIC trial made by slipocp (python -m slipocp synthesize subjects/subject2.yaml):
    the real OpenSim subject01 trial tracked with this subject's model, plus measurement noise.

problem: ../problems/paper_tracking.yaml
