# Robustness of the slip conclusions (issue 12 item 7): the real OpenSim trial's left and right
# windows under the model choices nobody chose on purpose. One dry solve per window x variant, then
# the default mu sweep (1.00 -> 0.05 in 0.01) on each; the critical mu under the 3 / 5 / 7 deg
# knee-RMSE criteria is read from the same trials (an analysis setting, not a new solve).
#   slipocp study studies/sensitivity.yaml        (table: results/studies/sensitivity/table.csv)
# Every --set key below is a field of slipocp/config/ (Subject: passive, contact, shoe; Problem:
# tracking); values that depend on the subject (contact.a1) are this subject's (1 515 000).
name: sensitivity
description: real trial, left and right windows x passive / knee-limit / contact / element-layout / CoP variants
subjects: [../subjects/opensim_subject01.yaml]
windows:
  - {name: left, leg: l, heel_contact_s: 1.245}    # the paper's leading leg
  - {name: right, leg: r, heel_contact_s: 0.618}
variants:
  baseline: []                                      # Anderson (1999) passive joints, knee stop +2 deg / 20 000
  passive_off: [passive.model=range_limit]          # previous model: MTP springs + soft knee limit at +10 deg only
  knee_stop_0deg: [passive.knee_stop_deg=0]
  knee_stop_5deg_10k: [passive.knee_stop_deg=5, passive.knee_stop_stiffness_Nm_per_rad=10000]
  knee_stop_10deg_10k: [passive.knee_stop_deg=10, passive.knee_stop_stiffness_Nm_per_rad=10000]
  contact_stiffness_x0.5: [contact.a1=757500]
  contact_stiffness_x2: [contact.a1=3030000]
  n15_equal_total_stiffness: [contact.elements_per_foot=15, contact.spacing_m=0.04, contact.a1=8989000]  # a1 x 89/15
  cop_fit_off: ["shoe.heel_shift_m={}"]             # shoe placement not fitted to the plate's CoP
  cop_goal_on: [tracking.cop_weight=1.0]            # the optional CoP goal (goals.TrackCoP) at weight 1
  # the initial-state fit without the leading-leg speeds (the landing heel slides at t = 0, the fit before issue 12's
  # last round) and the earlier, smaller moment-rate weight
  onset_fit_sliding: ['initial_state.fit=[pelvis_ty, pelvis_tilt, pelvis_tx, "mtp_angle_{trailing}", "speed:pelvis_tx", "speed:pelvis_ty", "speed:ankle_angle_{trailing}"]']
  moment_rate_0.01: [tracking.moment_rate_weight=0.01]
seeds: [1]
sweep:
  critical_knee_rmse_deg: [3, 5, 7]
  force: true        # sweep a variant whose dry run is not 'converged' too; the table's dry_status/forced say so
