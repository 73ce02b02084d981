# The recovery map (issue 16) through the study path (issue 17): the real OpenSim trial's left window,
# the baseline model (the current default dry solve of subjects/opensim_subject01.yaml), then the least
# corrective hip + knee moment that arrests the slip for mu x reaction latency (slipocp/recovery/case.py).
#   slipocp study studies/recovery.yaml --workers 1        (one worker: each cell is one IPOPT solve)
#   slipocp reproduce --recovery studies/recovery.yaml     (runs / resumes it, then renders the map)
# Budget: a converged cell of the 89-element trial took 140-500 IPOPT iterations (issue 16's first map,
# where 9 of 10 efforts stopped at a 60-iteration limit); 400 per attempt (+ one retry with the limits
# shifted by the forward run's excess) lets most converge; a cell still at the limit is reported as an
# upper bound (effort_upper_bound), never as the least effort.
name: recovery
description: real trial, left window, baseline - recovery map, 6 mu x 4 reaction latencies
subjects: [../subjects/opensim_subject01.yaml]
windows:
  - {name: left, leg: l, heel_contact_s: 1.245}    # the paper's leading leg (as studies/sensitivity.yaml)
variants:
  baseline: []
seeds: [1]
sweep:
  critical_knee_rmse_deg: [5]   # the default passive sweep (1.00 -> 0.05): the critical mu beside the map
  force: true                   # also on a dry run that is not 'converged' (then marked forced; the table says so)
recover:
  mu: [0.20, 0.14, 0.12, 0.10, 0.08, 0.05]
  latency_s: [0.05, 0.10, 0.15, 0.20]
  force: true                   # as the sweep: every cell records forced_on_dry_status
  set: [recovery.max_iter=400, recovery.retries=1]
  # Each cell starts from the solution of the same latency at the next larger mu (a dependency), and a cell still
  # at solver trouble gets one more solve of 800 iterations from its last iterate. Measured on this file's grid
  # (2 workers, 1632 s): 14 recovered (4 passive, 2 efforts upper bounds), 7 fall, 3 undecided; the same grid with
  # cold starts and no refine pass: 10 recovered (3 upper bounds), 5 fall, 9 undecided.
  warm_start: larger_mu
  refine_max_iter: 800
