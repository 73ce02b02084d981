"""The deterministic solver: IPOPT on a collocation NLP, exact Hessian from CasADi SX.

One typed options object (:class:`slipocp.config.IpoptOptions`) maps onto IPOPT's options here
and nowhere else.  A failed solve is recorded with IPOPT's own status and reported as failed -
never passed off as a result (STYLE: no ``except: sol = opti.debug``).
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import casadi as ca
import numpy as np

from . import interrupt
from .config import IpoptOptions
from .problem import NLP

SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


@dataclass
class SolveResult:
    success: bool
    return_status: str
    iterations: int
    wall_time_s: float
    objective: float
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    max_constraint_violation: float
    #: (wall time [s], objective, constraint violation) per iteration
    history: list = field(default_factory=list)
    #: the decision vector at every iteration (only when asked for: keep_iterates=True)
    iterates: list = field(default_factory=list)
    #: objective evaluations (IPOPT's nlp_f calls, line-search trials included)
    f_evaluations: int = 0


class _Progress(ca.Callback):
    """IPOPT iteration callback: a live status line (or nothing) and a cost history."""

    def __init__(self, nlp: NLP, label: str, printer: Optional[Callable[[str], None]], keep: bool = False):
        ca.Callback.__init__(self)
        self.keep, self.iterates = keep, []
        self.nx, self.ng = nlp.x0.size, nlp.lbg.size
        self.lbg, self.ubg = nlp.lbg, nlp.ubg
        self.label, self.printer = label, printer
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.history: list = []
        self.construct("progress", {"enable_fd": False})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if name == "f":
            return ca.Sparsity.dense(1)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        if interrupt.requested() is not None:  # Ctrl-C / SIGTERM: ask IPOPT to stop (User_Requested_Stop)
            return [1]
        f = float(arg[ca.nlpsol_out().index("f")])
        if self.keep:
            self.iterates.append(np.asarray(arg[ca.nlpsol_out().index("x")]).ravel().copy())
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        viol = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
        elapsed = time.perf_counter() - self.t0
        self.history.append((elapsed, f, viol))
        if self.printer and (self.tty or len(self.history) % 25 == 1):
            line = (f"{self.label}: iter {len(self.history) - 1:4d}  cost {f:10.4e}  "
                    f"constraint viol {viol:8.2e}  {elapsed:6.1f} s")
            self.printer("\r" + line if self.tty else line + "\n")
        return [0]


def ipopt_options(opts: IpoptOptions, verbose: bool) -> dict:
    return {
        "ipopt.max_iter": opts.max_iter,
        "ipopt.tol": opts.tol,
        "ipopt.constr_viol_tol": opts.constr_viol_tol,
        "ipopt.acceptable_tol": opts.acceptable_tol,
        "ipopt.acceptable_iter": opts.acceptable_iter,
        "ipopt.linear_solver": opts.linear_solver,
        "ipopt.hessian_approximation": opts.hessian,
        "ipopt.mu_strategy": opts.mu_strategy,
        "ipopt.nlp_scaling_method": opts.nlp_scaling_method,
        "ipopt.print_level": max(opts.print_level, 5) if verbose else opts.print_level,
        "ipopt.sb": "yes",
        "print_time": False,
        # the NLPs have no parameters p: skip computing their multipliers (an AD pass at every solve's end)
        "calc_lam_p": False,
    }


def solve(nlp: NLP, opts: IpoptOptions, label: str = "ipopt", progress: bool = True, verbose: bool = False,
          warm: Optional[tuple[np.ndarray, np.ndarray, np.ndarray]] = None, good_guess: bool = False,
          keep_iterates: bool = False) -> SolveResult:
    """Solve with IPOPT from ``nlp.x0`` (or a warm start (x, lam_x, lam_g)); ``good_guess``: the
    primal start is near a solution (mesh refinement), so restart the barrier low and monotone."""
    printer = (lambda s: (sys.stderr.write(s), sys.stderr.flush())) if progress and not verbose else None
    cb = _Progress(nlp, label, printer, keep_iterates)
    options = ipopt_options(opts, verbose)
    options.update(nlp.derivatives)
    options["iteration_callback"] = cb
    x0, lam_x0, lam_g0 = nlp.x0, np.zeros_like(nlp.x0), np.zeros_like(nlp.lbg)
    if warm is not None:
        x0, lam_x0, lam_g0 = warm
        options.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                        "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-4})
    elif good_guess:
        options.update({"ipopt.mu_init": opts.refine_mu_init, "ipopt.mu_strategy": "monotone"})
    t0 = time.perf_counter()
    solver = ca.nlpsol("tracking", "ipopt", nlp.nlp, options)
    with interrupt.deferred():  # a signal stops IPOPT via the callback, then raises Interrupted here
        sol = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_x0=lam_x0, lam_g0=lam_g0)
    wall = time.perf_counter() - t0
    if printer and cb.tty:
        sys.stderr.write("\n")
    stats = solver.stats()
    g = np.asarray(sol["g"]).ravel()
    viol = float(np.max(np.maximum(nlp.lbg - g, g - nlp.ubg), initial=0.0))
    status = stats.get("return_status", "unknown")
    return SolveResult(
        success=bool(stats.get("success", False)) or status in SUCCESS, return_status=status,
        iterations=int(stats.get("iter_count", len(cb.history))), wall_time_s=wall,
        objective=float(sol["f"]), x=np.asarray(sol["x"]).ravel(), lam_x=np.asarray(sol["lam_x"]).ravel(),
        lam_g=np.asarray(sol["lam_g"]).ravel(), max_constraint_violation=viol, history=cb.history,
        iterates=cb.iterates, f_evaluations=int(stats.get("n_call_nlp_f", 0)))
