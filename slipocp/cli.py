"""Command line: argparse, dispatch to a job, exit codes.  Nothing else: the jobs live in
:mod:`slipocp.jobs` (one module a sub-command, each with ``main(args) -> int``), their printed
text in :mod:`slipocp.reports.text`.

Exit codes: 0 success / converged, 1 solver failed (results still saved, status 'failed'),
2 bad input (one line on stderr, no traceback), 130 interrupted (SIGINT / Ctrl-C), 143 terminated
(SIGTERM); an interrupted run keeps its ``.partial`` folder and never gets a final name.

Adding a sub-command ``foo-bar``: write ``slipocp/jobs/foo_bar.py`` with ``main(args) -> int``,
add a ``_foo_bar_parser(sub)`` here that ends in ``p.set_defaults(job="foo_bar")``, and list it
in :data:`SUBCOMMANDS`.  The job module is imported only when its command runs, so ``--help``
stays fast and needs no CasADi.

argparse (standard library) is enough for a handful of sub-commands with ``--help`` text and
keeps the dependency list short.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Optional

from slipocp import interrupt
from slipocp.conventions import FEET
from slipocp.errors import InputError
from slipocp.version import __version__

EPILOG = """\
typical session:
  slipocp inspect subjects/subject1.yaml      check the trial before a long solve
  slipocp solve subjects/subject1.yaml        dry tracking (collocation + IPOPT)
  slipocp model subjects/subject1.yaml --urdf out.urdf   export the model
  slipocp model subjects/subject1.yaml --osim subject1.osim   ... as an OpenSim model
  slipocp animate results/subject1/<run-id> --mu 0.3 --out slip.mp4   watch a slip
"""


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("subject", type=Path, help="subject YAML file (e.g. subjects/subject1.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one value of the problem (or subject.* of the subject) file, "
                        "e.g. --set mesh.intervals=50 --set contact.elements_per_foot=15; repeatable")


def _add_results(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", type=Path, default=None, help="results root folder (default: ./results)")


def _model_parser(sub) -> None:
    p = sub.add_parser("model", help="build the subject's Pinocchio model; print it, export URDF / OpenSim .osim",
                       description="Build the planar 10-segment, 12-DOF model of a subject file and print "
                                   "its segments; optionally write a URDF that pinocchio.buildModelFromUrdf "
                                   "loads back (set gravity to -y after loading, see README), and/or an OpenSim 4 "
                                   ".osim model with the same bodies, joints and coordinate names, into which a "
                                   "run's kinematics.mot and grf.mot + grf.xml load (README: Open a run in OpenSim).")
    p.add_argument("subject", type=Path, help="subject YAML file")
    p.add_argument("--urdf", type=Path, help="write the model as URDF to this path")
    p.add_argument("--osim", type=Path, help="write the model as an OpenSim .osim file to this path (needs no opensim)")
    p.add_argument("--force", action="store_true", help="overwrite an existing URDF / .osim file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one value of the subject file, e.g. --set mass_kg=70 or "
                        "--set contact.elements_per_foot=15 (subject.* also accepted); repeatable")
    p.set_defaults(job="model")


def _inspect_parser(sub) -> None:
    p = sub.add_parser("inspect", help="check a trial: heel contacts, window, belt speed, peak RCOF, elements",
                       description="Print what the data pipeline finds in a subject's trial - heel-contact times per "
                                   "leg, the analysis window, treadmill belt speed, peak experimental RCOF, contact "
                                   "elements per foot, body weight vs mean vertical GRF, the initial-state fit - so "
                                   "a trial can be checked before a long solve.")
    _add_common(p)
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(job="inspect")


def _fit_shoe_parser(sub) -> None:
    p = sub.add_parser("fit-shoe", help="fit the shoe's fore-aft placement (shoe.heel_shift_m) to the measured CoP",
                       description="Choose the shoe's fore-aft placement on the leading rear-foot (shoe.heel_shift_m) "
                                   "that best puts the contact model's centre of pressure where the force plate "
                                   "measured it, in the data's pose and motion, each loaded sample's foot lowered "
                                   "until it carries the measured normal force (slipocp/ocp/shoefit.py). No tracking "
                                   "solve; prints the error curve and the value to put in the subject file (the "
                                   "file is not changed). The toe tip stays put (length grows as the heel moves "
                                   "back). Feet: the leading one by default.")
    _add_common(p)
    p.add_argument("--feet", choices=("leading", "both"), default="leading",
                   help="whose CoP errors are pooled (default: the leading foot)")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(job="fit_shoe")


def _solve_parser(sub) -> None:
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
    p.set_defaults(job="solve")


def _sweep_parser(sub) -> None:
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
    p.set_defaults(job="sweep")


def _muscles_parser(sub) -> None:
    p = sub.add_parser("muscles", help="beyond the paper: the dry run driven by the .osim's muscles, and its slips",
                       description="Muscle-driven dry tracking (issue 27) from a converged torque-driven dry run: the "
                                   "same eq. 3 with the subject .osim's Hill muscles (De Groote 2016 curves; paths, "
                                   "moment arms and parameters from the file) driven by excitations at the 20 nodes, "
                                   "small penalised reserves at the muscle-driven joints, the lumbar's joint moment. "
                                   "'converged' only when IPOPT succeeded AND the excitation replay (activation + "
                                   "contraction dynamics, exact contact) reproduces the collocation (the problem "
                                   "file's acceptance limits). Writes <run>/muscles[-n]/ (summary.json, "
                                   "excitations.sto, activations.sto, muscle_forces.sto, figures incl. excitations vs "
                                   "OpenSim CMC); --sweep adds the excitation-replay slip sweep beside the torque "
                                   "replay (<run>/muscles/sweep/: replay_comparison.md). `slipocp sweep "
                                   "<run>/muscles` sweeps an existing one. Exit 0 converged, 1 otherwise, 2 bad input.")
    p.add_argument("run", type=Path, help="a converged torque-driven dry run folder")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a problem value, e.g. --set muscles.tendon=compliant --set "
                        "muscles.force_velocity=false --set muscles.activation_time_constant_s=0.0225; repeatable")
    p.add_argument("--name", default="muscles", help="folder name inside the run (default: muscles)")
    p.add_argument("--sweep", action="store_true", help="then the excitation-replay slip sweep and the comparison")
    p.add_argument("--variants", action="store_true",
                   help="the baseline and the muscle-model sensitivity (compliant tendon, no force-velocity, "
                        "activation time constants x0.5 / x1.5), each its own dry solve + sweep (finished ones "
                        "reused): the torque-replay vs excitation-replay table, the sensitivity table and the "
                        "answer (--set applies to every variant)")
    p.add_argument("--report", type=Path, default=None, help="with --variants: write that section to this file")
    p.add_argument("--force", action="store_true", help="start from a torque run that is not 'converged'")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(job="muscles")


def _paper_parser(sub) -> None:
    p = sub.add_parser("paper", help="the paper's result set for a subject: solve, slip sweep, Table 1, figures",
                       description="Dry tracking (as `solve`), then the mu sweep (as `sweep`) on the new run: "
                                   "Figs. 3-5, Table 1, critical mu vs peak RCOF, in one results folder.")
    _add_common(p)
    _add_results(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(job="paper")


def _compare_parser(sub) -> None:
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
    p.set_defaults(job="compare")


def _reproduce_parser(sub) -> None:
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
    p.add_argument("--from-runs", type=Path, default=None, metavar="JSON",
                   help="rewrite the report from a previous reproduction's REPRODUCTION.json (no solve)")
    p.add_argument("--sensitivity", type=Path, nargs="+", default=[], metavar="STUDY.yaml|STUDY_DIR|ROWS.json",
                   help="add sensitivity tables (issue 12): a study file (e.g. studies/sensitivity.yaml: the study is "
                        "run first, or resumed - finished tasks are skipped), a `slipocp study` folder, or a JSON list "
                        "of {window, variant, dry, sweep} run folders; every cell read from the runs")
    p.add_argument("--recovery", type=Path, default=None, metavar="STUDY.yaml|STUDY_DIR|recovery.json",
                   help="add the recovery map (beyond the paper): a study file with a 'recover:' section (e.g. "
                        "studies/recovery.yaml: run or resumed first), a `slipocp study` folder (its recover tasks), "
                        "or the recovery.json of `slipocp recover`")
    p.add_argument("--study-root", type=Path, default=None, metavar="DIR",
                   help="where study files given to --sensitivity/--recovery run: DIR/<study name> "
                        "(default results/studies/<name>)")
    p.add_argument("--study-workers", type=int, default=1, metavar="N",
                   help="LocalCluster workers for those studies (default 1; see `slipocp study --workers`)")
    p.add_argument("--muscles", nargs="?", const="real", default=None, metavar="RUN",
                   help="beyond the paper (issue 27): a 'muscle-driven' section - the muscle-driven dry runs of "
                        "the real trial's torque run (or of RUN, a torque-driven run folder), baseline and the "
                        "muscle-model variants, each with its excitation-replay sweep (solved unless there)")
    p.set_defaults(job="reproduce")


def _recover_parser(sub) -> None:
    p = sub.add_parser("recover", help="beyond the paper: least corrective moment after a latency that stops a slip",
                       description="Active slip recovery (slipocp/recovery/case.py) on a dry run folder: the model is driven by "
                                   "the dry moments up to the reaction latency L (exact contact), then corrective moments "
                                   "dU on the problem file's recovery.joints (default leading hip and knee) are added. "
                                   "Minimises int sum dU^2 dt by collocation (smoothed friction, Radau IIA, IPOPT) subject "
                                   "to the no-fall criterion (recovery: section: heel slip <= 10 cm and pelvis drop <= 5 "
                                   "cm vs dry all along, slip velocity <= 0.1 m/s and extrapolated CoM at the horizon), "
                                   "then judges every solution by an exact-contact forward run: 'recovered' only if the "
                                   "forward run meets the criterion; otherwise 'fall' (infeasible) or 'undecided' (solver "
                                   "trouble). One cell, or the map over several mu x latencies. Budget: recovery.max_iter (400) IPOPT iterations per attempt, then one refine pass of recovery.refine_max_iter (800) for cells still at solver trouble. Writes "
                                   "<run>/recovery[-n]/: recovery.json, recovery_table.md, recovery_map.png, RECOVERY.md, "
                                   "cells/, motions/. Finished cells are cached in <run>/.recovery_cache/ (resumed).")
    p.add_argument("run", type=Path, help="dry run folder (a 'converged' one, unless --force)")
    p.add_argument("--mu", type=float, nargs="+", default=None,
                   help="leading-foot mu values (default: recovery.mu_points from the run's sweep's critical mu "
                        "down to recovery.mu_floor)")
    p.add_argument("--latency", type=float, nargs="+", default=None,
                   help="reaction latencies [s], multiples of the 10 ms moment-node step (default recovery.latencies_s)")
    p.add_argument("--horizon", type=float, default=None, help="end of the recovery horizon [s] (default 0.30)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the run's problem, e.g. --set recovery.slip_max_m=0.08; repeatable")
    p.add_argument("--no-resume", action="store_true", help="recompute cells even if cached")
    p.add_argument("--refine-iterations", type=int, default=None, metavar="N",
                   help="re-solve the cells whose verdict is solver trouble with N IPOPT iterations per attempt, "
                        "warm-started from their last iterate (recorded as 'refined' in the cell; default "
                        "recovery.refine_max_iter = 800; 0 = no refine pass)")
    p.add_argument("--force", action="store_true", help="use a dry run that is not 'converged' (output marked)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(job="recover")


def _study_parser(sub) -> None:
    p = sub.add_parser("study", help="a study file (subjects x windows x variants x seeds) on Dask: dry solves, "
                                     "sweeps, recovery cells",
                       description="Expand a study file (subject files or globs, windows = leading leg + heel contact, "
                                   "model variants as --set overrides, seeds, solve, sweep and recover settings; see "
                                   "studies/*.yaml and slipocp/study/config.py) into tasks - each dry solve, then its "
                                   "slip sweep and its recovery cells (mu x latency, `slipocp recover`'s cell with the "
                                   "study's recovery settings) - and run them with Dask distributed: a LocalCluster of one worker "
                                   "process per core by default, or an existing cluster (--scheduler). Each task writes "
                                   "its own run folder (named by a hash of its resolved inputs) in the study folder; "
                                   "running the command again skips finished tasks, reruns interrupted ones and, with "
                                   "--retry-failed, failed ones. Writes table.csv (one row per task; table.parquet "
                                   "with pyarrow), figures/critical_mu.png and, with recover tasks, recovery/<subject-window-variant-seed>/ "
                                   "(the map's recovery.json, table, heat map and RECOVERY.md). Exit 0 when every task finished with "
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
    p.set_defaults(job="study")


def _animate_parser(sub) -> None:
    p = sub.add_parser("animate", help="watch a slip: stick-figure animation of a run's dry motion and slip trials",
                       description="Sagittal stick-figure animation of a dry run folder's solved motion "
                                   "(kinematics.mot + grf.mot) with slip trials of its sweeps overlaid "
                                   "(sweep*/motions/mu_<mu>_kinematics.mot + _grf.mot, written by `slipocp sweep`): "
                                   "segments and contact elements by the model's forward kinematics (filled = below "
                                   "the floor), GRF arrows at the centre of pressure, time and mu labelled. "
                                   ".mp4 needs ffmpeg (pip install 'slipocp[video]'), .gif uses Pillow, "
                                   ".png writes one frame at --time.")
    p.add_argument("run", type=Path, help="dry run folder, e.g. results/subject1/<run-id>")
    p.add_argument("--mu", type=float, nargs="+", default=[], metavar="X",
                   help="slip trials to overlay (mu of the leading foot; must have been swept)")
    p.add_argument("--out", type=Path, default=None,
                   help="output file .mp4 / .gif / .png (default <run>/animation.mp4, .gif without ffmpeg)")
    p.add_argument("--frames", type=int, default=96, help="number of frames over the window (default 96: 2 ms; at most 10000)")
    p.add_argument("--fps", type=int, default=24, help="frames per second of the video (default 24: ~20x slow motion; 1-240)")
    p.add_argument("--time", type=float, default=None, help="time [s] of the frame a .png shows (default mid-window)")
    p.add_argument("--dpi", type=int, default=100, help="resolution: 100 gives 600 x 600 pixels (10-1000)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(job="animate")


def _runs_parser(sub) -> None:
    p = sub.add_parser("runs", help="list run folders (id, kind, status, partial/stale); remove stale ones",
                       description="List the run folders under the results root and the sweep folders inside them: "
                                   "name, kind and status (from summary.json / sweep.json) and state - final, "
                                   "running (a live process owns the .partial folder), stale (its process is gone) "
                                   "or unknown (owned by another host). --clean-stale removes the stale .partial "
                                   "folders; nothing is removed without it.")
    _add_results(p)
    p.add_argument("--clean-stale", action="store_true", help="remove .partial folders whose process is gone")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(job="runs")


def _fields_parser(sub) -> None:
    p = sub.add_parser("fields", help="every key of the subject and problem files: type, default, range, unit, meaning",
                       description="The field reference of the subject and problem YAML files, generated from the "
                                   "validated configuration models (slipocp/config/), so it always matches what "
                                   "the loader accepts. Keys are dotted as for --set (e.g. mesh.intervals).")
    p.add_argument("which", nargs="?", choices=("subject", "problem", "all"), default="all",
                   help="which file's keys (default: both)")
    p.add_argument("--markdown", action="store_true", help="as markdown tables (for docs)")
    p.set_defaults(job="fields")


def _init_parser(sub) -> None:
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
    p.add_argument("--leg", choices=FEET, default=None,
                   help="leading (slipping) leg (default: the paper's left one if its heel contact is usable, "
                        "else the right one)")
    p.add_argument("--out", type=Path, default=None, help="subject file to write (default <model name>.yaml)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(job="init")


def _synthesize_parser(sub) -> None:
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
    p.set_defaults(job="synthesize")

#: the sub-commands in the order of ``slipocp --help``; each registers its parser and ``job``
SUBCOMMANDS = (_model_parser, _inspect_parser, _fit_shoe_parser, _solve_parser, _sweep_parser, _muscles_parser, _paper_parser,
               _compare_parser, _reproduce_parser, _recover_parser, _study_parser, _animate_parser, _runs_parser,
               _init_parser, _fields_parser, _synthesize_parser)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slipocp",
        description="Passive slip simulations after heel contact (Mahboobin, Cham & Piazza 2010): "
                    "subject-specific planar gait model, Neptune foot-floor contact, dry tracking by "
                    "direct collocation + IPOPT or particle swarm, and friction sweeps.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"slipocp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(sub)
    return parser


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


def _say(text: str) -> None:
    """A line on stderr that never raises: the terminal or the `| tee` reading it may be gone."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        _quiet_streams()


def _quiet_streams() -> None:
    """Point stdout and stderr at /dev/null: once a reader has gone, the interpreter's final flush
    would fail too (and turn the exit status into 120); what is left to say has nobody to read it."""
    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
        except (OSError, ValueError, AttributeError):
            continue
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
        except OSError:
            pass


def _one_line_warnings(message, category, filename, lineno, file=None, line=None) -> None:
    """slipocp's own RuntimeWarnings (a compiler missing, the cache unusable) as one ``warning:`` line."""
    _say(f"warning: {message}")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "job", None):
        parser.print_help()
        return 2
    interrupted = None   # the exit code of an interrupt, whatever happens to the output streams after it
    try:
        with interrupt.guard(), warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings
            try:
                _check_results_root(getattr(args, "results", None))
                return int(importlib.import_module(f".jobs.{args.job}", __package__).main(args) or 0)
            except BaseException as exc:
                # whatever CasADi made of a Ctrl-C (an IPOPT status is caught in ipopt.solve; here:
                # RuntimeError, SystemError, KeyboardInterrupt) is an interrupt, not a failure; so is
                # a write to a closed stderr while a signal is pending
                interrupted = interrupt.exit_code(exc)
                if interrupted is None or isinstance(exc, SystemExit):
                    raise
                _say(f"interrupted ({'SIGTERM' if interrupted == 143 else 'SIGINT'}); the run folder stays .partial")
                return interrupted
    except InputError as exc:
        _say(f"error: {exc}")
        return 2
    except KeyboardInterrupt as exc:  # a signal in the instant the guard was being installed/removed
        return interrupted or getattr(exc, "exit_code", 130)
    except BrokenPipeError:  # output piped into `head` and the like
        _quiet_streams()
        return interrupted or 0
    except OSError as exc:   # the machine, not the input: a full disk, a folder gone, an I/O error
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"error: {where}{exc.strerror or exc} (nothing finished was changed; an unfinished run folder stays "
             ".partial)")
        return interrupted or 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
