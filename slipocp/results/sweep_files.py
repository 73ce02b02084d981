"""What a sweep folder holds: ``sweep.csv`` / ``sweep.json``, ``table1.md`` / ``table1.csv``,
``fig5_slip_family.png``, ``heel_slip.png``, ``fig6_experimental_slip.png`` (when the subject
has an experimental slip trial) and ``motions/`` (each trial as OpenSim files).  The folder itself
(``<run>/sweep[-n].partial`` -> ``<run>/sweep[-n]``) is a :class:`~slipocp.results.folder.PartialDir`
made by :func:`slipocp.slip.sweep.run`.
"""
from __future__ import annotations

import csv
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.config import Subject
from slipocp.conventions import TRANSLATIONS
from slipocp.data import COORDINATES as IK_COORDINATES
from slipocp.formats.external_loads import grf_columns
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.sto import read_sto, write_sto
from slipocp.model.plant import Plant
from slipocp.model.simulate import Trajectory
from slipocp.reports.text import table1_csv, table1_markdown
from slipocp.results.figure_worker import FigureWorker
from slipocp.results.folder import dumps


def write_sweep(out: Path, summary: dict, rows: list, study, trials, mus, crit, subject: Subject, plant: Plant,
                figures: Optional[FigureWorker] = None) -> None:
    """Everything of a sweep folder but its name: sweep.csv, Table 1 (.md, .csv), Figs. 5-6, the
    heel-slip figure, each trial's motion, and sweep.json last (it adds ``motions`` and ``fig6``).
    ``figures``: the helper process that draws them while the motions are written (started by the
    caller early, so matplotlib is imported by then); None = draw them here."""
    figures = figures or FigureWorker(enabled=False)
    keys = ["mu", "success", "hip_rmse_deg", "hip_max_abs_deg", "hip_onset_s", "knee_rmse_deg", "knee_max_abs_deg",
            "knee_onset_s", "heel_slip_max_m", "heel_slip_on_floor_m", "heel_slip_end_m", "heel_slip_velocity_peak_m_s", "peak_rcof_leading",
            "hip_diff_end_deg", "knee_diff_end_deg", "knee_max_extension_deg", "min_total_vertical_grf_N",
            "leading_foot_lifted", "leading_foot_lift_s", "heel_travel"]
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})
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
        figures.draw("slip_family_figure", out / "fig5_slip_family.png", leg, study.dry.t, dry, sel, crit, onsets,
                     title=f"{subject.name}: passive slips", lifted=lifted)
        slips = [(float(m), study.heel_xv(tr)[0] - study.heel_xv(study.dry)[0])
                 for m, tr in zip(mus, trials) if tr.success and float(m) in family]
        figures.draw("heel_slip_figure", out / "heel_slip.png", study.dry.t, slips,
                     title=f"{subject.name}: leading heel slip")
    note = _fig6(out, subject, plant, leg, study, trials, mus, crit, figures)   # queued before the motions
    summary["motions"] = _write_motions(out, plant, subject, trials, mus)
    summary["fig6"] = note
    figures.finish()   # every figure written (or FigureError) before sweep.json
    (out / "sweep.json").write_text(dumps(summary))  # non-finite floats as "nan"/"inf", see results.py


def _write_motions(out: Path, plant: Plant, subject: Subject, trials, mus) -> dict:
    """Each slip trial's motion as OpenSim files (issue 12 item 6), so a slip can be opened in OpenSim
    or plotted: ``motions/mu_<mu>_kinematics.mot`` (all coordinates, degrees for angles) and
    ``motions/mu_<mu>_grf.mot`` (exact-contact GRF and CoP in the layout of the dry run's grf.mot).

    Written by a few threads: each file is fsync'ed (write_sto is atomic and durable, ~2 ms a file
    here), and the waits overlap while another file is formatted (issue 15: 192 files took ~1.3 s)."""

    folder = out / "motions"
    folder.mkdir(exist_ok=True)
    names = plant.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]

    def write(mu: float, tr: Trajectory, cop: np.ndarray) -> None:
        tag = f"mu_{mu:.2f}"
        note = [f"slipocp passive slip of {subject.name}: dry moments, leading ({subject.leading_leg}) foot mu = "
                f"{mu:.4g}, exact contact; t = 0 at heel contact"]
        write_sto(folder / f"{tag}_kinematics.mot", tr.t, {n: tr.q[plant.idx(n)] for n in names}, name=tag,
                  in_degrees=True, angle_columns=angles, comments=note)
        write_sto(folder / f"{tag}_grf.mot", tr.t, grf_columns(tr.grf, cop, subject.contact.floor_height_m),
                  name=f"{tag}_grf", in_degrees=False, comments=note)

    done = [(float(mu), tr, tr.cop if tr.cop is not None else plant.contact_at(tr.q, tr.v, tr.mu)[1])
            for mu, tr in zip(mus, trials) if tr.success]   # CasADi here, only file work in the threads
    with ThreadPoolExecutor(max_workers=4, thread_name_prefix="motions") as pool:
        for f in [pool.submit(write, *job) for job in done]:
            f.result()   # the first error is raised here, as a serial loop would
    return {"folder": "motions", "mu": [job[0] for job in done]}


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


def _fig6(out, subject, plant, leg, study, trials, mus, crit, figures: FigureWorker) -> str:
    """Paper Fig. 6 needs an experimental slip trial; a subject without one is noted, not faked."""
    if subject.trial.slip_ik_file is None:
        return "skipped: the subject file names no experimental slip trial (trial.slip_ik_file)"

    table = read_sto(subject.trial.slip_ik_file)
    q = kinematics_to_si(table, [c for c in IK_COORDINATES if c in table])
    t0 = subject.trial.slip_heel_contact_s or 0.0
    t = table.time - t0
    keep = (t >= 0) & (t <= study.dry.t[-1])
    mu = crit - 0.01 if crit is not None else float(mus[-1])
    tr = trials[int(np.argmin(np.abs(mus - mu)))]
    exp = {f"hip_flexion_{leg}": np.degrees(q[f"hip_flexion_{leg}"][keep]),
           f"knee_flexion_{leg}": -np.degrees(q[f"knee_angle_{leg}"][keep])}
    figures.draw("experimental_slip_figure", out / "fig6_experimental_slip.png", leg, t[keep], exp, tr.t,
                 _channels(plant, leg, tr), float(mus[np.argmin(np.abs(mus - mu))]),
                 title=f"{subject.name}: experimental vs simulated slip")
    return "written"
