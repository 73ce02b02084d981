"""The paper's passive slip study (§2 last paragraph, §3, Table 1, Figs. 5-6) on a dry run folder.

For every mu from ``mu_start`` down to ``mu_floor`` in ``mu_step`` decrements, the plant is
integrated forward for the window from the dry solution's initial state with the dry joint
moments, the trailing foot dry (mu = 1) and the leading foot at mu (exact contact, CVODES).
Each trial is compared with the dry replay (mu = 1, same integrator): leading hip/knee RMSE and
max |difference|, divergence onset per joint, heel slip.  The critical mu and Table 1 follow
(:func:`slipocp.analysis.critical_mu`), beside the simulated and experimental peak RCOF.
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from . import analysis, plots
from .config import Problem, SlipSweep, Subject
from .errors import InputError
from .plant import FEET, Plant
from .results import PartialDir, dumps, open_run, read_summary
from .simulate import Simulator, Trajectory


def mu_values(cfg: SlipSweep, source: Optional[str] = None) -> np.ndarray:
    """mu_start, mu_start - step, ..., down to mu_floor (inclusive), validated."""
    for name in ("mu_start", "mu_step", "mu_floor"):
        x = getattr(cfg, name)
        if not (isinstance(x, (int, float)) and math.isfinite(x)):
            raise InputError(f"must be a finite number, got {x!r}", source, f"slip.{name}")
    if not 0 < cfg.mu_floor <= cfg.mu_start <= 2:
        raise InputError(f"need 0 < mu_floor <= mu_start <= 2, got mu_start={cfg.mu_start}, "
                         f"mu_floor={cfg.mu_floor}", source, "slip")
    n = int(math.floor((cfg.mu_start - cfg.mu_floor) / cfg.mu_step + 1e-9)) + 1
    return np.round(cfg.mu_start - cfg.mu_step * np.arange(n), 10)


def check_mu(mu: float) -> float:
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and 0 < mu <= 2):
        raise InputError(f"mu must be a number in (0, 2], got {mu!r}", field="--mu")
    return float(mu)


def load_run(run_dir: Path) -> tuple[Subject, Problem, dict, dict]:
    """The resolved subject and problem a run was made with, its solution arrays and summary.

    A damaged run folder (a file missing, garbled or of the wrong shape) is an :class:`InputError`
    naming the file, before anything is built: the sweep trusts these arrays blindly."""
    from .config import read_yaml, validate

    run_dir = open_run(run_dir)
    path = run_dir / "config.yaml"
    cfg = read_yaml(path)
    for key in ("subject", "problem"):
        if not isinstance(cfg.get(key), dict):
            raise InputError("missing section (expected the resolved configuration of the run)", path, key)
    subject = validate(Subject, cfg["subject"], path, "subject")
    problem = validate(Problem, cfg["problem"], path, "problem")
    sol = _load_solution(run_dir / "solution.npz")
    path = run_dir / "summary.json"
    try:  # read_summary lets a non-UTF-8 file through as UnicodeDecodeError
        summary = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read summary: {exc}", path) from None
    if not isinstance(summary, dict) or not isinstance(summary.get("peak_rcof", {}), dict):
        raise InputError("expected a JSON object (with 'peak_rcof' an object, if present)", path)
    return subject, problem, sol, summary


def _load_solution(path: Path) -> dict:
    """``solution.npz`` as name -> array, with the keys and shapes the sweep uses checked."""
    import zipfile
    import zlib

    from .model import COORDINATES

    if not path.is_file():
        raise InputError("file not found" if not path.exists() else "not a file", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            sol = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, AttributeError, TypeError, zipfile.BadZipFile, zlib.error):
        # np.load on a non-npz file: ValueError (pickle), BadZipFile, or an ndarray without .files
        raise InputError("not a readable numpy .npz archive (damaged run folder?)", path) from None
    need = ("actuated", "t_nodes", "u", "q0", "v0", "t", "q")
    missing = [k for k in need if k not in sol]
    if missing:
        raise InputError(f"missing array{'s' if len(missing) > 1 else ''} {', '.join(missing)}", path)
    nq, nu, m, n = len(COORDINATES), sol["actuated"].size, sol["t_nodes"].size, sol["t"].size
    shapes = {"actuated": (nu,), "t_nodes": (m,), "u": (nu, m), "q0": (nq,), "v0": (nq,), "t": (n,), "q": (nq, n)}
    for key, shape in shapes.items():
        if sol[key].shape != shape:
            raise InputError(f"array '{key}' has shape {sol[key].shape}, expected {shape}", path)
    joints = [c for c in COORDINATES if not c.startswith("pelvis")]
    if sol["actuated"].dtype.kind != "U" or not set(sol["actuated"].tolist()) <= set(joints):
        raise InputError(f"array 'actuated' must name joints among {' '.join(joints)}", path)
    for key in need[1:]:
        if sol[key].dtype.kind not in "fi" or not np.all(np.isfinite(sol[key])):
            raise InputError(f"array '{key}' is not all finite numbers", path)
    if m < 2 or n < 2 or np.any(np.diff(sol["t_nodes"]) <= 0) or np.any(np.diff(sol["t"]) <= 0):
        raise InputError("times 't_nodes' and 't' must be increasing with at least 2 values", path)
    return sol


class SlipStudy:
    """Trials of one dry solution: built once, run for any set of mu."""

    def __init__(self, plant: Plant, sol: dict, leg: str, cfg: SlipSweep, threads: Optional[int] = None):
        self.plant, self.sol, self.leg, self.cfg = plant, sol, leg, cfg
        self.sim = Simulator(plant, sol["t_nodes"], None, rtol=cfg.rtol, atol=cfg.atol, threads=threads, jit=cfg.jit)
        jid, point = analysis.heel_point(plant, leg)
        self.heel = plant.dyn.point_kinematics([jid], point.reshape(3, 1), name="heel")
        self.dry = self.trial(1.0)

    def mu_pair(self, mu: float) -> tuple[float, float]:
        return (mu, 1.0) if self.leg == "l" else (1.0, mu)

    def trial(self, mu: float) -> Trajectory:
        return self.sim.run(self.sol["q0"], self.sol["v0"], self.sol["u"], self.mu_pair(mu))

    def trials(self, mus: Sequence[float], progress=None) -> list[Trajectory]:
        """Trials in chunks (one mapped, multi-threaded call per chunk) with a progress callback."""
        out = []
        chunk = max(2, 2 * self.sim.threads)
        for i in range(0, len(mus), chunk):
            part = [self.mu_pair(m) for m in mus[i:i + chunk]]
            out += self.sim.run_many(self.sol["q0"], self.sol["v0"], self.sol["u"], part)
            if progress:
                progress(len(part))
        return out

    def heel_xv(self, tr: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = self.heel.map(len(tr.t))(tr.q, tr.v)
        return np.asarray(pos)[0], np.asarray(vel)[0]

    def metrics(self, tr: Trajectory) -> dict:
        if not tr.success:
            return {"success": False}
        hx, hv = self.heel_xv(tr)
        dx, dv = self.heel_xv(self.dry)
        m = analysis.slip_metrics(tr.t, tr.q, self.dry.q, hx, dx, hv, dv, self.plant.pm.idx_q, self.leg,
                                  self.cfg.onset_threshold_deg)
        k = FEET.index(self.leg) * 2
        m["peak_rcof_leading"] = analysis.optional(analysis.peak_rcof(tr.t, tr.grf[k], tr.grf[k + 1])[0])
        m.update(analysis.slip_realism(tr.t, tr.q, tr.grf, self.plant.pm.idx_q, self.leg))
        m["success"] = True
        return m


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
        folder_name: Optional[str] = None) -> tuple[Path, dict]:
    """The sweep job on an existing dry run folder; writes ``<run>/sweep[-n].partial/`` and renames it
    to ``<run>/sweep[-n]`` (``-trials_failed`` appended when trials failed) once sweep.json is written.
    Refuses a dry run that is not `converged` unless ``force``.  ``mus``: an explicit list of mu
    (a study's; critical mu as for the default sweep); ``folder_name``: instead of ``sweep`` (a
    study names the folder by its task id)."""
    from tqdm import tqdm

    log = log or (lambda m: None)
    run_dir = Path(run_dir)
    subject, problem, sol, dry_summary = load_run(run_dir)
    forced = require_good_run(dry_summary, run_dir, force)
    if forced:
        log(f"WARNING: sweeping a dry run whose status is '{forced}' (--force); the output is marked as forced")
    cfg = problem.slip.model_copy(update=overrides or {})
    listed = mus is not None
    if single_mu is not None:
        mus = np.array([check_mu(single_mu)])
    elif mus is not None:
        mus = np.array(sorted({check_mu(float(m)) for m in mus}, reverse=True))
    else:
        mus = mu_values(cfg, str(run_dir / "config.yaml"))
    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    leg = subject.leading_leg
    t0 = time.perf_counter()
    study = SlipStudy(plant, sol, leg, cfg)
    t_build = time.perf_counter() - t0
    bar = tqdm(total=len(mus), desc="slip trials", unit="trial", disable=quiet, leave=False)
    t1 = time.perf_counter()
    trials = study.trials(list(mus), progress=bar.update)
    t_trials = time.perf_counter() - t1
    bar.close()
    rows = []
    for mu, tr in zip(mus, trials):
        rows.append({"mu": float(mu), **study.metrics(tr)})
    ok = [r for r in rows if r.get("success")]
    crit = analysis.critical_mu([r["mu"] for r in ok], [r["knee_rmse_deg"] for r in ok], cfg.critical_knee_rmse_deg) \
        if single_mu is None else None
    ok_trials = [tr for tr in trials if tr.success]
    tab = analysis.table1([r["mu"] for r in ok], [tr.q for tr in ok_trials], study.dry.q, plant.pm.idx_q, leg, crit)
    rho = analysis.spearman([r["mu"] for r in ok], [r["knee_rmse_deg"] for r in ok]) if len(ok) > 2 else None
    peak = dry_summary.get("peak_rcof", {})
    dry_vs_coll = analysis.consistency(study.dry.t, study.dry.q, sol["t"], sol["q"],
                                       [n for n in plant.pm.coordinate_names if n not in ("pelvis_tx", "pelvis_ty")],
                                       plant.pm.idx_q)
    summary = {
        "kind": "slip_sweep", "run": str(run_dir), "subject": subject.name, "leading_leg": leg,
        "forced_on_dry_status": forced,
        "contact": "exact", "integrator": f"CVODES rtol={cfg.rtol:g} atol={cfg.atol:g}",
        "mu": {"start": cfg.mu_start, "step": cfg.mu_step, "floor": cfg.mu_floor, "n_trials": len(mus),
               "single": single_mu, "list": [float(m) for m in mus] if listed else None},
        "criterion": {"critical_knee_rmse_deg": cfg.critical_knee_rmse_deg,
                      "onset_threshold_deg": cfg.onset_threshold_deg},
        "critical_mu": crit,
        "peak_rcof_simulated": peak.get("simulated"), "peak_rcof_experimental": peak.get("experimental"),
        "critical_minus_peak_rcof_sim": None if crit is None or peak.get("simulated") is None
        else crit - peak["simulated"],
        "critical_minus_peak_rcof_exp": None if crit is None or peak.get("experimental") is None
        else crit - peak["experimental"],
        "peak_rcof_experimental_braking": peak.get("experimental_braking"),
        "peak_rcof_experimental_braking_time_s": peak.get("experimental_braking_time_s"),
        "critical_minus_peak_rcof_exp_braking": None if crit is None or peak.get("experimental_braking") is None
        else crit - peak["experimental_braking"],
        "realism": _realism(ok, plant.total_weight()),
        "spearman_mu_vs_knee_rmse": rho,
        "table1": tab,
        "dry_replay_vs_collocation_rms_deg": dry_vs_coll,
        "knee_diverges_before_hip": _knee_first(rows, crit),
        "failed_trials": [r["mu"] for r in rows if not r.get("success")],
        "timing": {"build_s": t_build, "trials_s": t_trials, "per_trial_s": t_trials / max(len(mus), 1),
                   "threads": study.sim.threads},
        "trials": rows,
    }
    summary["status"] = "complete" if not summary["failed_trials"] else "trials_failed"
    folder = PartialDir(run_dir, folder_name or ("sweep" if single_mu is None else f"mu-{single_mu:.2f}"))
    _write(folder.path, summary, rows, study, trials, mus, crit, subject, plant, tab)
    out = folder.finish(summary["status"])   # <run>/sweep[-n] or <run>/sweep[-n]-trials_failed
    log(f"sweep: {len(mus)} trials in {t_trials:.1f} s; critical mu {crit}; peak RCOF sim "
        f"{_f(peak.get('simulated'))} exp {_f(peak.get('experimental'))} (braking {_f(peak.get('experimental_braking'))})")
    return out, summary


def _f(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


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


def _write(out: Path, summary: dict, rows: list, study: SlipStudy, trials, mus, crit, subject, plant, tab) -> None:
    keys = ["mu", "success", "hip_rmse_deg", "hip_max_abs_deg", "hip_onset_s", "knee_rmse_deg", "knee_max_abs_deg",
            "knee_onset_s", "heel_slip_max_m", "heel_slip_end_m", "heel_slip_velocity_peak_m_s", "peak_rcof_leading",
            "hip_diff_end_deg", "knee_diff_end_deg", "knee_max_extension_deg", "min_total_vertical_grf_N",
            "leading_foot_lifted", "leading_foot_lift_s", "heel_travel"]
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})
    from .report import table1_csv, table1_markdown

    (out / "table1.md").write_text(table1_markdown(summary, subject.name))
    (out / "table1.csv").write_text(table1_csv(summary))
    leg = study.leg
    dry = _channels(plant, leg, study.dry)
    family = _family(mus, crit)
    sel = [(float(m), _channels(plant, leg, tr)) for m, tr in zip(mus, trials) if tr.success and float(m) in family]
    onsets = {r["mu"]: {f"knee_flexion_{leg}": r["knee_onset_s"], f"hip_flexion_{leg}": r["hip_onset_s"]}
              for r in rows if r.get("success") and r["mu"] in family}
    if len(mus) > 1 or mus[0] != 1.0:
        lifted = {r["mu"] for r in rows if r.get("success") and r.get("leading_foot_lifted")}
        plots.slip_family_figure(out / "fig5_slip_family.png", leg, study.dry.t, dry, sel, crit, onsets,
                                 title=f"{subject.name}: passive slips", lifted=lifted)
        slips = [(float(m), study.heel_xv(tr)[0] - study.heel_xv(study.dry)[0])
                 for m, tr in zip(mus, trials) if tr.success and float(m) in family]
        plots.heel_slip_figure(out / "heel_slip.png", study.dry.t, slips, title=f"{subject.name}: leading heel slip")
    summary["motions"] = _write_motions(out, plant, subject, trials, mus)
    note = _fig6(out, subject, plant, leg, study, trials, mus, crit)
    summary["fig6"] = note
    (out / "sweep.json").write_text(dumps(summary))  # non-finite floats as "nan"/"inf", see results.py


def _write_motions(out: Path, plant: Plant, subject: Subject, trials, mus) -> dict:
    """Each slip trial's motion as OpenSim files (issue 12 item 6), so a slip can be opened in OpenSim
    or plotted: ``motions/mu_<mu>_kinematics.mot`` (all coordinates, degrees for angles) and
    ``motions/mu_<mu>_grf.mot`` (exact-contact GRF and CoP in the layout of the dry run's grf.mot)."""
    from .opensim_io import TRANSLATIONS, grf_columns, write_sto

    folder = out / "motions"
    folder.mkdir(exist_ok=True)
    names = plant.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]
    forces = plant.contact(None).forces
    written = []
    for mu, tr in zip(mus, trials):
        if not tr.success:
            continue
        tag = f"mu_{float(mu):.2f}"
        note = [f"slipocp passive slip of {subject.name}: dry moments, leading ({subject.leading_leg}) foot mu = "
                f"{float(mu):.4g}, exact contact; t = 0 at heel contact"]
        write_sto(folder / f"{tag}_kinematics.mot", tr.t, {n: tr.q[plant.idx(n)] for n in names}, name=tag,
                  in_degrees=True, angle_columns=angles, comments=note)
        cop = np.asarray(forces.map(len(tr.t))(tr.q, tr.v, np.repeat(np.asarray(tr.mu, float).reshape(2, 1),
                                                                       len(tr.t), 1))[2])
        write_sto(folder / f"{tag}_grf.mot", tr.t, grf_columns(tr.grf, cop, subject.contact.floor_height_m),
                  name=f"{tag}_grf", in_degrees=False, comments=note)
        written.append(float(mu))
    return {"folder": "motions", "mu": written}


def _channels(plant: Plant, leg: str, tr: Trajectory) -> dict:
    return {f"hip_flexion_{leg}": np.degrees(tr.q[plant.idx(f"hip_flexion_{leg}")]),
            f"knee_flexion_{leg}": -np.degrees(tr.q[plant.idx(f"knee_angle_{leg}")])}


def _family(mus: np.ndarray, crit: Optional[float]) -> set:
    """The mu values drawn in Fig. 5: 1.0, a few intermediate, around the critical value, the floor."""
    picks = {float(mus[0]), float(mus[-1])}
    for target in (0.5, 0.3, 0.25):
        picks.add(float(mus[np.argmin(np.abs(mus - target))]))
    if crit is not None:
        for d in (-0.02, 0.0, 0.01, 0.03):
            picks.add(float(mus[np.argmin(np.abs(mus - (crit + d)))]))
    return picks


def _fig6(out, subject, plant, leg, study, trials, mus, crit) -> str:
    """Paper Fig. 6 needs an experimental slip trial; a subject without one is noted, not faked."""
    if subject.trial.slip_ik_file is None:
        return "skipped: the subject file names no experimental slip trial (trial.slip_ik_file)"
    from .data import COORDINATES
    from .opensim_io import kinematics_to_si, read_sto

    table = read_sto(subject.trial.slip_ik_file)
    q = kinematics_to_si(table, [c for c in COORDINATES if c in table])
    t0 = subject.trial.slip_heel_contact_s or 0.0
    t = table.time - t0
    keep = (t >= 0) & (t <= study.dry.t[-1])
    mu = crit - 0.01 if crit is not None else float(mus[-1])
    tr = trials[int(np.argmin(np.abs(mus - mu)))]
    exp = {f"hip_flexion_{leg}": np.degrees(q[f"hip_flexion_{leg}"][keep]),
           f"knee_flexion_{leg}": -np.degrees(q[f"knee_angle_{leg}"][keep])}
    plots.experimental_slip_figure(out / "fig6_experimental_slip.png", leg, t[keep], exp, tr.t,
                                   _channels(plant, leg, tr), float(mus[np.argmin(np.abs(mus - mu))]),
                                   title=f"{subject.name}: experimental vs simulated slip")
    return "written"
