"""Muscle-driven runs (issue 27): wall time of the muscle-driven dry solve (from a converged torque-driven run
of the real trial: problem build, IPOPT stages, the excitation-replay verdict) and of a 96-trial muscle
sweep (mu 1.00 -> 0.05) beside the torque replay's, plus the replay's tolerance check (rtol and atol
halved: the largest change of a leading-leg angle over the sweep).

    python benchmarks/muscles.py [RUN_DIR] [--set muscles.KEY=VALUE ...] [--no-solve MUSCLE_DIR]
    (default RUN_DIR: solve the real trial first; the muscle run is written into RUN_DIR/muscles-bench[-n])

Timings depend on the machine's load: the script prints `os.getloadavg()` beside them.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load() -> str:
    return "load average " + " ".join(f"{x:.1f}" for x in os.getloadavg())


def solve(run: Path, overrides: list) -> Path:
    from slipocp.pipelines.muscles import solve_muscle_dry

    t0 = time.perf_counter()
    mr = solve_muscle_dry(run, overrides, name="muscles-bench", log=lambda m: print(m, file=sys.stderr))
    wall = time.perf_counter() - t0
    s = mr.summary
    print(f"muscle-driven dry solve: {s['status']} in {wall:.0f} s wall ({load()})")
    for st in s["solve"]["stages"]:
        t = st["timing"]
        print(f"  stage '{st['stage']}': {st['status']}, {st['iterations']} iterations, {st['wall_time_s']:.0f} s "
              f"(functions {t.get('functions_s', 0):.0f} s, linear solver {t.get('linear_solver_s', 0):.0f} s)")
    print(f"  problem build + start {s['solve']['build_s']:.1f} s, verdict (excitation replay) "
          f"{s['timing']['verdict_s']:.1f} s, NLP {s['solve']['nlp']['n_x']} variables")
    c = s["comparison_with_torque_driven"]
    print("  tracking worst RMSE muscle/torque: " + ", ".join(f"{g} {v['muscles']:.2f}/{v['torques']:.2f}"
                                                                for g, v in c["worst_by_group"].items()))
    return mr.folder


def sweeps(muscle_dir: Path) -> None:
    from slipocp.results.muscles import load_muscle_run
    from slipocp.slip.muscle_sweep import muscle_study, torque_study
    from slipocp.slip.sweep import mu_values

    _, problem, _, summary = load_muscle_run(muscle_dir)
    cfg = problem.slip
    mus = list(mu_values(cfg))
    for label, build in (("torque replay", lambda c: torque_study(Path(summary["torque_run"]), c)[1]),
                         ("excitation replay", lambda c: muscle_study(muscle_dir, c)[3])):
        t0 = time.perf_counter()
        study = build(cfg)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = study.trials(mus)
        wall = time.perf_counter() - t0
        print(f"{label}: build {t_build:.1f} s (JIT {study.sim.jit}), {len(mus)} trials on {study.sim.threads} threads "
              f"in {wall:.1f} s ({wall / len(mus) * 1000:.0f} ms per trial), failed {sum(not t.success for t in out)} "
              f"({load()})")
    study = muscle_study(muscle_dir, cfg)[3]
    half = muscle_study(muscle_dir, cfg.model_copy(update={"rtol": cfg.rtol / 2, "atol": cfg.atol / 2}))[3]
    worst = 0.0
    for mu in (1.0, 0.3, 0.13, 0.1, 0.05):
        a, b = study.trial(mu), half.trial(mu)
        worst = max(worst, float(np.degrees(np.abs(a.q[2:] - b.q[2:]).max())))
    print(f"excitation replay tolerance check: rtol/atol halved moves an angle by at most {worst:.4f} deg")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", nargs="?", type=Path, help="a converged torque-driven dry run of the real trial")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--no-solve", type=Path, default=None, help="time only the sweeps of this muscle run")
    a = ap.parse_args()
    if a.no_solve is not None:
        sweeps(a.no_solve)
        return
    run = a.run
    if run is None:
        from slipocp.pipelines import solve_dry

        t0 = time.perf_counter()
        dry = solve_dry(ROOT / "subjects" / "opensim_subject01.yaml")
        print(f"torque-driven dry solve: {dry.status} in {time.perf_counter() - t0:.0f} s ({load()})")
        run = dry.folder
    sweeps(solve(run, a.overrides))


if __name__ == "__main__":
    main()
