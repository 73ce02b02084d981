# The real, public OpenSim gait10dof18musc example trial (subject01, treadmill walking).
# Data are read from ../shared (never copied into the repository).
# [data] = read from the trial's files; [ours] = our choice.
name: opensim_subject01
description: OpenSim example subject01, normal treadmill walking, left leg leading
mass_kg: 72.6            # [data] sum of the .osim body masses (optional with an .osim; another value
                         #   scales every segment's mass and inertia, as OpenSim's scale tool)
height_m: 1.80           # [ours] estimate: segment lengths are ~1.0-1.15x the 1.80 m generic model (optional;
                         #   only checked: refused if >10 % from the ~1.92 m thigh + shank imply)
leading_leg: l           # the paper's leading leg; left heel contact at ~1.247 s

model:
  source: osim
  osim_file: ../../shared/data/opensim_subject01/subject01.osim

shoe:                    # [ours] shoe of a 1.80 m adult
  length_m: 0.29
  ball_width_m: 0.100
  heel_width_m: 0.070
  # [data] per-foot heel placement, toe tip fixed (slipocp fit-shoe, issue 12 item 2): in the IK pose the left
  # foot loads 3-4 cm anterior of its plate's CoP, the right foot within 0.4 cm. fit-shoe finds l -0.040 m
  # (data-pose CoP RMS 3.5 -> 1.5 cm; flat to 1.7 cm at -0.030) and r -0.0025 m (= no change); -0.030 is the
  # value verified by solves (with initial_state.leading_foot_x_scale_m): left window CoP 5.0 -> 1.2 cm RMS
  heel_shift_m: {l: -0.030}

contact:
  a0: 0.0684
  a1: 1515000.0          # [ours] the paper's subject-1 value scaled by body weight (72.6 / 69)
  a2: 2.2
  a3: -16000.0
  a4: 0.8
  a5: 1.5
  a6: 3000.0
  elements_per_foot: 89  # [ours] as the paper's subject 1 (2 cm)
  spacing_m: 0.02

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
  ik_file: ../../shared/data/opensim_subject01/subject01_walk_IK.mot
  grf_file: ../../shared/data/opensim_subject01/subject01_walk_grf.mot
  external_loads_file: ../../shared/data/opensim_subject01/subject01_walk_grf.xml
  id_file: ../../shared/data/opensim_subject01/subject01_walk_ID.sto   # [data] OpenSim ID, compared in summary.json
  cmc_controls_file: ../../shared/data/opensim_subject01/subject01_walk_CMC_controls.sto   # [data] OpenSim CMC
                         #   excitations, compared with a muscle-driven run's (slipocp muscles)
  heel_contact_s: auto
  contact_threshold_N: 20.0
  window_s: 0.19
  truncate_s: 0.20
  resample_hz: 100.0
  belt_speed_m_s: auto   # treadmill: the stance foot drifts backwards; estimated from it
  note: Real treadmill trial (OpenSim example data, CC BY 3.0).

problem: ../problems/paper_tracking.yaml
