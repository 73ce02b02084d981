"""Dry tracking on the real trial: wall time, IPOPT iterations, errors and where the time goes, for
N in {15, 89} elements per foot x {20, 50} mesh intervals (Radau IIA, staged homotopy).

    python benchmarks/solve.py [--subject subjects/opensim_subject01.yaml] [--elements 89 --intervals 50]
                               [--modes vm,compiled] [--variants "base;homotopy.coarse_intervals=0"]
                               [--no-write]

Each run is the `slipocp solve` job step by step (slipocp/jobs/solve.py), each step timed:
``prepare`` (config + model + plant, trial window, initial-state fit), the homotopy stages, the
forward-simulation verdict, the swarm rescue (when the first solve is not converged), evaluation and
writing the run folder (into a temporary directory, figures included; ``--no-write`` skips it).

``--modes``: ``vm`` = CasADi's virtual machine, serial point evaluation, no JIT (SLIPOCP_NO_COMPILE=1,
SLIPOCP_THREADS=1: the code before issue 15), ``compiled`` = compiled + cached derivatives and
simulator over every core, compiled before use on a miss (SLIPOCP_NO_COMPILE=0), ``default`` = the
shipped setting (NLP on the VM until a background compile has cached it, slipocp/codegen/compiled.py).  ``compile s`` = compile time paid in that run (0 with
a warm cache, $SLIPOCP_CACHE or ~/.cache/slipocp).  ``--variants``: ';'-separated lists of ``--set``
overrides (',' between overrides; ``base`` = none), each run in every mode - compare the stage plan or
IPOPT options in one run.  The last column of the first table checks the objective against the first
run's of the same N and mesh (issue 15: unchanged to 1e-6 relative).

The breakdown table (one row per stage) splits IPOPT's wall time into function evaluations (CasADi's
own timers: objective, gradient, constraints, Jacobian, Hessian), the linear solver (IPOPT's timing
statistics: the primal-dual system solves, i.e. MUMPS factorizations, inertia corrections included, and
back-solves) and the rest of IPOPT; ``ms/it`` = IPOPT's wall time per iteration.  ``CPU`` = the same in
CPU seconds of this process (every thread): on a shared, loaded machine compare these, not wall times.  ``setup`` = the stage's mesh/targets + start (``guess``: a forward simulation on a new
mesh) + symbolic NLP build and compiled-code lookup + nlpsol construction.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

T_IMPORT0 = time.perf_counter()
import argparse  # noqa: E402
import os  # noqa: E402
import tempfile  # noqa: E402

from slipocp.codegen import compiled  # noqa: E402
from slipocp.config import load_run_config, resolved_config  # noqa: E402
from slipocp.data import extract_window, load_trial  # noqa: E402
from slipocp.model.planar import foot_x_function  # noqa: E402
from slipocp.model.plant import Plant  # noqa: E402
from slipocp.ocp.guess import fit_initial_state  # noqa: E402
from slipocp.results import RunFolder  # noqa: E402
from slipocp.results.dry import save_solution, write_dry_results  # noqa: E402
from slipocp.tracking.evaluate import dry_summary, evaluate_dry  # noqa: E402
from slipocp.tracking.prepare import Prepared  # noqa: E402
from slipocp.tracking.track import track  # noqa: E402

T_IMPORT = time.perf_counter() - T_IMPORT0
ROOT = Path(__file__).resolve().parents[1]


def timed_prepare(subject_file, overrides) -> tuple[Prepared, dict]:
    """slipocp.tracking.prepare.prepare, step by step, each step timed [s]."""
    t0 = time.perf_counter()
    subject, problem = load_run_config(subject_file, overrides)
    plant = Plant(subject, problem.controls.joints)
    t1 = time.perf_counter()
    foot_x = foot_x_function(plant.pm)
    window = extract_window(load_trial(subject, foot_x), subject, foot_x)
    t2 = time.perf_counter()
    init = fit_initial_state(plant, window, problem.smoothing, problem.initial_state.fit,
                             problem.initial_state.regularization, problem.initial_state.leading_foot_x_scale_m)
    t3 = time.perf_counter()
    return (Prepared(subject, problem, plant, window, init, t3 - t0),
            {"model_s": t1 - t0, "window_s": t2 - t1, "init_fit_s": t3 - t2})


def timed_write(prep, tracked, ev, out=None) -> tuple[float, Path]:
    """The run folder of `slipocp solve` (files, figures, summary.json) under ``out`` (default a
    temporary directory, removed) -> (seconds, folder)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="slipocp_bench_") as tmp:
        run = RunFolder(prep.subject.name, "dry", out or tmp, None)
        with run:
            run.write_config(resolved_config(prep.subject, prep.problem))
            summary = dry_summary(prep, tracked.sol, ev, run.run_id, tracked)
            write_dry_results(run, prep, tracked.sol, ev)
            save_solution(run, tracked.sol)
            run.write_json("summary.json", summary)
            run.finish(summary["status"])
    return time.perf_counter() - t0, run.final


HEAD = (f"{'mode':>8} {'variant':>10} {'N':>3} {'mesh':>4} {'prep s':>6} {'compile s':>9} {'solve s':>7} "
        f"{'iters':>5}  {'stages (iters/s)':26s} {'rot RMSE':>8} {'shear':>6} {'normal':>6} {'fwd':>5}  status     "
        "objective (rel. change)")
BHEAD = (f"  {'stage':34s} {'it':>4} {'setup':>6} ({'guess':>5} {'build':>5} {'nlpsol':>6}) {'ipopt':>6} = "
         f"{'funcs':>6} + {'linsol':>6} + {'other':>6}  {'ms/it':>6}  funcs: {'hess':>5} {'jac_g':>5} "
         f"{'grad_f':>6} {'f+g':>5}  |  CPU: {'ipopt':>6} {'linsol':>6} {'ms/it':>6}")


def breakdown(variant_label: str, prep_t: dict, tracked, t_eval: float, t_write) -> None:
    """Where the run's time went: preparation, every stage, verdict, rescue, evaluation, writing."""
    print(f"  [{variant_label}] imports {T_IMPORT:.2f} s (once per process); prepare: model+plant "
          f"{prep_t['model_s']:.2f}, window {prep_t['window_s']:.2f}, initial-state fit {prep_t['init_fit_s']:.2f} s")
    print(BHEAD)
    for st in tracked.sol.stages:
        t = st.get("timing", {})
        fn = t.get("per_function_s", {})
        setup = t.get("problem_s", 0) + t.get("guess_s", 0) + t.get("build_s", 0) + t.get("setup_s", 0)
        it = max(st["iterations"], 1)
        name = f"{st['stage']} ({st['intervals']})"
        print(f"  {name:34s} {st['iterations']:4d} {setup:6.2f} ({t.get('guess_s', 0):5.2f} {t.get('build_s', 0):5.2f} "
              f"{t.get('setup_s', 0):6.2f}) {t.get('solve_s', 0):6.2f} = {t.get('functions_s', 0):6.2f} + "
              f"{t.get('linear_solver_s', 0):6.2f} + {t.get('other_s', 0):6.2f}  {1e3 * t.get('solve_s', 0) / it:6.1f}"
              f"  funcs: {fn.get('hess_l', 0):5.2f} {fn.get('jac_g', 0):5.2f} {fn.get('grad_f', 0):6.2f} "
              f"{fn.get('f', 0) + fn.get('g', 0):5.2f}  |       {t.get('cpu_s', 0):6.2f} "
              f"{t.get('ipopt', {}).get('pd_system_cpu_s', 0):6.2f} {1e3 * t.get('cpu_s', 0) / it:6.1f}")
    tm = tracked.timing
    write = "skipped" if t_write is None else f"{t_write:.2f} s"
    print(f"  verdict (forward simulation) {tm.get('verdict_s', 0):.2f} s, swarm rescue {tm.get('rescue_s', 0):.2f} s"
          f"{' (needed)' if tracked.rescue.get('needed') else ''}, weight tuning {tm.get('tuning_s', 0):.2f} s, "
          f"evaluate {t_eval:.2f} s, writing {write}", flush=True)


def variants(text: str) -> list[tuple[str, list[str]]]:
    out = []
    for k, v in enumerate(x.strip() for x in text.split(";")):
        sets = [] if v in ("", "base") else [s.strip() for s in v.split(",") if s.strip()]
        out.append(("base" if not sets else f"v{k}", sets))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--elements", default="15,89")
    ap.add_argument("--intervals", default="20,50")
    ap.add_argument("--modes", default="compiled", help="comma list of vm, compiled, default (see above)")
    ap.add_argument("--variants", default="base", help="';'-separated override lists (see above)")
    ap.add_argument("--no-write", action="store_true", help="skip writing the run folder")
    ap.add_argument("--out", help="keep the run folders under this results root (default: a temporary one)")
    args = ap.parse_args()
    vs = variants(args.variants)
    for label, sets in vs:
        if sets:
            print(f"variant {label}: {' '.join(sets)}")
    runs = [(n, m, mode, v) for n in (int(x) for x in args.elements.split(","))
            for m in (int(x) for x in args.intervals.split(",")) for v in vs for mode in args.modes.split(",")]
    first: dict = {}
    for n, m, mode, (label, sets) in runs:
        os.environ["SLIPOCP_NO_COMPILE"] = {"vm": "1", "compiled": "0"}.get(mode, "")
        os.environ["SLIPOCP_THREADS"] = "1" if mode == "vm" else ""
        n_compiles, n_background = len(compiled.compile_log), len(compiled.background_log)
        prep, prep_t = timed_prepare(args.subject, [f"contact.elements_per_foot={n}", f"mesh.intervals={m}", *sets])
        res = track(prep, progress=False)
        sol = res.sol
        t0 = time.perf_counter()
        ev = evaluate_dry(prep, sol, res.check)
        t_eval = time.perf_counter() - t0
        t_write, folder = (None, None) if args.no_write else timed_write(prep, res, ev, args.out)
        s = ev["errors"]["summary"]
        stages = " ".join(f"{st['iterations']}/{st['wall_time_s']:.1f}" for st in sol.stages)
        t_compile = sum(c["wall_time_s"] for c in compiled.compile_log[n_compiles:])
        ref = first.setdefault((n, m), sol.objective)
        print(HEAD)
        print(f"{mode:>8} {label:>10} {n:3d} {m:4d} {prep.seconds:6.2f} {t_compile:9.1f} {sol.wall_time_s:7.2f} "
              f"{sol.iterations:5d}  {stages:26s} "
              f"{s['rotation_rmse_deg_max']:7.2f}d {s['shear_rmse_N_max']:5.1f}N {s['normal_rmse_N_max']:5.1f}N "
              f"{ev['dynamic_consistency']['max_rms_deg']:4.2f}d  {res.status:10s} "
              f"{sol.objective:.10g} ({abs(sol.objective - ref) / abs(ref):.1e})", flush=True)
        breakdown(label, prep_t, res, t_eval, t_write)
        if args.out:
            print(f"  run folder: {folder}")
        for c in compiled.compile_log[n_compiles:]:
            units = ", ".join(f"{k} {v:.1f} s" for k, v in c.get("units_s", {}).items())
            print(f"  compiled {c['tag']}: {c['wall_time_s']:.1f} s wall{f' (units: {units})' if units else ''}")
        for bg in compiled.background_log[n_background:]:
            print(f"  background compile started: {bg['tag']} {bg['key']} (pid {bg['pid']}; used from the next run)")


if __name__ == "__main__":
    main()
