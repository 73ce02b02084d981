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
