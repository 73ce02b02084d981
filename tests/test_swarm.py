"""The paper's PSO + Nelder-Mead: reproducibility and resume-after-interruption (small budgets)."""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.guess import data_guess
from slipocp.problem import TrackingProblem
from slipocp.swarm import SwarmState, acceptable, run_swarm
from slipocp.workflow import prepare

OVERRIDES = ["swarm.particles=6", "swarm.nelder_mead_every=2", "swarm.nelder_mead_particles=1",
             "swarm.nelder_mead_evals=150", "swarm.checkpoint_every=1", "swarm.seed=7"]


@pytest.fixture(scope="module")
def setup(root):
    prep = prepare(root / "subjects" / "subject2.yaml", OVERRIDES)
    tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, 10)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)
    return prep, g.u


def _run(setup, iterations, **kw):
    prep, u = setup
    return run_swarm(prep.plant, prep.window, prep.problem, prep.init, u, iterations=iterations,
                     threads=2, stop_when_acceptable=False, **kw)


def test_same_seed_same_history(setup):
    a = _run(setup, 3)
    b = _run(setup, 3)
    assert [h[1] for h in a.history] == [h[1] for h in b.history]
    assert np.array_equal(a.u, b.u) and a.evaluations == b.evaluations
    # the swarm improves on its starting point (particle 0 = the data-based guess)
    assert a.history[-1][1] <= a.history[0][1]


def test_resume_equals_uninterrupted(setup, tmp_path):
    full = _run(setup, 4)

    def stop_at_2(state):
        if state.iteration == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(setup, 4, checkpoint_dir=tmp_path, progress=stop_at_2)
    assert SwarmState.load(tmp_path).iteration == 2
    resumed = _run(setup, 4, checkpoint_dir=tmp_path, resume=True)
    assert np.array_equal(resumed.u, full.u)
    assert resumed.objective == full.objective and resumed.evaluations == full.evaluations
    assert [h[1] for h in resumed.history] == [h[1] for h in full.history]


def test_stopping_rule():
    assert acceptable({"rotation_deg": 9.9, "shear_N": 24.0, "normal_N": 99.0})
    assert not acceptable({"rotation_deg": 10.1, "shear_N": 1.0, "normal_N": 1.0})
