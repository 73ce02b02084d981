"""slipocp.checks.inverse_dynamics (issue 12): the rnea cases that explain a dry run's moments against ID.

* Radau IIA accelerations recovered from the velocity defects are exact for a polynomial motion
  the scheme integrates exactly (v quadratic, 2 stages);
* on a solved run, rnea(solved kinematics, solved contact elements) reproduces the solved moments
  plus the passive moments (the NLP's dynamics constraint, held by IPOPT to 1e-6 of 100 N m), and
  the contact resultant at the model's CoP on calcn gives the same hip, knee, ankle and lumbar
  moments as the element forces (only the MTP, inside the foot, differs);
* on the real trial, our model's inverse dynamics of the data (filtered kinematics, plate GRF at
  the plate CoP) agrees with OpenSim's subject01_walk_ID.sto, both windows: the segment parameters
  are not what separates the solved moments from ID.
"""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.checks.inverse_dynamics import (
    RunInverseDynamics,
    collocation_accelerations,
    compare,
    point_loads_fext,
)
from slipocp.checks.opensim import pinocchio_id
from slipocp.ocp.transcription import get_scheme


def test_collocation_accelerations_are_exact_for_a_quadratic_velocity():
    scheme = get_scheme("radau")
    t = scheme.times(0.19, 7)
    v = np.vstack([3 * t ** 2, 1.0 - 2.0 * t ** 2])            # q = t^3, t - 2 t^3 / 3
    a = collocation_accelerations(t, v, "radau")
    np.testing.assert_allclose(a, np.vstack([6 * t[1:], -4 * t[1:]]), rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def solved(root):
    """A short solve of the synthetic subject 2 (IPOPT success is all the constraint check needs)."""
    from slipocp.tracking.prepare import prepare
    from slipocp.tracking.track import track

    prep = prepare(root / "subjects" / "subject2.yaml",
                   ["mesh.intervals=10", "homotopy.coarse_intervals=10", "homotopy.rescue_swarm_iterations=0"])
    res = track(prep, progress=False)
    assert res.sol.success, res.sol.status
    s = res.sol
    sol = {"t": s.t, "q": s.q, "v": s.v, "t_nodes": s.t_nodes, "u": s.u, "q0": s.q0}
    return RunInverseDynamics(prep.plant, prep.window, prep.problem, sol, None)


def test_rnea_of_the_solution_reproduces_solved_plus_passive_moments(solved):
    cases = solved.cases()
    c = solved.consistency(cases)
    assert c["max_abs_actuated_Nm"] < 1e-4 and c["max_abs_pelvis"] < 1e-4, c
    act = [solved.plant.idx(n) for n in solved.plant.actuated]
    assert np.abs(cases["solved_active"][act]).max() > 20.0        # a real load, not a trivially small one
    assert np.abs(cases["solved_passive"][act]).max() > 0.5        # passive moments are part of the net ones


def test_contact_resultant_at_the_cop_equals_the_element_forces_above_the_foot(solved):
    cases = solved.cases()
    for n in ("hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r",
              "lumbar_extension", "pelvis_tx", "pelvis_ty", "pelvis_tilt"):
        i = solved.plant.idx(n)
        assert np.abs(cases["solved_resultant"][i] - cases["solved"][i]).max() < 1e-6, n


@pytest.mark.parametrize("window", [[], ["subject.leading_leg=r", "subject.trial.heel_contact_s=0.618"]],
                         ids=["left", "right"])
def test_our_inverse_dynamics_of_the_data_matches_opensim(shared_data, root, window):
    """Measured: RMSE 0.9-5.1 N m per joint (leading hip 3.0 left / 3.2 right), r 0.89-1.00 (lumbar
    0.76 / 0.92); the knee's tibia translation splines of subject01.osim, frozen in our model, and
    the filters (ours: 10 Hz kinematics, 20 Hz GRF splines) make up the rest."""
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "opensim_subject01.yaml", window)
    R = RunInverseDynamics(prep.plant, prep.window, prep.problem, {"t": np.linspace(0.0, 0.19, 101)},
                           prep.subject.trial.id_file)
    pm = prep.plant.pm
    q, v, a = R.data_kinematics()
    ours = pinocchio_id(pm, q, v, a, point_loads_fext(pm, q, R.plate_loads()))
    ref = R.opensim_id()
    for n, m in ref.items():
        cmp = compare(ours[prep.plant.idx(n)], m)
        assert cmp["rmse_Nm"] < 7.0, (n, cmp)
        assert cmp["r"] > (0.7 if n == "lumbar_extension" else 0.85), (n, cmp)
