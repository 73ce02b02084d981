"""Dry tracking on the real trial: wall time, IPOPT iterations and errors for
N in {15, 89} elements per foot x {20, 50} mesh intervals (Radau IIA, staged homotopy).

    python benchmarks/solve.py [--subject subjects/opensim_subject01.yaml] [--elements 89 --intervals 50]
                               [--modes vm,compiled]

Preparation (data window, initial-state fit) is reported separately from the solve; the solve time
includes the forward-simulation check that decides `converged` (and any swarm rescue).
``--modes``: ``vm`` = CasADi's virtual machine, serial point evaluation, no JIT (SLIPOCP_NO_COMPILE=1,
SLIPOCP_THREADS=1: the code before issue 15), ``compiled`` = compiled + cached derivatives and
simulator over every core.  ``compile s`` = the compile time paid in that solve (0 with a warm
cache, $SLIPOCP_CACHE or ~/.cache/slipocp).  The last column checks the objective against the
first mode's (issue 15: unchanged to 1e-6 relative).
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import argparse
import os
import time
from pathlib import Path

from slipocp import compiled
from slipocp.tracking import track
from slipocp.evaluate import evaluate_dry
from slipocp.prepare import prepare

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--elements", default="15,89")
    ap.add_argument("--intervals", default="20,50")
    ap.add_argument("--modes", default="compiled", help="comma list of vm, compiled (see above)")
    args = ap.parse_args()
    print(f"{'mode':>8} {'N':>3} {'mesh':>4} {'prep s':>7} {'compile s':>9} {'solve s':>8} {'iters':>6}  stages (iters/s)"
          f"            {'rot RMSE':>8} {'shear':>6} {'normal':>6} {'max rot':>7} {'max sh':>6} {'max nr':>6} {'fwd':>5}"
          "  objective (rel. change)")
    runs = [(n, m, mode) for n in (int(x) for x in args.elements.split(","))
            for m in (int(x) for x in args.intervals.split(",")) for mode in args.modes.split(",")]
    first: dict = {}
    for n, m, mode in runs:
        os.environ["SLIPOCP_NO_COMPILE"] = "1" if mode == "vm" else "0"
        os.environ["SLIPOCP_THREADS"] = "1" if mode == "vm" else ""
        n_compiles = len(compiled.compile_log)
        t0 = time.perf_counter()
        prep = prepare(args.subject, [f"contact.elements_per_foot={n}", f"mesh.intervals={m}"])
        t_prep = time.perf_counter() - t0
        res = track(prep, progress=False)
        sol = res.sol
        ev = evaluate_dry(prep, sol, res.check)
        s = ev["errors"]["summary"]
        stages = " ".join(f"{st['iterations']}/{st['wall_time_s']:.1f}" for st in sol.stages)
        t_compile = sum(c["wall_time_s"] for c in compiled.compile_log[n_compiles:])
        ref = first.setdefault((n, m), sol.objective)
        print(f"{mode:>8} {n:3d} {m:4d} {t_prep:7.2f} {t_compile:9.1f} {sol.wall_time_s:8.2f} {sol.iterations:6d}  "
              f"{stages:26s} "
              f"{s['rotation_rmse_deg_max']:7.2f}d {s['shear_rmse_N_max']:5.1f}N {s['normal_rmse_N_max']:5.1f}N "
              f"{s['rotation_max_abs_deg']:6.2f}d {s['shear_max_abs_N']:5.1f}N {s['normal_max_abs_N']:5.1f}N "
              f"{ev['dynamic_consistency']['max_rms_deg']:4.2f}d  {res.status}  "
              f"{sol.objective:.10g} ({abs(sol.objective - ref) / abs(ref):.1e})",
              flush=True)


if __name__ == "__main__":
    main()
