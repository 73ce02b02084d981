"""Forward integration of the plant driven by joint-moment histories: dry replays and passive slips.

The paper's slip trials (§2, last paragraph): integrate from the dry solution's initial state for
190 ms with the *dry* joint moments (same linear interpolation between the 20 nodes), the
trailing foot dry and the leading foot's mu reduced.  We integrate with SUNDIALS CVODES (BDF,
Newton with the exact Jacobian from CasADi AD) through ``casadi.integrator``: the contact's
viscous friction is extremely stiff (time constants ~1e-4 s), so an implicit, error-controlled
library integrator is the right tool; its tolerance is a parameter and
``benchmarks/sweep.py`` / the tests check that halving it changes joint angles by < 0.05 deg.

Moments are piecewise linear in time: one integrator call per control interval with the
interval's end values as parameters and the time since the interval start as the DAE's ``t``,
so the right-hand side is smooth within each call and the kinks sit on interval boundaries.
Trials for many mu values are one mapped call, evaluated on all cores ("thread" map).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from .config import Smoothing
from .plant import Plant


@dataclass(frozen=True)
class Trajectory:
    """A simulated trial: t (n,) [s], q, v (nq, n), grf (4, n) [shear_l, normal_l, shear_r, normal_r],
    moments u (nu, n) [N m], mu (2,) (l, r), success flag."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    grf: np.ndarray
    u: np.ndarray
    mu: np.ndarray
    success: bool = True


class Simulator:
    """Builds the integrators once for a plant and a control grid; ``run`` / ``run_many``."""

    def __init__(self, plant: Plant, t_nodes: np.ndarray, smoothing: Optional[Smoothing] = None,
                 rtol: float = 1e-6, atol: float = 1e-8, substeps: int = 10, threads: Optional[int] = None):
        self.plant = plant
        self.t_nodes = np.asarray(t_nodes, float)
        self.dt = float(self.t_nodes[1] - self.t_nodes[0])
        if not np.allclose(np.diff(self.t_nodes), self.dt):
            raise ValueError("control nodes must be evenly spaced")
        self.substeps = substeps
        self.rtol, self.atol = rtol, atol
        self.threads = threads or os.cpu_count() or 1
        nx, nu = 2 * plant.nq, plant.nu
        x = ca.SX.sym("x", nx)
        t = ca.SX.sym("t")
        p = ca.SX.sym("p", 2 * nu + 2)   # u_start, u_end, mu (l, r)
        u0, u1, mu = p[:nu], p[nu:2 * nu], p[2 * nu:]
        u = u0 + (u1 - u0) * (t / self.dt)
        out = plant.forward_expr(x[: plant.nq], x[plant.nq:], u, mu, smoothing)
        ode = ca.vertcat(x[plant.nq:], out["a"])
        grid = np.linspace(0.0, self.dt, substeps + 1)[1:]
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000, "newton_scheme": "direct",
                "linear_solver": "csparse", "max_step_size": self.dt / 2}
        self.step = ca.integrator("interval", "cvodes", {"x": x, "t": t, "p": p, "ode": ode}, 0.0, grid, opts)
        self.grf = ca.Function("grf", [x, p], [out["grf"]])
        # one whole trial as a function of (x0, moment nodes, mu): chain the interval integrators
        X0 = ca.MX.sym("x0", nx)
        U = ca.MX.sym("u", nu, len(self.t_nodes))
        MU = ca.MX.sym("mu", 2)
        xs, xk = [X0], X0
        for k in range(len(self.t_nodes) - 1):
            res = self.step(x0=xk, p=ca.vertcat(U[:, k], U[:, k + 1], MU))
            xf = res["xf"]
            xs.append(xf)
            xk = xf[:, -1]
        self.trial = ca.Function("trial", [X0, U, MU], [ca.horzcat(*xs)], ["x0", "u", "mu"], ["x"])
        self._maps: dict = {}

    @property
    def times(self) -> np.ndarray:
        """Output times (n,): 0, then ``substeps`` points per control interval."""
        sub = np.linspace(0.0, self.dt, self.substeps + 1)[1:]
        return np.concatenate([[0.0]] + [self.t_nodes[k] + sub for k in range(len(self.t_nodes) - 1)])

    def _moments_at(self, u_nodes: np.ndarray) -> np.ndarray:
        t = self.times
        return np.vstack([np.interp(t, self.t_nodes, row) for row in u_nodes])

    def _trajectory(self, X: np.ndarray, u_nodes: np.ndarray, mu: np.ndarray, ok: bool) -> Trajectory:
        nq = self.plant.nq
        t = self.times
        U = self._moments_at(u_nodes)
        p = np.vstack([U, U, np.repeat(np.asarray(mu, float).reshape(2, 1), len(t), 1)])
        grf = np.asarray(self.grf.map(len(t))(X, p))
        return Trajectory(t, X[:nq], X[nq:], grf, U, np.asarray(mu, float), ok)

    def run(self, q0, v0, u_nodes, mu=(1.0, 1.0)) -> Trajectory:
        """One trial from (q0, v0) with moment nodes u_nodes (nu, M) and mu (l, r)."""
        x0 = np.concatenate([q0, v0])
        try:
            X = np.asarray(self.trial(x0, u_nodes, np.asarray(mu, float)))
            ok = bool(np.all(np.isfinite(X)))
        except RuntimeError:
            X, ok = np.full((2 * self.plant.nq, len(self.times)), np.nan), False
        return self._trajectory(X, u_nodes, mu, ok)

    def run_many(self, q0, v0, u_nodes, mus: Sequence) -> list[Trajectory]:
        """Trials for several mu (each (l, r)) in one mapped call over all cores; a trial whose
        integration fails is returned with success False and NaN states."""
        mus = np.asarray(mus, float).reshape(-1, 2)
        n = len(mus)
        if n not in self._maps:
            self._maps[n] = self.trial.map(n, "thread", min(self.threads, n))
        x0 = np.concatenate([q0, v0])
        try:
            out = np.asarray(self._maps[n](x0, u_nodes, mus.T))
            blocks = np.split(out, n, axis=1)
            return [self._trajectory(b, u_nodes, m, bool(np.all(np.isfinite(b)))) for b, m in zip(blocks, mus)]
        except RuntimeError:
            return [self.run(q0, v0, u_nodes, m) for m in mus]
