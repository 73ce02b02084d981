"""The paper's stochastic optimiser: particle swarm + Nelder-Mead on the 140 moment parameters.

Paper §2: "a hybrid of particle swarm (Kennedy and Eberhart, 1995) and Nelder-Mead downhill
simplex (Press et al., 1988) ... downhill simplex optimizations were performed after every 50
particle swarm iterations using the global best particle and five randomly selected particles
(from 30 total particles)", stopping when the maximum errors are below 10 deg / 25 N / 100 N or
after 5000 swarm iterations.

* Objective: eq. 3 on the 20 data samples of a forward simulation (single shooting) from the
  fixed initial state - :class:`slipocp.problem.SampleCost`; the integrator is the slip study's
  CVODES (exact contact), batched over the swarm with a multi-threaded CasADi map and JIT.
* Swarm: constriction PSO of Clerc & Kennedy (2002), chi = 0.7298, c1 = c2 = 2.05, velocities
  clamped to a fraction of the range, positions clamped to the bounds.
* Nelder-Mead: scipy's implementation (bounded), started from each chosen particle with an
  initial simplex of +step along every coordinate; the simplex is evaluated as one batch.
* Reproducible: one seeded numpy Generator; the run is checkpointed (state + generator state)
  every ``checkpoint_every`` iterations and on Ctrl-C / SIGTERM, and :func:`run_swarm` resumes
  from a checkpoint to exactly the result an uninterrupted run gives.
"""
from __future__ import annotations

import json
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .config import Problem
from .data import Window
from .plant import Plant
from .guess import InitialState
from .problem import SampleCost
from .simulate import Simulator
from .solution import DrySolution


class SwarmObjective:
    """Batched eq. 3 by forward simulation: ``f(P) -> costs (n,), worst errors`` for P (n, nu*M)."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem, init: InitialState, t_nodes: np.ndarray,
                 threads: Optional[int] = None, rtol: Optional[float] = None, atol: Optional[float] = None):
        sw = cfg.swarm
        self.plant, self.init, self.t_nodes = plant, init, t_nodes
        self.nu, self.M = plant.nu, len(t_nodes)
        self.sim = Simulator(plant, t_nodes, None, rtol=rtol or sw.rtol, atol=atol or sw.atol, threads=threads,
                             jit="auto", fail_soft=True, max_steps=20000)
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
        X = self.sim.run_batch(self.init.q, self.init.v, [self.unflatten(p) for p in P])
        self.evaluations += len(P)
        costs, worst = np.empty(len(P)), []
        for k in range(len(P)):
            Xs = X[k][:, self.sample_idx]
            if not np.all(np.isfinite(Xs)) or np.abs(Xs).max() > 1e4:
                costs[k], w = np.inf, {"rotation_deg": np.inf, "shear_N": np.inf, "normal_N": np.inf}
            else:
                grf = self.sim.grf_of(Xs)
                costs[k], w = self.cost(Xs[: self.plant.nq], grf)
            worst.append(w)
        return costs, worst

    def trajectory(self, p: np.ndarray):
        """The forward simulation of one moment set (same integrator), as a Trajectory."""
        return self.sim.run(self.init.q, self.init.v, self.unflatten(p))


def acceptable(w: dict) -> bool:
    """The paper's stopping rule: max errors below 10 deg, 25 N shear, 100 N normal."""
    return w["rotation_deg"] < 10.0 and w["shear_N"] < 25.0 and w["normal_N"] < 100.0


@dataclass
class SwarmState:
    """Everything needed to continue a run bit-for-bit."""

    iteration: int
    x: np.ndarray
    v: np.ndarray
    pbest: np.ndarray
    pbest_f: np.ndarray
    gbest: np.ndarray
    gbest_f: float
    gbest_worst: dict
    rng_state: dict
    evaluations: int
    elapsed_s: float
    history: list = field(default_factory=list)   # (iteration, wall time, evaluations, best cost)

    def save(self, path: Path) -> None:
        """Atomic checkpoint: arrays in .npz, the rest in .json."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        np.savez(path / "state.tmp.npz", x=self.x, v=self.v, pbest=self.pbest, pbest_f=self.pbest_f, gbest=self.gbest)
        meta = {"iteration": self.iteration, "gbest_f": self.gbest_f, "gbest_worst": self.gbest_worst,
                "rng_state": self.rng_state, "evaluations": self.evaluations, "elapsed_s": self.elapsed_s,
                "history": self.history}
        (path / "state.tmp.json").write_text(json.dumps(meta, default=float))
        os.replace(path / "state.tmp.npz", path / "state.npz")
        os.replace(path / "state.tmp.json", path / "state.json")

    @staticmethod
    def load(path: Path) -> "SwarmState":
        path = Path(path)
        meta = json.loads((path / "state.json").read_text())
        with np.load(path / "state.npz") as z:
            arrays = {k: z[k] for k in z.files}
        return SwarmState(meta["iteration"], arrays["x"], arrays["v"], arrays["pbest"], arrays["pbest_f"],
                          arrays["gbest"], meta["gbest_f"], meta["gbest_worst"], meta["rng_state"],
                          meta["evaluations"], meta["elapsed_s"], [tuple(h) for h in meta["history"]])


class _Interrupt(Exception):
    pass


def _nelder_mead(objective: SwarmObjective, x0: np.ndarray, lb: np.ndarray, ub: np.ndarray, step: np.ndarray,
                 max_evals: int) -> tuple[np.ndarray, float, dict]:
    """Bounded Nelder-Mead from x0 (scipy); the initial simplex is evaluated as one batch."""
    from scipy.optimize import minimize

    n = len(x0)
    simplex = np.vstack([x0] + [np.clip(x0 + step[i] * np.eye(n)[i], lb, ub) for i in range(n)])
    f0, w0 = objective(simplex)
    cache = {simplex[k].tobytes(): (f0[k], w0[k]) for k in range(len(simplex))}
    worst_of = {}

    def f(x):
        key = np.asarray(x, float).tobytes()
        if key not in cache:
            c, w = objective(np.asarray(x, float)[None])
            cache[key] = (c[0], w[0])
        c, w = cache[key]
        worst_of[key] = w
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


def run_swarm(plant: Plant, window: Window, cfg: Problem, init: InitialState, guess_u: np.ndarray,
              iterations: Optional[int] = None, checkpoint_dir: Optional[Path] = None, resume: bool = False,
              progress: Optional[Callable] = None, threads: Optional[int] = None,
              stop_when_acceptable: bool = True) -> DrySolution:
    """Run (or resume) the hybrid PSO + Nelder-Mead; returns a :class:`DrySolution` (method 'swarm')."""
    sw = cfg.swarm
    iterations = iterations or sw.iterations
    t_nodes = np.linspace(0.0, window.window_s, cfg.controls.nodes)
    obj = SwarmObjective(plant, window, cfg, init, t_nodes, threads)
    n, dim = sw.particles, plant.nu * len(t_nodes)
    lb, ub = np.full(dim, -sw.bound_Nm), np.full(dim, sw.bound_Nm)
    vmax = sw.max_velocity * (ub - lb)
    if resume and checkpoint_dir is not None and (Path(checkpoint_dir) / "state.json").exists():
        st = SwarmState.load(checkpoint_dir)
        rng = np.random.default_rng()
        rng.bit_generator.state = st.rng_state
        obj.evaluations = st.evaluations
    else:
        rng = np.random.default_rng(sw.seed)
        base = np.clip(np.asarray(guess_u, float).ravel(), lb, ub)
        x = np.clip(base + rng.uniform(-1, 1, (n, dim)) * sw.init_spread_Nm, lb, ub)
        x[0] = base
        v = rng.uniform(-1, 1, (n, dim)) * 0.1 * vmax
        f, worst = obj(x)
        g = int(np.argmin(f))
        st = SwarmState(0, x, v, x.copy(), f.copy(), x[g].copy(), float(f[g]), worst[g],
                        rng.bit_generator.state, obj.evaluations, 0.0, [(0, 0.0, obj.evaluations, float(f[g]))])
    chi, c1, c2 = sw.constriction, sw.c1, sw.c2
    t_start = time.perf_counter() - st.elapsed_s

    def on_term(signum, frame):
        raise _Interrupt()

    old = signal.signal(signal.SIGTERM, on_term) if hasattr(signal, "SIGTERM") else None
    status = "budget spent"
    try:
        while st.iteration < iterations:
            if stop_when_acceptable and acceptable(st.gbest_worst):
                status = "acceptable errors reached"
                break
            r1, r2 = rng.random((n, dim)), rng.random((n, dim))
            st.v = chi * (st.v + c1 * r1 * (st.pbest - st.x) + c2 * r2 * (st.gbest - st.x))
            st.v = np.clip(st.v, -vmax, vmax)
            st.x = np.clip(st.x + st.v, lb, ub)
            f, worst = obj(st.x)
            better = f < st.pbest_f
            st.pbest[better], st.pbest_f[better] = st.x[better], f[better]
            g = int(np.argmin(st.pbest_f))
            if st.pbest_f[g] < st.gbest_f:
                st.gbest, st.gbest_f = st.pbest[g].copy(), float(st.pbest_f[g])
                st.gbest_worst = worst[g] if better[g] else st.gbest_worst
            st.iteration += 1
            if sw.nelder_mead_particles >= 0 and st.iteration % sw.nelder_mead_every == 0:
                picks = [int(np.argmin(st.pbest_f))] + list(rng.choice(n, size=min(sw.nelder_mead_particles, n),
                                                                        replace=False))
                step = sw.nelder_mead_step * (ub - lb) / 2
                for k in picks:
                    start = st.gbest if k == picks[0] else st.x[k]
                    xb, fb, wb = _nelder_mead(obj, start, lb, ub, step, sw.nelder_mead_evals)
                    st.x[k] = xb
                    if fb < st.pbest_f[k]:
                        st.pbest[k], st.pbest_f[k] = xb, fb
                    if fb < st.gbest_f:
                        st.gbest, st.gbest_f, st.gbest_worst = xb.copy(), fb, wb
            st.evaluations = obj.evaluations
            st.elapsed_s = time.perf_counter() - t_start
            st.history.append((st.iteration, st.elapsed_s, st.evaluations, st.gbest_f))
            st.rng_state = rng.bit_generator.state
            if progress:
                progress(st)
            if checkpoint_dir is not None and st.iteration % sw.checkpoint_every == 0:
                st.save(checkpoint_dir)
    except (KeyboardInterrupt, _Interrupt):
        st.rng_state = rng.bit_generator.state
        if checkpoint_dir is not None:
            st.save(checkpoint_dir)
        raise KeyboardInterrupt
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    if checkpoint_dir is not None:
        st.save(checkpoint_dir)
    u = obj.unflatten(st.gbest)
    tr = obj.trajectory(st.gbest)
    return DrySolution(
        method="swarm", success=bool(tr.success and np.isfinite(st.gbest_f)), status=status, actuated=plant.actuated,
        t_nodes=t_nodes, u=u, q0=init.q.copy(), v0=init.v.copy(), t=tr.t, q=tr.q, v=tr.v, grf=tr.grf,
        objective=st.gbest_f, terms={"eq3_samples": st.gbest_f, "worst": st.gbest_worst}, iterations=st.iteration,
        wall_time_s=st.elapsed_s, evaluations=st.evaluations,
        stages=[{"stage": "pso+nelder-mead", "iterations": st.iteration, "evaluations": st.evaluations,
                 "wall_time_s": st.elapsed_s, "status": status}],
        history=[(h[1], h[3]) for h in st.history])
