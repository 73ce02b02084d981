"""Dry tracking: iterations, wall and CPU time, errors and where the time goes, per solver
configuration, on the default subjects - and a guard against silent regressions (issue 26).

    python benchmarks/solve.py                       # real trial + subject 1: this commit's default, the
                                                     # previous commit, IPOPT+MUMPS and FATROP on the
                                                     # stage-wise formulation, one table each
    python benchmarks/solve.py --check               # the default subjects against benchmarks/solve_baseline.json
    python benchmarks/solve.py --check --record      # ... and record this commit's figures as the new baseline
    python benchmarks/solve.py --configs default,fatrop --subjects real --repeat 3 [--modes vm,compiled]
                               [--previous main] [--variants "base;homotopy.coarse_intervals=0"] [--no-write]

Configurations (``--configs``): ``default`` = the problem file as shipped; ``stagewise`` = the same on
the stage-wise formulation with IPOPT + MUMPS (solver.formulation=stagewise); ``fatrop`` = FATROP on
it (solver.name=fatrop; IPOPT the fallback); ``previous`` = the commit ``--previous`` (default
f3ecc54, the one before issue 26) extracted with ``git archive`` into a temporary folder and run
with its own benchmarks/solve.py in a child process (its own problem file and code; the subjects'
data paths pointed at this checkout's ../shared).

Each run is the `slipocp solve` job step by step (slipocp/jobs/solve.py), each step timed:
``prepare`` (config + model + plant, trial window, initial-state fit), the homotopy stages, the
forward-simulation verdict, the swarm rescue (when the first solve is not converged), evaluation and
writing the run folder (into a temporary directory, figures included; ``--no-write`` skips it).

``--modes``: ``vm`` = CasADi's virtual machine, serial point evaluation, no JIT (SLIPOCP_NO_COMPILE=1,
SLIPOCP_THREADS=1: the code before issue 15), ``compiled`` = compiled + cached derivatives and
simulator over every core, compiled before use on a miss (SLIPOCP_NO_COMPILE=0), ``default`` = the
shipped setting (NLP on the VM, simulators compiled; slipocp/codegen/compiled.py).  ``compile s`` =
compile time paid in that run (0 with a warm cache, $SLIPOCP_CACHE or ~/.cache/slipocp).
``--variants``: ';'-separated lists of ``--set`` overrides (',' between overrides; ``base`` = none),
each run in every mode.  ``--repeat K``: K runs of each, the table shows every run and the summary
the median wall time.  The last column of the first table checks the objective against the first
run's of the same subject (1e-4 relative is the issue's bar).

The breakdown table (one row per solver call) splits its wall time into function evaluations
(CasADi's own timers: objective, gradient, constraints, Jacobian, Hessian), the linear solver
(IPOPT: its timing statistics of the primal-dual system solves, i.e. MUMPS factorizations, inertia
corrections included, and back-solves; FATROP: its search-direction time, the Riccati recursion) and
the rest; ``ms/it`` = the solver's wall time per iteration.  ``CPU`` = the same in CPU seconds of
this process (every thread): on a shared, loaded machine compare these, not wall times.  ``setup`` =
the stage's mesh/targets + start (``guess``) + symbolic NLP build and compiled-code lookup + nlpsol
construction.

``--check``: the default configuration on the default subjects (real trial, subject 1, subject 2;
each as its subject file says, default mode), compared with ``benchmarks/solve_baseline.json``: every figure that moved is printed (total
and per-stage iterations, status, objective, worst rotation / shear / normal RMSE, CoP RMSE per foot,
leading hip and knee moments vs inverse dynamics) and the exit status is 1 when one got worse -
more iterations than the baseline's + 10 %, an objective 1e-4 relative higher, an error figure more
than 1 % (and 0.01 in its unit) higher, or a status other than converged.  A benchmark, not a timed
test: quote its output in every closing note that touches the solver, the fit or the defaults.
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


HEAD = (f"{'config':>9} {'mode':>8} {'variant':>8} {'subject':>9} {'prep s':>6} {'compile s':>9} {'solve s':>7} "
        f"{'CPU s':>6} {'iters':>5}  {'stages (iters/s)':30s} {'rot RMSE':>8} {'shear':>6} {'normal':>6} {'fwd':>5}  "
        "status     objective (rel. change)")
BHEAD = (f"  {'stage':44s} {'it':>4} {'setup':>6} ({'guess':>5} {'build':>5} {'nlpsol':>6}) {'solver':>6} = "
         f"{'funcs':>6} + {'linsol':>6} + {'other':>6}  {'ms/it':>6}  funcs: {'hess':>5} {'jac_g':>5} "
         f"{'grad_f':>6} {'f+g':>5}  |  CPU: {'solver':>6} {'linsol':>6} {'ms/it':>6}")

#: subject shorthands of --subjects
SUBJECTS = {"real": "opensim_subject01", "subject1": "subject1", "subject2": "subject2"}
#: the configurations of --configs: overrides of this checkout's problem file
CONFIGS = {"default": [], "stagewise": ["solver.formulation=stagewise"], "fatrop": ["solver.name=fatrop"]}
BASELINE = ROOT / "benchmarks" / "solve_baseline.json"


def breakdown(label: str, prep_t: dict, tracked, t_eval: float, t_write) -> None:
    """Where the run's time went: preparation, every solver call, verdict, rescue, evaluation, writing."""
    print(f"  [{label}] imports {T_IMPORT:.2f} s (once per process); prepare: model+plant "
          f"{prep_t['model_s']:.2f}, window {prep_t['window_s']:.2f}, initial-state fit {prep_t['init_fit_s']:.2f} s")
    print(BHEAD)
    for st in tracked.sol.stages:
        t = st.get("timing", {})
        fn = t.get("per_function_s", {})
        setup = t.get("problem_s", 0) + t.get("guess_s", 0) + t.get("build_s", 0) + t.get("setup_s", 0)
        it = max(st["iterations"], 1)
        name = f"{st['stage']} ({st['intervals']}){' ' + st['solver'] if st.get('solver') else ''}"
        lin_cpu = t.get("ipopt", {}).get("pd_system_cpu_s", t.get("linear_solver_s", 0))
        print(f"  {name:44s} {st['iterations']:4d} {setup:6.2f} ({t.get('guess_s', 0):5.2f} {t.get('build_s', 0):5.2f} "
              f"{t.get('setup_s', 0):6.2f}) {t.get('solve_s', 0):6.2f} = {t.get('functions_s', 0):6.2f} + "
              f"{t.get('linear_solver_s', 0):6.2f} + {t.get('other_s', 0):6.2f}  {1e3 * t.get('solve_s', 0) / it:6.1f}"
              f"  funcs: {fn.get('hess_l', 0):5.2f} {fn.get('jac_g', 0):5.2f} {fn.get('grad_f', 0):6.2f} "
              f"{fn.get('f', 0) + fn.get('g', 0):5.2f}  |       {t.get('cpu_s', 0):6.2f} "
              f"{lin_cpu:6.2f} {1e3 * t.get('cpu_s', 0) / it:6.1f}")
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


def figures(ev: dict, sol, status: str) -> dict:
    """The figures --check compares: iterations, status, objective and the error figures - against the
    smoothed targets the solver tracked (the keys the baseline had before issue 28B, comparable across
    commits) and against the raw files (``raw_*``: what summary.json reports since)."""
    ids = ((ev.get("moments_vs_id") or {}).get("joints") or {})
    out = {"iterations": int(sol.iterations), "stage_iterations": [int(st["iterations"]) for st in sol.stages],
           "status": status, "objective": float(sol.objective)}
    sources = [("", ev.get("errors_smoothed_targets") or ev["errors"], ev.get("cop_error_smoothed_targets")
                or ev.get("cop_error") or {})]
    if "errors_smoothed_targets" in ev:
        sources.append(("raw_", ev["errors"], ev.get("cop_error") or {}))
    for prefix, errors, cop in sources:
        s = errors["summary"]
        out.update({f"{prefix}rotation_rmse_deg": float(s["rotation_rmse_deg_max"]),
                    f"{prefix}shear_rmse_N": float(s["shear_rmse_N_max"]),
                    f"{prefix}normal_rmse_N": float(s["normal_rmse_N_max"])})
        for side in ("l", "r"):
            if isinstance(cop.get(side), dict) and cop[side].get("rmse_m") is not None:
                out[f"{prefix}cop_{side}_rmse_cm"] = 100.0 * float(cop[side]["rmse_m"])
    for role in ("leading_hip", "leading_knee"):
        if role in ids:
            out[f"{role}_vs_id_Nm"] = float(ids[role]["rmse_Nm"])
    return out


def run_once(config: str, mode: str, subject: str, sets: list, args) -> dict:
    """One `slipocp solve` of this checkout, step by step, with its tables printed; -> its figures."""
    os.environ["SLIPOCP_NO_COMPILE"] = {"vm": "1", "compiled": "0"}.get(mode, "")
    os.environ["SLIPOCP_THREADS"] = "1" if mode == "vm" else ""
    n_compiles, n_background = len(compiled.compile_log), len(compiled.background_log)
    sizes = [] if args.check else [f"contact.elements_per_foot={args.elements}", f"mesh.intervals={args.intervals}"]
    over = [*sizes, *CONFIGS[config], *sets]
    prep, prep_t = timed_prepare(ROOT / "subjects" / f"{SUBJECTS[subject]}.yaml", over)
    c0 = time.process_time()
    res = track(prep, progress=False)
    cpu = time.process_time() - c0
    sol = res.sol
    t0 = time.perf_counter()
    ev = evaluate_dry(prep, sol, res.check)
    t_eval = time.perf_counter() - t0
    t_write, folder = (None, None) if args.no_write else timed_write(prep, res, ev, args.out)
    s = ev["errors"]["summary"]
    stages = " ".join(f"{st['iterations']}/{st['wall_time_s']:.1f}" for st in sol.stages)
    t_compile = sum(c["wall_time_s"] for c in compiled.compile_log[n_compiles:])
    ref = FIRST.setdefault(subject, sol.objective)
    print(HEAD)
    print(f"{config:>9} {mode:>8} {sets and 'var' or 'base':>8} {subject:>9} {prep.seconds:6.2f} {t_compile:9.1f} "
          f"{sol.wall_time_s:7.2f} {cpu:6.2f} {sol.iterations:5d}  {stages:30s} "
          f"{s['rotation_rmse_deg_max']:7.2f}d {s['shear_rmse_N_max']:5.1f}N {s['normal_rmse_N_max']:5.1f}N "
          f"{ev['dynamic_consistency']['max_rms_deg']:4.2f}d  {res.status:10s} "
          f"{sol.objective:.10g} ({abs(sol.objective - ref) / abs(ref):.1e})", flush=True)
    breakdown(f"{config}, {subject}", prep_t, res, t_eval, t_write)
    if args.out:
        print(f"  run folder: {folder}")
    for c in compiled.compile_log[n_compiles:]:
        units = ", ".join(f"{k} {v:.1f} s" for k, v in c.get("units_s", {}).items())
        print(f"  compiled {c['tag']}: {c['wall_time_s']:.1f} s wall{f' (units: {units})' if units else ''}")
    for bg in compiled.background_log[n_background:]:
        print(f"  background compile started: {bg['tag']} {bg['key']} (pid {bg['pid']}; used from the next run)")
    return {**figures(ev, sol, res.status), "solve_s": sol.wall_time_s, "cpu_s": cpu}


FIRST: dict = {}


def run_previous(commit: str, subject: str, args) -> None:
    """The commit's own benchmarks/solve.py on its own tree (git archive into a temporary folder),
    its subject files pointed at this checkout's ../shared data; its tables printed as they come."""
    import subprocess

    with tempfile.TemporaryDirectory(prefix="slipocp_prev_") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        shared = str(ROOT.parent / "shared") + "/"
        for f in Path(tmp, "subjects").glob("*.yaml"):
            f.write_text(f.read_text().replace("../../shared/", shared))
        cmd = [sys.executable, str(Path(tmp) / "benchmarks" / "solve.py"), "--subject",
               str(Path(tmp) / "subjects" / f"{SUBJECTS[subject]}.yaml"), "--elements", str(args.elements),
               "--intervals", str(args.intervals), "--modes", "default", "--no-write"]
        print(f"previous commit {commit} ({subject}): {' '.join(cmd[1:2])} ...", flush=True)
        env = {**os.environ, "SLIPOCP_NO_COMPILE": "", "SLIPOCP_THREADS": ""}
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, env=env)
        print("\n".join(ln for ln in proc.stdout.splitlines() if "Warning" not in ln))
        if proc.returncode != 0:
            print(f"  previous commit failed: {proc.stderr.strip()[-800:]}")


def check(args) -> int:
    """--check: the default configuration on the default subjects against the recorded baseline."""
    import json

    current = {}
    for subject in ("real", "subject1", "subject2"):
        current[subject] = run_once("default", "default", subject, [], args)
    if args.record:
        meta = {"note": "recorded by `python benchmarks/solve.py --check --record` (default configuration, "
                        "default mode: the NLP on CasADi's VM; each subject file as shipped)", "figures": current}
        BASELINE.write_text(json.dumps(meta, indent=1) + "\n")
        print(f"\nrecorded {BASELINE.relative_to(ROOT)}")
        return 0
    if not BASELINE.exists():
        print(f"no baseline {BASELINE.relative_to(ROOT)}: record one with --check --record")
        return 1
    base = json.loads(BASELINE.read_text())["figures"]
    worse, moved = [], 0
    print(f"\n{'subject':>9} {'figure':>22} {'baseline':>14} {'now':>14}  change")
    for subject, now in current.items():
        was = base.get(subject, {})
        for key, v in now.items():
            if key in ("solve_s", "cpu_s") or key not in was:
                continue
            old = was[key]
            if old == v:
                continue
            moved += 1
            flag = ""
            if key == "status":
                flag = "WORSE" if v != "converged" else ""
            elif key == "iterations":
                flag = "WORSE" if v > old * 1.1 else ""
            elif key == "objective":
                flag = "WORSE" if v > old + 1e-4 * abs(old) else ""
            elif key != "stage_iterations":
                flag = "WORSE" if v > old * 1.01 and v > old + 0.01 else ""
            if flag:
                worse.append((subject, key))
            if isinstance(v, float):
                change = f"{v - old:+.4g} ({(v - old) / abs(old) if old else float('inf'):+.1%})"
                print(f"{subject:>9} {key:>22} {old:14.8g} {v:14.8g}  {change} {flag}")
            else:
                print(f"{subject:>9} {key:>22} {str(old):>14} {str(v):>14}  {flag}")
    if not moved:
        print("nothing moved")
    print(f"\n{len(worse)} figure(s) worse than the baseline: {worse}" if worse else "\nno figure worse than the baseline")
    return 1 if worse else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subjects", default="real,subject1", help=f"comma list of {', '.join(SUBJECTS)}")
    ap.add_argument("--configs", default="default,previous,stagewise,fatrop",
                    help=f"comma list of {', '.join(CONFIGS)}, previous")
    ap.add_argument("--previous", default="f3ecc54", help="the commit of the 'previous' configuration")
    ap.add_argument("--elements", type=int, default=89)
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--modes", default="default", help="comma list of vm, compiled, default (see above)")
    ap.add_argument("--variants", default="base", help="';'-separated override lists (see above)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration (median wall time)")
    ap.add_argument("--no-write", action="store_true", help="skip writing the run folder")
    ap.add_argument("--out", help="keep the run folders under this results root (default: a temporary one)")
    ap.add_argument("--check", action="store_true", help="compare the default subjects with the baseline file")
    ap.add_argument("--record", action="store_true", help="with --check: record the baseline file")
    args = ap.parse_args()
    if args.check:
        args.no_write = True
        sys.exit(check(args))
    vs = variants(args.variants)
    for label, sets in vs:
        if sets:
            print(f"variant {label}: {' '.join(sets)}")
    summary = []
    for subject in args.subjects.split(","):
        for config in args.configs.split(","):
            if config == "previous":
                run_previous(args.previous, subject, args)
                continue
            for mode in args.modes.split(","):
                for label, sets in vs:
                    runs = [run_once(config, mode, subject, sets, args) for _ in range(args.repeat)]
                    walls = sorted(r["solve_s"] for r in runs)
                    summary.append((subject, config, mode, label, runs[0], walls[len(walls) // 2],
                                    sorted(r["cpu_s"] for r in runs)[len(runs) // 2]))
    print(f"\n{'subject':>9} {'config':>9} {'mode':>8} {'variant':>7} {'iters':>5} {'solve s (median)':>16} "
          f"{'CPU s':>6} {'status':>10} {'objective':>16} {'rot':>6} {'shear':>6} {'normal':>6}")
    for subject, config, mode, label, r, wall, cpu in summary:
        print(f"{subject:>9} {config:>9} {mode:>8} {label:>7} {r['iterations']:5d} {wall:16.2f} {cpu:6.2f} "
              f"{r['status']:>10} {r['objective']:16.10g} {r['rotation_rmse_deg']:6.3f} {r['shear_rmse_N']:6.2f} "
              f"{r['normal_rmse_N']:6.2f}")


if __name__ == "__main__":
    main()
