"""The paper's passive slip study (§2 last paragraph, §3, Table 1, Figs. 5-6) on a dry run folder.

For every mu from ``mu_start`` down to ``mu_floor`` in ``mu_step`` decrements, the plant is
integrated forward for the window from the dry solution's initial state with the dry joint
moments, the trailing foot dry (mu = 1) and the leading foot at mu (exact contact, CVODES).
Each trial is compared with the dry replay (mu = 1, same integrator): leading hip/knee RMSE and
max |difference|, divergence onset per joint, heel slip.  The critical mu and Table 1 follow
(:func:`slipocp.analysis.critical_mu_of_trials`: knee RMSE above ``critical_knee_rmse_deg`` *and*
the heel sliding more than ``critical_heel_slip_m``), beside the knee criterion alone, the slip-onset
mu and the simulated and experimental peak RCOF.
The trials themselves and their metrics: :class:`slipocp.slip.trials.SlipStudy`.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from slipocp import analysis
from slipocp.config import SlipSweep, validate
from slipocp.errors import InputError
from slipocp.model.plant import Plant
from slipocp.reports.text import sweep_log_line
from slipocp.results import PartialDir
from slipocp.results.figure_worker import FigureWorker
from slipocp.results.load import load_run
from slipocp.results.sweep_files import write_sweep
from slipocp.slip.trials import SlipStudy


def mu_values(cfg: SlipSweep) -> np.ndarray:
    """mu_start, mu_start - step, ..., down to mu_floor (inclusive); ``cfg`` is validated (its range
    rule lives in :class:`slipocp.config.SlipSweep`)."""
    return np.round(cfg.mu_start - cfg.mu_step * np.arange(cfg.n_trials()), 10)


def slip_settings(problem_slip: SlipSweep, overrides: Optional[dict], source=None) -> SlipSweep:
    """The problem file's ``slip`` section with ``overrides`` (e.g. the command line's range),
    validated as a whole (``model_copy(update=...)`` would skip the range rule)."""
    return validate(SlipSweep, {**problem_slip.model_dump(), **(overrides or {})}, source, "slip")


def check_mu(mu: float, field: str = "--mu", upper: float = 2.0) -> float:
    """A friction coefficient given on the command line: a finite number in (0, upper]; the one
    check of every mu option (the problem file's slip section is checked by config.SlipSweep)."""
    if not (isinstance(mu, (int, float)) and not isinstance(mu, bool) and math.isfinite(mu) and 0 < mu <= upper):
        raise InputError(f"mu must be a number in (0, {upper:g}], got {mu!r}", field=field)
    return float(mu)


def require_good_run(summary: dict, run_dir: Path, force: bool) -> Optional[str]:
    """A slip study replays the dry moments, so it means something only for a `converged` dry run
    (IPOPT succeeded and its forward simulation reproduces it).  Returns the status when forced."""
    status = summary.get("status")
    if status == "converged":
        return None
    if not force:
        why = (summary.get("dynamic_consistency") or {}).get("worst") or summary.get("solver_status")
        raise InputError(f"the dry run is '{status}', not 'converged' ({why}); its slip trials would replay wrong "
                         f"moments - pass --force to sweep it anyway (the output is then marked as forced)",
                         run_dir / "summary.json", "status")
    return str(status)


def run(run_dir: Path, overrides: Optional[dict] = None, single_mu: Optional[float] = None, quiet: bool = False,
        log=None, force: bool = False, mus: Optional[Sequence[float]] = None,
        folder_name: Optional[str] = None, figures: Optional[FigureWorker] = None) -> tuple[Path, dict]:
    """The sweep job on an existing dry run folder; writes ``<run>/sweep[-n].partial/`` and renames it
    to ``<run>/sweep[-n]`` (``-trials_failed`` appended when trials failed) once sweep.json is written.
    Refuses a dry run that is not `converged` unless ``force``.  ``mus``: an explicit list of mu
    (a study's; critical mu as for the default sweep); ``folder_name``: instead of ``sweep`` (a
    study names the folder by its task id); ``figures``: a figure helper started by the caller
    (the CLI starts it before its heavy imports), else one is started here; stopped on return."""

    log = log or (lambda m: None)
    run_dir = Path(run_dir)
    subject, problem, sol, dry_summary = load_run(run_dir)
    forced = require_good_run(dry_summary, run_dir, force)
    if forced:
        log(f"WARNING: sweeping a dry run whose status is '{forced}' (--force); the output is marked as forced")
    cfg = slip_settings(problem.slip, overrides)
    mus, mu_record = _mu_choice(cfg, run_dir, single_mu, mus)
    figures = figures or FigureWorker()   # a helper process: imports matplotlib meanwhile, then draws
    try:
        plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
        t0 = time.perf_counter()
        study = SlipStudy(plant, sol, subject.leading_leg, cfg)
        t_build = time.perf_counter() - t0
        bar = tqdm(total=len(mus), desc="slip trials", unit="trial", disable=quiet, leave=False)
        t1 = time.perf_counter()
        trials = study.trials(list(mus), progress=bar.update)
        t_trials = time.perf_counter() - t1
        bar.close()
        rows = [{"mu": float(mu), **study.metrics(tr)} for mu, tr in zip(mus, trials)]
        summary = _summary(run_dir, subject, plant, cfg, mu_record, forced, study, trials, rows, sol, dry_summary,
                           {"build_s": t_build, "trials_s": t_trials})
        summary["status"] = "complete" if not summary["failed_trials"] else "trials_failed"
        folder = PartialDir(run_dir, folder_name or ("sweep" if single_mu is None else f"mu-{single_mu:.2f}"))
        write_sweep(folder.path, summary, rows, study, trials, mus, summary["critical_mu"], subject, plant, figures)
        out = folder.finish(summary["status"])   # <run>/sweep[-n] or <run>/sweep[-n]-trials_failed
    finally:
        figures.close()   # after an error or interrupt: the helper is stopped, never left behind
    log(sweep_log_line(summary))
    return out, summary


def _mu_choice(cfg: SlipSweep, run_dir: Path, single_mu: Optional[float],
               mus: Optional[Sequence[float]]) -> tuple[np.ndarray, dict]:
    """The mu of the trials (one ``single_mu``, a study's list, else the problem file's sweep), and
    sweep.json's record of them."""
    listed = mus is not None
    if single_mu is not None:
        mus = np.array([check_mu(single_mu)])
    elif mus is not None:
        mus = np.array(sorted({check_mu(float(m)) for m in mus}, reverse=True))
    else:
        mus = mu_values(cfg)
    return mus, {"start": cfg.mu_start, "step": cfg.mu_step, "floor": cfg.mu_floor, "n_trials": len(mus),
                 "single": single_mu, "list": [float(m) for m in mus] if listed else None}


def _summary(run_dir: Path, subject, plant: Plant, cfg: SlipSweep, mu_record: dict, forced: Optional[str],
             study: SlipStudy, trials: list, rows: list, sol: dict, dry_summary: dict, timing: dict) -> dict:
    """sweep.json's record (without its status): critical mu (none for a single-mu run) beside the
    simulated and experimental peak RCOF of the dry run, Table 1, realism, knee-before-hip onsets."""
    leg = subject.leading_leg
    ok = [r for r in rows if r.get("success")]
    single = mu_record["single"] is not None
    crit = None if single else analysis.critical_mu_of_trials(rows, cfg.critical_knee_rmse_deg, cfg.critical_heel_slip_m)
    knee_only = None if single else analysis.critical_mu_of_trials(rows, cfg.critical_knee_rmse_deg, 0.0)
    at_knee_only = next((r for r in rows if knee_only is not None and r["mu"] == knee_only), {})
    ok_trials = [tr for tr in trials if tr.success]
    tab = analysis.table1([r["mu"] for r in ok], [tr.q for tr in ok_trials], study.dry.q, plant.pm.idx_q, leg, crit)
    rho = analysis.spearman([r["mu"] for r in ok], [r["knee_rmse_deg"] for r in ok]) if len(ok) > 2 else None
    peak = dry_summary.get("peak_rcof", {})
    onset, onset_gap = analysis.slip_onset_vs_rcof(rows, peak.get("experimental_braking"))
    dry_vs_coll = analysis.consistency(study.dry.t, study.dry.q, sol["t"], sol["q"],
                                       [n for n in plant.pm.coordinate_names if n not in ("pelvis_tx", "pelvis_ty")],
                                       plant.pm.idx_q)
    return {
        "kind": "slip_sweep", "run": str(run_dir), "subject": subject.name, "leading_leg": leg,
        "forced_on_dry_status": forced,
        "contact": "exact", "integrator": f"CVODES rtol={cfg.rtol:g} atol={cfg.atol:g}",
        "mu": mu_record,
        "criterion": {"critical_knee_rmse_deg": cfg.critical_knee_rmse_deg,
                      "critical_heel_slip_m": cfg.critical_heel_slip_m,
                      "critical_rule": analysis.critical_rule(cfg.critical_knee_rmse_deg, cfg.critical_heel_slip_m),
                      "onset_threshold_deg": cfg.onset_threshold_deg},
        "critical_mu": crit,
        "critical_mu_knee_only": knee_only,
        "heel_slip_at_knee_only_m": at_knee_only.get("heel_slip_on_floor_m", at_knee_only.get("heel_slip_max_m")),
        "peak_rcof_simulated": peak.get("simulated"), "peak_rcof_experimental": peak.get("experimental"),
        "critical_minus_peak_rcof_sim": None if crit is None or peak.get("simulated") is None
        else crit - peak["simulated"],
        "critical_minus_peak_rcof_exp": None if crit is None or peak.get("experimental") is None
        else crit - peak["experimental"],
        "peak_rcof_experimental_braking": peak.get("experimental_braking"),
        "peak_rcof_experimental_raw": peak.get("experimental_raw"),
        "peak_rcof_experimental_braking_raw": peak.get("experimental_braking_raw"),
        "peak_rcof_experimental_braking_time_s": peak.get("experimental_braking_time_s"),
        "critical_minus_peak_rcof_exp_braking": None if crit is None or peak.get("experimental_braking") is None
        else crit - peak["experimental_braking"],
        "slip_onset_mu": onset, "slip_onset_threshold_m": analysis.SLIP_ONSET_M,
        "slip_onset_minus_peak_rcof_exp_braking": onset_gap,
        "realism": _realism(ok, plant.total_weight()),
        "spearman_mu_vs_knee_rmse": rho,
        "table1": tab,
        "dry_replay_vs_collocation_rms_deg": dry_vs_coll,
        "knee_diverges_before_hip": _knee_first(rows, crit),
        "failed_trials": [r["mu"] for r in rows if not r.get("success")],
        "timing": {**timing, "per_trial_s": timing["trials_s"] / max(mu_record["n_trials"], 1), "threads": study.sim.threads},
        "trials": rows,
    }


def _realism(ok: list, body_weight_N: float) -> dict:
    """Slip realism over all successful trials: is any of them a lift, a hyperextension, a fall?"""
    if not ok:
        return {}
    low = min(ok, key=lambda r: r["min_total_vertical_grf_N"])
    knee = max(ok, key=lambda r: r["knee_max_extension_deg"])
    return {"lift_threshold_N": analysis.LIFT_THRESHOLD_N, "contact_established_N": analysis.LOADED_N,
            "lifted_trials_mu": [r["mu"] for r in ok if r["leading_foot_lifted"]],
            "knee_max_extension_deg": knee["knee_max_extension_deg"], "knee_max_extension_mu": knee["mu"],
            "min_total_vertical_grf_N": low["min_total_vertical_grf_N"], "min_total_vertical_grf_mu": low["mu"],
            "min_total_vertical_grf_bw": low["min_total_vertical_grf_N"] / body_weight_N,
            "leading_normal_min_after_contact_N": min(r["leading_normal_min_after_contact_N"] for r in ok),
            "body_weight_N": body_weight_N}


def _knee_first(rows: list, crit: Optional[float]) -> dict:
    """Onset of divergence of knee and hip for the trials below the critical mu (paper Fig. 5)."""
    below = [r for r in rows if r.get("success") and (crit is None or r["mu"] <= crit + 1e-9)]
    pairs = [(r["mu"], r["knee_onset_s"], r["hip_onset_s"]) for r in below]
    both = [(mu, k, h) for mu, k, h in pairs if np.isfinite(k)]
    first = [np.isfinite(k) and (not np.isfinite(h) or k < h) for _, k, h in both]
    return {"trials": len(both), "knee_first": int(sum(first)),
            "fraction": (sum(first) / len(both)) if both else None,
            "onsets_s": [{"mu": mu, "knee": k, "hip": h} for mu, k, h in pairs]}
