"""The muscle-driven pipeline (issue 27): a converged torque-driven dry run folder -> a judged muscle-driven
dry run ``<run>/muscles[-n]/`` -> (optionally) its excitation-replay slip sweep beside the torque replay.

:func:`solve_muscle_dry` chains :func:`slipocp.tracking.prepare.prepare_config` (the run's own resolved
configuration, ``actuation: muscles`` and the ``muscles``/``--set`` overrides) ->
:func:`slipocp.tracking.muscles.track_muscles` (IPOPT from the torque solution, the excitation-replay
verdict, the comparison with the torque-driven run, the CMC comparison) -> the files of
:mod:`slipocp.results.muscles` -> summary.json -> the folder's final name (``muscles`` when converged,
``muscles-<status>`` otherwise); :func:`slipocp.slip.muscle_sweep.run_muscle_sweep` then sweeps it.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from slipocp import analysis
from slipocp.config import Problem, apply_overrides, resolved_config, split_overrides, validate
from slipocp.errors import InputError
from slipocp.reports.muscles import muscle_section
from slipocp.results import PartialDir
from slipocp.results.folder import read_summary
from slipocp.results.load import load_run
from slipocp.results.muscles import write_config, write_muscle_run
from slipocp.slip.muscle_sweep import run_muscle_sweep
from slipocp.slip.sweep import require_good_run
from slipocp.tracking.muscles import MuscleTracked, cmc_comparison, track_muscles
from slipocp.tracking.prepare import Prepared, prepare_config


@dataclass
class MuscleRun:
    prep: Prepared
    tracked: MuscleTracked
    folder: Path
    summary: dict
    sweep: Optional[dict] = None
    sweep_folder: Optional[Path] = None

    @property
    def status(self) -> str:
        return self.summary["status"]


def muscle_problem(problem: Problem, overrides: Optional[list[str]], source: Path) -> Problem:
    """The torque run's problem with ``actuation: muscles`` and problem-level ``--set`` overrides."""
    subj, prob = split_overrides(overrides)
    if subj:
        raise InputError(f"--set {subj[0]}: a muscle-driven run keeps its torque run's subject; solve a new torque "
                         "run for another subject setting", field="--set")
    data = apply_overrides(problem.model_dump(mode="json"), ["actuation=muscles"] + list(prob), source)
    return validate(Problem, data, source)


def solve_muscle_dry(run_dir, overrides: Optional[list[str]] = None, *, name: str = "muscles", force: bool = False,
                     sweep: bool = False, progress: bool = False, verbose: bool = False,
                     log: Optional[Callable[[str], None]] = None) -> MuscleRun:
    """The muscle-driven dry run of a converged torque-driven run folder (``force`` for another status)."""
    log = log or (lambda m: None)
    run_dir = Path(run_dir)
    subject, problem0, sol, summary0 = load_run(run_dir)
    forced = require_good_run(summary0, run_dir, force)
    problem = muscle_problem(problem0, overrides, run_dir / "config.yaml")
    if subject.model.source != "osim":   # checked before a folder is made (MusclePlant says it again)
        raise InputError("muscle actuation reads the muscles from the subject's OpenSim model: the run's subject "
                         "needs model.source: osim with an osim_file", run_dir / "config.yaml", "subject.model.source")
    t0 = time.perf_counter()
    prep = prepare_config(subject, problem, log)
    # the torque run's own initial state (the same fit, taken from its solution so nothing can drift)
    prep = dataclasses.replace(prep, init=dataclasses.replace(prep.init, q=sol["q0"].copy(), v=sol["v0"].copy()))
    if "grf" not in sol or "v" not in sol:
        raise InputError("the torque run's solution.npz has no 'v' / 'grf' arrays (made by an older slipocp); "
                         "solve it again", run_dir / "solution.npz")
    torque = sol
    folder = PartialDir(run_dir, name)
    write_config(folder, resolved_config(subject, problem), run_dir)
    tracked = track_muscles(prep, problem, torque, progress=progress, verbose=verbose, log=log)
    cmc = None
    if subject.trial.cmc_controls_file is not None:
        cmc = cmc_comparison(tracked.sol, prep.window, tracked.plant.muscles.names, subject.trial.cmc_controls_file)
    write_muscle_run(folder, prep, tracked, cmc)
    summary = muscle_summary(prep, tracked, cmc, run_dir, forced, time.perf_counter() - t0)
    folder.write_json("summary.json", summary)
    path = folder.finish(summary["status"])
    log(f"muscle-driven dry run: {summary['status']} ({tracked.check.get('worst')}) -> {path}")
    out = MuscleRun(prep, tracked, path, summary)
    if sweep and summary["status"] == "converged":
        out.sweep_folder, out.sweep = run_muscle_sweep(path, log=log, quiet=not progress)
    return out


def muscle_summary(prep: Prepared, tracked: MuscleTracked, cmc: Optional[dict], torque_run: Path,
                   forced: Optional[str], seconds: float) -> dict:
    """summary.json of a muscle-driven dry run: the verdict, the comparison with the torque-driven run
    (tracking errors, net moments, reserves), the CMC comparison, the solver record, peak RCOF."""
    s, w, sol, plant = prep.subject, prep.window, tracked.sol, tracked.plant
    lead = s.leading_leg
    args = (w, prep.problem.tracking.rotations, plant.pm.idx_q, sol.t, sol.q, sol.grf)
    errors, smoothed = analysis.raw_tracking_errors(*args), analysis.tracking_errors(*args)
    peak_exp, t_exp = w.peak_rcof(lead, s.trial.rcof_threshold_N)
    t_fine = np.linspace(0, w.window_s, int(round(w.window_s * 1000)) + 1)
    peak_sim, t_sim = analysis.peak_rcof_sim(t_fine, analysis.interpolate(sol.t, sol.grf, t_fine), lead,
                                             s.trial.rcof_threshold_N)
    braking_N = s.trial.rcof_braking_threshold_fraction_bw * plant.total_weight()
    g_exp = w.grf_at(lead, t_fine)
    brake_exp, t_brake = analysis.braking_peak_rcof(t_fine, g_exp.fx, g_exp.fy, braking_N)
    comp = tracked.comparison
    return {
        "kind": "muscle_dry_tracking", "subject": s.name, "status": tracked.status, "solver_status": sol.status,
        "torque_run": str(torque_run), "forced_on_torque_status": forced,
        "verdict": {k: v for k, v in tracked.check.items() if k != "forward"},
        "dynamic_consistency": {k: v for k, v in tracked.check.items() if k != "forward"},
        "muscles": {"names": list(plant.muscles.names), "torque_joints": list(plant.torque_joints),
                    "reserve_joints": list(plant.reserve_joints), "osim": str(plant.osim_file),
                    "settings": prep.problem.muscles.model_dump(), "joint_passive": plant.joint_passive.model_dump()},
        "objective": sol.objective, "objective_terms": sol.terms, "iterations": sol.iterations,
        "solve": sol.record, "timing": {**tracked.timing, "total_s": seconds},
        "errors": errors, "errors_smoothed_targets": smoothed, "comparison_with_torque_driven": comp,
        "tracking_within_20_percent": comp["tracking_within_20_percent"],
        "reserves_within_5_percent": comp["reserves_within_5_percent"],
        "cmc": None if cmc is None else {k: v for k, v in cmc.items() if k not in ("t", "series")},
        "peak_rcof": {"experimental": peak_exp, "experimental_time_s": t_exp, "simulated": peak_sim,
                      "simulated_time_s": t_sim, "experimental_braking": analysis.optional(brake_exp),
                      "experimental_braking_time_s": analysis.optional(t_brake)},
        "leading_leg": lead, "heel_contact_s": w.heel_contact_s, "mesh": {"intervals": prep.problem.mesh.intervals,
                                                                          "scheme": prep.problem.mesh.scheme},
        "activation_range": {"min": float(sol.act.min()), "max": float(sol.act.max())},
        "fiber_length_range": {"min": float(sol.lt.min()), "max": float(sol.lt.max())},
        "fiber_velocity_range": {"min": float(sol.vt.min()), "max": float(sol.vt.max())},
    }


#: the muscle-model sensitivity of issue 27: each a full muscle-driven dry solve from the same torque run
#: (so each variant tracks the same dry trial) and its excitation-replay sweep
MUSCLE_VARIANTS = {
    "baseline": [],
    "compliant_tendon": ["muscles.tendon=compliant"],
    "no_force_velocity": ["muscles.force_velocity=false"],
    "tau_x0.5": ["muscles.activation_time_constant_s=0.0075", "muscles.deactivation_time_constant_s=0.03"],
    "tau_x1.5": ["muscles.activation_time_constant_s=0.0225", "muscles.deactivation_time_constant_s=0.09"],
}


def variant_folder_name(variant: str) -> str:
    return "muscles" if variant == "baseline" else f"muscles-{variant}"


def muscle_variants(run_dir, variants: Optional[dict] = None, extra: Optional[list[str]] = None, force: bool = False,
                    log: Optional[Callable[[str], None]] = None) -> list[dict]:
    """Each variant's muscle-driven dry run and sweep on a torque run folder (``<run>/muscles[-<variant>]``),
    a finished one with its sweep reused (resumable, as a study); ``extra``: overrides added to every variant
    (e.g. ``slip.jit=false``).  Returns one record per variant: folder, summary, sweep summary (or None)."""
    log = log or (lambda m: None)
    run_dir = Path(run_dir)
    out = []
    for variant, over in (variants or MUSCLE_VARIANTS).items():
        name = variant_folder_name(variant)
        folder = _finished(run_dir, name)
        summary = sweep_summary = None
        if folder is not None:
            summary = read_summary(folder)
        else:
            log(f"muscle-driven variant {variant}: solve")
            mr = solve_muscle_dry(run_dir, list(over) + list(extra or []), name=name, force=force, log=log)
            folder, summary = mr.folder, mr.summary
        if summary.get("status") == "converged":
            sweeps = sorted(p for p in folder.glob("sweep*") if (p / "sweep.json").is_file() and
                            not p.name.endswith(".partial"))
            if sweeps:
                sweep_summary = read_summary(sweeps[0], "sweep.json")
            else:
                log(f"muscle-driven variant {variant}: sweep")
                _, sweep_summary = run_muscle_sweep(folder, log=log, compare=variant == "baseline")
        out.append({"variant": variant, "overrides": list(over), "folder": str(folder), "summary": summary,
                    "sweep": sweep_summary})
    return out


def _finished(base: Path, name: str) -> Optional[Path]:
    """``<base>/<name>`` or ``<base>/<name>-<status>`` (inconsistent, failed) with a summary.json: a finished
    muscle-driven run (variant names share the prefix, so only the statuses a run can end with count)."""
    for p in [base / name] + [base / f"{name}-{st}" for st in ("inconsistent", "failed")]:
        if p.is_dir() and (p / "summary.json").is_file():
            return p
    return None


def muscle_section_of(run_dir: Path, log=None, extra: Optional[list[str]] = None) -> str:
    """The "muscle-driven" section (issue 27) of a torque-driven run folder for ``slipocp reproduce`` and
    ``slipocp muscles --variants``: its muscle-driven variants (:data:`MUSCLE_VARIANTS`, each solved and
    swept unless already there) and the baseline's torque-replay vs excitation-replay table."""
    records = muscle_variants(run_dir, extra=extra, log=log)
    base = next((r for r in records if r["variant"] == "baseline" and r.get("sweep")), None)
    table = None
    if base is not None:
        found = sorted(Path(base["folder"]).glob("sweep*/replay_comparison.json"))
        table = json.loads(found[0].read_text()) if found else None
    return muscle_section(records, table, f"Run folders: `{Path(run_dir)}/muscles*`.")
