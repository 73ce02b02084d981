"""Forward integration of the muscle-driven plant: excitation replays (dry verdict, passive slips).

As :class:`slipocp.model.simulate.Simulator` for the torque plant - SUNDIALS CVODES (BDF, Newton with
CasADi's exact Jacobian), the controls piecewise linear between their nodes through hat functions of
the ODE's time, many mu in one threaded map, JIT-compiled with a C compiler - but the state is
x = (q, v, a[, F~_T]) and the controls are the excitations (nm, M) and joint moments (7, M) at the
same nodes, stacked as one (nm + 7, M) array (what :class:`slipocp.slip.trials.SlipStudy` replays as
its ``u``).  The muscle states at t = 0 (activations, tendon forces) are the simulator's
``muscle_state0``: a slip replay starts from the dry solution's.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from slipocp import interrupt
from slipocp.codegen import compiled
from slipocp.config import Smoothing
from slipocp.conventions import DRY
from slipocp.model.controls import interpolate_moments
from slipocp.model.simulate import Trajectory, compiler_available
from slipocp.muscles.plant import MusclePlant


@dataclass(frozen=True)
class MuscleTrajectory(Trajectory):
    """A :class:`Trajectory` (``u`` = the stacked controls (nm + 7, n): excitations, then joint
    moments) with the muscle states: activations ``act`` (nm, n), tendon forces ``ft`` (nm, n) or None."""

    act: Optional[np.ndarray] = None
    ft: Optional[np.ndarray] = None


class MuscleSimulator:
    """Builds the integrator once for a muscle plant, a control grid and the muscle states at t = 0."""

    def __init__(self, plant: MusclePlant, t_nodes: np.ndarray, muscle_state0: np.ndarray,
                 smoothing: Optional[Smoothing] = None, rtol: float = 1e-6, atol: float = 1e-8, substeps: int = 10,
                 threads: Optional[int] = None, jit=False, max_steps: int = 500000):
        self.plant = plant
        self.t_nodes = np.asarray(t_nodes, float)
        self.dt = float(self.t_nodes[1] - self.t_nodes[0])
        if not np.allclose(np.diff(self.t_nodes), self.dt):
            raise ValueError("control nodes must be evenly spaced")
        self.muscle_state0 = np.asarray(muscle_state0, float).ravel()
        if self.muscle_state0.size != plant.n_muscle_states:
            raise ValueError(f"muscle_state0 has {self.muscle_state0.size} entries, the plant {plant.n_muscle_states}")
        self.substeps, self.rtol, self.atol = substeps, rtol, atol
        self.threads = threads or os.cpu_count() or 1
        self.jit = compiler_available() if jit == "auto" else bool(jit)
        nq, nm, nu, M = plant.nq, plant.nm, plant.nu, len(self.t_nodes)
        self.nx = 2 * nq + plant.n_muscle_states
        self.nc = nm + nu
        x = ca.SX.sym("x", self.nx)
        t = ca.SX.sym("t")
        C = ca.SX.sym("c", self.nc, M)
        mu = ca.SX.sym("mu", 2)
        hat = ca.vertcat(*[ca.fmax(0, 1 - ca.fabs(t - tk) / self.dt) for tk in self.t_nodes])
        c = ca.mtimes(C, hat)
        out = plant.forward_expr(x, c[:nm], c[nm:], mu, smoothing)
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps}
        dae = {"x": x, "t": t, "p": ca.vertcat(ca.vec(C), mu), "ode": out["xdot"]}

        def build(extra: dict) -> ca.Function:
            return ca.integrator("muscle_trial_ode", "cvodes", dae, 0.0, self.times[1:], {**opts, **extra})

        self.integrator = build({})
        if self.jit:
            self.integrator = compiled.jit_cached(self.integrator, build, "muscle-simulator-cvodes-1")
        forces = plant.contact(smoothing).forces
        self.contact_forces = (compiled.cached([forces], lambda: [forces], "simulator-contact-forces-1",
                                               kind="simulator")[0] if self.jit else forces)
        X0 = ca.MX.sym("x0", self.nx)
        CM = ca.MX.sym("c", self.nc, M)
        MU = ca.MX.sym("mu", 2)
        xf = self.integrator(x0=X0, p=ca.vertcat(ca.vec(CM), MU))["xf"]
        self.trial = ca.Function("muscle_trial", [X0, CM, MU], [ca.horzcat(X0, xf)], ["x0", "c", "mu"], ["x"])
        self._maps: dict = {}

    @classmethod
    def exact(cls, plant: MusclePlant, t_nodes: np.ndarray, muscle_state0: np.ndarray, slip,
              threads: Optional[int] = None) -> "MuscleSimulator":
        """The exact-contact replay at the slip trials' tolerances (``slip``: the problem's SlipSweep)."""
        return cls(plant, t_nodes, muscle_state0, None, rtol=slip.rtol, atol=slip.atol, threads=threads,
                   jit=slip.jit)

    @property
    def times(self) -> np.ndarray:
        sub = np.linspace(0.0, self.dt, self.substeps + 1)[1:]
        return np.concatenate([[0.0]] + [self.t_nodes[k] + sub for k in range(len(self.t_nodes) - 1)])

    def _contact(self, X: np.ndarray, mus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, nq = X.shape[1], self.plant.nq
        key = ("grf", n)
        if key not in self._maps:
            self._maps[key] = self.contact_forces.map(n, "thread", min(self.threads, n))
        with interrupt.deferred():
            _, grf, cop = self._maps[key](X[:nq], X[nq:2 * nq], mus)
        return np.asarray(grf), np.asarray(cop)

    def _trajectory(self, X: np.ndarray, controls: np.ndarray, mu, ok: bool, contact=None) -> MuscleTrajectory:
        nq, nm, t = self.plant.nq, self.plant.nm, self.times
        if contact is None:
            contact = self._contact(X, np.repeat(np.asarray(mu, float).reshape(2, 1), len(t), 1))
        grf, cop = contact
        ft = X[2 * nq + nm:] if self.plant.n_fibre else None
        return MuscleTrajectory(t, X[:nq], X[nq:2 * nq], grf, interpolate_moments(self.t_nodes, controls, t),
                                np.asarray(mu, float), ok, cop, act=X[2 * nq:2 * nq + nm], ft=ft)

    def x0(self, q0, v0) -> np.ndarray:
        return np.concatenate([np.asarray(q0, float), np.asarray(v0, float), self.muscle_state0])

    def run(self, q0, v0, controls, mu=DRY) -> MuscleTrajectory:
        """One trial from (q0, v0, muscle_state0) with control nodes (nm + 7, M) at mu (l, r)."""
        with interrupt.deferred():
            try:
                X = np.asarray(self.trial(self.x0(q0, v0), controls, np.asarray(mu, float)))
                ok = bool(np.all(np.isfinite(X)))
            except RuntimeError:
                X, ok = np.full((self.nx, len(self.times)), np.nan), False
        return self._trajectory(X, controls, mu, ok)

    def run_many(self, q0, v0, controls, mus: Sequence) -> list[MuscleTrajectory]:
        """Trials for several mu in one threaded call; a failing trial: success False, NaN states."""
        mus = np.asarray(mus, float).reshape(-1, 2)
        n = len(mus)
        if n not in self._maps:
            self._maps[n] = self.trial.map(n, "thread", min(self.threads, n))
        try:
            with interrupt.deferred():
                out = np.asarray(self._maps[n](self.x0(q0, v0), controls, mus.T))
            grf, cop = self._contact(out, np.repeat(mus.T, len(self.times), axis=1))
            parts = [np.split(a, n, axis=1) for a in (out, grf, cop)]
            return [self._trajectory(b, controls, m, bool(np.all(np.isfinite(b))), (g, c))
                    for b, g, c, m in zip(*parts, mus)]
        except RuntimeError:
            return [self.run(q0, v0, controls, m) for m in mus]

    def grf_of(self, X: np.ndarray, mu=DRY) -> np.ndarray:
        return self._contact(X, np.repeat(np.asarray(mu, float).reshape(2, 1), X.shape[1], 1))[0]
