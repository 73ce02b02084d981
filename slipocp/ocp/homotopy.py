"""The staged plan of the deterministic solve (homotopy), independent of the solver's internals.

1. pelvis residual forces allowed (penalised), on the coarse mesh, with the contact smoothing widths
   x ``homotopy.residual_smoothing_factor`` - keeps the solver out of the "flying" local minimum a
   cold residual-free solve can fall into, on a gentler landscape for the first steps from the data;
2. residuals removed, same mesh, the problem's smoothing;
3. residuals removed, on the final mesh (skipped when it equals the coarse one), started from the
   stage-2 solution resampled (``homotopy.final_start``; or a forward simulation of its moments)
   with a low-barrier monotone restart; or, with ``homotopy.final_duals``, stage 2's multipliers
   moved onto the final mesh (:func:`interpolate_duals`) as IPOPT's warm start.

With ``ipopt.hessian: gauss-newton`` (the default) every stage is solved with the tracking least
squares' Gauss-Newton Hessian to ``ipopt.gauss_newton_tol``, and the final stage is then polished
with the exact Hessian from the Gauss-Newton solution (primal and dual) to ``ipopt.tol``
(:func:`_polish`): Gauss-Newton's positive semidefinite Hessian needs no inertia corrections and
takes long steps far from the solution, Newton converges quadratically near it.  Real trial
(issue 26): 430 iterations with the exact Hessian throughout, 46 this way, the same optimum.

``homotopy.coarse_tol`` (off by default) loosens the tolerance of stages 1-2; the final stage is
always solved to ``ipopt.tol``.
Smoothing continuation (``smoothing.continuation`` factors) runs within the final stage.
Each solve is one call of :func:`slipocp.ocp.ipopt.solve`, or with ``solver.name: fatrop`` of
:func:`slipocp.ocp.fatrop.solve` (IPOPT solving the stage again when FATROP fails and ``solver.fallback``).
"""
from __future__ import annotations

import time

import numpy as np

from slipocp.ocp import fatrop
from slipocp.ocp.guess import data_guess, forward_guess, resample_guess
from slipocp.ocp.ipopt import solve
from slipocp.ocp.problem import TrackingProblem
from slipocp.ocp.solution import DrySolution


def stage_plan(cfg, refine_only: bool = False) -> list:
    """[(label, intervals, with residuals)] of the staged solve; ``refine_only``: just the final mesh
    (a re-solve from a good guess, e.g. between weight-tuning rounds)."""
    hz = cfg.homotopy
    N_final = cfg.mesh.intervals
    N_coarse = hz.coarse_intervals or N_final
    if refine_only:
        return [("final mesh", N_final, False)]
    plan = [("residuals", N_coarse, True)] if hz.pelvis_residuals else []
    plan.append(("no residuals", N_coarse, False))
    if N_final != N_coarse:
        plan.append(("final mesh", N_final, False))
    return plan


def _stage_guess(plant, window, cfg, init, tp, prev_guess, prev_tp):
    """The start of one stage: the data, the caller's guess, or the previous stage's solution."""
    if prev_guess is None:
        return data_guess(plant, window, tp.t_points, tp.t_nodes, init, cfg.smoothing)
    if prev_tp is not None and prev_tp.N == tp.N:
        return prev_guess
    if prev_tp is None:  # the caller's guess
        same = len(prev_guess.t) == tp.P and np.allclose(prev_guess.t, tp.t_points)
        return prev_guess if same else resample_guess(prev_guess, tp.t_points, prev_guess.source)
    if cfg.homotopy.final_start == "interpolate":
        return resample_guess(prev_guess, tp.t_points, prev_guess.source)
    try:  # consistent states beat interpolated ones under stiff contact
        return forward_guess(plant, tp.t_points, tp.t_nodes, prev_guess.u, init.q, init.v, cfg.smoothing,
                             f"forward simulation of {prev_guess.source}")
    except RuntimeError:
        return resample_guess(prev_guess, tp.t_points, prev_guess.source)


def _stage_options(cfg, final: bool):
    """IPOPT options of one stage: ``homotopy.coarse_tol`` (when set and looser) before the final stage."""
    tol = cfg.homotopy.coarse_tol
    if final or tol <= cfg.ipopt.tol:
        return cfg.ipopt
    return cfg.ipopt.model_copy(update={"tol": tol, "constr_viol_tol": max(tol, cfg.ipopt.constr_viol_tol),
                                        "acceptable_tol": max(tol, cfg.ipopt.acceptable_tol)})


def _gauss_newton_options(opts):
    """A Gauss-Newton solve stops at ``ipopt.gauss_newton_tol`` (when looser than its tol): its tail
    converges only linearly, and the exact-Hessian polish finishes the final stage in a few steps;
    and after ``ipopt.gauss_newton_max_iter`` iterations (then the exact Hessian takes over)."""
    update = {"max_iter": min(opts.max_iter, opts.gauss_newton_max_iter)}
    if opts.gauss_newton_tol > opts.tol:
        update.update({"tol": opts.gauss_newton_tol, "acceptable_tol": max(opts.gauss_newton_tol, opts.acceptable_tol)})
    return opts.model_copy(update=update)


def _stage_smoothing(cfg, with_res: bool, factor: float):
    """The contact smoothing of one solve: the continuation ``factor``, and in the residual stage
    ``homotopy.residual_smoothing_factor`` (wider widths, a gentler landscape for the first steps)."""
    f = factor * (cfg.homotopy.residual_smoothing_factor if with_res else 1.0)
    return cfg.smoothing.scaled(f) if f != 1.0 else cfg.smoothing


def _record(label, N, with_res, factor, result, nlp, prep_times: dict) -> dict:
    """One stage's summary.json record; ``timing`` = the stage's preparation (``problem_s`` mesh and
    targets, ``guess_s`` its start, e.g. a forward simulation, ``build_s`` the NLP's symbolic graph and
    compiled-code lookup) + IPOPT's breakdown (:func:`slipocp.ocp.ipopt._timing`)."""
    rec = {"stage": label, "intervals": N, "residuals": with_res, "smoothing_factor": factor,
           "status": result.return_status, "success": result.success, "iterations": result.iterations,
           "wall_time_s": result.wall_time_s, "objective": result.objective,
           "max_constraint_violation": result.max_constraint_violation, "f_evaluations": result.f_evaluations,
           "timing": {**prep_times, **result.timing}}
    if with_res:
        r = nlp.unpack(result.x)["r"]
        rec["max_abs_pelvis_residual"] = {"pelvis_tx_N": float(np.abs(r[0]).max()),
                                          "pelvis_ty_N": float(np.abs(r[1]).max()),
                                          "pelvis_tilt_Nm": float(np.abs(r[2]).max())}
    return rec


def solve_tracking(plant, window, cfg, init, progress: bool = True, verbose: bool = False,
                   guess=None, log=None, keep_iterates: bool = False, refine_only: bool = False) -> DrySolution:
    """Dry tracking by collocation in the stages of :func:`stage_plan`, each warm-starting the next.

    ``guess`` (a :class:`slipocp.ocp.guess.Guess`, e.g. from the swarm or an earlier solve) replaces the
    data-based start of the first stage; ``refine_only`` runs only the final-mesh stage from it.
    ``success`` is IPOPT's verdict on every stage; whether the answer is physically right is
    decided afterwards by :mod:`slipocp.tracking.track` (forward simulation)."""
    log = log or (lambda msg: None)
    plan = stage_plan(cfg, refine_only and guess is not None)
    gn = cfg.ipopt.hessian == "gauss-newton"
    t_start = time.perf_counter()
    stages, history, iterate_u = [], [], []
    prev_guess, prev_tp, warm = guess, None, None
    result = tp = nlp = prev_nlp = None
    completed = False

    use_fatrop = cfg.solver.name == "fatrop"

    def run(nlp, opts, name, warm, good_guess, record_label, N, with_res, factor, times):
        """One solver call (FATROP, then IPOPT from the same start when it fails and ``solver.fallback``),
        its history and summary record appended; -> its result."""
        attempts = [("fatrop", fatrop.solve)] if use_fatrop else []
        if not use_fatrop or cfg.solver.fallback:
            attempts.append(("ipopt", solve))
        for which, solve_fn in attempts:
            label_k = name if which == "ipopt" and not use_fatrop else f"{name} [{which}]"
            log(label_k)
            res = solve_fn(nlp, opts, label=label_k, progress=progress, verbose=verbose, warm=warm,
                           good_guess=good_guess, keep_iterates=keep_iterates and which == "ipopt")
            offset = history[-1][0] if history else 0.0
            history.extend((offset + t, f) for t, f, _ in res.history)
            if keep_iterates:
                iterate_u.extend((offset + h[0], nlp.unpack(x)["u"]) for h, x in zip(res.history, res.iterates))
            rec = _record(record_label, N, with_res, factor, res, nlp, times)
            rec["solver"] = which
            stages.append(rec)
            times = {"problem_s": 0.0, "guess_s": 0.0, "build_s": 0.0}
            if res.success:
                break
        return res

    for k, (label, N, with_res) in enumerate(plan):
        t0 = time.perf_counter()
        tp = TrackingProblem(plant, window, cfg, init, intervals=N)
        t1 = time.perf_counter()
        g = _stage_guess(plant, window, cfg, init, tp, prev_guess, prev_tp)
        times = {"problem_s": t1 - t0, "guess_s": time.perf_counter() - t1}
        final_stage = k == len(plan) - 1
        factors = cfg.smoothing.continuation if final_stage else (1.0,)
        for j, factor in enumerate(factors):
            smoothing = _stage_smoothing(cfg, with_res, factor)
            t0 = time.perf_counter()
            nlp = tp.build(smoothing, with_res, g)
            times["build_s"] = time.perf_counter() - t0
            same = warm is not None and prev_tp is not None and prev_tp.N == N and not with_res \
                and warm[0].size == nlp.x0.size
            if (j == 0 and warm is not None and prev_tp is not None and prev_tp.N != N and cfg.homotopy.final_duals
                    and not with_res and not prev_nlp.with_residuals):  # a new mesh: the last stage's multipliers
                warm = (nlp.x0, *interpolate_duals(prev_tp, prev_nlp, warm[1], warm[2], tp, nlp))
                same = True
            f_shown = smoothing.force_width_N / cfg.smoothing.force_width_N
            name = f"stage {k + 1}/{len(plan)} ({label}, {N} intervals{'' if f_shown == 1 else f', widths x{f_shown:g}'})"
            opts = _stage_options(cfg, final_stage)
            result = run(nlp, _gauss_newton_options(opts) if gn else opts, name, warm if same else None,
                         label == "final mesh", label, N, with_res, f_shown, times)
            times = {"problem_s": 0.0, "guess_s": 0.0}
            warm = (result.x, result.lam_x, result.lam_g)
            left = opts.max_iter - result.iterations
            if gn and not result.success and left > 0:
                # Gauss-Newton did not get there (it can cycle where the dropped curvature matters, e.g.
                # a coarse mesh): the exact Hessian carries on from its last iterate; should that cycle too
                # (the last iterate can sit where neither converges: the 3-D gait2354 trial on 20 intervals
                # cycled 900 exact iterations there), the exact Hessian solves the stage from its own start
                budget = min(left, EXACT_CONTINUATION_ITERATIONS)
                result, nlp = _polish(tp, nlp, smoothing, with_res, g, result, opts.model_copy(update={"max_iter": budget}),
                                      name, label, N, f_shown, run, fallback=False)
                left -= result.iterations
                if not result.success and left > 0:
                    result, nlp = _cold_exact(tp, smoothing, with_res, g, opts.model_copy(update={"max_iter": left}),
                                              name, label, N, f_shown, run)
                warm = (result.x, result.lam_x, result.lam_g)
            elif gn and result.success and final_stage and j == len(factors) - 1 and opts.gauss_newton_tol > opts.tol:
                result, nlp = _polish(tp, nlp, smoothing, with_res, g, result, opts, name, label, N, f_shown, run)
                warm = (result.x, result.lam_x, result.lam_g)
            g = tp.guess_from_solution(nlp, result.x, f"stage {k + 1}")
            if not result.success:
                break
        prev_guess, prev_tp, prev_nlp = g, tp, nlp
        if not result.success:
            break
        completed = final_stage
    vals = nlp.unpack(result.x)
    grf = tp.grf_at_points(nlp, result.x, smoothing)   # the widths of the last continuation step, as solved
    ok = result.success and completed
    return DrySolution(
        method="ipopt", success=ok, status=result.return_status, actuated=plant.actuated,
        t_nodes=tp.t_nodes, u=vals["u"], q0=vals["q"][:, 0].copy(), v0=vals["v"][:, 0].copy(),
        t=tp.t_points, q=vals["q"], v=vals["v"], grf=grf, objective=result.objective,
        terms=tp.cost_terms(nlp, result.x), iterations=sum(s["iterations"] for s in stages),
        wall_time_s=time.perf_counter() - t_start, evaluations=sum(s["f_evaluations"] for s in stages),
        stages=stages, history=history, iterate_u=iterate_u, guess=g)


#: iterations the exact Hessian gets to finish a failed Gauss-Newton solve from its last iterate before
#: the stage is solved with the exact Hessian from its own start (the 3-D gait2354 trial on 20 intervals:
#: stage 1's continuation cycled for 900 iterations, stage 2's converged in 92)
EXACT_CONTINUATION_ITERATIONS = 150


def _cold_exact(tp, smoothing, with_res, g, opts, name, label, N, factor, run):
    """The stage solved with the exact Hessian from its own start ``g`` (no warm start): the reference
    path of the exact-Hessian solve, for a stage where Gauss-Newton and its continuation both failed."""
    t0 = time.perf_counter()
    exact = tp.build(smoothing, with_res, g, hessian="exact")
    times = {"problem_s": 0.0, "guess_s": 0.0, "build_s": time.perf_counter() - t0}
    res = run(exact, opts.model_copy(update={"hessian": "exact"}), f"{name}, exact Hessian from the stage's start",
              None, label == "final mesh", f"{label} (exact Hessian, restart)", N, with_res, factor, times)
    return res, exact


def _polish(tp, nlp, smoothing, with_res, g, result, opts, name, label, N, factor, run, fallback: bool = True):
    """The final stage's Gauss-Newton solution finished with the exact Hessian (warm start: its primal
    and dual point) to ``ipopt.tol``: Newton's quadratic convergence where Gauss-Newton's is linear
    (real trial: 3 iterations instead of ~20).  Should the polish fail, Gauss-Newton continues from its
    own solution to ``ipopt.tol``.  -> (result, its NLP)."""
    t0 = time.perf_counter()
    exact = tp.build(smoothing, with_res, g, hessian="exact")
    times = {"problem_s": 0.0, "guess_s": 0.0, "build_s": time.perf_counter() - t0}
    warm = (result.x, result.lam_x, result.lam_g)
    polished = run(exact, opts.model_copy(update={"hessian": "exact"}), f"{name}, exact Hessian", warm, False,
                   f"{label} (exact Hessian)", N, with_res, factor, times)
    if polished.success or not fallback:
        return polished, exact
    times = {"problem_s": 0.0, "guess_s": 0.0, "build_s": 0.0}
    return run(nlp, opts, f"{name}, Gauss-Newton to tol", warm, False, f"{label} (Gauss-Newton to tol)", N, with_res,
               factor, times), nlp


def interpolate_duals(tp_old: TrackingProblem, nlp_old, lam_x: np.ndarray, lam_g: np.ndarray,
                      tp_new: TrackingProblem, nlp_new) -> tuple[np.ndarray, np.ndarray]:
    """The multipliers of a solution on ``tp_old``'s mesh moved onto ``tp_new``'s (same scheme, same
    variables but the residuals): :meth:`slipocp.ocp.transcription.Transcription.transfer_multipliers`
    with the point rows of the dry problem (the dynamics residuals) and the moment nodes carried."""
    if nlp_old.with_residuals or nlp_new.with_residuals:
        raise ValueError("multipliers move between stages without residual forces")
    n_rows = (lam_g.size - nlp_old.layout.scheme.per_interval * 2 * tp_old.plant.nq * tp_old.N) // tp_old.Pd
    lam_x_new, lam_g_new = nlp_old.layout.transfer_multipliers(nlp_new.layout, lam_x, lam_g, n_rows, carried=("u",))
    if lam_g_new.size != nlp_new.lbg.size:
        raise ValueError("constraint layout differs from the expected one")
    return lam_x_new, lam_g_new
