# The real, public OpenSim gait10dof18musc example trial (subject01, treadmill walking).
# Data are read from ../shared (never copied into the repository).
# [data] = read from the trial's files; [ours] = our choice.
name: opensim_subject01
description: OpenSim example subject01, normal treadmill walking, left leg leading
mass_kg: 72.6            # [data] sum of the .osim body masses
height_m: 1.80           # [ours] estimate: segment lengths are ~1.0-1.15x the 1.80 m generic model
leading_leg: l           # the paper's leading leg; left heel contact at ~1.247 s

model:
  source: osim
  osim_file: ../../shared/data/opensim_subject01/subject01.osim

shoe:                    # [ours] shoe of a 1.80 m adult
  length_m: 0.29
  ball_width_m: 0.100
  heel_width_m: 0.070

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
  mtp_stiffness_Nm_per_rad: 100.0
  mtp_damping_Nms_per_rad: 1.0

trial:
  ik_file: ../../shared/data/opensim_subject01/subject01_walk_IK.mot
  grf_file: ../../shared/data/opensim_subject01/subject01_walk_grf.mot
  external_loads_file: ../../shared/data/opensim_subject01/subject01_walk_grf.xml
  heel_contact_s: auto
  contact_threshold_N: 20.0
  window_s: 0.19
  truncate_s: 0.20
  resample_hz: 100.0
  belt_speed_m_s: auto   # treadmill: the stance foot drifts backwards; estimated from it
  note: Real treadmill trial (OpenSim example data, CC BY 3.0).

problem: ../problems/paper_tracking.yaml
