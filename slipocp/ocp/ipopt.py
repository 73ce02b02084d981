"""The deterministic solver: IPOPT on a collocation NLP, exact Hessian from CasADi SX.

One typed options object (:class:`slipocp.config.IpoptOptions`) maps onto IPOPT's options here
and nowhere else.  A failed solve is recorded with IPOPT's own status and reported as failed -
never passed off as a result (STYLE: no ``except: sol = opti.debug``).
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import casadi as ca
import numpy as np

from slipocp import interrupt
from slipocp.config import IpoptOptions
from slipocp.ocp.problem import NLP

SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
#: derivative functions an NLP may carry for another solver (slipocp.ocp.fatrop), not IPOPT options
NOT_IPOPT = ("hess_lag_grad",)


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
    #: where the wall time went [s]: see :func:`_timing`
    timing: dict = field(default_factory=dict)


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
        # the Gauss-Newton variants are exact Hessians to IPOPT (ours, passed as hess_lag)
        "ipopt.hessian_approximation": "limited-memory" if opts.hessian == "limited-memory" else "exact",
        "ipopt.mu_strategy": opts.mu_strategy,
        "ipopt.nlp_scaling_method": opts.nlp_scaling_method,
        "ipopt.print_level": max(opts.print_level, 5) if verbose else opts.print_level,
        "ipopt.sb": "yes",
        "print_time": False,
        # the NLPs have no parameters p: skip computing their multipliers (an AD pass at every solve's end)
        "calc_lam_p": False,
        **({} if opts.mumps_scaling or opts.linear_solver != "mumps" else
           {"ipopt.mumps_permuting_scaling": 0, "ipopt.mumps_scaling": 0}),
    }


#: IPOPT's timing-statistics lines -> our names (IpTimingStatistics.cpp; wall clock).  With MUMPS,
#: IPOPT 3.14 leaves LinearSystemFactorization at 0: the factorizations (inertia corrections included)
#: are inside PDSystemSolverTotal, the primal-dual system solves, which is what we call the linear solver
_IPOPT_TASKS = {"OverallAlgorithm": "ipopt_total_s", "PDSystemSolverTotal": "pd_system_s",
                "LinearSystemBackSolve": "backsolve_s", "LinearSystemSymbolicFactorization": "symbolic_s",
                "UpdateBarrierParameter": "barrier_update_s", "Function Evaluations": "ipopt_function_s"}


def _ipopt_timing(path: str) -> dict:
    """IPOPT's own wall times, parsed from its output file (``print_timing_statistics``)."""
    out = {}
    try:
        text = Path(path).read_text()
    except OSError:
        return out
    lg_rg = [ln.split()[6] for ln in text.splitlines() if re.match(r"\s*\d+r?\s+[-+\d.eE]+\s+[-+\d.eE]+", ln)
             and len(ln.split()) >= 10]
    if lg_rg:
        out["regularized_iterations"] = sum(v != "-" for v in lg_rg)
    for line in text.splitlines():
        m = re.match(r"\s*([A-Za-z ]+?)\.*:\s*([-\d.]+) \(sys:\s*([-\d.]+) wall:\s*([-\d.]+)\)", line)
        if m and m.group(1) in _IPOPT_TASKS:
            out[_IPOPT_TASKS[m.group(1)]] = float(m.group(4))
            out[_IPOPT_TASKS[m.group(1)][:-2] + "_cpu_s"] = float(m.group(2)) + float(m.group(3))  # user + sys
    return out


def _timing(stats: dict, ipopt_file: str, setup_s: float, wall_s: float) -> dict:
    """Where a solve's wall time went: ``setup_s`` (nlpsol construction), ``solve_s`` (the call),
    ``functions_s`` (CasADi's wall time in f, g, gradient, Jacobian, Hessian; the threaded point maps
    included), ``linear_solver_s`` (IPOPT's factorizations + back-solves, i.e. MUMPS), ``other_s``
    (the rest of IPOPT: line search, barrier updates, residuals, callbacks) and per function.
    ``regularized_iterations``: iterations whose Hessian needed an inertia correction (each costs
    extra factorizations), from the iteration log when ``$SLIPOCP_IPOPT_LOG`` keeps it."""
    fn = {k[len("t_wall_nlp_"):]: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_")}
    ip = _ipopt_timing(ipopt_file)
    lin = ip.get("pd_system_s", 0.0) + ip.get("symbolic_s", 0.0)
    functions = sum(fn.values())
    return {"setup_s": setup_s, "solve_s": wall_s, "functions_s": functions, "linear_solver_s": lin,
            "other_s": max(wall_s - functions - lin, 0.0), "per_function_s": fn, "ipopt": ip,
            "calls": {k[len("n_call_nlp_"):]: int(v) for k, v in stats.items() if k.startswith("n_call_nlp_")}}


def solve(nlp: NLP, opts: IpoptOptions, label: str = "ipopt", progress: bool = True, verbose: bool = False,
          warm: Optional[tuple[np.ndarray, np.ndarray, np.ndarray]] = None, good_guess: bool = False,
          keep_iterates: bool = False) -> SolveResult:
    """Solve with IPOPT from ``nlp.x0`` (or a warm start (x, lam_x, lam_g)); ``good_guess``: the
    primal start is near a solution (mesh refinement), so restart the barrier low and monotone."""
    printer = (lambda s: (sys.stderr.write(s), sys.stderr.flush())) if progress and not verbose else None
    cb = _Progress(nlp, label, printer, keep_iterates)
    options = ipopt_options(opts, verbose)
    options.update({k: v for k, v in nlp.derivatives.items() if k not in NOT_IPOPT})
    options["iteration_callback"] = cb
    x0, lam_x0, lam_g0 = nlp.x0, np.zeros_like(nlp.x0), np.zeros_like(nlp.lbg)
    if warm is not None:
        x0, lam_x0, lam_g0 = warm
        options.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                        "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-4})
    elif good_guess:
        options.update({"ipopt.mu_init": opts.refine_mu_init, "ipopt.mu_strategy": "monotone"})
    log_dir = os.environ.get("SLIPOCP_IPOPT_LOG", "").strip()
    if log_dir:  # diagnosis: keep IPOPT's full iteration log (one file per solve)
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        fd, ipopt_file = tempfile.mkstemp(prefix=re.sub(r"[^\w.-]+", "_", label)[:80] + "_", suffix=".txt",
                                          dir=log_dir)
    else:  # IPOPT's timing statistics (summary level: no per-iteration lines) into a scratch file
        fd, ipopt_file = tempfile.mkstemp(prefix="slipocp_ipopt_", suffix=".txt")
    os.close(fd)
    options.update({"ipopt.print_timing_statistics": "yes", "ipopt.output_file": ipopt_file,
                    "ipopt.file_print_level": 5 if log_dir else 3})
    try:
        t0 = time.perf_counter()
        solver = ca.nlpsol("tracking", "ipopt", nlp.nlp, options)
        t_setup = time.perf_counter() - t0
        t0, c0 = time.perf_counter(), time.process_time()
        with interrupt.deferred():  # a signal stops IPOPT via the callback, then raises Interrupted here
            sol = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_x0=lam_x0, lam_g0=lam_g0)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        timing = _timing(stats, ipopt_file, t_setup, wall)
        timing["cpu_s"] = time.process_time() - c0  # every thread of this process: robust to machine load
    finally:
        if not log_dir:
            os.unlink(ipopt_file)
    if printer and cb.tty:
        sys.stderr.write("\n")
    g = np.asarray(sol["g"]).ravel()
    viol = float(np.max(np.maximum(nlp.lbg - g, g - nlp.ubg), initial=0.0))
    status = stats.get("return_status", "unknown")
    return SolveResult(
        success=bool(stats.get("success", False)) or status in SUCCESS, return_status=status,
        iterations=int(stats.get("iter_count", len(cb.history))), wall_time_s=t_setup + wall,
        objective=float(sol["f"]), x=np.asarray(sol["x"]).ravel(), lam_x=np.asarray(sol["lam_x"]).ravel(),
        lam_g=np.asarray(sol["lam_g"]).ravel(), max_constraint_violation=viol, history=cb.history,
        iterates=cb.iterates, f_evaluations=int(stats.get("n_call_nlp_f", 0)), timing=timing)
