# Beyond the paper (issue 27): muscle-driven slips on the real trial's left window. Every muscle variant is a
# muscle-driven dry run (actuation=muscles) started from the torque-driven dry run (the 'torques' task, shared),
# then its excitation-replay sweep 1.00 -> 0.05; the torque variant is the paper's moment replay.
#   slipocp study studies/muscles.yaml           (table: results/studies/muscles/table.csv)
#   slipocp reproduce --muscles                  (the same variants into REPRODUCTION.md, see the README)
name: muscles
description: real trial, left window - torque replay vs excitation replay, and the muscle model's sensitivity
subjects: [../subjects/opensim_subject01.yaml]
variants:
  torques: []
  muscles: [actuation=muscles]
  compliant_tendon: [actuation=muscles, muscles.tendon=compliant]
  no_force_velocity: [actuation=muscles, muscles.force_velocity=false]
  tau_x0.5: [actuation=muscles, muscles.activation_time_constant_s=0.0075, muscles.deactivation_time_constant_s=0.03]
  tau_x1.5: [actuation=muscles, muscles.activation_time_constant_s=0.0225, muscles.deactivation_time_constant_s=0.09]
seeds: [1]
sweep:
  critical_knee_rmse_deg: [3, 5, 7]
