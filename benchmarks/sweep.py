"""Slip trials: wall time of one trial and of the full sweep 1.00 -> 0.05 (96 trials), and the
tolerance check (halving rtol), on a dry run of the real trial at N = 89; then the end-to-end
``slipocp sweep`` command (a new process: imports, model, JIT load, trials, tables, figures, motions),
before/after in one run: the code at ``--before`` (a git revision, exported with ``git archive``;
default: the commit before issue 15's sweep work) and this checkout, each run ``--repeat`` times with
a warm compile cache (the first run of each may compile), alternating, so both see the same load.
The sweep.json files are compared: critical mu and every per-trial number.

    python benchmarks/sweep.py [RUN_DIR] [--before REV] [--repeat 3] [--command-only]
    (default RUN_DIR: solve the real trial first)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "8ec43c6"   # main before issue 15's sweep-command work


def trials(run: Path) -> None:
    """One trial and the 96-trial sweep, VM vs JIT; the tolerance check."""
    from slipocp.model.plant import Plant
    from slipocp.results.load import load_run
    from slipocp.slip.sweep import mu_values
    from slipocp.slip.trials import SlipStudy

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
        out = study.trials(mus)
        t_sweep = time.perf_counter() - t0
        print(f"jit={jit!s:5s} build {t_build:5.2f} s | one trial (1 thread): "
              + ", ".join(f"mu={m}: {t * 1000:.0f} ms" for m, t in zip((1.0, 0.5, 0.1), times))
              + f" | sweep of {len(mus)} trials on {study.sim.threads} threads: {t_sweep:.2f} s "
              f"({t_sweep / len(mus) * 1000:.1f} ms per trial), failed: {sum(not t.success for t in out)}")
    half = SlipStudy(plant, sol, subject.leading_leg, cfg.model_copy(update={"rtol": cfg.rtol / 2, "atol": cfg.atol / 2}))
    for mu in (1.0, 0.1):
        d = np.abs(study.trial(mu).q[2:] - half.trial(mu).q[2:]).max()
        print(f"tolerance check mu={mu}: rtol {cfg.rtol:g} vs {cfg.rtol / 2:g}: max joint-angle change {math.degrees(d):.4f} deg")


def export(rev: str, into: Path) -> Path:
    """The tree of ``rev`` as plain files (git archive), to run the 'before' command from."""
    into.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def run_command(tree: Path, run: Path) -> tuple[float, float, int, dict]:
    """``python -m slipocp sweep RUN --quiet`` from ``tree``: wall time, CPU time (user + system,
    its helper processes included: a load-independent measure of the work), exit code, sweep.json."""
    import resource

    before = set(run.iterdir())
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "slipocp", "sweep", str(run), "--quiet"], capture_output=True,
                          text=True, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    new = [p for p in set(run.iterdir()) - before if p.is_dir()]
    summary = json.loads((new[0] / "sweep.json").read_text()) if len(new) == 1 else {}
    for p in new:
        shutil.rmtree(p)
    if proc.returncode != 0:
        print(proc.stderr[-2000:])
    return wall, cpu, proc.returncode, summary


def compare(a: dict, b: dict) -> str:
    """Critical mu equal? The largest relative difference over every per-trial number."""
    def num(x):
        return float(x) if isinstance(x, str) and x in ("nan", "inf", "-inf") else x

    worst, where = 0.0, None
    for ra, rb in zip(a.get("trials", []), b.get("trials", [])):
        for k, x in ra.items():
            x, y = num(x), num(rb.get(k))
            if isinstance(x, float) and isinstance(y, float) and not (x == y or (math.isnan(x) and math.isnan(y))):
                d = abs(x - y) / max(abs(x), abs(y), 1e-300)
                if d > worst:
                    worst, where = d, f"mu={ra['mu']} {k}"
            elif not isinstance(x, float) and x != rb.get(k):
                return f"trial mu={ra.get('mu')} {k}: {x!r} vs {rb.get(k)!r}"
    same_n = len(a.get("trials", [])) == len(b.get("trials", []))
    return (f"critical mu {a.get('critical_mu')} vs {b.get('critical_mu')} "
            f"({'equal' if a.get('critical_mu') == b.get('critical_mu') else 'DIFFERENT'}), "
            f"{len(b.get('trials', []))} trials{'' if same_n else ' (COUNT DIFFERS)'}, "
            f"largest relative difference of a per-trial number {worst:.1e}{f' ({where})' if where else ''}")


def command(run: Path, before_rev: str, repeat: int) -> None:
    """Warm end-to-end ``slipocp sweep`` before/after, alternating; medians and the comparison."""
    with tempfile.TemporaryDirectory(prefix="slipocp-before-") as tmp:
        trees = {"before": export(before_rev, Path(tmp)), "after": ROOT}
        walls: dict = {k: [] for k in trees}
        cpus: dict = {k: [] for k in trees}
        last: dict = {}
        for label in trees:                   # warm-up: the compile cache, the OS file cache
            run_command(trees[label], run)
        for _ in range(repeat):
            for label, tree in trees.items():
                wall, cpu, code, summary = run_command(tree, run)
                walls[label].append(wall)
                cpus[label].append(cpu)
                last[label] = summary
                tm = summary.get("timing", {})
                print(f"`slipocp sweep` ({label}): {wall:.2f} s wall, {cpu:.2f} s CPU, exit {code}, critical mu "
                      f"{summary.get('critical_mu')}, build {tm.get('build_s', 0):.2f} s, trials {tm.get('trials_s', 0):.2f} s "
                      f"on {tm.get('threads')} threads", flush=True)
        b, a = (float(np.median(walls[k])) for k in ("before", "after"))
        cb, ca = (float(np.median(cpus[k])) for k in ("before", "after"))
        print(f"median of {repeat}: before {b:.2f} s wall / {cb:.2f} s CPU, after {a:.2f} s wall / {ca:.2f} s CPU "
              f"-> {b / a:.2f}x wall, {cb / ca:.2f}x CPU")
        print("sweep.json after vs before: " + compare(last["before"], last["after"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", nargs="?", type=Path, help="a converged dry run folder (default: solve the real trial)")
    ap.add_argument("--before", default=BEFORE, help=f"git revision of the 'before' code (default {BEFORE})")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--command-only", action="store_true", help="skip the in-process trial timings")
    args = ap.parse_args()
    run = args.run
    if run is None:
        from slipocp.pipelines import solve_dry

        run = solve_dry(ROOT / "subjects" / "opensim_subject01.yaml").folder
    if not args.command_only:
        trials(run)
    command(Path(run), args.before, args.repeat)


if __name__ == "__main__":
    main()
