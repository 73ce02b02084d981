"""Forward integration of the plant driven by joint-moment histories: dry replays and passive slips.

The paper's slip trials (§2, last paragraph): integrate from the dry solution's initial state for
190 ms with the *dry* joint moments (same linear interpolation between the 20 nodes), the
trailing foot dry and the leading foot's mu reduced.  We integrate with SUNDIALS CVODES (BDF,
Newton with the exact Jacobian from CasADi AD) through ``casadi.integrator``: the contact's
viscous friction is extremely stiff (time constants ~1e-4 s), so an implicit, error-controlled
library integrator is the right tool; its tolerance is a parameter and
``benchmarks/sweep.py`` / the tests check that halving it changes joint angles by < 0.05 deg.

Moments are piecewise linear in time (hat functions of the DAE's ``t`` over the control nodes);
trials for many mu values are one mapped call, evaluated on all cores ("thread" map).  With a C
compiler on the PATH the integrator's ODE and Jacobian functions are JIT-compiled (measured: 58 ->
12 ms per trial) once per model/contact/grid/tolerances and cached in the user cache
(:func:`slipocp.codegen.compiled.jit_cached`; ``SLIPOCP_NO_COMPILE=1`` turns it off).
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
from slipocp.model.plant import Plant


@dataclass(frozen=True)
class Trajectory:
    """A simulated trial: t (n,) [s], q, v (nq, n), grf (4, n) [shear_l, normal_l, shear_r, normal_r],
    moments u (nu, n) [N m], mu (2,) (l, r), success flag, and each foot's centre of pressure x
    cop (2, n) [m] (l, r; computed with the GRF, so writing a trial's grf.mot needs no second pass)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    grf: np.ndarray
    u: np.ndarray
    mu: np.ndarray
    success: bool = True
    cop: Optional[np.ndarray] = None


def compiler_available() -> bool:
    """A C compiler is on the PATH and compilation is not disabled (``SLIPOCP_NO_COMPILE``)."""
    return compiled.enabled("simulator") and compiled.compiler() is not None


class Simulator:
    """Builds the integrator once for a plant and a control grid; ``run`` / ``run_many``.

    The moments are the piecewise-linear interpolant of the nodes, written with hat functions
    of t inside the ODE, so one CVODES call covers the window (kinks at the nodes are handled by
    its error control).  ``jit``: compile the ODE and its Jacobian to C with the system compiler
    (once per structure, then loaded from the cache; ~5x faster trials); ``"auto"`` uses it when a
    C compiler is on the PATH and ``SLIPOCP_NO_COMPILE`` is not set."""

    def __init__(self, plant: Plant, t_nodes: np.ndarray, smoothing: Optional[Smoothing] = None,
                 rtol: float = 1e-6, atol: float = 1e-8, substeps: int = 10, threads: Optional[int] = None,
                 jit=False, fail_soft: bool = False, max_steps: int = 500000):
        self.plant = plant
        self.t_nodes = np.asarray(t_nodes, float)
        self.dt = float(self.t_nodes[1] - self.t_nodes[0])
        if not np.allclose(np.diff(self.t_nodes), self.dt):
            raise ValueError("control nodes must be evenly spaced")
        self.substeps = substeps
        self.rtol, self.atol = rtol, atol
        self.threads = threads or os.cpu_count() or 1
        self.jit = compiler_available() if jit == "auto" else bool(jit)
        nq, nu, M = plant.nq, plant.nu, len(self.t_nodes)
        x = ca.SX.sym("x", 2 * nq)
        t = ca.SX.sym("t")
        U = ca.SX.sym("u", nu, M)
        mu = ca.SX.sym("mu", 2)
        hat = ca.vertcat(*[ca.fmax(0, 1 - ca.fabs(t - tk) / self.dt) for tk in self.t_nodes])
        u = ca.mtimes(U, hat)
        out = plant.forward_expr(x[:nq], x[nq:], u, mu, smoothing)
        ode = ca.vertcat(x[nq:], out["a"])
        # fail_soft: a failing trial returns whatever CVODES reached instead of raising (the swarm
        # evaluates wild moment sets by the thousand; their cost is what matters, not an exception)
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "error_on_fail": not fail_soft}
        p = ca.vertcat(ca.vec(U), mu)
        dae = {"x": x, "t": t, "p": p, "ode": ode}

        def build(extra: dict) -> ca.Function:
            return ca.integrator("trial_ode", "cvodes", dae, 0.0, self.times[1:], {**opts, **extra})

        self.integrator = build({})
        if self.jit:  # compiled once per model/contact/grid/tolerances, then loaded from the user cache
            self.integrator = compiled.jit_cached(self.integrator, build, "simulator-cvodes-1")
        forces = plant.contact(smoothing).forces
        # the GRF/CoP along every trial (VM: ~8-20 ms a trial, a tenth of the sweep) compiled alike
        self.contact_forces = (compiled.cached([forces], lambda: [forces], "simulator-contact-forces-1",
                                               kind="simulator")[0] if self.jit else forces)
        X0 = ca.MX.sym("x0", 2 * nq)
        UM = ca.MX.sym("u", nu, M)
        MU = ca.MX.sym("mu", 2)
        xf = self.integrator(x0=X0, p=ca.vertcat(ca.vec(UM), MU))["xf"]
        self.trial = ca.Function("trial", [X0, UM, MU], [ca.horzcat(X0, xf)], ["x0", "u", "mu"], ["x"])
        self._maps: dict = {}

    @classmethod
    def exact(cls, plant: Plant, t_nodes: np.ndarray, slip, threads: Optional[int] = None) -> "Simulator":
        """The exact-contact replay (paper eq. 2, no smoothing) at the slip trials' tolerances
        (``slip``: the problem's :class:`slipocp.config.SlipSweep` section).  One plant for the slip
        trials, the dry run's forward-simulation verdict, the comparison's yardstick and the recovery
        verdict: the integrator that judges a dry solution is the one that slips it."""
        return cls(plant, t_nodes, None, rtol=slip.rtol, atol=slip.atol, threads=threads, jit=slip.jit)

    @property
    def times(self) -> np.ndarray:
        """Output times (n,): 0, then ``substeps`` points per control interval."""
        sub = np.linspace(0.0, self.dt, self.substeps + 1)[1:]
        return np.concatenate([[0.0]] + [self.t_nodes[k] + sub for k in range(len(self.t_nodes) - 1)])

    def _moments_at(self, u_nodes: np.ndarray) -> np.ndarray:
        t = self.times
        return interpolate_moments(self.t_nodes, u_nodes, t)

    def _trajectory(self, X: np.ndarray, u_nodes: np.ndarray, mu: np.ndarray, ok: bool,
                    contact: Optional[tuple] = None) -> Trajectory:
        """A Trajectory of states X (2 nq, n_t); ``contact``: its (grf, cop) when already computed."""
        nq, t = self.plant.nq, self.times
        grf, cop = contact or self._contact(X, np.repeat(np.asarray(mu, float).reshape(2, 1), len(t), 1))
        return Trajectory(t, X[:nq], X[nq:], grf, self._moments_at(u_nodes), np.asarray(mu, float), ok, cop)

    def run(self, q0, v0, u_nodes, mu=DRY) -> Trajectory:
        """One trial from (q0, v0) with moment nodes u_nodes (nu, M) and mu (l, r)."""
        x0 = np.concatenate([q0, v0])
        with interrupt.deferred():  # Ctrl-C inside CVODES: recorded, raised after the call
            try:
                X = np.asarray(self.trial(x0, u_nodes, np.asarray(mu, float)))
                ok = bool(np.all(np.isfinite(X)))
            except RuntimeError:
                X, ok = np.full((2 * self.plant.nq, len(self.times)), np.nan), False
        return self._trajectory(X, u_nodes, mu, ok)

    #: trials per threaded call of :meth:`run_batch`, per thread: a Ctrl-C waits for the call in
    #: flight only (a swarm's Nelder-Mead starts with a simplex of 141 trials in one batch - in one
    #: call, under load, an interrupt waited for all of them)
    BATCH_CHUNK_PER_THREAD = 4

    def run_batch(self, q0, v0, u_list: Sequence[np.ndarray], mu=DRY) -> np.ndarray:
        """States (n, 2 nq, n_t) for several moment sets at one mu, in multi-threaded calls of at most
        :data:`BATCH_CHUNK_PER_THREAD` trials per thread (each trial is independent: the same numbers
        as one call), a pending interrupt raised between calls."""
        n = len(u_list)
        chunk = max(1, self.threads) * self.BATCH_CHUNK_PER_THREAD
        x0 = np.concatenate([q0, v0])
        parts = []
        for start in range(0, n, chunk):
            part = list(u_list[start:start + chunk])
            m = len(part)
            key = ("batch", m)
            if key not in self._maps:
                self._maps[key] = self.trial.map(m, "thread", min(self.threads, m))
            with interrupt.deferred():  # threaded map: a signal must not surface as SystemError
                out = np.asarray(self._maps[key](x0, np.hstack(part),
                                                 np.repeat(np.asarray(mu, float).reshape(2, 1), m, 1)))
            parts += np.split(out, m, axis=1)
        return np.stack(parts)

    def grf_of(self, X: np.ndarray, mu=DRY) -> np.ndarray:
        """grf (4, n_t) along states X (2 nq, n_t)."""
        return self._contact(X, np.repeat(np.asarray(mu, float).reshape(2, 1), X.shape[1], 1))[0]

    def _contact(self, X: np.ndarray, mus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(grf (4, n), cop (2, n)) along states X (2 nq, n) with friction mus (2, n): the contact
        forces mapped over the n samples on all cores, the map built once per n."""
        n, nq = X.shape[1], self.plant.nq
        key = ("grf", n)
        if key not in self._maps:
            self._maps[key] = self.contact_forces.map(n, "thread", min(self.threads, n))
        with interrupt.deferred():   # threaded map: a signal must not surface as SystemError
            _, grf, cop = self._maps[key](X[:nq], X[nq:], mus)
        return np.asarray(grf), np.asarray(cop)

    def run_many(self, q0, v0, u_nodes, mus: Sequence) -> list[Trajectory]:
        """Trials for several mu (each (l, r)) in one mapped call over all cores; a trial whose
        integration fails is returned with success False and NaN states."""
        mus = np.asarray(mus, float).reshape(-1, 2)
        n = len(mus)
        if n not in self._maps:
            self._maps[n] = self.trial.map(n, "thread", min(self.threads, n))
        x0 = np.concatenate([q0, v0])
        try:
            with interrupt.deferred():  # threaded map: a signal must not surface as SystemError
                out = np.asarray(self._maps[n](x0, u_nodes, mus.T))
            # the GRF / CoP of every trial in one threaded call (the same per-sample values)
            grf, cop = self._contact(out, np.repeat(mus.T, len(self.times), axis=1))
            parts = [np.split(a, n, axis=1) for a in (out, grf, cop)]
            return [self._trajectory(b, u_nodes, m, bool(np.all(np.isfinite(b))), (g, c))
                    for b, g, c, m in zip(*parts, mus)]
        except RuntimeError:
            return [self.run(q0, v0, u_nodes, m) for m in mus]
