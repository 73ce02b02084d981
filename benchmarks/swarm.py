"""The paper's swarm: time per iteration (30 forward simulations), per Nelder-Mead phase, and the
projected time of the paper's 5000 x 30 budget, on the real trial (N = 89) - before/after in one run.

Modes (``--modes``, each a fresh swarm from the same seed, one after another in this process):

* ``sequential``  the Nelder-Mead runs of a phase one after another (the code before issue 15's
  lockstep; same results);
* ``lockstep``    the default: the runs of a phase evaluated together (:mod:`slipocp.swarm.nelder_mead`);
  checked to give the same history as ``sequential`` bit for bit;
* ``coarse``      lockstep + ``swarm.coarse_rtol`` (``--coarse-rtol``, default 1e-2) for every
  iteration measured; the projection assumes the coarse phase covers ``--coarse-fraction`` of
  the budget (the rest at full accuracy).  The same particles' costs at both tolerances are printed.

    python benchmarks/swarm.py [--iterations 55] [--modes sequential,lockstep,coarse]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import argparse
import time

import numpy as np

from slipocp.ocp.guess import data_guess
from slipocp.ocp.problem import TrackingProblem
from slipocp.swarm import nelder_mead as swarm_nm
from slipocp.swarm import pso as swarm_mod
from slipocp.swarm.pso import SwarmObjective, run_swarm
from slipocp.tracking.prepare import prepare

ROOT = Path(__file__).resolve().parents[1]


def timed_run(prep, cfg, guess_u, iterations: int, lockstep: bool):
    """One swarm run; (solution, per-iteration wall times, iteration numbers)."""
    marks = []
    original = swarm_nm.nelder_mead_phase
    swarm_mod.nelder_mead_phase = lambda *a: original(*a, lockstep=lockstep)
    try:
        t0 = time.perf_counter()
        sol = run_swarm(prep.plant, prep.window, cfg, prep.init, guess_u, iterations=iterations,
                        progress=lambda st: marks.append((st.iteration, time.perf_counter() - t0)),
                        stop_when_acceptable=False)
    finally:
        swarm_mod.nelder_mead_phase = original
    it, t = np.array([m[0] for m in marks]), np.array([m[1] for m in marks])
    return sol, np.diff(np.concatenate([[0.0], t])), it


def per_phase(dt: np.ndarray, it: np.ndarray, every: int) -> tuple[float, float]:
    """Median time of a PSO iteration and of a Nelder-Mead phase (its iteration minus a PSO one)."""
    nm = it % every == 0
    swarm_it = float(np.median(dt[~nm]))
    return swarm_it, (float(np.median(dt[nm]) - swarm_it) if nm.any() else float("nan"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--iterations", type=int, default=55, help="swarm iterations per mode (>= 51: one NM phase)")
    ap.add_argument("--modes", default="sequential,lockstep,coarse")
    ap.add_argument("--coarse-rtol", type=float, default=1e-2)
    ap.add_argument("--coarse-fraction", type=float, default=0.9,
                    help="share of the paper budget the projection runs at the coarse tolerance")
    args = ap.parse_args()
    prep = prepare(args.subject)
    cfg = prep.problem
    tp = TrackingProblem(prep.plant, prep.window, cfg, prep.init, cfg.homotopy.coarse_intervals)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, cfg.smoothing)
    sw, n = cfg.swarm, cfg.swarm.iterations
    print(f"particles {sw.particles}, integrator rtol {sw.rtol:g} (JIT), NM every {sw.nelder_mead_every}: "
          f"global best + {sw.nelder_mead_particles} particles x {sw.nelder_mead_evals} evaluations")
    results = {}
    for mode in args.modes.split(","):
        run_cfg = cfg
        if mode == "coarse":
            run_cfg = cfg.model_copy(update={"swarm": sw.model_copy(update={
                "coarse_rtol": args.coarse_rtol, "coarse_iterations": args.iterations})})
        sol, dt, it = timed_run(prep, run_cfg, g.u, args.iterations, lockstep=mode != "sequential")
        swarm_it, nm_phase = per_phase(dt, it, sw.nelder_mead_every)
        results[mode] = (sol, swarm_it, nm_phase)
        full_it, full_nm = results.get("lockstep", (None, swarm_it, nm_phase))[1:]
        if mode == "coarse":   # coarse for a fraction of the budget, full accuracy (lockstep) for the rest
            k = int(args.coarse_fraction * n)
            projected = k * swarm_it + (n - k) * full_it + (n // sw.nelder_mead_every) * (
                args.coarse_fraction * nm_phase + (1 - args.coarse_fraction) * full_nm)
        else:
            projected = n * swarm_it + (n // sw.nelder_mead_every) * nm_phase
        print(f"[{mode:10s}] {swarm_it:.3f} s per PSO iteration ({swarm_it / sw.particles * 1000:.1f} ms per "
              f"simulation), {nm_phase:.1f} s per Nelder-Mead phase -> paper budget projected {projected / 60:.1f} min"
              f" | after {args.iterations} iterations: cost {sol.objective:.6g}, {sol.evaluations} evaluations, "
              f"{sol.wall_time_s:.1f} s", flush=True)
    _checks(results, prep, cfg, args)


def _checks(results: dict, prep, cfg, args) -> None:
    """Same seed, same particles: lockstep = sequential exactly; coarse vs full costs of the same particles."""
    if "sequential" in results and "lockstep" in results:
        a, b = results["sequential"][0], results["lockstep"][0]
        same = np.array_equal(a.u, b.u) and [h[1] for h in a.history] == [h[1] for h in b.history]
        print(f"lockstep vs sequential, same seed: identical history and result: {same}")
    if "coarse" in results:
        t_nodes = np.linspace(0.0, prep.window.window_s, cfg.controls.nodes)
        full = SwarmObjective(prep.plant, prep.window, cfg, prep.init, t_nodes)
        coarse = SwarmObjective(prep.plant, prep.window, cfg, prep.init, t_nodes, rtol=args.coarse_rtol,
                                atol=cfg.swarm.atol * args.coarse_rtol / cfg.swarm.rtol)
        P = np.vstack([r[0].u.ravel() for r in results.values()])
        fc, ff = coarse(P)[0], full(P)[0]
        print("same particles (each mode's result), cost at rtol "
              f"{args.coarse_rtol:g} vs {cfg.swarm.rtol:g}: " + ", ".join(f"{c:.6g} vs {f:.6g}" for c, f in zip(fc, ff))
              + f"; max relative difference {np.max(np.abs(fc - ff) / ff):.2e}")


if __name__ == "__main__":
    main()
