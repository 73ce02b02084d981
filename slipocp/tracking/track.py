"""A dry tracking solve that is only called `converged` when it is physically right.

IPOPT's "optimal" says the NLP's KKT conditions hold; it does not say the collocation trajectory is
what the model does.  A collocation solution is *dynamically consistent* when the plant, driven by
the solved moments from the solved initial state and integrated with the exact contact law (the
slip trials' plant), reproduces it.  Status of a dry run:

* ``converged`` - IPOPT succeeded on every stage and the forward simulation is within the problem
  file's ``acceptance`` limits (default <= 1 deg RMS on every tracked rotation, <= 10 % of body
  weight RMS on every GRF channel);
* ``inconsistent`` - IPOPT succeeded but the forward simulation disagrees;
* ``failed`` - IPOPT did not succeed.

(The verdict itself is :mod:`slipocp.tracking.verdict`.)  :func:`track` adds the recoveries: for an
`inconsistent` solve first :func:`slipocp.tracking.gap.close_gap` (issue 28: the mesh or the contact
smoothing, diagnosed, then refined from the solution itself); then, for what is still not
converged, the particle-swarm *rescue* of issue 10 (the swarm's best moments, forward-simulated,
become IPOPT's start; skipped when the swarm does not improve on its start); and the paper's weight
rule (:class:`slipocp.config.WeightTuning`) between re-solves.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

from slipocp import analysis
from slipocp.config import Problem
from slipocp.conventions import GRF_CHANNELS
from slipocp.ocp.guess import data_guess, forward_guess
from slipocp.ocp.homotopy import solve_tracking
from slipocp.ocp.problem import mesh_times
from slipocp.ocp.solution import DrySolution
from slipocp.swarm.pso import run_swarm
from slipocp.tracking.gap import close_gap
from slipocp.tracking.verdict import Tracked, consistency_check, status_of

__all__ = ["Tracked", "consistency_check", "status_of", "track"]


def _rescue(prep, problem: Problem, progress: bool, verbose: bool, log) -> tuple[Optional[DrySolution], dict]:
    """The swarm from the data's moments, then IPOPT from the swarm's best moments."""

    K = problem.homotopy.rescue_swarm_iterations
    t_points, t_nodes = mesh_times(problem, prep.window.window_s, problem.homotopy.coarse_intervals or None)
    g0 = data_guess(prep.plant, prep.window, t_points, t_nodes, prep.init, problem.smoothing)
    log(f"rescue: {K} swarm iterations ({problem.swarm.particles} particles) from the data's moments")
    t0 = time.perf_counter()
    sw = run_swarm(prep.plant, prep.window, problem, prep.init, g0.u, iterations=K)
    info = {"needed": True, "swarm_iterations": sw.iterations, "swarm_cost": sw.objective,
            "swarm_wall_time_s": time.perf_counter() - t0}
    start = sw.history[0][1] if sw.history else None
    info["swarm_start_cost"] = start
    if start is not None and not sw.objective < (1.0 - 1e-6) * start:
        # the swarm did not improve on its first generation (the data's moments among it): a re-solve
        # from there restarts IPOPT about where it failed - it cannot help
        return None, {**info, "skipped": f"the swarm did not improve on its start in {sw.iterations} iterations: "
                                         "no re-solve"}
    try:
        g = forward_guess(prep.plant, t_points, t_nodes, sw.u, prep.init.q, prep.init.v, problem.smoothing,
                          f"swarm ({sw.iterations} iterations)")
    except RuntimeError as exc:
        return None, {**info, "error": str(exc)}
    return solve_tracking(prep.plant, prep.window, problem, prep.init, progress=progress, verbose=verbose,
                          guess=g, log=log), info


def _channel_ratios(prep, problem: Problem, sol: DrySolution) -> dict:
    """Each tracked channel's RMSE at the data samples divided by its target (the goal's scale)."""
    errors = analysis.tracking_errors(prep.window, problem.tracking.rotations, prep.plant.pm.idx_q,
                                      sol.t, sol.q, sol.grf)["channels"]
    tr = problem.tracking
    scales = dict(zip(GRF_CHANNELS, tr.grf_scales(prep.plant.total_weight())))
    return {c: e["rmse"] / (scales[c] if c in scales else tr.rotation_scale_deg) for c, e in errors.items()}


def _raise_weight(problem: Problem, channel: str) -> Problem:
    tr = problem.tracking
    key = "grf_weight" if channel in GRF_CHANNELS else "rotation_weight"
    weights = dict(getattr(tr, key))
    weights[channel] = weights.get(channel, 1.0) * problem.weight_tuning.factor
    return problem.model_copy(update={"tracking": tr.model_copy(update={key: weights})})


def _tune(prep, result: Tracked, progress: bool, verbose: bool, log) -> Tracked:
    """The paper's rule between runs: raise the weight of the channel that misses its target most."""
    for k in range(result.problem.weight_tuning.rounds):
        ratios = _channel_ratios(prep, result.problem, result.sol)
        worst = max(ratios, key=ratios.get)
        rec = {"round": k + 1, "worst_channel": worst, "rmse_over_target": ratios}
        if ratios[worst] <= 1.0:
            result.tuning.append({**rec, "action": "all channels meet their targets: stop"})
            break
        problem = _raise_weight(result.problem, worst)
        log(f"weight tuning round {k + 1}: {worst} is {ratios[worst]:.2f} x its target; weight x"
            f"{problem.weight_tuning.factor:g}")
        sol = solve_tracking(prep.plant, prep.window, problem, prep.init, progress=progress, verbose=verbose,
                             guess=result.sol.guess, log=log, refine_only=True)
        check = consistency_check(prep.plant, problem, sol)
        status = status_of(sol, check)
        rec.update({"action": f"raised {worst}", "status": status, "iterations": sol.iterations,
                    "weights": {"rotation": dict(problem.tracking.rotation_weight),
                                "grf": dict(problem.tracking.grf_weight)}})
        result.tuning.append(rec)
        if status != "converged":  # keep the last good solution
            rec["action"] += f"; re-solve {status}, kept the previous solution"
            break
        result = Tracked(sol, check, status, problem, result.rescue, result.tuning, gap=result.gap)
    return result


_RANK = {"converged": 0, "inconsistent": 1, "failed": 2}


def _better(status_a: str, sol_a: DrySolution, status_b: str, sol_b: DrySolution) -> bool:
    """Whether solution a (the rescue) should replace b (the first solve): a better verdict wins,
    unless b was an IPOPT success and a's objective is more than twice b's (a 'converged' answer that
    tracks the data far worse is not a rescue); with equal verdicts the lower objective wins."""
    if _RANK[status_a] != _RANK[status_b]:
        return _RANK[status_a] < _RANK[status_b] and not (
            status_b != "failed" and sol_a.objective > 2.0 * sol_b.objective)
    return sol_a.objective < sol_b.objective


def track(prep, progress: bool = True, verbose: bool = False, log: Optional[Callable[[str], None]] = None) -> Tracked:
    """Staged IPOPT solve from the data, verified by forward simulation; an `inconsistent` solve goes
    first to :func:`slipocp.tracking.gap.close_gap` (the contact smoothing toward the exact law, a
    finer mesh); what is still not `converged` gets the swarm rescue (skipped when the swarm does not
    improve on its start); optional weight tuning.  Iterations and wall time in ``sol`` cover all solves."""
    log = log or (lambda m: None)
    problem = prep.problem
    t0 = time.perf_counter()
    sol = solve_tracking(prep.plant, prep.window, problem, prep.init, progress=progress, verbose=verbose, log=log)
    t1 = time.perf_counter()
    check = consistency_check(prep.plant, problem, sol)
    timing = {"solve_s": t1 - t0, "verdict_s": time.perf_counter() - t1, "gap_s": 0.0, "rescue_s": 0.0,
              "tuning_s": 0.0}
    result = Tracked(sol, check, status_of(sol, check), problem)
    total_iterations = sol.iterations
    t1 = time.perf_counter()
    hz = problem.homotopy
    if result.status == "inconsistent" and (hz.gap_smoothing_factors or hz.gap_mesh_factor > 1):
        result = close_gap(prep, result, timing["solve_s"], progress, verbose, log)
        total_iterations += sum(a["iterations"] for a in result.gap["attempts"])
    timing["gap_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    if result.status != "converged" and hz.rescue_swarm_iterations > 0:
        # the last resort, on the problem the gap closing ended with (its mesh and smoothing)
        log(f"{result.status}: {result.check.get('worst') or result.sol.status}")
        rescued, info = _rescue(prep, result.problem, progress, verbose, log)
        info["status_before"] = result.status
        info["status_after"], info["kept"] = result.status, "first solve"
        if rescued is not None:
            total_iterations += rescued.iterations
            r_check = consistency_check(prep.plant, result.problem, rescued)
            r_status = status_of(rescued, r_check)
            info["status_after"] = r_status
            if _better(r_status, rescued, result.status, result.sol):
                result = Tracked(rescued, r_check, r_status, result.problem, gap=result.gap)
                info["kept"] = "rescue"
        result.rescue = info
    timing["rescue_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    if result.status == "converged" and result.problem.weight_tuning.rounds > 0:
        result = _tune(prep, result, progress, verbose, log)
        total_iterations += sum(r.get("iterations", 0) for r in result.tuning)
    timing["tuning_s"] = time.perf_counter() - t1
    result.timing = timing
    result.sol.iterations = total_iterations
    result.sol.wall_time_s = time.perf_counter() - t0
    return result
