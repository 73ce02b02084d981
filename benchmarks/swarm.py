"""The paper's swarm: time per iteration (30 forward simulations), per Nelder-Mead phase, and the
projected time of the paper's 5000 x 30 budget, on the real trial (N = 89).

    python benchmarks/swarm.py [--iterations 60] [--subject subjects/opensim_subject01.yaml]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import argparse
import time
from pathlib import Path

import numpy as np

from slipocp.guess import data_guess
from slipocp.problem import TrackingProblem
from slipocp.swarm import run_swarm
from slipocp.prepare import prepare

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--iterations", type=int, default=60)
    args = ap.parse_args()
    prep = prepare(args.subject)
    cfg = prep.problem
    tp = TrackingProblem(prep.plant, prep.window, cfg, prep.init, cfg.homotopy.coarse_intervals)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, cfg.smoothing)
    marks = []
    t0 = time.perf_counter()
    sol = run_swarm(prep.plant, prep.window, cfg, prep.init, g.u, iterations=args.iterations,
                    progress=lambda st: marks.append((st.iteration, time.perf_counter() - t0, st.evaluations)),
                    stop_when_acceptable=False)
    t, it = np.array([m[1] for m in marks]), np.array([m[0] for m in marks])
    dt = np.diff(np.concatenate([[0.0], t]))
    nm = it % cfg.swarm.nelder_mead_every == 0
    swarm_it = float(np.median(dt[~nm]))
    nm_phase = float(np.median(dt[nm]) - swarm_it) if nm.any() else float("nan")
    n = cfg.swarm.iterations
    projected = n * swarm_it + (n // cfg.swarm.nelder_mead_every) * (nm_phase if np.isfinite(nm_phase) else 0)
    print(f"particles {cfg.swarm.particles}, integrator rtol {cfg.swarm.rtol:g} (JIT), threads 2")
    print(f"time per swarm iteration ({cfg.swarm.particles} forward simulations): {swarm_it:.3f} s "
          f"({swarm_it / cfg.swarm.particles * 1000:.1f} ms per simulation)")
    print(f"time per Nelder-Mead phase (global best + {cfg.swarm.nelder_mead_particles} particles, "
          f"{cfg.swarm.nelder_mead_evals} evaluations each): {nm_phase:.1f} s")
    print(f"projected paper budget ({n} iterations x {cfg.swarm.particles} particles, NM every "
          f"{cfg.swarm.nelder_mead_every}): {projected / 60:.1f} min")
    print(f"after {args.iterations} iterations: best eq. 3 cost {sol.objective:.4g}, {sol.evaluations} evaluations, "
          f"{t[-1]:.1f} s")


if __name__ == "__main__":
    main()
