"""Command line: parse, call the pipeline, print, exit codes.

Exit codes: 0 success / converged, 1 solver failed (results still saved, status 'failed'),
2 bad input (one line on stderr, no traceback), 130 interrupted (SIGINT / Ctrl-C), 143 terminated
(SIGTERM); an interrupted run keeps its ``.partial`` folder and never gets a final name.

argparse (standard library) is enough for a handful of sub-commands with ``--help`` text and
keeps the dependency list short.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Optional

from .errors import InputError

EPILOG = """\
typical session:
  slipocp inspect subjects/subject1.yaml      check the trial before a long solve
  slipocp solve subjects/subject1.yaml        dry tracking (collocation + IPOPT)
  slipocp model subjects/subject1.yaml --urdf out.urdf   export the model
"""


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("subject", type=Path, help="subject YAML file (e.g. subjects/subject1.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one value of the problem (or subject.* of the subject) file, "
                        "e.g. --set mesh.intervals=50 --set contact.elements_per_foot=15; repeatable")


def _add_results(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", type=Path, default=None, help="results root folder (default: ./results)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slipocp",
        description="Passive slip simulations after heel contact (Mahboobin, Cham & Piazza 2010): "
                    "subject-specific planar gait model, Neptune foot-floor contact, dry tracking by "
                    "direct collocation + IPOPT or particle swarm, and friction sweeps.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from . import __version__

    parser.add_argument("--version", action="version", version=f"slipocp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("model", help="build the subject's Pinocchio model; print it, export URDF",
                       description="Build the planar 10-segment, 12-DOF model of a subject file and print "
                                   "its segments; optionally write a URDF that pinocchio.buildModelFromUrdf "
                                   "loads back (set gravity to -y after loading, see README).")
    p.add_argument("subject", type=Path, help="subject YAML file")
    p.add_argument("--urdf", type=Path, help="write the model as URDF to this path")
    p.add_argument("--force", action="store_true", help="overwrite an existing URDF file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("inspect", help="check a trial: heel contacts, window, belt speed, peak RCOF, elements",
                       description="Print what the data pipeline finds in a subject's trial - heel-contact times per "
                                   "leg, the analysis window, treadmill belt speed, peak experimental RCOF, contact "
                                   "elements per foot, body weight vs mean vertical GRF, the initial-state fit - so "
                                   "a trial can be checked before a long solve.")
    _add_common(p)
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("fit-shoe", help="fit the shoe's fore-aft placement (shoe.heel_shift_m) to the measured CoP",
                       description="Choose the shoe's fore-aft placement on the leading rear-foot (shoe.heel_shift_m) "
                                   "that best puts the contact model's centre of pressure where the force plate "
                                   "measured it, in the data's pose and motion, each loaded sample's foot lowered "
                                   "until it carries the measured normal force (slipocp/shoefit.py). No tracking "
                                   "solve; prints the error curve and the value to put in the subject file (the "
                                   "file is not changed). The toe tip stays put (length grows as the heel moves "
                                   "back). Feet: the leading one by default.")
    _add_common(p)
    p.add_argument("--feet", choices=("leading", "both"), default="leading",
                   help="whose CoP errors are pooled (default: the leading foot)")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(func=cmd_fit_shoe)

    p = sub.add_parser("solve", help="dry tracking by direct collocation + IPOPT (paper eq. 3)",
                       description="Track the dry trial's 8 joint rotations and both feet's GRF over 0-190 ms after "
                                   "heel contact with 7 joint moments x 20 nodes (paper eq. 3), by direct collocation "
                                   "and IPOPT (pelvis-residual homotopy, coarse-to-fine mesh). Writes "
                                   "results/<subject>/<run-id>/ (OpenSim .mot/.sto, summary.json, config.yaml, "
                                   "figures). A run is 'converged' only when IPOPT succeeded AND a forward simulation "
                                   "with exact contact, driven by the solved moments, reproduces the collocation "
                                   "(limits in the problem file's 'acceptance' section); otherwise it is 'inconsistent' "
                                   "or 'failed' and its folder name says so. When the first solve is not converged, a "
                                   "short particle swarm rescues it (homotopy.rescue_swarm_iterations). Exit code 0 "
                                   "converged, 1 inconsistent or failed (results saved), 2 bad input.")
    _add_common(p)
    _add_results(p)
    p.add_argument("--tune-weights", type=int, nargs="?", const=5, default=None, metavar="K",
                   help="the paper's weight rule: after a solve, raise the weight of the channel that misses its "
                        "RMSE target most and re-solve, until all channels meet their targets or after K rounds "
                        "(default 5); recorded in summary.json")
    verbosity = p.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", action="store_true", help="no progress output")
    verbosity.add_argument("--verbose", action="store_true", help="IPOPT's own iteration log")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("sweep", help="passive slip trials on an existing dry run: mu sweep, critical mu, Table 1",
                       description="Re-run the slip study on a dry run folder (results/<subject>/<run-id>): forward "
                                   "integration with the dry moments while the leading foot's mu drops from mu_start "
                                   "to mu_floor in mu_step decrements (or one --mu), exact contact, all cores. Writes "
                                   "<run>/sweep[-n]/: sweep.csv/json, table1.md/csv, Fig. 5, heel slip, Fig. 6 if "
                                   "the subject has an experimental slip trial.")
    p.add_argument("run", type=Path, help="dry run folder")
    p.add_argument("--mu", type=float, default=None, help="a single mu instead of the sweep")
    p.add_argument("--mu-start", type=float, default=None, help="first mu (default from the problem file, 1.00)")
    p.add_argument("--mu-step", type=float, default=None, help="decrement (default 0.01)")
    p.add_argument("--mu-floor", type=float, default=None, help="last mu (default 0.05)")
    p.add_argument("--force", action="store_true",
                   help="sweep a dry run that is not 'converged' (the output is marked as forced)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("paper", help="the paper's result set for a subject: solve, slip sweep, Table 1, figures",
                       description="Dry tracking (as `solve`), then the mu sweep (as `sweep`) on the new run: "
                                   "Figs. 3-5, Table 1, critical mu vs peak RCOF, in one results folder.")
    _add_common(p)
    _add_results(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("compare", help="IPOPT collocation vs the paper's PSO + Nelder-Mead on one problem",
                       description="Solve the dry tracking with IPOPT and with the paper's particle swarm + "
                                   "Nelder-Mead, warm-start IPOPT from the swarm after K iterations, and judge both "
                                   "final moment sets with the same forward simulation and eq. 3: cost, errors, wall "
                                   "time, evaluations, moment smoothness, critical mu; figures and compare.md.")
    _add_common(p)
    p.add_argument("--swarm-iterations", type=int, default=None,
                   help="swarm budget (default from the problem file: the paper's 5000, ~20 min)")
    p.add_argument("--resume", type=Path, default=None,
                   help="continue the swarm of an interrupted comparison (its .partial folder or swarm_checkpoint/) "
                        "in a new run folder; a missing or foreign checkpoint is exit 2")
    p.add_argument("--force", action="store_true",
                   help="compare even when IPOPT's dry solve is not 'converged' (the output is marked as forced)")
    _add_results(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("reproduce", help="the paper end to end -> results/REPRODUCTION.md",
                       description="Dry solve, slip sweep and deterministic-vs-stochastic comparison for subject 1, "
                                   "subject 2 and (with ../shared) the real trial, plus the 15/16-element variants; "
                                   "writes results/REPRODUCTION.md with the paper's numbers beside ours, read from the "
                                   "runs' summary files, and copies the figures to results/figures/. About 20-30 min "
                                   "with the default 200-iteration swarm.")
    p.add_argument("--swarm-iterations", type=int, default=200, help="swarm budget of the comparison (default 200)")
    p.add_argument("--paper-budget", action="store_true",
                   help="use the paper's 5000-iteration swarm (adds ~20-25 min per subject; projected time printed)")
    p.add_argument("--mu-floor", type=float, default=None, help="lowest mu of the sweeps (default 0.05)")
    p.add_argument("--only", nargs="+", default=None, metavar="CASE",
                   help="run only these cases: subject1 subject2 subject1_coarse subject2_coarse real real_coarse")
    p.add_argument("--no-compare", action="store_true", help="skip the deterministic-vs-stochastic comparison")
    _add_results(p)
    p.add_argument("--report", type=Path, default=None, help="report path (default: <results>/REPRODUCTION.md)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("study", help="a study file (subjects x windows x variants x seeds) on Dask: dry solves + sweeps",
                       description="Expand a study file (subject files or globs, windows = leading leg + heel contact, "
                                   "model variants as --set overrides, seeds, solve and sweep settings; see "
                                   "studies/*.yaml and slipocp/study_config.py) into tasks - each dry solve, then its "
                                   "slip sweep - and run them with Dask distributed: a LocalCluster of one worker "
                                   "process per core by default, or an existing cluster (--scheduler). Each task writes "
                                   "its own run folder (named by a hash of its resolved inputs) in the study folder; "
                                   "running the command again skips finished tasks, reruns interrupted ones and, with "
                                   "--retry-failed, failed ones. Writes table.csv (one row per task; table.parquet "
                                   "with pyarrow) and figures/critical_mu.png. Exit 0 when every task finished with "
                                   "a good status, 1 otherwise, 2 bad input.")
    p.add_argument("study", type=Path, help="study YAML file (e.g. studies/tiny.yaml)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (e.g. tcp://127.0.0.1:8786); default: a LocalCluster")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes, 1 thread each (default: one per core)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the tasks that failed (status failed / trials_failed / error); "
                        "their old folders move to <out>/retired/")
    p.add_argument("--out", type=Path, default=None, help="study folder (default: results/studies/<name>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("runs", help="list run folders (id, kind, status, partial/stale); remove stale ones",
                       description="List the run folders under the results root and the sweep folders inside them: "
                                   "name, kind and status (from summary.json / sweep.json) and state - final, "
                                   "running (a live process owns the .partial folder), stale (its process is gone) "
                                   "or unknown (owned by another host). --clean-stale removes the stale .partial "
                                   "folders; nothing is removed without it.")
    _add_results(p)
    p.add_argument("--clean-stale", action="store_true", help="remove .partial folders whose process is gone")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(func=cmd_runs)

    p = sub.add_parser("init", help="write a subject YAML for another lab's OpenSim model + IK + GRF files",
                       description="Read an OpenSim model (.osim), its IK (.mot/.sto, OpenSim 3 or 4 labels) and GRF "
                                   "files and write a commented subject YAML (relative paths, problem: "
                                   "problems/paper_tracking.yaml) with the detected coordinate map, which force plate "
                                   "is which foot (from --external-loads, or from where each plate's CoP lies at its "
                                   "heel contacts), the leading leg's heel contact, the belt speed and the body mass; "
                                   "the file is checked by the data pipeline before it is written. What cannot be "
                                   "decided is exit 2 with one line. Never overwrites without --force.")
    p.add_argument("--osim", type=Path, required=True, help="OpenSim model file")
    p.add_argument("--ik", type=Path, required=True, help="IK coordinates (.mot/.sto)")
    p.add_argument("--grf", type=Path, required=True, help="ground reaction forces (.mot)")
    p.add_argument("--external-loads", type=Path, default=None, help="OpenSim ExternalLoads .xml (foot mapping)")
    p.add_argument("--leg", choices=("l", "r"), default="l", help="leading (slipping) leg (default l, the paper's)")
    p.add_argument("--out", type=Path, default=None, help="subject file to write (default <model name>.yaml)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("synthesize", help="regenerate a paper subject's SYNTHETIC dry trial from a real trial",
                       description="The paper's trials are not public. This tracks a real trial (default "
                                   "subjects/opensim_subject01.yaml, which needs ../shared) with the subject's model, "
                                   "forward-simulates the result with exact contact, samples it at 120 Hz (motion) and "
                                   "1080 Hz (forces), adds seeded measurement noise and writes the subject's trial "
                                   "files, marked SYNTHETIC in their headers.")
    p.add_argument("subject", type=Path, help="subject YAML whose trial files are written")
    p.add_argument("--source", type=Path, default=None, help="subject YAML of the real trial to track")
    p.add_argument("--seed", type=int, default=1, help="noise seed (default 1)")
    p.add_argument("--force", action="store_true", help="overwrite existing trial files")
    p.set_defaults(func=cmd_synthesize)
    return parser


# ------------------------------------------------------------------------------------ commands
def cmd_model(args) -> int:
    from .config import load_subject
    from .model import build_model, write_urdf

    subject = load_subject(args.subject, check_files=False)
    pm = build_model(subject)
    m = pm.model
    summary = {
        "subject": subject.name,
        "source": pm.skeleton.source,
        "nq": m.nq,
        "coordinates": list(pm.coordinate_names),
        "total_mass_kg": pm.total_mass,
        "segments": {name: {"mass_kg": float(m.inertias[pm.joint_of[name]].mass),
                            "com_m": [float(x) for x in m.inertias[pm.joint_of[name]].lever[:2]]}
                     for name in ("torso", "pelvis", "femur_r", "tibia_r", "calcn_r", "toes_r",
                                  "femur_l", "tibia_l", "calcn_l", "toes_l")},
        "lengths_m": {
            "thigh (hip-knee)": float(abs(pm.skeleton.joints["knee_angle_r"][2][1])),
            "shank (knee-ankle)": float(abs(pm.skeleton.joints["ankle_angle_r"][2][1])),
            "rear-foot (ankle-MTP)": float(abs(pm.mtp_location["r"][0])),
        },
    }
    if args.urdf:
        summary["urdf"] = str(write_urdf(pm, args.urdf, overwrite=args.force))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{subject.name}: {summary['source']}")
        print(f"  {m.nq} DOF: {' '.join(summary['coordinates'])}")
        print(f"  total mass {pm.total_mass:.2f} kg")
        for name, s in summary["segments"].items():
            print(f"  {name:8s} {s['mass_kg']:7.3f} kg  COM ({s['com_m'][0]:+.4f}, {s['com_m'][1]:+.4f}) m")
        for name, val in summary["lengths_m"].items():
            print(f"  {name:22s} {val:.4f} m")
        if args.urdf:
            print(f"  URDF written to {summary['urdf']}")
    return 0


def cmd_fit_shoe(args) -> int:
    from .workflow import fit_shoe

    res = fit_shoe(args.subject, args.overrides, args.feet)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    cur, best = res["current"], res["best"]
    print(f"CoP error in the data pose ({', '.join(res['feet'])} foot, normal > {res['threshold_N']:.0f} N), "
          f"RMS / mean (+ = model anterior) [cm]:")
    for row in res["curve"]:
        mark = " <- best" if row is best else (" <- current" if row is cur else "")
        feet = "  ".join(f"{s}: {row[s]['rmse_m'] * 100:5.2f} / {row[s]['mean_m'] * 100:+5.2f}"
                         for s in ("l", "r") if row.get(s))
        print(f"  heel shift {row['heel_shift_m']:+.4f} m (sole {row['length_m']:.4f} m)   {feet}{mark}")
    side = res["feet"][0]
    print(f"best: shoe.heel_shift_m: {{{side}: {res['best_heel_shift_m']:.4f}}}  (sole {res['best_length_m']:.4f} m; "
          f"now {res['current_heel_shift_m'] or 'none'})" + ("  WARNING: at the edge of the grid" if res["at_grid_edge"] else ""))
    return 0


def cmd_inspect(args) -> int:
    from .workflow import inspect

    info = inspect(args.subject, args.overrides)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    side = {"l": "left", "r": "right"}
    lead = info["leading_leg"]
    w = info["window"]
    pr = info["peak_rcof_experimental"]
    print(f"{info['subject']}: {info['ik_file']}")
    for leg in ("l", "r"):
        hc = ", ".join(f"{t:.3f}" for t in info["heel_contacts_s"][leg]) or "none"
        to = ", ".join(f"{t:.3f}" for t in info["toe_offs_s"][leg]) or "none"
        print(f"  {side[leg]:5s} heel contacts [s]: {hc:28s} toe-offs [s]: {to}")
    print(f"  window: t = 0 at {w['t0_file_s']:.4f} s ({side[lead]} heel contact), {w['window_s'] * 1000:.0f} ms "
          f"simulated, data truncated at {w['truncate_s'] * 1000:.0f} ms, {w['samples']} samples at "
          f"{w['resample_hz']:g} Hz")
    print(f"  belt speed: {info['belt_speed_m_s']:.3f} m/s" + ("  (overground)" if info["belt_speed_m_s"] == 0 else ""))
    print(f"  peak experimental RCOF: {side[lead]} (leading) {pr['leading']:.3f} at {pr['leading_time_s'] * 1000:.0f} ms;"
          f" trailing {pr['trailing']:.3f} at {pr['trailing_time_s'] * 1000:.0f} ms")
    el, gr = info["elements_per_foot"], info["planar_element_groups_per_foot"]
    print(f"  contact elements per foot: left {el['l']}, right {el['r']} "
          f"(planar groups: {gr['l']}, {gr['r']})")
    imp = info["vertical_impulse"]
    print(f"  model: {info['model_source']}")
    print(f"  body weight {info['body_weight_N']:.1f} N ({info['mass_kg']:.2f} kg), mean vertical GRF in window "
          f"{info['mean_vertical_grf_N']:.1f} N = {imp['ratio_to_bw']:.2f} BW (loading response: the impulse above BW, "
          f"{imp['impulse_above_bw_Ns']:+.1f} N s, changes the COM's vertical velocity by "
          f"{imp['com_dvy_from_grf_m_s']:+.2f} m/s; the pelvis's changes by {imp['pelvis_dvy_from_ik_m_s']:+.2f} m/s in the IK)")
    fit = info["initial_state_fit"]
    offs = ", ".join(f"{k} {v:+.4f}" for k, v in fit["offsets"].items())
    print(f"  initial-state fit: {offs}")
    print("    GRF at t=0 sim/exp [N]: " + ", ".join(
        f"{k} {fit['grf_sim_N'][k]:.1f}/{fit['grf_exp_N'][k]:.1f}" for k in fit["grf_sim_N"]))
    if info["note"]:
        print(f"  note: {info['note']}")
    for w in info["warnings"]:
        print(f"  warning: {w}")
    return 0


def cmd_init(args) -> int:
    from .subject_init import init_subject

    out, found = init_subject(args.osim, args.ik, args.grf, args.external_loads, args.leg, args.out, args.force)
    side = {"l": "left", "r": "right"}[found["leading_leg"]]
    print(f"wrote {out}: {side} heel contact at {found['heel_contact_s']:.4f} s, belt {found['belt_speed_m_s']:.3f} m/s, "
          f"{found['mass_kg']:.2f} kg, GRF columns {found['grf_columns']}"
          + (f", coordinate map {found['coordinate_map']}" if found["coordinate_map"] else ""))
    for note in found["notes"]:
        print(f"  note: {note}")
    print(f"next: slipocp inspect {out}")
    return 0


def _tuning_overrides(args) -> list:
    if args.tune_weights is None:
        return []
    if args.tune_weights < 1:
        raise InputError(f"must be >= 1, got {args.tune_weights}", field="--tune-weights")
    return [f"weight_tuning.rounds={args.tune_weights}"]


def _status_line(summary: dict, folder) -> str:
    """One line that says whether the run is good, and if not, why."""
    st = summary["status"]
    head = f"{st}: {summary['iterations']} IPOPT iterations, {summary['wall_time_s']:.1f} s"
    if summary.get("rescue", {}).get("needed"):
        head += f" (swarm rescue: {summary['rescue'].get('status_before')} -> {summary['rescue'].get('status_after')})"
    if st == "inconsistent":
        head += f"; NOT A GOOD RUN: IPOPT converged but the forward simulation differs: {summary['dynamic_consistency']['worst']}"
    elif st == "failed":
        head += f"; NOT A GOOD RUN: IPOPT {summary['solver_status']}"
    return f"{head} -> {folder}"


def cmd_solve(args) -> int:
    from .workflow import error_table, solve

    folder, summary = solve(args.subject, args.overrides + _tuning_overrides(args), quiet=args.quiet,
                            verbose=args.verbose, results_root=args.results)
    if not args.quiet:
        print(error_table(summary))
    print(_status_line(summary, folder))
    return 0 if summary["status"] == "converged" else 1


def _mu_overrides(args) -> dict:
    import math

    out = {}
    for key in ("mu_start", "mu_step", "mu_floor"):
        val = getattr(args, key)
        if val is not None:
            if not (math.isfinite(val) and 0 < val <= 2):
                raise InputError(f"must be a number in (0, 2], got {val}", field="--" + key.replace("_", "-"))
            out[key] = val
    if args.mu is not None and out:
        raise InputError("give either --mu or a range (--mu-start/--mu-step/--mu-floor), not both", field="--mu")
    return out


def _print_sweep(summary: dict) -> None:
    from .report import table1_markdown

    crit = summary["critical_mu"]
    t = summary["timing"]
    print(f"{summary['mu']['n_trials']} trials, {t['trials_s']:.1f} s ({t['per_trial_s'] * 1000:.0f} ms per trial, "
          f"{t['threads']} threads)")
    if summary["mu"]["single"] is None:
        pr_s, pr_e = summary.get("peak_rcof_simulated"), summary.get("peak_rcof_experimental")
        fmt = (lambda x: "n/a" if x is None else f"{x:.3f}")
        print(f"critical mu {fmt(crit)}   peak RCOF simulated {fmt(pr_s)}, experimental {fmt(pr_e)}")
        rho = summary.get("spearman_mu_vs_knee_rmse")
        if rho is not None:
            print(f"Spearman rho (mu vs knee RMSE): {rho:.3f}")
        kf = summary["knee_diverges_before_hip"]
        if kf["trials"]:
            print(f"knee diverges before hip in {kf['knee_first']} of {kf['trials']} trials below the critical mu")
        print(table1_markdown(summary, summary["subject"]))
    else:
        r = summary["trials"][0]
        if r.get("success"):
            print(f"mu {r['mu']:.2f}: knee RMSE {r['knee_rmse_deg']:.2f} deg (max {r['knee_max_abs_deg']:.2f}), "
                  f"hip RMSE {r['hip_rmse_deg']:.2f} deg, heel slip {r['heel_slip_max_m'] * 100:.1f} cm")


def cmd_sweep(args) -> int:
    from .sweep import run

    overrides = _mu_overrides(args)
    folder, summary = run(args.run, overrides, single_mu=args.mu, quiet=args.quiet,
                          log=lambda m: print(m, file=sys.stderr), force=args.force)
    _print_sweep(summary)
    print(f"-> {folder}")
    return 0 if not summary["failed_trials"] else 1


def cmd_paper(args) -> int:
    from .sweep import run
    from .workflow import error_table, solve

    folder, summary = solve(args.subject, args.overrides, quiet=args.quiet, results_root=args.results)
    if not args.quiet:
        print(error_table(summary))
    if summary["status"] != "converged":
        print(_status_line(summary, folder) + "; no slip sweep on it")
        return 1
    sweep_dir, sw = run(folder, quiet=args.quiet, log=lambda m: print(m, file=sys.stderr))
    _print_sweep(sw)
    print(f"-> {folder}")
    return 0


def cmd_compare(args) -> int:
    from .compare import run

    if args.swarm_iterations is not None and args.swarm_iterations < 1:
        raise InputError(f"must be >= 1, got {args.swarm_iterations}", field="--swarm-iterations")
    folder, summary = run(args.subject, args.overrides, args.swarm_iterations, args.results, args.quiet, args.resume,
                          force=args.force)
    print((folder / "compare.md").read_text())
    print(f"-> {folder}")
    return 0 if summary["status"] == "complete" else 1


def cmd_reproduce(args) -> int:
    from .reproduce import cases, run

    known = {c.key for c in cases(True)}
    for key in args.only or []:
        if key not in known:
            raise InputError(f"unknown case {key!r}; choose from {' '.join(sorted(known))}", field="--only")
    if args.swarm_iterations < 1:
        raise InputError(f"must be >= 1, got {args.swarm_iterations}", field="--swarm-iterations")
    if args.mu_floor is not None and not (0 < args.mu_floor <= 1):
        raise InputError(f"must be in (0, 1], got {args.mu_floor}", field="--mu-floor")
    if args.paper_budget:
        print("paper budget: 5000 swarm iterations per subject, projected ~20-25 min each on 2 cores "
              "(benchmarks/swarm.py measures it)", file=sys.stderr)
    path = run(args.results, args.swarm_iterations, args.paper_budget, args.mu_floor, args.only,
               not args.no_compare, args.report, log=lambda m: print(m, file=sys.stderr))
    print(f"-> {path}")
    return 0


GOOD_TASK_STATUS = {"converged", "complete"}


def cmd_study(args) -> int:
    from .study import run

    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers sizes the LocalCluster; an existing cluster (--scheduler) has its own workers",
                         field="--workers")
    res = run(args.study, args.scheduler, args.workers, args.retry_failed, args.out, progress=not args.quiet,
              log=lambda m: print(m, file=sys.stderr))
    info = res["info"]
    print(f"{info['tasks']} tasks: " + ", ".join(f"{n} {s}" for s, n in info["statuses"].items())
          + f"; ran {info['ran']} in {info['wall_s']:.1f} s (task time {info['task_wall_s_sum']:.1f} s)")
    for p in res["paths"]:
        print(f"-> {p}")
    return 0 if set(info["statuses"]) <= GOOD_TASK_STATUS else 1


def cmd_runs(args) -> int:
    from .results import list_runs, remove_partial

    rows = list_runs(args.results)
    removed = []
    if args.clean_stale:
        for r in rows:
            if r["state"] == "stale":
                remove_partial(Path(r["path"]))
                removed.append(r["path"])
    if args.json:
        print(json.dumps({"runs": rows, "removed": removed}, indent=2))
        return 0
    if not rows:
        print("no runs")
    for r in rows:
        state = r["state"] + (f" (pid {r['pid']})" if r.get("pid") and r["state"] != "final" else "")
        print(f"{r['subject']:20s} {r['name']:44s} {r['kind'] or '-':14s} {r['status'] or '-':22s} {state}")
    for path in removed:
        print(f"removed stale {path}")
    return 0


def cmd_synthesize(args) -> int:
    from .synthetic import synthesize

    synthesize(args.subject, args.source, seed=args.seed, overwrite=args.force,
               log=lambda m: print(m, file=sys.stderr))
    return 0


def _check_results_root(root: Optional[Path]) -> None:
    """``--results`` must be a folder we can write run folders in - checked before a long solve,
    which otherwise ended in a NotADirectoryError / PermissionError traceback after the work.
    Trying is the only reliable test (permission bits say nothing for root or on /proc)."""
    if root is None:
        return
    if root.exists() and not root.is_dir():
        raise InputError("is a file, expected a results folder", root, "--results")
    probe = root  # nothing is created here: the nearest existing folder must be writable
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(f"{probe} is not a folder")
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise InputError(f"cannot write a results folder here: {exc.strerror or exc}", root, "--results") from None


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from . import interrupt

    try:
        with interrupt.guard():
            try:
                _check_results_root(getattr(args, "results", None))
                return int(args.func(args) or 0)
            except BaseException as exc:
                # whatever CasADi made of a Ctrl-C (an IPOPT status is caught in ipopt.solve; here:
                # RuntimeError, SystemError, KeyboardInterrupt) is an interrupt, not a failure
                code = interrupt.exit_code(exc)
                if code is None or isinstance(exc, SystemExit):
                    raise
                print(f"interrupted ({'SIGTERM' if code == 143 else 'SIGINT'}); the run folder stays .partial",
                      file=sys.stderr)
                return code
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # a signal in the instant the guard was being installed/removed
        return getattr(exc, "exit_code", 130)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
