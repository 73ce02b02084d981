"""Dry tracking by collocation + IPOPT (issue: solve).  The real-trial cases run the whole
staged solve (a few tens of seconds each) and are marked slow."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module", params=[89, 15], ids=["N89", "N15"])
def real_solution(request, real_runs):
    r = real_runs(request.param)
    assert r["prep"].plant.elements_per_foot() == {"l": request.param, "r": request.param}
    return request.param, r["prep"], r["sol"], r["ev"]


#: RMSE targets per element count: (rotation deg, shear N, normal N, forward-vs-collocation deg).
#: N = 89: the issue's targets (paper: < 6 deg, < 18 / 33 N), plus the paper's max-error acceptance.
#: N = 15 (4 cm grid): ~2 elements under the heel cannot carry the heel-strike load without ~3 cm of
#: penetration, so the leading normal force rises late.  This problem has (at least) two minima -
#: ~37 N and ~50 N normal RMSE (max ~85 / ~109 N) - and which one IPOPT reaches moves with last-bit
#: changes of the problem (the review found 50.5 N at 7356ad4, the previous session 36.9 N).  So N = 15
#: is held to the paper's own coarse-element results (§4, Fig. 8: RMSE < 12 deg, < 42 N shear,
#: < 124 N normal for subject 1), not to the 89-element targets nor to the 100 N max-error acceptance,
#: which the paper's coarse runs (124 N RMSE) did not meet either.
TARGETS = {89: (2.0, 15.0, 25.0, 1.0), 15: (12.0, 42.0, 124.0, 1.0)}


@pytest.mark.slow
def test_real_trial_converges_within_paper_criteria(real_solution):
    n, prep, sol, ev = real_solution
    assert sol.success, sol.status
    s = ev["errors_smoothed_targets"]["summary"]   # what the solver is given to track
    if n == 89:  # the paper's acceptance: max instantaneous errors < 10 deg, 25 N shear, 100 N normal
        assert s["rotation_max_abs_deg"] < 10.0
        assert s["shear_max_abs_N"] < 25.0
        assert s["normal_max_abs_N"] < 100.0
    rot, shear, normal, _ = TARGETS[n]
    assert s["rotation_rmse_deg_max"] <= rot
    assert s["shear_rmse_N_max"] <= shear
    assert s["normal_rmse_N_max"] <= normal
    # against the raw files the RMSE targets hold too (N = 89: 1.72 deg, 11.3 N, 22.8 N); their max errors
    # do not: the trailing foot's force rings in the first 3 ms (shear 110 -> 0.5 -> 155 N at the first
    # collocation points), between the 100 Hz targets at 0 and 10 ms (106 N shear, 133 N normal, issue 28)
    raw = ev["errors"]["summary"]
    assert raw["rotation_rmse_deg_max"] <= rot and raw["shear_rmse_N_max"] <= shear
    assert raw["normal_rmse_N_max"] <= normal


@pytest.mark.slow
def test_real_trial_is_dynamically_consistent(real_solution):
    """Forward integration (exact contact, mu = 1) from the solution's initial state with its
    moments reproduces the collocation trajectory within 1 deg RMS on every joint."""
    n, prep, sol, ev = real_solution
    dc = ev["dynamic_consistency"]
    assert dc["forward_success"]
    assert len(dc["rms_deg"]) == 10  # pelvis tilt + 9 joints
    assert dc["max_rms_deg"] < TARGETS[n][3], dc["rms_deg"]
    assert dc["ok"] and dc["max_grf_rms_N"] <= 0.1 * prep.plant.total_weight(), dc["worst"]  # the verdict: converged


@pytest.mark.slow
def test_residual_homotopy_leaves_no_residuals(real_solution):
    n, prep, sol, ev = real_solution
    stage1 = sol.stages[0]
    assert stage1["residuals"] and "max_abs_pelvis_residual" in stage1
    assert all(not s["residuals"] for s in sol.stages[1:])
    # the final NLP has no residual variables: its dynamics hold with the pelvis unactuated
    assert sol.stages[-1]["max_constraint_violation"] < 1e-5


@pytest.mark.slow
def test_default_command_writes_results(tmp_path, root):
    """`python -m slipocp solve subjects/subject1.yaml` on the shipped (synthetic) trial."""
    proc = subprocess.run([sys.executable, "-m", "slipocp", "solve", str(root / "subjects" / "subject1.yaml"),
                           "--quiet", "--results", str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    runs = list((tmp_path / "subject1").iterdir())
    assert len(runs) == 1 and not runs[0].name.endswith(".partial")
    summary = json.loads((runs[0] / "summary.json").read_text())
    assert summary["status"] == "converged" and summary["synthetic_trial"]
    for name in ("kinematics.mot", "moments.sto", "grf.mot", "grf.xml", "config.yaml",
                 "figures/fig3_tracking.png", "figures/fig4_rcof.png"):
        assert (runs[0] / name).exists(), name
    # a second run gets a new folder; nothing is overwritten
    from slipocp.results import RunFolder

    again = RunFolder("subject1", "dry", tmp_path, run_id=runs[0].name)
    assert again.final != runs[0]
    again.finish("converged")


def test_bad_override_exits_2(root):
    proc = subprocess.run([sys.executable, "-m", "slipocp", "solve", str(root / "subjects" / "subject1.yaml"),
                           "--set", "mesh.intervals=-3"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "mesh.intervals" in proc.stderr
