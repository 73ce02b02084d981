# A tiny study for the tests (tests/test_study.py) and a first look at `slipocp study`:
# 2 synthetic subjects x 2 model variants, each dry solve on a short mesh with 15 contact elements
# (seconds, not minutes; such quick solves are usually NOT 'converged' - hence sweep.force), then
# 3 slip trials. Not a result: a check that the engine runs, resumes and scales.
name: tiny
description: engine test - 2 synthetic subjects x 2 variants x 3 mu, short meshes
subjects: [../subjects/subject1.yaml, ../subjects/subject2.yaml]
solve:
  set: [mesh.intervals=10, homotopy.coarse_intervals=0, homotopy.rescue_swarm_iterations=0,
        contact.elements_per_foot=15, contact.spacing_m=0.04, ipopt.max_iter=25, slip.jit=false]
variants:
  baseline: []
  passive_off: [passive.model=range_limit]
seeds: [1]
sweep:
  mu: [1.0, 0.5, 0.2]
  critical_knee_rmse_deg: [3, 7]
  force: true          # the quick dry solves are rarely 'converged'; sweep them anyway (marked forced)
