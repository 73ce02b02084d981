"""What a dry run folder holds, written and read back: ``kinematics.mot`` (degrees), ``speeds.sto``,
``moments.sto`` (the nodes), ``grf.mot`` + ``grf.xml`` (contact-model GRF as OpenSim
ExternalLoads), ``forward_dry.mot``, ``experiment.mot``, Figs. 3-4, the CoP and ID figures, and
``solution.npz`` (the arrays a sweep or a comparison reuses).  summary.json is written by the job,
last, before :meth:`~slipocp.results.folder.PartialDir.finish`.
"""
from __future__ import annotations

import numpy as np

from slipocp import analysis
from slipocp.conventions import FEET, NORMAL_ROWS, SIDE_NAME, TRANSLATIONS, grf_rows
from slipocp.data import rcof
from slipocp.data.targets import targets_at
from slipocp.formats.external_loads import external_loads_xml, grf_columns
from slipocp.model.to_osim import write_osim
from slipocp.ocp.solution import DrySolution
from slipocp.reports import plots
from slipocp.results.folder import RunFolder
from slipocp.tracking.evaluate import channel_series, cop_evaluation
from slipocp.tracking.prepare import Prepared


def write_dry_results(run: RunFolder, prep: Prepared, sol: DrySolution, ev: dict) -> None:
    """OpenSim files, figures; summary.json is written by the caller."""
    pl, w, s = prep.plant, prep.window, prep.subject
    names = pl.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]
    comments = [f"slipocp dry tracking ({sol.method}) of {s.name}; t = 0 at {SIDE_NAME[s.leading_leg]} heel contact "
                f"({w.heel_contact_s:.4f} s in {w.ik_file.name})"]
    if s.trial.note:
        comments.append(" ".join(s.trial.note.split()))
    run.write_sto("kinematics.mot", sol.t, {n: sol.q[pl.idx(n)] for n in names}, in_degrees=True,
                  angle_columns=angles, comments=comments)
    run.write_sto("speeds.sto", sol.t, {n: sol.v[pl.idx(n)] for n in names}, in_degrees=False, comments=comments)
    run.write_sto("moments.sto", sol.t_nodes, {f"{j}_moment": sol.u[k] for k, j in enumerate(sol.actuated)},
                  in_degrees=False, comments=comments + ["joint moment nodes, linear interpolation in between"])
    _, cop = pl.contact_at(sol.q, sol.v, smoothing=prep.problem.smoothing)
    run.write_sto("grf.mot", sol.t, grf_columns(sol.grf, cop, s.contact.floor_height_m), in_degrees=False,
                  comments=comments + ["ground reaction forces of the contact model (right: ground_force_*, "
                                       "left: 1_ground_force_*)"])
    run.file("grf.xml").write_text(external_loads_xml("grf.mot"))

    write_osim(pl.pm, run.file("model.osim"), feet=pl.feet)  # the run opens in OpenSim on its own (README)
    fwd = ev["forward"]
    if fwd.success:
        run.write_sto("forward_dry.mot", fwd.t, {n: fwd.q[pl.idx(n)] for n in names}, in_degrees=True,
                      angle_columns=angles, comments=comments + ["forward simulation, exact contact, mu = 1"])
    data_cols = {n: w.coordinates[n] for n in names if n in w.coordinates}
    run.write_sto("experiment.mot", w.times, data_cols, in_degrees=True,
                  angle_columns=[n for n in data_cols if n not in TRANSLATIONS],
                  comments=["the tracked data: smoothing splines resampled at 100 Hz, overground frame"])
    write_targets(run, prep, sol)
    # figures (paper Figs. 3 and 4)
    lead = s.leading_leg
    exp_grf = np.vstack([x for side in FEET for x in (w.grf[side].fx, w.grf[side].fy)])
    q_exp = np.vstack([w.coordinates.get(n, np.zeros_like(w.times)) for n in names])
    t_fine = np.linspace(0, w.window_s, 191)
    q_fine = analysis.interpolate(sol.t, sol.q, t_fine)
    g_fine = analysis.interpolate(sol.t, sol.grf, t_fine)
    raw = analysis.raw_window(w)
    plots.tracking_figure(run.file("figures/fig3_tracking.png"), lead, w.times,
                          channel_series(pl, lead, q_exp, exp_grf), t_fine, channel_series(pl, lead, q_fine, g_fine),
                          title=f"{s.name}: dry tracking ({sol.method}, {pl.elements_per_foot()[lead]} elements/foot)",
                          t_mark=w.times, sim_mark=channel_series(pl, lead, analysis.interpolate(sol.t, sol.q, w.times),
                                                                  analysis.interpolate(sol.t, sol.grf, w.times)),
                          raw=_raw_channels(lead, raw))
    pr = ev["peak_rcof"]
    t_1k = np.linspace(0.0, w.window_s, int(round(w.window_s * 1000)) + 1)  # as Window.peak_rcof
    g_1k = w.grf_at(lead, t_1k)
    plots.rcof_figure(run.file("figures/fig4_rcof.png"), w.times,
                      analysis.rcof_series(exp_grf, lead, s.trial.rcof_threshold_N), t_fine,
                      analysis.rcof_series(g_fine, lead, s.trial.rcof_threshold_N),
                      pr["experimental"], pr["simulated"], title=f"{s.name}: RCOF, {SIDE_NAME[lead]} foot",
                      t_exp_fine=t_1k, rcof_exp_fine=rcof(g_1k.fx, g_1k.fy, s.trial.rcof_threshold_N),
                      peak_exp_time_s=pr["experimental_time_s"], peak_sim_time_s=pr["simulated_time_s"])
    ce = cop_evaluation(prep, sol, t_fine)
    plots.cop_figure(run.file("figures/cop.png"), ce["t"], ce["cop_sim"], ce["normal_sim"], ce["cop_exp"],
                     ce["normal_exp"], ce["errors"]["threshold_N"], lead, ev["cop_error"],
                     title=f"{s.name}: centre of pressure",
                     raw=(raw["t_grf"], raw["cop_x"], raw["grf"][NORMAL_ROWS]), no_cop=w.raw.no_cop)
    mid = ev.get("moments_vs_id")
    if mid:
        plots.moments_vs_id_figure(run.file("figures/moments_vs_id.png"), np.asarray(mid["t"]), mid["sim_Nm"],
                                   mid["id_Nm"], lead, mid["joints"], title=f"{s.name}: dry moments vs OpenSim ID")


def _raw_channels(leg: str, raw: dict) -> dict:
    """Fig. 3's leading-leg channels from the raw samples in the window: {key: (t (n,) [s], values)}."""
    shear, normal = grf_rows(leg)
    return {f"hip_flexion_{leg}": (raw["t_ik"], np.degrees(raw["coordinates"][f"hip_flexion_{leg}"])),
            f"knee_flexion_{leg}": (raw["t_ik"], -np.degrees(raw["coordinates"][f"knee_angle_{leg}"])),
            f"shear_{leg}": (raw["t_grf"], raw["grf"][shear]), f"normal_{leg}": (raw["t_grf"], raw["grf"][normal])}


def write_targets(run: RunFolder, prep: Prepared, sol: DrySolution) -> None:
    """The targets as the solver tracked them - the data splines at the collocation points ``sol.t``
    (smoothed, overground frame, t = 0 at heel contact): ``targets_kinematics.mot`` (every coordinate,
    degrees; the tracked rotations named in the header) and ``targets_grf.mot`` (both feet in the
    layout of ``grf.mot``; CoP NaN where the spline has none: an unloaded foot or a file without CoP)."""
    w, s = prep.window, prep.subject
    rotations = tuple(prep.problem.tracking.rotations)
    coords = w.coordinates_at(sol.t)
    names = [n for n in prep.plant.pm.coordinate_names if n in coords]
    note = [f"slipocp tracking targets of {s.name} at the {len(sol.t)} collocation points: smoothing splines of "
            f"{w.ik_file.name} / {w.grf_file.name}, overground frame (belt {w.belt_speed_m_s:.3f} m/s), t = 0 at "
            f"{SIDE_NAME[s.leading_leg]} heel contact ({w.heel_contact_s:.4f} s file time)"]
    run.write_sto("targets_kinematics.mot", sol.t, {n: coords[n] for n in names}, in_degrees=True,
                  angle_columns=[n for n in names if n not in TRANSLATIONS],
                  comments=note + [f"tracked rotations: {' '.join(rotations)}"])
    tg = targets_at(w, rotations, sol.t)
    defined = np.isfinite(tg.cop_x)
    _, cop_model = prep.plant.contact_at(sol.q, sol.v, smoothing=prep.problem.smoothing)
    cop = np.vstack([np.interp(sol.t, sol.t[defined[k]], tg.cop_x[k][defined[k]]) if defined[k].any() else cop_model[k]
                     for k in range(2)])
    cols = grf_columns(tg.grf, cop, s.contact.floor_height_m)
    cols.update({"1_cop_is_target": defined[0].astype(float), "cop_is_target": defined[1].astype(float)})
    run.write_sto("targets_grf.mot", sol.t, cols, in_degrees=False,
                  comments=note + ["tracked GRF (shear, normal per foot); the CoP x is the measured one where "
                                   "(1_)cop_is_target = 1 (tracked only if tracking.cop_weight > 0); elsewhere (foot "
                                   "unloaded) the nearest measured value, or the model's CoP for a file without CoP"])


def save_solution(run: RunFolder, sol: DrySolution, prefix: str = "") -> None:
    """The solution itself (numpy archive, ``<prefix>solution.npz``) so sweeps and comparisons can
    reuse it; a comparison keeps two (``ipopt_``, ``swarm_``)."""
    np.savez(run.file(prefix + "solution.npz"), method=sol.method, actuated=np.array(sol.actuated), t_nodes=sol.t_nodes,
             u=sol.u, q0=sol.q0, v0=sol.v0, t=sol.t, q=sol.q, v=sol.v, grf=sol.grf)
