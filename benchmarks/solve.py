"""Dry tracking on the real trial: wall time, IPOPT iterations and errors for
N in {15, 89} elements per foot x {20, 50} mesh intervals (Radau IIA, staged homotopy).

    python benchmarks/solve.py [--subject subjects/opensim_subject01.yaml]

Preparation (data window, initial-state fit) is reported separately from the solve; the solve time
includes the forward-simulation check that decides `converged` (and any swarm rescue).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from slipocp.tracking import track
from slipocp.evaluate import evaluate_dry
from slipocp.prepare import prepare

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--elements", default="15,89")
    ap.add_argument("--intervals", default="20,50")
    args = ap.parse_args()
    print(f"{'N':>3} {'mesh':>4} {'prep s':>7} {'solve s':>8} {'iters':>6}  stages (iters/s)            "
          f"{'rot RMSE':>8} {'shear':>6} {'normal':>6} {'max rot':>7} {'max sh':>6} {'max nr':>6} {'fwd':>5}")
    for n in (int(x) for x in args.elements.split(",")):
        for m in (int(x) for x in args.intervals.split(",")):
            t0 = time.perf_counter()
            prep = prepare(args.subject, [f"contact.elements_per_foot={n}", f"mesh.intervals={m}"])
            t_prep = time.perf_counter() - t0
            res = track(prep, progress=False)
            sol = res.sol
            ev = evaluate_dry(prep, sol, res.check)
            s = ev["errors"]["summary"]
            stages = " ".join(f"{st['iterations']}/{st['wall_time_s']:.1f}" for st in sol.stages)
            print(f"{n:3d} {m:4d} {t_prep:7.2f} {sol.wall_time_s:8.2f} {sol.iterations:6d}  {stages:26s} "
                  f"{s['rotation_rmse_deg_max']:7.2f}d {s['shear_rmse_N_max']:5.1f}N {s['normal_rmse_N_max']:5.1f}N "
                  f"{s['rotation_max_abs_deg']:6.2f}d {s['shear_max_abs_N']:5.1f}N {s['normal_max_abs_N']:5.1f}N "
                  f"{ev['dynamic_consistency']['max_rms_deg']:4.2f}d  {res.status}",
                  flush=True)


if __name__ == "__main__":
    main()
