"""The paper's stochastic optimiser: particle swarm + Nelder-Mead on the 140 moment parameters.

Paper §2: "a hybrid of particle swarm (Kennedy and Eberhart, 1995) and Nelder-Mead downhill
simplex (Press et al., 1988) ... downhill simplex optimizations were performed after every 50
particle swarm iterations using the global best particle and five randomly selected particles
(from 30 total particles)", stopping when the maximum errors are below 10 deg / 25 N / 100 N or
after 5000 swarm iterations.

* Objective: eq. 3 on the 20 data samples of a forward simulation (single shooting) from the
  fixed initial state - :class:`slipocp.ocp.problem.SampleCost`; the integrator is the slip study's
  CVODES (exact contact), batched over the swarm with a multi-threaded CasADi map and JIT.
* Swarm: constriction PSO of Clerc & Kennedy (2002), chi = 0.7298, c1 = c2 = 2.05, velocities
  clamped to a fraction of the range, positions clamped to the bounds.
* Nelder-Mead: scipy's implementation (bounded), started from each chosen particle with an
  initial simplex of +step along every coordinate; the runs of a phase are evaluated in lockstep,
  one batch for all of them (:mod:`slipocp.swarm.nelder_mead`).
* Optional coarse phase (``swarm.coarse_rtol``, ``swarm.coarse_iterations``; off by default): the
  first iterations simulate with a looser tolerance, then the bests are re-evaluated at full accuracy.
* Reproducible: one seeded numpy Generator, checkpointed at iteration boundaries and resumable to
  exactly the uninterrupted result (:mod:`slipocp.swarm.checkpoint`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from slipocp import interrupt
from slipocp.config import Problem
from slipocp.conventions import ACCEPT_MAX
from slipocp.data import Window
from slipocp.errors import InputError
from slipocp.model.plant import Plant
from slipocp.model.simulate import Simulator
from slipocp.ocp.guess import InitialState
from slipocp.ocp.problem import SampleCost
from slipocp.ocp.solution import DrySolution
from slipocp.swarm.checkpoint import SwarmState, fingerprint, load_checkpoint
from slipocp.swarm.nelder_mead import nelder_mead_phase


class SwarmObjective:
    """Batched eq. 3 by forward simulation: ``f(P) -> costs (n,), worst errors`` for P (n, nu*M)."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem, init: InitialState, t_nodes: np.ndarray,
                 threads: Optional[int] = None, rtol: Optional[float] = None, atol: Optional[float] = None,
                 coarse_rtol: Optional[float] = None):
        sw = cfg.swarm
        self.plant, self.init, self.t_nodes = plant, init, t_nodes
        self.nu, self.M = plant.nu, len(t_nodes)
        rtol, atol = rtol or sw.rtol, atol or sw.atol
        self.sim = Simulator(plant, t_nodes, None, rtol=rtol, atol=atol, threads=threads,
                             jit="auto", fail_soft=True, max_steps=20000)
        #: ``coarse_rtol``: a second integrator (atol scaled alike) used while ``self.coarse`` is set
        self.coarse_sim = None if coarse_rtol is None else Simulator(
            plant, t_nodes, None, rtol=coarse_rtol, atol=atol * coarse_rtol / rtol, threads=threads, jit="auto",
            fail_soft=True, max_steps=20000)
        self.coarse = False
        self.cost = SampleCost(plant, window, cfg)
        times = self.sim.times
        self.sample_idx = np.array([int(np.argmin(np.abs(times - t))) for t in window.times])
        if np.abs(times[self.sample_idx] - window.times).max() > 1e-9:
            raise ValueError("the simulation grid must contain the data sample times")
        self.evaluations = 0

    def unflatten(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p, float).reshape(self.nu, self.M)

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, list]:
        P = np.atleast_2d(P)
        sim = self.coarse_sim if self.coarse and self.coarse_sim is not None else self.sim
        X = sim.run_batch(self.init.q, self.init.v, [self.unflatten(p) for p in P])
        self.evaluations += len(P)
        Xs = X[:, :, self.sample_idx]
        ok = [bool(np.all(np.isfinite(x)) and np.abs(x).max() <= 1e4) for x in Xs]
        # the GRF of every sane particle's samples in one mapped call (the same per-column values)
        grf = np.split(self.sim.grf_of(np.hstack([x for x, g in zip(Xs, ok) if g])), sum(ok), axis=1) if any(ok) else []
        costs, worst, j = np.empty(len(P)), [], 0
        for k in range(len(P)):
            if not ok[k]:
                costs[k], w = np.inf, {"rotation_deg": np.inf, "shear_N": np.inf, "normal_N": np.inf}
            else:
                costs[k], w = self.cost(Xs[k][: self.plant.nq], grf[j])
                j += 1
            worst.append(w)
        return costs, worst

    def trajectory(self, p: np.ndarray):
        """The forward simulation of one moment set (the full-accuracy integrator), as a Trajectory."""
        return self.sim.run(self.init.q, self.init.v, self.unflatten(p))


def acceptable(w: dict) -> bool:
    """The paper's stopping rule: max errors below 10 deg, 25 N shear, 100 N normal (conventions.ACCEPT_MAX)."""
    return all(w[k] < limit for k, limit in ACCEPT_MAX.items())


def run_swarm(plant: Plant, window: Window, cfg: Problem, init: InitialState, guess_u: np.ndarray,
              iterations: Optional[int] = None, checkpoint_dir: Optional[Path] = None, resume: bool = False,
              progress: Optional[Callable] = None, threads: Optional[int] = None,
              stop_when_acceptable: bool = True, resume_from: Optional[Path] = None, keep_at: tuple = (),
              context: str = "") -> DrySolution:
    """Run (or resume) the hybrid PSO + Nelder-Mead; returns a :class:`DrySolution` (method 'swarm').

    ``checkpoint_dir``: where checkpoints are written.  ``resume_from`` (or ``resume=True``: from
    ``checkpoint_dir``): continue the run saved there - an :class:`InputError` if there is no
    checkpoint or it belongs to another run (``context`` is part of the fingerprint).
    ``keep_at``: iterations whose global best is kept in the state (``state.kept``), checkpoints
    included, so a resumed run still knows them.  ``progress(state)`` is called after every
    iteration and once after a resume."""
    sw = cfg.swarm
    iterations = iterations or sw.iterations
    t_nodes = np.linspace(0.0, window.window_s, cfg.controls.nodes)
    dim = plant.nu * len(t_nodes)
    fp, describe = fingerprint(cfg, init, guess_u, window, plant, context)
    resume_from = _resume_source(resume, resume_from, checkpoint_dir)
    loaded = None
    if resume_from is not None:  # before building the objective: a bad checkpoint fails fast
        loaded = load_checkpoint(resume_from, plant, window, cfg, init, guess_u, context)
    obj = SwarmObjective(plant, window, cfg, init, t_nodes, threads,
                         coarse_rtol=sw.coarse_rtol if sw.coarse_iterations > 0 else None)
    box = _Box(np.full(dim, -sw.bound_Nm), np.full(dim, sw.bound_Nm), sw.max_velocity)
    keep = {int(k) for k in keep_at}
    resumed_at = loaded.iteration if loaded is not None else None   # before the loop advances ``loaded``
    status = "budget spent"
    with interrupt.guard():   # SIGINT/SIGTERM -> Interrupted (a KeyboardInterrupt), also in library use
        if loaded is not None:
            st, rng = loaded, _resumed_rng(loaded, obj)
        else:
            obj.coarse = obj.coarse_sim is not None
            st, rng = _fresh_state(obj, sw, guess_u, box, fp, describe)
            if checkpoint_dir is not None:
                st.save(checkpoint_dir)
        t_start = time.perf_counter() - st.elapsed_s
        snapshot = st.copy()   # the last iteration boundary: what an interrupt checkpoints
        try:
            if loaded is not None and progress:
                progress(st)
            while st.iteration < iterations:
                if stop_when_acceptable and acceptable(st.gbest_worst):
                    if _coarse(st, obj):   # acceptable at the coarse tolerance: judged again at full accuracy
                        _leave_coarse(st, obj)
                        snapshot = st.copy()
                        continue
                    status = "acceptable errors reached"
                    break
                obj.coarse = _coarse(st, obj)
                _pso_step(st, obj, rng, sw, box)
                if sw.nelder_mead_particles >= 0 and st.iteration % sw.nelder_mead_every == 0:
                    nelder_mead_phase(st, obj, rng, sw, box)
                if obj.coarse and st.iteration >= sw.coarse_iterations:
                    _leave_coarse(st, obj)
                _close_iteration(st, obj, rng, t_start, keep)
                snapshot = st.copy()
                if checkpoint_dir is not None and st.iteration % sw.checkpoint_every == 0:
                    snapshot.save(checkpoint_dir)
                if progress:
                    progress(st)
        except KeyboardInterrupt:   # Ctrl-C, SIGTERM (interrupt.Interrupted), a test hook
            if checkpoint_dir is not None:
                snapshot.save(checkpoint_dir)
            raise
        if _coarse(st, obj):   # the budget ended in the coarse phase: the result at full accuracy
            _leave_coarse(st, obj)
        if checkpoint_dir is not None:
            st.save(checkpoint_dir)
        tr = obj.trajectory(st.gbest)
    return _swarm_solution(st, obj.unflatten(st.gbest), tr, plant, init, t_nodes, status, resumed_at)


@dataclass(frozen=True)
class _Box:
    """The search box of the moment parameters [N m] and the velocity clamp (a fraction of its range)."""
    lb: np.ndarray
    ub: np.ndarray
    max_velocity: float

    @property
    def vmax(self) -> np.ndarray:
        return self.max_velocity * (self.ub - self.lb)


def _resume_source(resume: bool, resume_from: Optional[Path], checkpoint_dir: Optional[Path]) -> Optional[Path]:
    """Where to resume from: ``resume_from``, else ``checkpoint_dir`` when ``resume``, else nowhere."""
    if resume and resume_from is None:
        if checkpoint_dir is None:
            raise InputError("resume needs a checkpoint folder", field="--resume")
        return checkpoint_dir
    return resume_from


def _resumed_rng(st: SwarmState, obj: SwarmObjective) -> np.random.Generator:
    """The generator exactly where the checkpoint left it; the evaluation count carried on."""
    rng = np.random.default_rng()
    rng.bit_generator.state = st.rng_state
    obj.evaluations = st.evaluations
    return rng


def _fresh_state(obj: SwarmObjective, sw, guess_u: np.ndarray, box: _Box, fp: str,
                 describe: dict) -> tuple[SwarmState, np.random.Generator]:
    """Iteration 0: particle 0 at the guess, the others spread uniformly around it (clamped to the
    box), small random velocities; evaluated once."""
    n, dim = sw.particles, len(box.lb)
    rng = np.random.default_rng(sw.seed)
    base = np.clip(np.asarray(guess_u, float).ravel(), box.lb, box.ub)
    x = np.clip(base + rng.uniform(-1, 1, (n, dim)) * sw.init_spread_Nm, box.lb, box.ub)
    x[0] = base
    v = rng.uniform(-1, 1, (n, dim)) * 0.1 * box.vmax
    f, worst = obj(x)
    g = int(np.argmin(f))
    st = SwarmState(0, x, v, x.copy(), f.copy(), x[g].copy(), float(f[g]), worst[g],
                    rng.bit_generator.state, obj.evaluations, 0.0, [(0, 0.0, obj.evaluations, float(f[g]))],
                    fingerprint=fp, describe=describe)
    return st, rng


def _pso_step(st: SwarmState, obj: SwarmObjective, rng: np.random.Generator, sw, box: _Box) -> None:
    """One constriction-PSO iteration (Clerc & Kennedy 2002) in place: velocities, positions,
    personal and global bests; ``st.iteration`` advanced."""
    r1, r2 = rng.random(st.x.shape), rng.random(st.x.shape)
    st.v = sw.constriction * (st.v + sw.c1 * r1 * (st.pbest - st.x) + sw.c2 * r2 * (st.gbest - st.x))
    st.v = np.clip(st.v, -box.vmax, box.vmax)
    st.x = np.clip(st.x + st.v, box.lb, box.ub)
    f, worst = obj(st.x)
    better = f < st.pbest_f
    st.pbest[better], st.pbest_f[better] = st.x[better], f[better]
    g = int(np.argmin(st.pbest_f))
    if st.pbest_f[g] < st.gbest_f:
        st.gbest, st.gbest_f = st.pbest[g].copy(), float(st.pbest_f[g])
        st.gbest_worst = worst[g] if better[g] else st.gbest_worst
    st.iteration += 1


def _coarse(st: SwarmState, obj: SwarmObjective) -> bool:
    """Is the run in its coarse-tolerance phase (``swarm.coarse_rtol``)?"""
    return obj.coarse_sim is not None and not st.coarse_done


def _leave_coarse(st: SwarmState, obj: SwarmObjective) -> None:
    """End of the coarse phase: every personal best and the global best re-evaluated at full
    accuracy (one batch), the global best the better of the old one and the best personal best."""
    obj.coarse = False
    f, w = obj(np.vstack([st.pbest, st.gbest[None]]))
    st.pbest_f = f[:-1].copy()
    g = int(np.argmin(st.pbest_f))
    if f[-1] <= st.pbest_f[g]:
        st.gbest_f, st.gbest_worst = float(f[-1]), w[-1]
    else:
        st.gbest, st.gbest_f, st.gbest_worst = st.pbest[g].copy(), float(st.pbest_f[g]), w[g]
    st.evaluations = obj.evaluations
    st.coarse_done = True


def _close_iteration(st: SwarmState, obj: SwarmObjective, rng: np.random.Generator, t_start: float,
                     keep: set) -> None:
    """The iteration-boundary bookkeeping a checkpoint needs: counts, time, history, generator
    state, and the global best kept at the ``keep`` iterations."""
    st.evaluations = obj.evaluations
    st.elapsed_s = time.perf_counter() - t_start
    st.history.append((st.iteration, st.elapsed_s, st.evaluations, st.gbest_f))
    st.rng_state = rng.bit_generator.state
    if st.iteration in keep:
        st.kept[str(st.iteration)] = {"gbest": st.gbest.copy(), "gbest_f": st.gbest_f, "elapsed_s": st.elapsed_s}


def _swarm_solution(st: SwarmState, u: np.ndarray, tr, plant: Plant, init: InitialState, t_nodes: np.ndarray,
                    status: str, resumed_at: Optional[int]) -> DrySolution:
    """The swarm's global best as a :class:`DrySolution` with its forward simulation ``tr``."""
    return DrySolution(
        method="swarm", success=bool(tr.success and np.isfinite(st.gbest_f)), status=status, actuated=plant.actuated,
        t_nodes=t_nodes, u=u, q0=init.q.copy(), v0=init.v.copy(), t=tr.t, q=tr.q, v=tr.v, grf=tr.grf,
        objective=st.gbest_f, terms={"eq3_samples": st.gbest_f, "worst": st.gbest_worst}, iterations=st.iteration,
        wall_time_s=st.elapsed_s, evaluations=st.evaluations,
        stages=[{"stage": "pso+nelder-mead", "iterations": st.iteration, "evaluations": st.evaluations,
                 "wall_time_s": st.elapsed_s, "status": status, "nelder_mead_runs": st.nelder_mead_runs,
                 "resumed_from_iteration": resumed_at}],
        history=[(h[1], h[3]) for h in st.history])
