# The dry tracking problem of Mahboobin, Cham & Piazza (2010), paper §2, eq. 3.
#
# This file names what the paper fixes ([paper]) and what a study would change; every other setting is the
# code's default, defined and explained once beside its field (slipocp/config/problem.py). The whole
# reference - every key with its type, default, range, unit and meaning - is printed by
#
#     python -m slipocp fields problem          (or: slipocp fields subject, slipocp fields --markdown)
#
# A key written here overrides the default; so does `--set section.key=value` on the command line.
name: paper_tracking
description: >
  Track the eight joint rotations and both feet's shear and normal GRF over 0-190 ms after heel
  contact of the leading leg with 7 joint moments x 20 nodes (140 parameters), linear interpolation.

tracking:
  rotations: [pelvis_tilt, lumbar_extension, hip_flexion_l, hip_flexion_r,
              knee_angle_l, knee_angle_r, ankle_angle_l, ankle_angle_r]   # [paper] the 8 rotations of eq. 3
  # [ours, defaults] errors are divided by scales (2 deg, 15 N shear and 25 N normal as fractions of body weight)
  # before squaring, so each channel weighs the same; the paper hand-tuned weights 8e4-1.2e5 and 0.08-5.12.

controls:
  joints: [hip_flexion_l, hip_flexion_r, knee_angle_l, knee_angle_r,
           ankle_angle_l, ankle_angle_r, lumbar_extension]   # [paper] 7 joint moments
  nodes: 20                    # [paper] 20 values evenly spaced over 0-0.19 s
  interpolation: linear        # [paper] (Pandy et al. 1995)

slip:
  mu_start: 1.0                # [paper] from mu = 1.0 ...
  mu_step: 0.01                # [paper] ... in decrements of 0.01

swarm:
  particles: 30                # [paper]
  iterations: 5000             # [paper] one optimisation run = 5000 swarm iterations
  nelder_mead_every: 50        # [paper]
  nelder_mead_particles: 5     # [paper] global best + 5 random particles
