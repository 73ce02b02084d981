"""The simulator's batched paths (issue 15) against its one-trial path, bit for bit: a chunk of slip
trials in one threaded call with their GRF / CoP in one threaded contact call, the compiled contact
forces against CasADi's virtual machine, and the CoP kept on the Trajectory against the plant's own."""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.model.simulate import Simulator, compiler_available
from slipocp.ocp.guess import data_guess
from slipocp.ocp.problem import TrackingProblem
from slipocp.tracking.prepare import prepare


@pytest.fixture(scope="module")
def case(root):
    prep = prepare(root / "subjects" / "subject2.yaml", ["contact.elements_per_foot=15", "contact.spacing_m=0.04"])
    tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, 10)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)
    t_nodes = np.linspace(0.0, prep.window.window_s, prep.problem.controls.nodes)
    return prep, g.u, t_nodes


def test_run_many_equals_one_at_a_time(case):
    prep, u, t_nodes = case
    sim = Simulator(prep.plant, t_nodes, None, rtol=1e-4, atol=1e-6, threads=2, jit="auto")
    mus = [(1.0, 1.0), (0.3, 1.0), (0.1, 1.0), (1.0, 0.05)]
    many = sim.run_many(prep.init.q, prep.init.v, u, mus)
    for tr, mu in zip(many, mus):
        one = sim.run(prep.init.q, prep.init.v, u, mu)
        assert tr.success and one.success
        for name in ("q", "v", "grf", "cop", "u"):
            assert np.array_equal(getattr(tr, name), getattr(one, name)), name
        # the CoP kept with the GRF is the plant's own (what the motion files used to recompute)
        grf, cop = prep.plant.contact_at(tr.q, tr.v, tr.mu)
        assert np.array_equal(cop, tr.cop) and np.array_equal(grf, tr.grf)
    # friction matters: the low-mu trial slips away from the dry one
    assert np.abs(many[2].q - many[0].q).max() > 1e-3


@pytest.mark.skipif(not compiler_available(), reason="no C compiler (or SLIPOCP_NO_COMPILE)")
def test_compiled_contact_forces_equal_the_vm(case):
    prep, u, t_nodes = case
    sim = Simulator(prep.plant, t_nodes, None, rtol=1e-4, atol=1e-6, threads=2, jit=True)
    tr = sim.run(prep.init.q, prep.init.v, u, (0.2, 1.0))
    n = len(tr.t)
    mus = np.repeat(np.array([[0.2], [1.0]]), n, 1)
    vm = prep.plant.contact(None).forces.map(n)(tr.q, tr.v, mus)
    c = sim.contact_forces.map(n)(tr.q, tr.v, mus)
    assert sim.contact_forces is not prep.plant.contact(None).forces   # the compiled one, not the VM graph
    for a, b in zip(vm, c):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.abs(np.asarray(vm[1])).max() > 100   # the feet carry load: a real comparison


def test_batch_is_interruptible_between_chunks_and_equal_to_one_call(case):
    """Issue 25.8: a Ctrl-C in the swarm's Nelder-Mead phase waited for its whole first batch (the
    simplex: 141 trials in one threaded call; minutes under load).  The batch now runs in calls of a
    few trials per thread with a pending interrupt raised between them - and gives the same states."""
    from slipocp import interrupt

    prep, u, t_nodes = case
    sim = Simulator(prep.plant, t_nodes, None, rtol=1e-4, atol=1e-6, threads=2, jit="auto")
    rng = np.random.default_rng(4)
    us = [u + rng.normal(scale=2.0, size=u.shape) for _ in range(11)]
    X = sim.run_batch(prep.init.q, prep.init.v, us)
    one = sim.trial.map(len(us), "thread", 2)(np.concatenate([prep.init.q, prep.init.v]), np.hstack(us),
                                              np.ones((2, len(us))))
    assert np.array_equal(X, np.stack(np.split(np.asarray(one), len(us), axis=1)))
    calls = []
    real = sim.trial.map

    class Counting:
        def __init__(self, f, n):
            self.f, self.n = f, n

        def __call__(self, *args):
            calls.append(self.n)                                    # trials integrated by this call
            interrupt._handler(interrupt.signal.SIGINT, None)     # Ctrl-C arrives during the first call
            return self.f(*args)

    sim._maps.clear()
    sim.trial = type("T", (), {"map": lambda self, n, *a: Counting(real(n, *a), n)})()
    with interrupt.guard():
        with pytest.raises(interrupt.Interrupted):
            sim.run_batch(prep.init.q, prep.init.v, us * 4)        # 44 trials
    assert len(calls) == 1 and calls[0] <= 2 * Simulator.BATCH_CHUNK_PER_THREAD, calls   # not all 44
