"""The paper's PSO + Nelder-Mead: reproducibility and resume-after-interruption (small budgets).

Resume is tested from interrupts *inside* the objective (a KeyboardInterrupt on the k-th batched
evaluation: mid-iteration, positions and generator already advanced) as well as between
iterations, and must give the uninterrupted run's answer bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.errors import InputError
from slipocp.ocp.guess import data_guess
from slipocp.ocp.problem import TrackingProblem
from slipocp.swarm import pso as swarm_mod
from slipocp.swarm.checkpoint import SwarmState, fingerprint
from slipocp.swarm.pso import acceptable, run_swarm
from slipocp.tracking.prepare import prepare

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


@pytest.fixture(scope="module")
def full4(setup):
    """The uninterrupted 4-iteration run and how many objective calls it made."""
    calls = [0]
    original = swarm_mod.SwarmObjective.__call__

    def counting(self, P):
        calls[0] += 1
        return original(self, P)

    swarm_mod.SwarmObjective.__call__ = counting
    try:
        sol = _run(setup, 4)
    finally:
        swarm_mod.SwarmObjective.__call__ = original
    return sol, calls[0]


def test_same_seed_same_history(setup):
    a = _run(setup, 3)
    b = _run(setup, 3)
    assert [h[1] for h in a.history] == [h[1] for h in b.history]
    assert np.array_equal(a.u, b.u) and a.evaluations == b.evaluations
    # the swarm improves on its starting point (particle 0 = the data-based guess)
    assert a.history[-1][1] <= a.history[0][1]


def test_resume_equals_uninterrupted(setup, tmp_path, full4):
    full, _ = full4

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


def _same(a, b):
    assert np.array_equal(a.u, b.u)
    assert a.objective == b.objective and a.evaluations == b.evaluations and a.iterations == b.iterations
    assert [h[1] for h in a.history] == [h[1] for h in b.history]
    assert a.terms["worst"] == b.terms["worst"]


@pytest.mark.parametrize("where", ["first PSO step", "inside the last Nelder-Mead"])
def test_resume_after_interrupt_inside_objective(setup, tmp_path, full4, monkeypatch, where):
    """Ctrl-C arriving while the swarm evaluates (the checkpoint must be the last iteration
    boundary, not the half-updated state) - then resume equals the uninterrupted run exactly."""
    full, calls = full4
    k = 2 if where == "first PSO step" else calls - 2
    original = swarm_mod.SwarmObjective.__call__
    seen = [0]

    def hook(self, P):
        seen[0] += 1
        if seen[0] == k:
            raise KeyboardInterrupt
        return original(self, P)

    monkeypatch.setattr(swarm_mod.SwarmObjective, "__call__", hook)
    with pytest.raises(KeyboardInterrupt):
        _run(setup, 4, checkpoint_dir=tmp_path, keep_at=(1,))
    monkeypatch.setattr(swarm_mod.SwarmObjective, "__call__", original)
    saved = SwarmState.load(tmp_path)
    assert saved.iteration == (0 if k == 2 else 3)
    resumed = _run(setup, 4, checkpoint_dir=tmp_path / "new", resume_from=tmp_path, keep_at=(1,))
    _same(resumed, full)
    assert resumed.stages[0]["resumed_from_iteration"] == saved.iteration
    # the kept best after 1 iteration (the comparison's warm start) survives the resume
    assert "1" in SwarmState.load(tmp_path / "new").kept


def test_resume_needs_a_checkpoint_of_this_run(setup, tmp_path):
    prep, u = setup
    with pytest.raises(InputError, match="no swarm checkpoint"):
        _run(setup, 2, resume_from=tmp_path)
    with pytest.raises(InputError, match="no swarm checkpoint"):
        _run(setup, 2, checkpoint_dir=tmp_path, resume=True)
    # a checkpoint of another seed / swarm size: refused, naming the difference
    st = SwarmState(0, np.zeros((6, u.size)), np.zeros((6, u.size)), np.zeros((6, u.size)), np.zeros(6),
                    np.zeros(u.size), 1.0, {}, {}, 0, 0.0)
    fp, describe = fingerprint(prep.problem, prep.init, u, prep.window, prep.plant)
    st.fingerprint, st.describe = fp, dict(describe, seed=8)
    other = prep.problem.model_copy(update={"swarm": prep.problem.swarm.model_copy(update={"seed": 8})})
    st.fingerprint = fingerprint(other, prep.init, u, prep.window, prep.plant)[0]
    st.save(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.npz"]   # no temporary file left
    with pytest.raises(InputError, match="seed 8"):
        _run(setup, 2, resume_from=tmp_path)


def test_stopping_rule():
    assert acceptable({"rotation_deg": 9.9, "shear_N": 24.0, "normal_N": 99.0})
    assert not acceptable({"rotation_deg": 10.1, "shear_N": 1.0, "normal_N": 1.0})


# ------------------------------------------------------------------ Nelder-Mead phase in lockstep
def _quadratic(calls):
    """A cheap objective in the swarm's calling convention: a shifted, scaled sphere."""
    def f(P):
        calls.append(len(np.atleast_2d(P)))
        P = np.atleast_2d(P)
        c = ((P - 0.3) ** 2 * np.arange(1, P.shape[1] + 1)).sum(1)
        return c, [{"rotation_deg": float(x), "shear_N": 0.0, "normal_N": 0.0} for x in c]
    return f


def test_lockstep_runs_equal_one_after_another():
    """Four downhill-simplex runs evaluated in lockstep give bit for bit the runs made one by one,
    in fewer objective calls (the point of lockstep: one batch per round)."""
    from slipocp.swarm.nelder_mead import nelder_mead, nelder_mead_lockstep

    rng = np.random.default_rng(3)
    starts = [rng.uniform(-1, 1, 8) for _ in range(4)]
    lb, ub, step = -np.ones(8) * 2, np.ones(8) * 2, np.full(8, 0.1)
    one, many = [], []
    alone = [nelder_mead(_quadratic(one), s, lb, ub, step, 60) for s in starts]
    together = nelder_mead_lockstep(_quadratic(many), starts, lb, ub, step, 60)
    for (xa, fa, wa), (xb, fb, wb) in zip(alone, together):
        assert np.array_equal(xa, xb) and fa == fb and wa == wb
    assert sum(one) == sum(many) and len(many) < len(one) / 3
    assert alone[0][1] < _quadratic([])(starts[0][None])[0][0]   # it does minimise


def test_lockstep_interrupt_releases_the_runs():
    """Ctrl-C inside the objective (the main thread) ends every run's thread and propagates."""
    import threading

    from slipocp.swarm.nelder_mead import nelder_mead_lockstep

    calls = []
    inner = _quadratic(calls)

    def stop_on_third(P):
        if len(calls) == 2:
            raise KeyboardInterrupt
        return inner(P)

    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        nelder_mead_lockstep(stop_on_third, [np.zeros(5), np.ones(5)], -np.ones(5) * 3, np.ones(5) * 3,
                             np.full(5, 0.1), 40)
    assert threading.active_count() == before


def test_nelder_mead_phase_lockstep_equals_sequential(setup):
    """The swarm's phase on the real objective (subject 2): lockstep = sequential, bit for bit,
    also when a random pick is the best particle (it must start from the updated global best)."""
    from slipocp.swarm.nelder_mead import nelder_mead_phase

    prep, u = setup
    sw = prep.problem.swarm.model_copy(update={"nelder_mead_particles": 2, "nelder_mead_evals": 144})
    t_nodes = np.linspace(0.0, prep.window.window_s, prep.problem.controls.nodes)
    obj = swarm_mod.SwarmObjective(prep.plant, prep.window, prep.problem, prep.init, t_nodes, threads=2)
    box = swarm_mod._Box(np.full(u.size, -sw.bound_Nm), np.full(u.size, sw.bound_Nm), sw.max_velocity)
    st, _ = swarm_mod._fresh_state(obj, sw, u, box, "fp", {})
    best = int(np.argmin(st.pbest_f))
    seed = next(s for s in range(200) if best in np.random.default_rng(s).choice(sw.particles, 2, replace=False))
    out = []
    for lockstep in (True, False):
        s = st.copy()
        nelder_mead_phase(s, obj, np.random.default_rng(seed), sw, box, lockstep=lockstep)
        out.append(s)
    a, b = out
    assert np.array_equal(a.x, b.x) and np.array_equal(a.pbest, b.pbest) and np.array_equal(a.pbest_f, b.pbest_f)
    assert np.array_equal(a.gbest, b.gbest) and a.gbest_f == b.gbest_f and a.gbest_worst == b.gbest_worst
    assert a.nelder_mead_runs == b.nelder_mead_runs == 3


# ------------------------------------------------------------------ coarse-tolerance phase
COARSE = ["swarm.coarse_rtol=1e-2", "swarm.coarse_iterations=2"]


@pytest.fixture(scope="module")
def coarse_setup(root):
    prep = prepare(root / "subjects" / "subject2.yaml", OVERRIDES + COARSE)
    tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, 10)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)
    return prep, g.u


def test_coarse_phase_result_is_a_full_accuracy_cost(coarse_setup, setup):
    """With a coarse first phase the returned cost is the full-tolerance cost of the returned
    moments (a fresh objective at swarm.rtol gives the same number), and the coarse costs of the
    same particles differ from the full ones by little (the tolerance trade measured, not assumed)."""
    prep, u = coarse_setup
    sol = run_swarm(prep.plant, prep.window, prep.problem, prep.init, u, iterations=3, threads=2,
                    stop_when_acceptable=False)
    t_nodes = np.linspace(0.0, prep.window.window_s, prep.problem.controls.nodes)
    full = swarm_mod.SwarmObjective(prep.plant, prep.window, prep.problem, prep.init, t_nodes, threads=2)
    assert full(sol.u.ravel()[None])[0][0] == pytest.approx(sol.objective, rel=1e-12)
    coarse = swarm_mod.SwarmObjective(prep.plant, prep.window, prep.problem, prep.init, t_nodes, threads=2,
                                      rtol=1e-2, atol=1e-4)
    P = np.vstack([u.ravel(), sol.u.ravel()])
    assert np.allclose(coarse(P)[0], full(P)[0], rtol=0.05)
    # off by default: the same seed without the coarse settings is the unchanged run
    assert setup[0].problem.swarm.coarse_rtol is None


def test_coarse_phase_resume_across_the_switch(coarse_setup, tmp_path):
    """Interrupted in the coarse phase and resumed: the uninterrupted run's answer exactly (the
    phase is part of the checkpoint)."""
    prep, u = coarse_setup

    def go(**kw):
        return run_swarm(prep.plant, prep.window, prep.problem, prep.init, u, iterations=3, threads=2,
                         stop_when_acceptable=False, **kw)

    full = go()

    def stop_at_1(state):
        if state.iteration == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        go(checkpoint_dir=tmp_path, progress=stop_at_1)
    saved = SwarmState.load(tmp_path)
    assert saved.iteration == 1 and not saved.coarse_done
    _same(go(checkpoint_dir=tmp_path, resume=True), full)
    assert SwarmState.load(tmp_path).coarse_done


def test_coarse_settings_checked():
    from slipocp.config import Swarm

    with pytest.raises(ValueError, match="go together"):
        Swarm(coarse_rtol=1e-2)
    with pytest.raises(ValueError, match="looser"):
        Swarm(coarse_rtol=1e-4, coarse_iterations=10)
    assert Swarm(coarse_rtol=1e-2, coarse_iterations=10).coarse_iterations == 10
