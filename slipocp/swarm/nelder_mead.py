"""The swarm's Nelder-Mead phase (paper §2: "downhill simplex optimizations were performed after
every 50 particle swarm iterations using the global best particle and five randomly selected
particles"), with the six runs evaluated in lockstep.

Why lockstep: scipy's Nelder-Mead asks for one point at a time.  Run one after another, the six
runs evaluate their ~60 points after the initial simplex one by one on one core - about half of a
paper-budget swarm's wall time (per 50 iterations: 1500 PSO simulations in batches of 30, but
6 x 59 single ones).  The runs are independent (each starts from its own particle), so each runs
in its own thread and asks :class:`Lockstep` for its points; the main thread evaluates whatever
the live runs have asked for as one batch (one multi-threaded CasADi map call) and hands the
answers back.  An evaluation does not depend on the batch it is in, so every run sees exactly the
values it would see alone and the phase's result is bit-identical to the sequential one
(``tests/test_swarm.py`` checks it); only the main thread calls the objective (signal handling,
CasADi's deferred-interrupt regions).
"""
from __future__ import annotations

import threading
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

#: objective(P (n, dim)) -> (costs (n,), worst errors [n dicts])
Objective = Callable[[np.ndarray], tuple]


class _Aborted(Exception):
    """The main thread stopped serving (an interrupt or an error): the run's thread ends."""


def nelder_mead(objective: Objective, x0: np.ndarray, lb: np.ndarray, ub: np.ndarray, step: np.ndarray,
                max_evals: int) -> tuple[np.ndarray, float, dict]:
    """Bounded Nelder-Mead from x0 (scipy); the initial simplex is evaluated as one batch."""

    n = len(x0)
    simplex = np.vstack([x0] + [np.clip(x0 + step[i] * np.eye(n)[i], lb, ub) for i in range(n)])
    f0, w0 = objective(simplex)
    cache = {simplex[k].tobytes(): (f0[k], w0[k]) for k in range(len(simplex))}

    def f(x):
        key = np.asarray(x, float).tobytes()
        if key not in cache:
            c, w = objective(np.asarray(x, float)[None])
            cache[key] = (c[0], w[0])
        c = cache[key][0]
        return c if np.isfinite(c) else 1e12

    res = minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lb, ub)),
                   options={"initial_simplex": simplex, "maxfev": max(max_evals, n + 2), "xatol": 1e-3,
                            "fatol": 1e-8, "adaptive": True})
    best = np.asarray(res.x, float)
    c, w = cache.get(best.tobytes(), (None, None))
    if c is None:
        cs, ws = objective(best[None])
        c, w = cs[0], ws[0]
    return best, float(c), w


class Lockstep:
    """Collects the points that ``n`` concurrently running minimisers ask for and evaluates them
    together: ``ask`` (their threads) blocks until ``serve`` (the main thread) has answered."""

    def __init__(self, objective: Objective, n: int):
        self.objective = objective
        self._cond = threading.Condition()
        self._asked: dict[int, np.ndarray] = {}
        self._answers: dict[int, tuple] = {}
        self._running = n
        self._abort = False
        self.batches = 0

    def ask(self, run: int, P: np.ndarray) -> tuple:
        with self._cond:
            self._asked[run] = np.atleast_2d(P)
            self._cond.notify_all()
            while run not in self._answers:
                if self._abort:
                    raise _Aborted
                self._cond.wait()
            return self._answers.pop(run)

    def leave(self) -> None:
        with self._cond:
            self._running -= 1
            self._cond.notify_all()

    def serve(self) -> None:
        """Answer batches until every run has left; on any exception (Ctrl-C inside the objective)
        the runs are released with :class:`_Aborted` and the exception propagates."""
        try:
            while True:
                with self._cond:
                    while len(self._asked) < self._running:
                        self._cond.wait(0.05)   # a timeout: signals reach the main thread
                    if not self._asked:
                        return
                    asked, self._asked = sorted(self._asked.items()), {}
                f, w = self.objective(np.vstack([P for _, P in asked]))
                self.batches += 1
                answers, i = {}, 0
                for run, P in asked:
                    answers[run] = (f[i:i + len(P)], w[i:i + len(P)])
                    i += len(P)
                with self._cond:
                    self._answers.update(answers)
                    self._cond.notify_all()
        except BaseException:
            with self._cond:
                self._abort = True
                self._cond.notify_all()
            raise


def nelder_mead_lockstep(objective: Objective, starts: Sequence[np.ndarray], lb: np.ndarray, ub: np.ndarray,
                         step: np.ndarray, max_evals: int) -> list[tuple[np.ndarray, float, dict]]:
    """:func:`nelder_mead` from each start, the runs in threads evaluated in lockstep (same results
    as one after another)."""
    if len(starts) == 1:
        return [nelder_mead(objective, starts[0], lb, ub, step, max_evals)]
    lock = Lockstep(objective, len(starts))
    results: list = [None] * len(starts)
    errors: list = []

    def work(i: int) -> None:
        try:
            results[i] = nelder_mead(lambda P: lock.ask(i, P), starts[i], lb, ub, step, max_evals)
        except _Aborted:
            pass
        except BaseException as exc:   # re-raised in the main thread below
            errors.append(exc)
        finally:
            lock.leave()

    threads = [threading.Thread(target=work, args=(i,), daemon=True, name=f"nelder-mead-{i}")
               for i in range(len(starts))]
    for t in threads:
        t.start()
    try:
        lock.serve()
    finally:
        for t in threads:
            t.join()
    if errors:
        raise errors[0]
    return results


def nelder_mead_phase(st, obj: Objective, rng: np.random.Generator, sw, box, lockstep: bool = True) -> None:
    """Paper §2: downhill simplex from the global best and ``nelder_mead_particles`` random
    particles; each result replaces its particle and updates the bests, in pick order.

    The runs that can start at once - the first (from the global best) and every random pick
    other than the best particle (its start ``st.x[k]`` no earlier run of the phase changes) - run
    in lockstep; a random pick equal to the best particle starts from the global best as the
    earlier runs leave it, so it runs when its turn comes.  Same picks, starts and order of
    updates as running them one after another (``lockstep=False``: one after another)."""
    n = st.x.shape[0]
    picks = [int(np.argmin(st.pbest_f))] + list(rng.choice(n, size=min(sw.nelder_mead_particles, n),
                                                            replace=False))
    step = sw.nelder_mead_step * (box.ub - box.lb) / 2
    now = [i for i, k in enumerate(picks) if i == 0 or k != picks[0]] if lockstep else []
    starts = [(st.gbest if i == 0 else st.x[picks[i]]).copy() for i in now]
    done = dict(zip(now, nelder_mead_lockstep(obj, starts, box.lb, box.ub, step, sw.nelder_mead_evals)))
    for i, k in enumerate(picks):
        if i in done:
            xb, fb, wb = done[i]
        else:   # as it always ran: from the global best for the best particle, else from the particle
            start = st.gbest if k == picks[0] else st.x[k]
            xb, fb, wb = nelder_mead(obj, start.copy(), box.lb, box.ub, step, sw.nelder_mead_evals)
        st.x[k] = xb
        if fb < st.pbest_f[k]:
            st.pbest[k], st.pbest_f[k] = xb, fb
        if fb < st.gbest_f:
            st.gbest, st.gbest_f, st.gbest_worst = xb.copy(), fb, wb
    st.nelder_mead_runs += len(picks)
