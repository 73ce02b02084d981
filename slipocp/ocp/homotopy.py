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
    grf = tp.grf_at_points(nlp, result.x, cfg.smoothing)
    planned = sum(len(cfg.smoothing.continuation) if i == len(plan) - 1 else 1 for i in range(len(plan)))
    ok = result.success and len(stages) == planned
    return DrySolution(
        method="ipopt", success=ok, status=result.return_status, actuated=plant.actuated,
        t_nodes=tp.t_nodes, u=vals["u"], q0=vals["q"][:, 0].copy(), v0=vals["v"][:, 0].copy(),
        t=tp.t_points, q=vals["q"], v=vals["v"], grf=grf, objective=result.objective,
        terms=tp.cost_terms(nlp, result.x), iterations=sum(s["iterations"] for s in stages),
        wall_time_s=time.perf_counter() - t_start, evaluations=sum(s["f_evaluations"] for s in stages),
        stages=stages, history=history, iterate_u=iterate_u, guess=g)


def _per_stage(values: np.ndarray, h_old: float, h_new: float, c: np.ndarray, n_new: int) -> np.ndarray:
    """Multipliers (rows, N_old * s) at the stage points (abscissae ``c``), column k s + i = stage i
    of interval k, onto N_new intervals: each stage index interpolated on its own in time as a
    density (/ h), then times the new step (a multiplier of a constraint integrated over one interval
    scales with h).  Radau's stages have unequal weights, so their multipliers are not one curve."""
    s = len(c)
    rows, n_old = values.shape[0], values.shape[1] // s
    out = np.zeros((rows, n_new * s))
    for i in range(s):
        t_old = (np.arange(n_old) + c[i]) * h_old
        t_new = (np.arange(n_new) + c[i]) * h_new
        dens = values[:, i::s] / h_old
        out[:, i::s] = np.vstack([np.interp(t_new, t_old, r) for r in dens]) * h_new
    return out


def interpolate_duals(tp_old: TrackingProblem, nlp_old, lam_x: np.ndarray, lam_g: np.ndarray,
                      tp_new: TrackingProblem, nlp_new) -> tuple[np.ndarray, np.ndarray]:
    """The multipliers of a solution on ``tp_old``'s mesh moved onto ``tp_new``'s (same scheme,
    same variables but the residuals): dynamics and defect multipliers per stage index and
    coordinate (:func:`_per_stage`), the fixed initial state's and the moment nodes' bound
    multipliers as they are.  Layout of g: (ng, Pd) point residuals then the scheme's defects
    [positions (s nq, N), velocities (s nq, N)], as built by :class:`slipocp.codegen.structured.PointwiseNLP`."""
    s = tp_new.scheme.per_interval
    if tp_old.scheme.per_interval != s or tp_old.Pd != tp_old.N * s or tp_new.Pd != tp_new.N * s:
        raise ValueError("dual interpolation needs the same scheme with s points per interval and none at t = 0")
    nq, c = tp_new.plant.nq, tp_new.scheme.tableau[0]
    h_old, h_new = tp_old.T / tp_old.N, tp_new.T / tp_new.N
    ng = (lam_g.size - 2 * s * nq * tp_old.N) // tp_old.Pd
    parts = []
    dyn = lam_g[:ng * tp_old.Pd].reshape(tp_old.Pd, ng).T
    parts.append(_per_stage(dyn, h_old, h_new, c, tp_new.N).T.ravel())
    off = ng * tp_old.Pd
    for _ in range(2):  # position, velocity defects: (s nq, N) column-major
        blk = lam_g[off:off + s * nq * tp_old.N].reshape(tp_old.N, s, nq)      # [k, i, c]
        off += s * nq * tp_old.N
        stage_cols = blk.transpose(2, 0, 1).reshape(nq, tp_old.N * s)          # column k s + i
        new = _per_stage(stage_cols, h_old, h_new, c, tp_new.N).reshape(nq, tp_new.N, s)
        parts.append(new.transpose(1, 2, 0).ravel())
    lam_g_new = np.concatenate(parts)
    if lam_g_new.size != nlp_new.lbg.size:
        raise ValueError("constraint layout differs from the expected one")
    def raw(nlp, x, name):  # a block of a multiplier vector (unscaled: as IPOPT sees it)
        start, shape, _ = nlp.blocks[name]
        return x[start:start + shape[0] * shape[1]].reshape(shape, order="F")

    new = {}
    for name in ("q", "v"):
        vals = raw(nlp_old, lam_x, name)
        new[name] = np.hstack([vals[:, :1], _per_stage(vals[:, 1:], h_old, h_new, c, tp_new.N)])
    new["a"] = _per_stage(raw(nlp_old, lam_x, "a"), h_old, h_new, c, tp_new.N)
    new["u"] = raw(nlp_old, lam_x, "u")
    lam_x_new = np.zeros(nlp_new.x0.size)
    for name, (start, shape, _) in nlp_new.blocks.items():
        lam_x_new[start:start + shape[0] * shape[1]] = new[name].reshape(-1, order="F")
    return lam_x_new, lam_g_new
