"""Issue 10: a dry run is `converged` only when it is physically right, under every offered scheme.

The shipped subject 2 (a synthetic known-answer trial, no ../shared needed) is solved on a 20-interval
mesh under each collocation scheme and held to one acceptance: IPOPT success, the forward simulation
with exact contact reproducing the collocation (<= 1 deg RMS per tracked rotation, <= 10 % BW RMS
per GRF channel), the paper's max errors and our RMSE targets.
"""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.ocp.transcription import SCHEMES

SHORT = ["mesh.intervals=20", "homotopy.coarse_intervals=20"]


@pytest.fixture(scope="module")
def prepared(root):
    from slipocp.tracking.prepare import prepare

    return {name: prepare(root / "subjects" / "subject2.yaml", SHORT + [f"mesh.scheme={name}",
                                                                       "homotopy.rescue_swarm_iterations=0"])
            for name in SCHEMES}


@pytest.fixture(scope="module")
def tracked(prepared):
    from slipocp.tracking.track import track

    return {name: track(prep, progress=False) for name, prep in prepared.items()}


@pytest.mark.slow
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_every_offered_scheme_meets_the_same_acceptance(scheme, prepared, tracked):
    from slipocp.tracking.evaluate import evaluate_dry

    prep, res = prepared[scheme], tracked[scheme]
    assert res.status == "converged", (res.sol.status, res.check.get("worst"))
    assert not res.rescue["needed"]
    ev = evaluate_dry(prep, res.sol, res.check)
    s = ev["errors_smoothed_targets"]["summary"]   # the schemes are judged on what they are given to track
    assert s["rotation_max_abs_deg"] < 10 and s["shear_max_abs_N"] < 25 and s["normal_max_abs_N"] < 100
    assert s["rotation_rmse_deg_max"] <= 2.0 and s["shear_rmse_N_max"] <= 15.0 and s["normal_rmse_N_max"] <= 25.0
    dc = ev["dynamic_consistency"]
    assert dc["max_rms_deg"] <= 1.0 and dc["max_grf_rms_N"] <= 0.1 * prep.plant.total_weight()


@pytest.mark.slow
def test_wrong_moments_are_inconsistent_not_converged(prepared, tracked):
    """The check that exposed the withdrawn schemes: IPOPT's success with moments that do not
    produce the trajectory (here: the solved knee moments + 40 N m) is `inconsistent`."""
    from dataclasses import replace

    from slipocp.tracking.track import consistency_check, status_of

    prep, res = prepared["radau"], tracked["radau"]
    u = res.sol.u.copy()
    u[list(res.sol.actuated).index("knee_angle_l")] += 40.0
    bad = replace(res.sol, u=u)
    check = consistency_check(prep.plant, prep.problem, bad)
    assert bad.success and not check["ok"] and status_of(bad, check) == "inconsistent"
    assert check["tracked_rms_deg"]["knee_angle_l"] > 1.0
    # and the true solution passes the same check with margin
    assert res.check["ok"] and res.check["max_rms_deg"] < 0.5


@pytest.mark.slow
def test_weight_rule_raises_the_worst_channel(prepared, tracked):
    """The paper's rule (§2), one round: the channel with the largest RMSE/target gets its weight
    doubled, the problem is re-solved, and the round is recorded."""
    from slipocp.tracking.track import Tracked, _channel_ratios, _tune

    prep, res = prepared["radau"], tracked["radau"]
    # targets 0.2 deg: the known-answer trial meets 2 deg everywhere, so demand more to force a round
    problem = prep.problem.model_copy(update={
        "weight_tuning": prep.problem.weight_tuning.model_copy(update={"rounds": 1}),
        "tracking": prep.problem.tracking.model_copy(update={"rotation_scale_deg": 0.2})})
    ratios = _channel_ratios(prep, problem, res.sol)
    worst = max(ratios, key=ratios.get)
    assert ratios[worst] > 1 and not worst.startswith(("shear", "normal"))
    out = _tune(prep, Tracked(res.sol, res.check, res.status, problem), False, False, lambda m: None)
    rec = out.tuning[0]
    assert rec["worst_channel"] == worst and rec["action"].startswith(f"raised {worst}")
    assert rec["weights"]["rotation"][worst] == pytest.approx(2 * problem.tracking.rotation_weight.get(worst, 1.0))
    if rec["status"] == "converged":  # the re-solve with the raised weight tracks that channel better
        assert _channel_ratios(prep, out.problem, out.sol)[worst] < ratios[worst]
    else:
        assert out.sol is res.sol  # the previous good solution is kept


@pytest.mark.slow
def test_swarm_rescue_runs_when_the_first_solve_fails(root):
    """A solve that IPOPT cannot finish (3 iterations) triggers the swarm rescue; the rescue is
    recorded with the statuses before and after, and nothing is called converged."""
    from slipocp.tracking.prepare import prepare
    from slipocp.tracking.track import track

    prep = prepare(root / "subjects" / "subject2.yaml",
                   ["mesh.intervals=10", "homotopy.coarse_intervals=10", "ipopt.max_iter=3",
                    "homotopy.rescue_swarm_iterations=2", "swarm.particles=4"])
    res = track(prep, progress=False)
    assert res.rescue["needed"] and res.rescue["status_before"] == "failed"
    assert res.rescue["swarm_iterations"] <= 2 and np.isfinite(res.rescue["swarm_cost"])
    assert res.status == "failed" == res.rescue["status_after"]


def test_sweep_refuses_a_run_that_is_not_converged(tmp_path):
    from slipocp.errors import InputError
    from slipocp.slip.sweep import require_good_run

    bad = {"status": "inconsistent", "dynamic_consistency": {"worst": "knee_angle_l 3.2 deg RMS (limit 1)"}}
    with pytest.raises(InputError, match="--force") as exc:
        require_good_run(bad, tmp_path, force=False)
    assert "knee_angle_l" in str(exc.value) and "\n" not in str(exc.value)
    assert require_good_run(bad, tmp_path, force=True) == "inconsistent"
    assert require_good_run({"status": "converged"}, tmp_path, force=False) is None


def test_withdrawn_scheme_is_a_one_line_input_error(root):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "slipocp", "inspect", str(root / "subjects" / "subject2.yaml"),
                           "--set", "mesh.scheme=trapezoidal"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "withdrawn" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
