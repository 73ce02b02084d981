"""The staged plan of the deterministic solve (homotopy), independent of the solver's internals.

1. pelvis residual forces allowed (penalised), on the coarse mesh - keeps the solver out of the
   "flying" local minimum a cold residual-free solve can fall into;
2. residuals removed, same mesh (warm start: same variables but the residuals);
3. residuals removed, on the final mesh (skipped when it equals the coarse one), started from a
   forward simulation of the stage-2 moments (consistent states beat interpolated ones under
   stiff contact: an interpolated start wandered for 670+ iterations) with a low-barrier monotone
   restart; or, with ``homotopy.final_duals``, stage 2's multipliers moved onto the final mesh
   (:func:`interpolate_duals`) as IPOPT's warm start (85 instead of 110 iterations on the real trial,
   same objective, but no CPU gain: see slipocp.config.Homotopy).

``homotopy.coarse_tol`` (off by default) loosens IPOPT's tolerance of stages 1-2; the final stage is
always solved to ``ipopt.tol``.
Smoothing continuation (``smoothing.continuation`` factors) runs within the final stage.
Each stage is one call of :func:`slipocp.ocp.ipopt.solve`.
"""
from __future__ import annotations

import time

import numpy as np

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
    t_start = time.perf_counter()
    stages, history, iterate_u = [], [], []
    prev_guess, prev_tp, warm = guess, None, None
    result = tp = nlp = prev_nlp = None
    for k, (label, N, with_res) in enumerate(plan):
        t0 = time.perf_counter()
        tp = TrackingProblem(plant, window, cfg, init, intervals=N)
        t1 = time.perf_counter()
        g = _stage_guess(plant, window, cfg, init, tp, prev_guess, prev_tp)
        times = {"problem_s": t1 - t0, "guess_s": time.perf_counter() - t1}
        factors = cfg.smoothing.continuation if k == len(plan) - 1 else (1.0,)
        for j, factor in enumerate(factors):
            smoothing = cfg.smoothing.scaled(factor) if factor != 1.0 else cfg.smoothing
            t0 = time.perf_counter()
            nlp = tp.build(smoothing, with_res, g)
            times["build_s"] = time.perf_counter() - t0
            same = warm is not None and prev_tp is not None and prev_tp.N == N and not with_res \
                and warm[0].size == nlp.x0.size
            if (j == 0 and warm is not None and prev_tp is not None and prev_tp.N != N and cfg.homotopy.final_duals
                    and not with_res and not prev_nlp.with_residuals):  # a new mesh: the last stage's multipliers
                warm = (nlp.x0, *interpolate_duals(prev_tp, prev_nlp, warm[1], warm[2], tp, nlp))
                same = True
            name = f"stage {k + 1}/{len(plan)} ({label}, {N} intervals{'' if factor == 1 else f', widths x{factor:g}'})"
            log(name)
            result = solve(nlp, _stage_options(cfg, k == len(plan) - 1), label=name, progress=progress, verbose=verbose,
                           warm=warm if same else None, good_guess=label == "final mesh", keep_iterates=keep_iterates)
            offset = history[-1][0] if history else 0.0
            history += [(offset + t, f) for t, f, _ in result.history]
            if keep_iterates:
                iterate_u += [(offset + h[0], nlp.unpack(x)["u"]) for h, x in zip(result.history, result.iterates)]
            stages.append(_record(label, N, with_res, factor, result, nlp, times))
            times = {"problem_s": 0.0, "guess_s": 0.0}
            g = tp.guess_from_solution(nlp, result.x, f"stage {k + 1}")
            warm = (result.x, result.lam_x, result.lam_g)
        prev_guess, prev_tp, prev_nlp = g, tp, nlp
        if not result.success:
            break
    vals = nlp.unpack(result.x)
    grf = tp.grf_at_points(nlp, result.x, smoothing)   # the widths of the last continuation step, as solved
    planned = sum(len(cfg.smoothing.continuation) if i == len(plan) - 1 else 1 for i in range(len(plan)))
    ok = result.success and len(stages) == planned
    return DrySolution(
        method="ipopt", success=ok, status=result.return_status, actuated=plant.actuated,
        t_nodes=tp.t_nodes, u=vals["u"], q0=vals["q"][:, 0].copy(), v0=vals["v"][:, 0].copy(),
        t=tp.t_points, q=vals["q"], v=vals["v"], grf=grf, objective=result.objective,
        terms=tp.cost_terms(nlp, result.x), iterations=sum(s["iterations"] for s in stages),
        wall_time_s=time.perf_counter() - t_start, evaluations=sum(s["f_evaluations"] for s in stages),
        stages=stages, history=history, iterate_u=iterate_u, guess=g)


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
