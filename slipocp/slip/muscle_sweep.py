"""Muscle-driven passive slips (issue 27 item 4): the paper's sweep with the dry *excitations* replayed
through activation and contraction dynamics (:class:`slipocp.muscles.simulate.MuscleSimulator`, exact
contact) instead of the dry joint moments, side by side with the torque replay of the torque-driven
dry run the muscle-driven one started from.

Each replay is compared with its own dry trial (mu = 1, same integrator), exactly as the torque sweep
(:class:`slipocp.slip.trials.SlipStudy`, :mod:`slipocp.slip.sweep`): critical mu, slip onset, Table 1,
Fig. 5.  :func:`replay_table` adds the leading hip, knee and heel at 100 and 190 ms for every mu from
the floor up to the torque replay's critical mu.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from slipocp import analysis
from slipocp.model.plant import Plant
from slipocp.muscles.plant import MusclePlant
from slipocp.muscles.simulate import MuscleSimulator
from slipocp.reports import muscles as muscle_reports
from slipocp.results import PartialDir
from slipocp.results.folder import dumps
from slipocp.results.load import load_run
from slipocp.results.muscles import load_muscle_run
from slipocp.results.sweep_files import write_sweep
from slipocp.slip.sweep import _mu_choice, _summary, require_good_run, slip_settings
from slipocp.slip.trials import SlipStudy

#: the instants of the replay table [s after heel contact]
TABLE_TIMES_S = (0.10, 0.19)


def muscle_study(folder: Path, cfg=None, threads: Optional[int] = None):
    """(subject, problem, plant, study) of a muscle-driven run folder: its excitation replay."""
    subject, problem, sol, summary = load_muscle_run(folder)
    cfg = cfg or problem.slip
    plant = MusclePlant(subject, problem.muscles)
    sim = MuscleSimulator.exact(plant, sol["t_nodes"], sol["muscle_state0"], cfg, threads=threads)
    replay = {"t_nodes": sol["t_nodes"], "q0": sol["q0"], "v0": sol["v0"], "u": np.vstack([sol["e"], sol["u"]]),
              "t": sol["t"], "q": sol["q"]}
    return subject, problem, plant, SlipStudy(plant, replay, subject.leading_leg, cfg, sim=sim), summary


def torque_study(run_dir: Path, cfg, threads: Optional[int] = None):
    """(plant, study) of the torque-driven dry run: its moment replay."""
    subject, _, sol, _ = load_run(run_dir)
    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    return plant, SlipStudy(plant, sol, subject.leading_leg, cfg, threads=threads)


def run_muscle_sweep(folder: Path, overrides: Optional[dict] = None, mus: Optional[Sequence[float]] = None,
                     quiet: bool = True, log=None, force: bool = False, compare: bool = True,
                     folder_name: str = "sweep") -> tuple[Path, dict]:
    """The sweep on a muscle-driven run folder -> ``<folder>/sweep[-n]/`` (as the torque sweep's
    folder, plus ``replay_comparison.{json,md}`` and ``figures/replay_comparison.png`` when ``compare``:
    the torque replay of the dry run in ``summary.json['torque_run']`` at the same mu)."""
    log = log or (lambda m: None)
    folder = Path(folder)
    _, problem0, _, summary0 = load_muscle_run(folder)
    forced = require_good_run(summary0, folder, force)
    cfg = slip_settings(problem0.slip, overrides)
    mus_arr, mu_record = _mu_choice(cfg, folder, None, mus)
    t0 = time.perf_counter()
    subject, problem, plant, study, summary = muscle_study(folder, cfg)
    t_build = time.perf_counter() - t0
    bar = tqdm(total=len(mus_arr), desc="muscle slip trials", unit="trial", disable=quiet, leave=False)
    t1 = time.perf_counter()
    trials = study.trials(list(mus_arr), progress=bar.update)
    t_trials = time.perf_counter() - t1
    bar.close()
    rows = [{"mu": float(mu), **study.metrics(tr)} for mu, tr in zip(mus_arr, trials)]
    replay = {"t": study.sol["t"], "q": study.sol["q"]}
    out = _summary(folder, subject, plant, cfg, mu_record, forced, study, trials, rows, replay, summary,
                   {"build_s": t_build, "trials_s": t_trials})
    out["kind"] = "muscle_slip_sweep"
    out["replay"] = "excitations through activation and contraction dynamics"
    out["muscles"] = problem.muscles.model_dump()
    out["activation_range"] = _activation_range(trials)
    out["fiber_ranges"] = _fiber_ranges(plant, trials)
    out["status"] = "complete" if not out["failed_trials"] else "trials_failed"
    target = PartialDir(folder, folder_name)
    write_sweep(target.path, out, rows, study, trials, mus_arr, out["critical_mu"], subject, plant)
    if compare and summary.get("torque_run"):
        t2 = time.perf_counter()
        _, tstudy = torque_study(Path(summary["torque_run"]), cfg)
        t_trials_torque = tstudy.trials(list(mus_arr))
        trows = [{"mu": float(mu), **tstudy.metrics(tr)} for mu, tr in zip(mus_arr, t_trials_torque)]
        table = replay_table(tstudy, t_trials_torque, trows, study, trials, rows, mus_arr, cfg.critical_knee_rmse_deg)
        table["torque_replay_s"] = time.perf_counter() - t2
        (target.path / "replay_comparison.json").write_text(dumps(table))
        (target.path / "replay_comparison.md").write_text(muscle_reports.replay_table_markdown(table))
        muscle_reports.replay_figure(target.path / "figures" / "replay_comparison.png", subject.leading_leg, mus_arr,
                                     {"torque replay": table["columns"]["torques"],
                                      "excitation replay": table["columns"]["muscles"]},
                                     {"torque replay": table["summary"]["torques"]["critical_mu"],
                                      "excitation replay": table["summary"]["muscles"]["critical_mu"]},
                                     title=f"{subject.name}: passive slips, torque vs excitation replay")
        out["replay_comparison"] = table["summary"]
        (target.path / "sweep.json").write_text(dumps(out))
    path = target.finish(out["status"])
    log(f"muscle sweep: {len(mus_arr)} trials in {t_trials:.1f} s, critical mu {out['critical_mu']}, "
        f"slip onset mu {out['slip_onset_mu']} -> {path}")
    return path, out


def _activation_range(trials) -> dict:
    ok = [tr for tr in trials if tr.success and tr.act is not None]
    if not ok:
        return {}
    return {"min": float(min(tr.act.min() for tr in ok)), "max": float(max(tr.act.max() for tr in ok))}


def _fiber_ranges(plant: MusclePlant, trials) -> dict:
    """The normalised fibre lengths and velocities the replays reach (the curves' domains: l~ in
    [0.2, 1.8], v~ in [-1, 1]): min / max over all successful trials, and where v~ is smallest."""
    lo_v, hi_v, lo_l, hi_l, where = np.inf, -np.inf, np.inf, -np.inf, None
    for tr in trials:
        if not tr.success:
            continue
        m = plant.muscle_moments_at(tr.q, tr.v, tr.act, tr.ft)
        if m["vt"].min() < lo_v:
            k = np.unravel_index(np.argmin(m["vt"]), m["vt"].shape)
            where = {"mu": float(tr.mu.min()), "muscle": plant.muscles.names[k[0]], "t_s": float(tr.t[k[1]])}
        lo_v, hi_v = min(lo_v, float(m["vt"].min())), max(hi_v, float(m["vt"].max()))
        lo_l, hi_l = min(lo_l, float(m["lt"].min())), max(hi_l, float(m["lt"].max()))
    return {"fiber_velocity": [lo_v, hi_v], "fiber_length": [lo_l, hi_l], "fastest_shortening": where}


def _at(study: SlipStudy, tr, t_s: float) -> dict:
    """Leading hip and knee [deg] and heel [m] minus the replay's own dry trial at t_s."""
    idx, leg = study.plant.pm.idx_q, study.leg
    hx, _ = study.heel_xv(tr)
    dx, _ = study.heel_xv(study.dry)
    hip, knee = idx[f"hip_flexion_{leg}"], idx[f"knee_angle_{leg}"]

    def diff(row):
        return float(np.degrees(np.interp(t_s, tr.t, tr.q[row]) - np.interp(t_s, study.dry.t, study.dry.q[row])))

    return {"hip": diff(hip), "knee": diff(knee), "heel": float(np.interp(t_s, tr.t, hx) - np.interp(t_s, tr.t, dx))}


def replay_table(tstudy: SlipStudy, t_trials, trows, mstudy: SlipStudy, m_trials, mrows, mus,
                 knee_rmse_deg: float) -> dict:
    """Critical mu and slip onset of both replays, and per mu from the floor up to the torque replay's
    critical mu the leading hip / knee / heel differences from dry at 100 and 190 ms."""
    summary = {}
    for key, rows in (("torques", trows), ("muscles", mrows)):
        crit = analysis.critical_mu_of_trials(rows, knee_rmse_deg)
        onset, _ = analysis.slip_onset_vs_rcof(rows, None)
        summary[key] = {"critical_mu": crit, "slip_onset_mu": onset,
                        "failed_trials": [r["mu"] for r in rows if not r.get("success")]}
    top = summary["torques"]["critical_mu"] or 0.0
    rows = []
    for mu, tt, mt, tr_, mr_ in zip(mus, t_trials, m_trials, trows, mrows):
        if mu > top + 1e-9 or not (tt.success and mt.success):
            continue
        rec = {"mu": float(mu)}
        for key, study, tr in (("torques", tstudy, tt), ("muscles", mstudy, mt)):
            vals = {}
            for t_s in TABLE_TIMES_S:
                at = _at(study, tr, t_s)
                tag = int(round(t_s * 1000))
                vals.update({f"hip_{tag}": at["hip"], f"knee_{tag}": at["knee"], f"heel_{tag}": at["heel"]})
            rec[key] = vals
        rows.append(rec)
    rows.sort(key=lambda r: r["mu"])
    columns = {key: {"mu": [r["mu"] for r in rs],
                     "knee_rmse_deg": [r.get("knee_rmse_deg", np.nan) for r in rs],
                     "heel_slip_end_m": [r.get("heel_slip_end_m", np.nan) for r in rs]}
               for key, rs in (("torques", trows), ("muscles", mrows))}
    return {"summary": summary, "rows": rows, "columns": columns, "times_s": list(TABLE_TIMES_S),
            "criterion": {"critical_knee_rmse_deg": knee_rmse_deg, "slip_onset_m": analysis.SLIP_ONSET_M},
            "signs": "differences from each replay's own dry trial; OpenSim signs (hip + flexion, knee + extension); "
                     "heel + forward"}
