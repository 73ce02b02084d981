# The recovery map (issue 16) through the study path (issue 17): the real OpenSim trial's left window,
# the baseline model (the current default dry solve of subjects/opensim_subject01.yaml), then the least
# corrective hip + knee moment that arrests the slip for mu x reaction latency (slipocp/recover.py).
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
  # warm_start: shorter_latency would start each cell from the same mu's solved cell at the next shorter
  # latency; on the quick 15-element case it was worse than the passive start (150 iterations, limit, E = 42
  # vs 85 iterations, E = 0.6), so the cells start cold
  # (the run of 2026-12-15, /work/runs/h8/recovery). warm_start: larger_mu (as `slipocp recover`'s map) is
  # untried here: 9 of 24 cold cells ended undecided at 400 iterations, most with an infeasible last iterate;
  # switching changes the ids of every cell below mu 0.20 (they re-run)
