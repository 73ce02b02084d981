"""The comparison pipeline - deterministic vs stochastic (paper §2 and §4): IPOPT collocation against the paper's PSO +
Nelder-Mead on the same problem, judged by one yardstick.

Both final moment sets are re-evaluated with the *same* forward simulation (CVODES, exact
contact, the slip study's tolerance) and the *same* eq. 3 on the data samples
(:class:`slipocp.ocp.problem.SampleCost`) - neither is judged by its own surrogate (IPOPT's
collocation objective, the swarm's looser-tolerance shooting).  Reported: cost, per-channel
RMSE and max errors, wall time, objective evaluations, moment smoothness (mean squared second
difference of the nodes - the paper expected gradient-based moments to be smoother, §4), and the
critical mu each moment set gives.  IPOPT's iterates are replayed through the same evaluation so
cost vs wall time is comparable on one plot.  The swarm warm start: IPOPT started from the swarm's
best forward trajectory after K iterations, against the data-based start.

``--resume`` continues the swarm of an interrupted comparison (its ``.partial`` folder or its
``swarm_checkpoint/``) in a *new* run folder; the swarm's best after K iterations is part of the
checkpoint, so a resumed comparison keeps the warm-start block.  The folder is finished
(``<id>`` for status "complete", ``<id>-<status>`` otherwise) only after summary.json is written.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np
from tqdm import tqdm

from slipocp import analysis
from slipocp.config import resolved_config
from slipocp.errors import InputError
from slipocp.model.simulate import Simulator
from slipocp.ocp.guess import data_guess, forward_guess
from slipocp.ocp.homotopy import solve_tracking
from slipocp.ocp.problem import SampleCost, mesh_times
from slipocp.ocp.solution import DrySolution
from slipocp.reports import plots
from slipocp.reports.text import compare_markdown, stderr_log
from slipocp.results import RunFolder
from slipocp.results.dry import save_solution
from slipocp.slip.sweep import mu_values
from slipocp.slip.trials import SlipStudy
from slipocp.swarm.checkpoint import load_checkpoint
from slipocp.swarm.pso import run_swarm
from slipocp.tracking.prepare import Prepared, prepare
from slipocp.tracking.track import consistency_check, status_of


def judge(prep: Prepared, sim: Simulator, cost: SampleCost, sol: DrySolution, sample_idx: np.ndarray) -> dict:
    """The common evaluation of one moment set."""
    tr = sim.run(prep.init.q, prep.init.v, sol.u)
    Xs = np.vstack([tr.q, tr.v])[:, sample_idx]
    c, worst = cost(Xs[: prep.plant.nq], tr.grf[:, sample_idx])
    args = (prep.window, prep.problem.tracking.rotations, prep.plant.pm.idx_q, tr.t, tr.q, tr.grf)
    dt = sol.t_nodes[1] - sol.t_nodes[0]
    return {"eq3_cost": c, "worst": worst, "errors": analysis.raw_tracking_errors(*args),
            "errors_smoothed_targets": analysis.tracking_errors(*args),
            "smoothness": analysis.moment_smoothness(sol.u, dt), "trajectory": tr}


def critical_of(prep: Prepared, sol: DrySolution) -> Optional[float]:
    """The critical mu a moment set gives (the slip sweep on it)."""
    cfg = prep.problem.slip
    study = SlipStudy(prep.plant, {"q0": prep.init.q, "v0": prep.init.v, "u": sol.u, "t_nodes": sol.t_nodes},
                      prep.subject.leading_leg, cfg)
    mus = list(mu_values(cfg))
    rows = [{"mu": m, **study.metrics(tr)} for m, tr in zip(mus, study.trials(mus))]
    return analysis.critical_mu_of_trials(rows, cfg.critical_knee_rmse_deg, cfg.critical_heel_slip_m)


def run(subject_file, overrides=None, swarm_iterations: Optional[int] = None, results_root=None, quiet=False,
        resume: Optional[Path] = None, force: bool = False) -> tuple[Path, dict]:
    """The comparison job; refuses (InputError) when IPOPT's data-start solve is not `converged`
    unless ``force`` (then the summary carries ``forced_on_ipopt_status``)."""
    log = stderr_log(quiet)
    prep = prepare(subject_file, overrides, log)
    cfg = prep.problem
    K = cfg.swarm.warm_start_iterations
    iters = swarm_iterations or cfg.swarm.iterations
    context = json.dumps(resolved_config(prep.subject, prep.problem), sort_keys=True, default=str)
    coarse = mesh_times(cfg, prep.window.window_s, cfg.homotopy.coarse_intervals or None)   # (points, nodes)
    guess = data_guess(prep.plant, prep.window, *coarse, prep.init, cfg.smoothing)
    if resume is not None:  # a missing or foreign checkpoint fails before any work is done (exit 2)
        load_checkpoint(resume, prep.plant, prep.window, cfg, prep.init, guess.u, context)
    run_dir = RunFolder(prep.subject.name, "compare", results_root, leading_leg=prep.subject.leading_leg)
    with run_dir:
        run_dir.write_config(resolved_config(prep.subject, prep.problem), seed=cfg.swarm.seed)
        # 1. IPOPT from the data-based guess (iterates kept for the cost-vs-time replay)
        log("IPOPT (data-based start)")
        ip = solve_tracking(prep.plant, prep.window, cfg, prep.init, progress=not quiet, keep_iterates=True)
        ip_status = status_of(ip, consistency_check(prep.plant, cfg, ip))
        if ip_status != "converged" and not force:
            raise InputError(f"IPOPT's dry solve is '{ip_status}', not 'converged': the comparison would judge a wrong "
                             f"answer - pass --force to compare anyway (the output is then marked as forced)",
                             subject_file, "compare")
        # 2. the paper's swarm; remember the best moments after K iterations for the warm start
        log(f"swarm: {cfg.swarm.particles} particles, {iters} iterations (Nelder-Mead every "
            f"{cfg.swarm.nelder_mead_every})")
        swarm_sol, at_K = _swarm(prep, guess.u, iters, run_dir, resume, context, quiet)
        # 3. IPOPT warm-started from the swarm after K iterations
        warm = _warm_start(prep, coarse, at_K, quiet, log)
        # 4. one yardstick
        sim = Simulator.exact(prep.plant, ip.t_nodes, cfg.slip)
        cost = SampleCost(prep.plant, prep.window, cfg)
        idx = np.array([int(np.argmin(np.abs(sim.times - t))) for t in prep.window.times])
        judged = {"ipopt": judge(prep, sim, cost, ip, idx), "swarm": judge(prep, sim, cost, swarm_sol, idx)}
        crit = {"ipopt": critical_of(prep, ip), "swarm": critical_of(prep, swarm_sol)}
        replay = _replay_ipopt(prep, sim, cost, idx, ip)
        summary = _summary(prep, ip, swarm_sol, warm, judged, crit, K, at_K, iters)
        summary["ipopt"]["verdict"] = ip_status
        summary["forced_on_ipopt_status"] = None if ip_status == "converged" else ip_status
        if warm is not None:
            summary["warm_start"]["verdict"] = status_of(warm, consistency_check(prep.plant, cfg, warm))
        summary["run_id"] = run_dir.run_id
        summary["resumed_from"] = str(resume) if resume is not None else None
        save_solution(run_dir, ip, prefix="ipopt_")
        save_solution(run_dir, swarm_sol, prefix="swarm_")
        _figures(run_dir, prep, ip, swarm_sol, replay)
        run_dir.file("compare.md").write_text(compare_markdown(summary))
        run_dir.write_json("summary.json", summary)
        run_dir.finish(summary["status"])
    return run_dir.final, summary


def _swarm(prep: Prepared, u_guess, iters: int, run_dir: RunFolder, resume, context: str, quiet: bool):
    """The paper's swarm from the data-based moments, checkpointed in the run folder; the best
    moments after ``swarm.warm_start_iterations`` are kept (in the checkpoint too, so a resumed run
    still has them) for the warm start: (solution, {"u", "wall"} or {})."""
    K = prep.problem.swarm.warm_start_iterations
    at_K: dict = {}
    bar = tqdm(total=iters, desc="swarm", unit="iter", disable=quiet, leave=False)

    def progress(st):
        if str(K) in st.kept and "u" not in at_K:
            at_K["u"] = st.kept[str(K)]["gbest"].copy()
            at_K["wall"] = st.kept[str(K)]["elapsed_s"]
        bar.n = st.iteration
        bar.set_postfix_str(f"best eq.3 cost {st.gbest_f:.4g}, {st.evaluations} evaluations")   # refreshes

    try:
        sol = run_swarm(prep.plant, prep.window, prep.problem, prep.init, u_guess, iterations=iters,
                        checkpoint_dir=run_dir.file("swarm_checkpoint"), resume_from=resume,
                        progress=progress, stop_when_acceptable=False, keep_at=(K,), context=context)
    finally:
        bar.close()
    return sol, at_K


def _warm_start(prep: Prepared, coarse: tuple, at_K: dict, quiet: bool, log) -> Optional[DrySolution]:
    """IPOPT started from the forward simulation of the swarm's best after K iterations (None when
    the swarm never got there or that start cannot be simulated)."""
    if "u" not in at_K:
        return None
    K, cfg = prep.problem.swarm.warm_start_iterations, prep.problem
    log(f"IPOPT (warm start from the swarm after {K} iterations)")
    u_K = np.asarray(at_K["u"]).reshape(prep.plant.nu, -1)
    try:
        g = forward_guess(prep.plant, *coarse, u_K, prep.init.q, prep.init.v,
                          cfg.smoothing, f"swarm after {K} iterations")
        return solve_tracking(prep.plant, prep.window, cfg, prep.init, progress=not quiet, guess=g)
    except RuntimeError as exc:
        log(f"  warm start skipped: {exc}")
        return None


def _replay_ipopt(prep, sim, cost, idx, ip: DrySolution) -> list:
    """(wall time, eq. 3 by forward simulation) of IPOPT's iterates, batched."""
    if not ip.iterate_u:
        return []
    picks = ip.iterate_u[:: max(1, len(ip.iterate_u) // 60)] + [ip.iterate_u[-1]]
    out = []
    for i in range(0, len(picks), 16):
        chunk = picks[i:i + 16]
        X = sim.run_batch(prep.init.q, prep.init.v, [u for _, u in chunk])
        for (t, _), Xk in zip(chunk, X):
            Xs = Xk[:, idx]
            c, _ = cost(Xs[: prep.plant.nq], sim.grf_of(Xs)) if np.all(np.isfinite(Xs)) else (np.inf, None)
            out.append((t, c))
    return out


def _summary(prep, ip, swarm_sol, warm, judged, crit, K, at_K, iters) -> dict:
    def block(name, sol):
        j = judged[name]
        return {"eq3_cost_forward": j["eq3_cost"], "max_errors": j["worst"], "errors": j["errors"],
                "errors_smoothed_targets": j["errors_smoothed_targets"],
                "moment_smoothness_mean_sq_second_diff": j["smoothness"], "wall_time_s": sol.wall_time_s,
                "iterations": sol.iterations, "objective_evaluations": sol.evaluations, "status": sol.status,
                "own_objective": sol.objective, "critical_mu": crit[name]}

    out = {"kind": "compare", "subject": prep.subject.name, "swarm_budget_iterations": iters,
           "ipopt": block("ipopt", ip), "swarm": block("swarm", swarm_sol)}
    a, b = out["ipopt"]["eq3_cost_forward"], out["swarm"]["eq3_cost_forward"]
    # complete: both moment sets were judged (finite costs); their own solver statuses are reported above
    out["status"] = "complete" if np.isfinite(a) and np.isfinite(b) else "failed"
    out["lower_cost"] = ("ipopt" if a < b else "swarm") if out["status"] == "complete" else None
    # a ratio only between two judged costs (inf / finite would read as 0.0, a false "swarm wins")
    out["cost_ratio_swarm_over_ipopt"] = b / a if out["status"] == "complete" and a > 0 else None
    out["smoothness_ratio_swarm_over_ipopt"] = (out["swarm"]["moment_smoothness_mean_sq_second_diff"]
                                                / max(out["ipopt"]["moment_smoothness_mean_sq_second_diff"], 1e-30))
    if warm is not None:
        out["warm_start"] = {"after_swarm_iterations": K, "swarm_wall_time_s": at_K.get("wall"),
                             "ipopt_iterations": warm.iterations, "ipopt_wall_time_s": warm.wall_time_s,
                             "data_start_iterations": ip.iterations, "data_start_wall_time_s": ip.wall_time_s,
                             "iteration_ratio": warm.iterations / max(ip.iterations, 1), "success": warm.success,
                             "objective": warm.objective, "data_start_objective": ip.objective}
    return out


def _figures(run: RunFolder, prep, ip, swarm_sol, replay) -> None:
    hist = {}
    if replay:
        t, c = zip(*[(t, c) for t, c in replay if np.isfinite(c)]) if any(np.isfinite(c) for _, c in replay) else ([], [])
        if t:
            hist["IPOPT (iterates replayed: forward sim + eq. 3)"] = (np.array(t), np.array(c))
    if swarm_sol.history:
        t, c = zip(*swarm_sol.history)
        hist["PSO + Nelder-Mead (eq. 3, forward sim)"] = (np.array(t), np.array(c))
    if hist:
        plots.cost_history_figure(run.file("figures/cost_vs_time.png"), hist,
                                  title=f"{prep.subject.name}: deterministic vs stochastic")
    leg = prep.subject.leading_leg
    sets = {}
    for name, sol in (("IPOPT", ip), ("PSO + Nelder-Mead", swarm_sol)):
        sets[name] = {j: sol.u[k] for k, j in enumerate(sol.actuated)}
    plots.moments_figure(run.file("figures/fig7_moments.png"), leg, ip.t_nodes, sets,
                         title=f"{prep.subject.name}: leading-leg moments")
