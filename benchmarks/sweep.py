"""Slip trials: wall time of one trial and of the full sweep 1.00 -> 0.05 (96 trials), and the
tolerance check (halving rtol), on a dry run of the real trial at N = 89; then the end-to-end
``slipocp sweep`` command (new process: imports, model, JIT load, trials, tables, figures) without
compilation (SLIPOCP_NO_COMPILE=1, the "before") and with the compile cache (twice: the first may
compile, the second is warm).

    python benchmarks/sweep.py [RUN_DIR]     (default: solve the real trial first)
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import numpy as np

from slipocp.plant import Plant
from slipocp.results.load import load_run
from slipocp.slip_study import SlipStudy
from slipocp.sweep import mu_values

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    if len(sys.argv) > 1:
        run = Path(sys.argv[1])
    else:
        from slipocp.jobs.solve import solve

        run, _ = solve(ROOT / "subjects" / "opensim_subject01.yaml", quiet=True)
    subject, problem, sol, _ = load_run(run)
    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    cfg = problem.slip
    mus = list(mu_values(cfg))
    for jit in (False, True):
        t0 = time.perf_counter()
        study = SlipStudy(plant, sol, subject.leading_leg, cfg.model_copy(update={"jit": jit}))
        t_build = time.perf_counter() - t0
        times = []
        for mu in (1.0, 0.5, 0.1):
            t0 = time.perf_counter()
            study.trial(mu)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        trials = study.trials(mus)
        t_sweep = time.perf_counter() - t0
        print(f"jit={jit!s:5s} build {t_build:5.2f} s | one trial (1 thread): "
              + ", ".join(f"mu={m}: {t * 1000:.0f} ms" for m, t in zip((1.0, 0.5, 0.1), times))
              + f" | sweep of {len(mus)} trials on {study.sim.threads} threads: {t_sweep:.2f} s "
              f"({t_sweep / len(mus) * 1000:.1f} ms per trial), failed: {sum(not t.success for t in trials)}")
    half = SlipStudy(plant, sol, subject.leading_leg, cfg.model_copy(update={"rtol": cfg.rtol / 2, "atol": cfg.atol / 2}))
    for mu in (1.0, 0.1):
        d = np.abs(study.trial(mu).q[2:] - half.trial(mu).q[2:]).max()
        print(f"tolerance check mu={mu}: rtol {cfg.rtol:g} vs {cfg.rtol / 2:g}: max joint-angle change {math.degrees(d):.4f} deg")
    command(run)


def command(run: Path) -> None:
    """Wall time of the whole ``slipocp sweep RUN`` command, and its critical mu, per mode."""
    import json

    for label, env in (("no compile", {"SLIPOCP_NO_COMPILE": "1"}), ("compiled, 1st", {}), ("compiled, warm", {})):
        before = set(run.iterdir())
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "slipocp", "sweep", str(run), "--quiet"], capture_output=True,
                              text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT), **env})
        wall = time.perf_counter() - t0
        new = [p for p in set(run.iterdir()) - before if p.is_dir()]
        crit = json.loads((new[0] / "sweep.json").read_text()).get("critical_mu") if new else None
        print(f"`slipocp sweep` end to end ({label}): {wall:.1f} s, exit {proc.returncode}, critical mu {crit}")
        for p in new:
            shutil.rmtree(p)


if __name__ == "__main__":
    main()
