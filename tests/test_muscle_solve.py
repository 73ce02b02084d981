"""The muscle-driven dry run end to end on a lean problem (issue 27): a torque-driven run, the muscle-driven
run from it judged by the same verdict, its excitation-replay sweep beside the torque replay."""
from __future__ import annotations

import json

import numpy as np
import pytest

from slipocp.config import Problem
from slipocp.errors import InputError
from slipocp.pipelines import solve_dry
from slipocp.pipelines.muscles import muscle_problem, solve_muscle_dry
from slipocp.results.muscles import is_muscle_run, load_muscle_run
from slipocp.slip.muscle_sweep import run_muscle_sweep

#: 15 elements 4 cm apart (the paper's coarse foot, Fig. 8) on a 20-interval mesh; CVODES on CasADi's VM
#: (a JIT compile of the muscle plant's integrator costs minutes of gcc the first time)
LEAN = ["contact.elements_per_foot=15", "contact.spacing_m=0.04", "mesh.intervals=20", "homotopy.coarse_intervals=20",
        "homotopy.rescue_swarm_iterations=0", "slip.jit=false"]


@pytest.fixture(scope="module")
def torque_run(shared_data, root, tmp_path_factory):
    run = solve_dry(root / "subjects" / "opensim_subject01.yaml", LEAN, results_root=tmp_path_factory.mktemp("m"))
    assert run.status == "converged"
    return run


@pytest.mark.slow
def test_muscle_driven_run_is_converged_and_replays_its_slips(torque_run):
    run = solve_muscle_dry(torque_run.folder)
    s = run.summary
    assert run.status == "converged", s["verdict"]["worst"]
    # the same verdict as the torque-driven run: the excitation replay (activation + contraction dynamics,
    # exact contact) reproduces the collocation within the acceptance limits
    assert s["verdict"]["max_rms_deg"] <= 1.0
    c = s["comparison_with_torque_driven"]
    assert c["reserves_within_5_percent"]
    for j, v in c["joints"].items():
        if "reserve_rms_Nm" in v:
            assert v["reserve_rms_fraction_of_peak"] <= 0.05, j
    # tracking as good as the torque-driven run's, group by group (the 20 %)
    assert c["worst_ratio"] <= 1.25
    # the net moments the muscles deliver are the torque-driven solution's (same motion to ~1 deg)
    assert max(v["net_rms_diff_Nm"] for v in c["joints"].values()) < 15.0
    assert 0.0 < s["activation_range"]["min"] and s["activation_range"]["max"] <= 1.0
    assert s["cmc"] is not None and len(s["cmc"]["muscles"]) == 18
    assert is_muscle_run(run.folder)
    _, problem, sol, _ = load_muscle_run(run.folder)
    assert problem.actuation == "muscles" and sol["e"].shape == (18, 20)
    for name in ("excitations.sto", "activations.sto", "muscle_forces.sto", "forward_dry.mot",
                 "figures/excitations_vs_cmc.png"):
        assert (run.folder / name).is_file(), name

    folder, sweep = run_muscle_sweep(run.folder, mus=[1.0, 0.3, 0.1, 0.05])
    assert sweep["status"] == "complete" and sweep["kind"] == "muscle_slip_sweep"
    rows = {r["mu"]: r for r in sweep["trials"]}
    assert rows[1.0]["knee_rmse_deg"] < 1e-6           # mu = 1 is the dry replay itself
    assert rows[0.05]["heel_slip_end_m"] > 0.05           # a slippery floor still slides the heel
    table = json.loads((folder / "replay_comparison.json").read_text())
    assert {"torques", "muscles"} <= set(table["summary"])
    assert (folder / "replay_comparison.md").is_file() and (folder / "figures" / "replay_comparison.png").is_file()
    # at 100 ms the two replays have barely diverged from dry (the slip is still < 2 cm)
    for r in table["rows"]:
        assert abs(r["muscles"]["heel_100"]) < 0.03 and np.isfinite(r["torques"]["knee_190"])


def test_muscle_runs_take_problem_overrides_only(tmp_path):
    base = Problem()
    p = muscle_problem(base, ["muscles.tendon=compliant", "muscles.activation_time_constant_s=0.0225"], tmp_path / "c")
    assert p.actuation == "muscles" and p.muscles.tendon == "compliant"
    assert p.muscles.activation_time_constant_s == 0.0225 and p.tracking == base.tracking
    with pytest.raises(InputError, match="keeps its torque run's subject"):
        muscle_problem(base, ["subject.mass_kg=70"], tmp_path / "c")
    with pytest.raises(InputError, match="force-velocity"):
        muscle_problem(base, ["muscles.tendon=compliant", "muscles.force_velocity=false"], tmp_path / "c")
