"""The structure-exploiting solver: FATROP on the stage-wise NLP (CasADi's ``fatrop`` plugin).

FATROP (Vanroye, Sathya, De Schutter & Decré 2023, "FATROP: A Fast Constrained Optimal Control
Problem Solver for Robot Trajectory Optimization and Control", IROS) is an interior-point method of
IPOPT's family (filter line search, inertia correction, restoration) whose Newton systems are solved
by a generalised Riccati recursion over the stages instead of a sparse LDL' (MUMPS): its cost grows
linearly with the number of intervals and with the cube of a stage's size.  It ships in the casadi
wheel.  It needs the NLP ordered stage by stage (:mod:`slipocp.ocp.stagewise`), takes the stage
dimensions from us (``structure_detection: manual``) and the full symmetric Hessian.

The options come from the problem file's ``ipopt`` section (tolerances, iteration limit, the barrier
start of a warm or good start); FATROP has no dual warm start, so a warm start passes the primal point
with a low initial barrier.  The result is a :class:`slipocp.ocp.ipopt.SolveResult` like IPOPT's.

Measured (issue 26, benchmarks/solve.py, NLP on the VM, shared 2-core machine): FATROP solves every
stage of the default plan on the real trial and subject 1 to the same optimum as IPOPT (objectives
equal to 2e-11 / 2e-10 relative), in 66 / 61 iterations against IPOPT's 45-46 / 46-51: without a dual
warm start the stages it restarts (the residual-free coarse stage, the exact polish) take 16 and 4
iterations instead of 6 and 1-2.  Its Riccati recursion costs about what MUMPS does here (final mesh,
N = 50: 0.47 s for 14 iterations against MUMPS' 0.38 s CPU for 12 on the point-wise NLP, once MUMPS'
own scaling is off), so the stage-wise NLP's denser stage Jacobians and the function evaluations
decide, and IPOPT on the point-wise layout stays the default.
"""
from __future__ import annotations

import os
import tempfile
import time
from typing import Optional

import casadi as ca
import numpy as np

from slipocp import interrupt
from slipocp.config import IpoptOptions
from slipocp.ocp.ipopt import SolveResult
from slipocp.ocp.problem import NLP


def fatrop_options(nlp: NLP, opts: IpoptOptions, verbose: bool, low_barrier: Optional[float]) -> dict:
    """nlpsol options: the manual stage structure, our derivative functions, FATROP's own options."""
    st = nlp.info["fatrop"]
    inner = {"tol": opts.tol, "constr_viol_tol": opts.constr_viol_tol, "tol_acceptable": opts.acceptable_tol,
             "acceptable_iter": opts.acceptable_iter, "max_iter": opts.max_iter,
             "print_level": 5 if verbose else 0}
    if low_barrier is not None:
        inner["mu_init"] = low_barrier
    return {"structure_detection": "manual", "N": st.N, "nx": list(st.nx), "nu": list(st.nu), "ng": list(st.ng),
            "fatrop": inner, "print_time": False, "cache": derivative_cache(nlp.derivatives)}


def derivative_cache(derivatives: dict) -> dict:
    """Our derivative functions (IPOPT's custom-derivative options, :class:`slipocp.codegen.structured.PointwiseNLP`)
    in the shapes the fatrop plugin asks its function cache for: ``nlp_grad_f`` -> grad f,
    ``nlp_jac_g`` -> (g, jac g), ``nlp_hess_l`` -> (grad of the Lagrangian, its Hessian, the upper
    triangle mirrored: FATROP wants the symmetric pattern)."""
    grad_f, jac_g, hess = derivatives["grad_f"], derivatives["jac_g"], derivatives["hess_lag_grad"]
    x, p = ca.MX.sym("x", grad_f.size1_in(0)), ca.MX.sym("p", grad_f.size1_in(1))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", jac_g.size1_out(0))
    _, grad = grad_f(x, p)
    grad_l, h = hess(x, p, lam_f, lam_g)
    return {"nlp_grad_f": ca.Function("nlp_grad_f", [x, p], [grad], ["x", "p"], ["grad_f_x"]),
            "nlp_jac_g": jac_g,
            "nlp_hess_l": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [grad_l, ca.triu2symm(h)],
                                      ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"])}


def solve(nlp: NLP, opts: IpoptOptions, label: str = "fatrop", progress: bool = True, verbose: bool = False,
          warm: Optional[tuple[np.ndarray, np.ndarray, np.ndarray]] = None, good_guess: bool = False,
          keep_iterates: bool = False) -> SolveResult:
    """Solve with FATROP from ``nlp.x0`` (or a warm start's primal point); the same contract as
    :func:`slipocp.ocp.ipopt.solve` (``keep_iterates`` is not offered: FATROP calls no iteration callback)."""
    if "fatrop" not in nlp.info:
        raise ValueError("FATROP needs the stage-wise NLP (solver.formulation: stagewise)")
    x0 = nlp.x0 if warm is None else warm[0]
    low = opts.refine_mu_init if (warm is not None or good_guess) else None
    options = fatrop_options(nlp, opts, verbose, low)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="slipocp_fatrop_") as tmp:
        # the plugin saves its Hessian function into the working directory (casadi 3.7/3.8): keep it out
        os.chdir(tmp)
        try:
            t0 = time.perf_counter()
            solver = ca.nlpsol("tracking", "fatrop", nlp.nlp, options)
            t_setup = time.perf_counter() - t0
            t0, c0 = time.perf_counter(), time.process_time()
            with interrupt.deferred():
                sol = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            os.chdir(cwd)
    stats = solver.stats()
    g = np.asarray(sol["g"]).ravel()
    viol = float(np.max(np.maximum(nlp.lbg - g, g - nlp.ubg), initial=0.0))
    fat = stats.get("fatrop", {})
    fn = {k[len("t_wall_nlp_"):]: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_")}
    functions = sum(fn.values()) or sum(float(fat.get(k, 0.0)) for k in
                                        ("eval_hess_time", "eval_jac_time", "eval_cv_time", "eval_grad_time",
                                         "eval_obj_time"))
    linear = float(fat.get("compute_sd_time", 0.0))
    timing = {"setup_s": t_setup, "solve_s": wall, "functions_s": functions, "linear_solver_s": linear,
              "other_s": max(wall - functions - linear, 0.0), "per_function_s": fn, "cpu_s": cpu,
              "fatrop": {k: float(v) for k, v in fat.items()},
              "calls": {k[len("n_call_nlp_"):]: int(v) for k, v in stats.items() if k.startswith("n_call_nlp_")}}
    status = str(stats.get("return_status", "unknown"))
    if stats.get("unified_return_status"):   # e.g. SOLVER_RET_LIMITED for FATROP's iteration limit (code 1)
        status = f"{stats['unified_return_status']} ({status})"
    success = bool(stats.get("success", False))
    return SolveResult(
        success=success, return_status=f"fatrop: {status}", iterations=int(stats.get("iter_count", 0)),
        wall_time_s=t_setup + wall, objective=float(sol["f"]), x=np.asarray(sol["x"]).ravel(),
        lam_x=np.asarray(sol["lam_x"]).ravel(), lam_g=np.asarray(sol["lam_g"]).ravel(),
        max_constraint_violation=viol, history=[], iterates=[],
        f_evaluations=int(stats.get("n_call_nlp_f", fat.get("eval_obj_count", 0))), timing=timing)
