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

:func:`track` adds the two recoveries of issue 10: a particle-swarm *rescue* when the data-guess
solve is not converged (the swarm's best moments, forward-simulated, become IPOPT's start), and the
paper's weight rule (:class:`slipocp.config.WeightTuning`) between re-solves.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from slipocp import analysis
from slipocp.config import Problem
from slipocp.conventions import DRY, GRF_CHANNELS
from slipocp.model.simulate import Simulator
from slipocp.ocp.guess import data_guess, forward_guess
from slipocp.ocp.homotopy import solve_tracking
from slipocp.ocp.problem import mesh_times
from slipocp.ocp.solution import DrySolution
from slipocp.swarm.pso import run_swarm


def consistency_check(plant, problem: Problem, sol: DrySolution) -> dict:
    """Forward simulation (exact contact, mu = 1) of a solution's moments from its initial state,
    compared with the solver's own trajectory: RMS per joint [deg], per GRF channel [N], verdict."""

    sim = Simulator.exact(plant, sol.t_nodes, problem.slip)
    return forward_verdict(plant, problem, sim.run(sol.q0, sol.v0, sol.u, DRY), sol.t, sol.q, sol.grf)


def forward_verdict(plant, problem: Problem, fwd, t: np.ndarray, q: np.ndarray, grf: np.ndarray) -> dict:
    """A forward run ``fwd`` (a Trajectory) against a solver's trajectory (t, q, grf): the acceptance
    limits of the problem file applied to the RMS per tracked rotation and per GRF channel (any plant:
    the torque-driven one, or the muscle-driven one of :mod:`slipocp.tracking.muscles`)."""
    lim = problem.acceptance
    bw = plant.total_weight()
    out = {"forward_success": bool(fwd.success), "limits": {"rotation_rms_deg": lim.consistency_rotation_rms_deg,
                                                             "grf_rms_N": lim.consistency_grf_rms_fraction_bw * bw},
           "forward": fwd}
    if not fwd.success:
        return {**out, "ok": False, "rms_deg": {}, "grf_rms_N": {}, "max_rms_deg": None, "max_grf_rms_N": None,
                "worst": "forward simulation failed"}
    joints = [n for n in plant.pm.coordinate_names if n not in ("pelvis_tx", "pelvis_ty")]
    rms = analysis.consistency(fwd.t, fwd.q, t, q, joints, plant.pm.idx_q)
    grf_col = analysis.interpolate(t, grf, fwd.t)
    grf_rms = {c: float(np.sqrt(np.mean((fwd.grf[k] - grf_col[k]) ** 2))) for k, c in enumerate(GRF_CHANNELS)}
    tracked = {n: rms[n] for n in problem.tracking.rotations if n in rms}
    worst_rot = max(tracked, key=tracked.get)
    worst_grf = max(grf_rms, key=grf_rms.get)
    ok_rot = tracked[worst_rot] <= lim.consistency_rotation_rms_deg
    ok_grf = grf_rms[worst_grf] <= out["limits"]["grf_rms_N"]
    worst = (f"{worst_rot} {tracked[worst_rot]:.2f} deg RMS (limit {lim.consistency_rotation_rms_deg:g}), "
             f"{worst_grf} {grf_rms[worst_grf]:.1f} N RMS (limit {out['limits']['grf_rms_N']:.1f})")
    return {**out, "ok": bool(ok_rot and ok_grf), "rms_deg": rms, "tracked_rms_deg": tracked, "grf_rms_N": grf_rms,
            "max_rms_deg": max(tracked.values()), "max_grf_rms_N": grf_rms[worst_grf], "worst": worst}


def status_of(sol: DrySolution, check: dict) -> str:
    if not sol.success:
        return "failed"
    return "converged" if check["ok"] else "inconsistent"


@dataclass
class Tracked:
    """A dry solve with its verdict, and what it took to get there."""

    sol: DrySolution
    check: dict
    status: str
    problem: Problem
    rescue: dict = field(default_factory=lambda: {"needed": False})
    tuning: list = field(default_factory=list)
    #: wall time [s] of the first staged solve (``solve_s``), its forward-simulation verdict
    #: (``verdict_s``), the swarm rescue with its re-solve and verdict (``rescue_s``), weight tuning
    timing: dict = field(default_factory=dict)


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
        result = Tracked(sol, check, status, problem, result.rescue, result.tuning)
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
    """Staged IPOPT solve from the data, verified by forward simulation; swarm rescue when it is not
    converged; optional weight tuning.  Iterations and wall time in ``sol`` cover all solves."""
    log = log or (lambda m: None)
    problem = prep.problem
    t0 = time.perf_counter()
    sol = solve_tracking(prep.plant, prep.window, problem, prep.init, progress=progress, verbose=verbose, log=log)
    t1 = time.perf_counter()
    check = consistency_check(prep.plant, problem, sol)
    timing = {"solve_s": t1 - t0, "verdict_s": time.perf_counter() - t1, "rescue_s": 0.0, "tuning_s": 0.0}
    result = Tracked(sol, check, status_of(sol, check), problem)
    total_iterations = sol.iterations
    t1 = time.perf_counter()
    if result.status != "converged" and problem.homotopy.rescue_swarm_iterations > 0:
        log(f"{result.status}: {check.get('worst') or sol.status}")
        rescued, info = _rescue(prep, problem, progress, verbose, log)
        info["status_before"] = result.status
        if rescued is not None:
            total_iterations += rescued.iterations
            r_check = consistency_check(prep.plant, problem, rescued)
            r_status = status_of(rescued, r_check)
            info["status_after"] = r_status
            if _better(r_status, rescued, result.status, result.sol):
                result = Tracked(rescued, r_check, r_status, problem)
                info["kept"] = "rescue"
            else:
                info["kept"] = "first solve"
        result.rescue = info
    timing["rescue_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    if result.status == "converged" and problem.weight_tuning.rounds > 0:
        result = _tune(prep, result, progress, verbose, log)
        total_iterations += sum(r.get("iterations", 0) for r in result.tuning)
    timing["tuning_s"] = time.perf_counter() - t1
    result.timing = timing
    result.sol.iterations = total_iterations
    result.sol.wall_time_s = time.perf_counter() - t0
    return result
