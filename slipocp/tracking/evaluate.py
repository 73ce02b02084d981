"""The dry solution judged against the trial: errors at the data samples, peak RCOF, the model's
centre of pressure against the force plate's, solved moments against OpenSim inverse dynamics, the
dynamic-consistency verdict, and the summary.json record of a dry run.

Numbers only: the files of a run folder are written by :mod:`slipocp.results.dry`, the printed
text by :mod:`slipocp.reports.text`.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from slipocp import analysis
from slipocp.conventions import FEET, GRF_CHANNELS, NORMAL_ROWS, grf_rows
from slipocp.formats.kinematics import read_inverse_dynamics
from slipocp.model.controls import interpolate_moments
from slipocp.model.plant import Plant
from slipocp.ocp.solution import DrySolution
from slipocp.tracking.prepare import Prepared, warnings_of
from slipocp.tracking.verdict import consistency_check, status_of


def channel_series(plant: Plant, leg: str, q: np.ndarray, grf: np.ndarray) -> dict:
    """Leading-leg channels of the paper's figures in display units (deg, N)."""
    shear, normal = grf_rows(leg)
    return {f"hip_flexion_{leg}": np.degrees(q[plant.idx(f"hip_flexion_{leg}")]),
            f"knee_flexion_{leg}": -np.degrees(q[plant.idx(f"knee_angle_{leg}")]),
            f"shear_{leg}": grf[shear], f"normal_{leg}": grf[normal]}


def evaluate_dry(prep: Prepared, sol: DrySolution, check: Optional[dict] = None) -> dict:
    """Errors against the raw input files at their own samples (``errors``, ``cop_error``) and, beside
    them, against the smoothed targets the solver tracked (``*_smoothed_targets``), peak RCOF (sim,
    exp smoothed and raw), and dynamic consistency: the forward
    simulation of the solution's moments from its initial state (exact contact, mu = 1) against the
    solver's trajectory (:func:`slipocp.tracking.track.consistency_check`; pass ``check`` to reuse one)."""
    s, w, pl, cfg = prep.subject, prep.window, prep.plant, prep.problem
    lead = s.leading_leg
    errors = analysis.raw_tracking_errors(w, cfg.tracking.rotations, pl.pm.idx_q, sol.t, sol.q, sol.grf)
    smoothed = analysis.tracking_errors(w, cfg.tracking.rotations, pl.pm.idx_q, sol.t, sol.q, sol.grf)
    peak_exp, t_exp = w.peak_rcof(lead, s.trial.rcof_threshold_N)
    t_fine = np.linspace(0, w.window_s, int(round(w.window_s * 1000)) + 1)
    grf_fine = analysis.interpolate(sol.t, sol.grf, t_fine)
    peak_sim, t_sim = analysis.peak_rcof_sim(t_fine, grf_fine, lead, s.trial.rcof_threshold_N)
    braking_N = s.trial.rcof_braking_threshold_fraction_bw * pl.total_weight()
    g_exp, (shear, normal) = w.grf_at(lead, t_fine), grf_rows(lead)
    brake_exp, t_brake_exp = analysis.braking_peak_rcof(t_fine, g_exp.fx, g_exp.fy, braking_N)
    brake_sim, t_brake_sim = analysis.braking_peak_rcof(t_fine, grf_fine[shear], grf_fine[normal], braking_N)
    raw = analysis.raw_window(w)
    lead_rows = grf_rows(lead)
    peak_raw, t_raw = analysis.peak_rcof(raw["t_grf"], raw["grf"][lead_rows[0]], raw["grf"][lead_rows[1]],
                                         s.trial.rcof_threshold_N)
    brake_raw, t_brake_raw = analysis.braking_peak_rcof(raw["t_grf"], raw["grf"][lead_rows[0]],
                                                        raw["grf"][lead_rows[1]], braking_N)
    check = check if check is not None else consistency_check(pl, cfg, sol)
    return {
        "errors": errors,
        "errors_smoothed_targets": smoothed,
        "cop_error": cop_evaluation_raw(prep, sol)["errors"],
        "cop_error_smoothed_targets": cop_evaluation(prep, sol)["errors"],
        "moments_vs_id": moments_vs_id(prep, sol),
        "peak_rcof": {"experimental": peak_exp, "experimental_time_s": t_exp,
                      "simulated": peak_sim, "simulated_time_s": t_sim,
                      "experimental_braking": analysis.optional(brake_exp),
                      "experimental_braking_time_s": analysis.optional(t_brake_exp),
                      "simulated_braking": analysis.optional(brake_sim),
                      "simulated_braking_time_s": analysis.optional(t_brake_sim),
                      "braking_rule": f"posterior shear and normal > {s.trial.rcof_braking_threshold_fraction_bw:g} BW "
                                      f"({braking_N:.1f} N)",
                      "experimental_raw": analysis.optional(peak_raw), "experimental_raw_time_s": analysis.optional(t_raw),
                      "experimental_braking_raw": analysis.optional(brake_raw),
                      "experimental_braking_raw_time_s": analysis.optional(t_brake_raw),
                      "experimental_from": "the smoothed GRF splines at 1 kHz (the *_raw values: the plate's own "
                                           "samples in the window)"},
        "dynamic_consistency": {k: v for k, v in check.items() if k != "forward"},
        "forward": check["forward"],
    }


def cop_evaluation(prep: Prepared, sol: DrySolution, t: Optional[np.ndarray] = None) -> dict:
    """The model's CoP (the solver's smoothed contact, on the solution interpolated to the data's
    samples, or to ``t``) against the force plate's, and the error metric of
    :func:`slipocp.analysis.cop_errors` (feet loaded > ``tracking.cop_threshold_fraction_bw`` BW)."""
    w, pl = prep.window, prep.plant
    thr = prep.problem.tracking.cop_threshold_fraction_bw * pl.total_weight()
    ts = w.times if t is None else np.asarray(t, float)
    q, v = analysis.interpolate(sol.t, sol.q, ts), analysis.interpolate(sol.t, sol.v, ts)
    grf, cop = pl.contact_at(q, v, smoothing=prep.problem.smoothing)
    exp = [w.grf_at(side, ts) for side in FEET]
    cop_exp, normal_exp = np.vstack([g.cop_x for g in exp]), np.vstack([g.fy for g in exp])
    errors = analysis.cop_errors(cop, cop_exp, normal_exp, thr)
    errors.update({"threshold_N": thr, "against": analysis.AGAINST_SMOOTHED, "no_cop_in_file": list(w.raw.no_cop)})
    return {"t": ts, "cop_sim": cop, "normal_sim": grf[NORMAL_ROWS], "cop_exp": cop_exp, "normal_exp": normal_exp,
            "errors": errors}


def cop_evaluation_raw(prep: Prepared, sol: DrySolution) -> dict:
    """:func:`cop_evaluation` against the force plates' own samples in the window (overground frame,
    :func:`slipocp.analysis.raw_window`), gated by each sample's measured normal force; a foot whose
    file has no CoP has no samples (``no_cop_in_file``) and no error."""
    w, pl = prep.window, prep.plant
    thr = prep.problem.tracking.cop_threshold_fraction_bw * pl.total_weight()
    raw = analysis.raw_window(w)
    ts = np.clip(raw["t_grf"], sol.t[0], sol.t[-1])
    q, v = analysis.interpolate(sol.t, sol.q, ts), analysis.interpolate(sol.t, sol.v, ts)
    grf, cop = pl.contact_at(q, v, smoothing=prep.problem.smoothing)
    normal_exp = raw["grf"][NORMAL_ROWS]
    errors = analysis.cop_errors(cop, raw["cop_x"], normal_exp, thr)
    errors.update({"threshold_N": thr, "against": analysis.AGAINST_RAW, "no_cop_in_file": list(w.raw.no_cop)})
    return {"t": raw["t_grf"], "cop_sim": cop, "normal_sim": grf[NORMAL_ROWS], "cop_exp": raw["cop_x"],
            "normal_exp": normal_exp, "errors": errors}


def moments_vs_id(prep: Prepared, sol: DrySolution) -> Optional[dict]:
    """Solved moments (linear between the nodes) against the subject's inverse-dynamics file at the
    data's samples (t = 0 at heel contact = ``window.heel_contact_s`` in file time; the treadmill ->
    overground shift leaves forces and moments unchanged); None when the subject names no ID file."""

    id_file = prep.subject.trial.id_file
    if id_file is None:
        return None
    w = prep.window
    t_file = w.heel_contact_s + w.times
    t_id, moments, missing = read_inverse_dynamics(id_file, sol.actuated, window=(t_file[0], t_file[-1]))
    u = interpolate_moments(sol.t_nodes, sol.u, w.times)
    sim = {name: u[k] for k, name in enumerate(sol.actuated)}
    ref = {name: np.interp(t_file, t_id, m) for name, m in moments.items()}
    trail = prep.subject.trailing_leg
    roles = {p.format(lead=prep.subject.leading_leg, trail=trail): r for r, p in analysis.ID_JOINTS}
    out = analysis.moments_vs_id(w.times, sim, ref, prep.subject.leading_leg,
                                 {roles.get(n, n): why for n, why in missing.items()})
    out.update({"id_file": str(id_file), "samples": len(w.times),
                "note": "ID resampled (linear) at the data samples, t = 0 at heel contact; "
                        "solved moments linear between the nodes",
                "t": w.times.tolist(), "sim_Nm": {n: v.tolist() for n, v in sim.items()},
                "id_Nm": {n: v.tolist() for n, v in ref.items()}})
    return out


def dry_summary(prep: Prepared, sol: DrySolution, ev: dict, run_id: str, tracked=None) -> dict:
    """summary.json of a dry run; ``status`` is :mod:`slipocp.tracking.track`'s verdict (IPOPT and the
    forward simulation), ``solver_status`` IPOPT's own."""
    s, pl = prep.subject, prep.plant
    residual_stage = next((st for st in sol.stages if st.get("residuals")), None)
    return {
        "kind": "dry_tracking",
        "run_id": run_id,
        "subject": s.name,
        "method": sol.method,
        "status": tracked.status if tracked is not None else status_of(sol, ev["dynamic_consistency"]),
        "solver_status": sol.status,
        "iterations": sol.iterations,
        "wall_time_s": sol.wall_time_s,
        "preparation_s": prep.seconds,
        "objective": sol.objective,
        "objective_terms": sol.terms,
        "stages": sol.stages,
        "homotopy_residual_max": residual_stage.get("max_abs_pelvis_residual") if residual_stage else None,
        "mesh": {"intervals": prep.problem.mesh.intervals, "scheme": prep.problem.mesh.scheme,
                 "coarse_intervals": prep.problem.homotopy.coarse_intervals},
        "elements_per_foot": pl.elements_per_foot(),
        "leading_leg": s.leading_leg,
        "heel_contact_s": prep.window.heel_contact_s,
        "belt_speed_m_s": prep.window.belt_speed_m_s,
        "initial_state_fit": {"offsets": prep.init.offsets,
                              "grf_sim_N": dict(zip(GRF_CHANNELS, prep.init.grf_sim.tolist())),
                              "grf_exp_N": dict(zip(GRF_CHANNELS, prep.init.grf_exp.tolist()))},
        "errors": ev["errors"],
        "errors_smoothed_targets": ev["errors_smoothed_targets"],
        "cop_error": ev["cop_error"],
        "cop_error_smoothed_targets": ev["cop_error_smoothed_targets"],
        "moments_vs_id": ({k: v for k, v in ev["moments_vs_id"].items() if k not in ("t", "sim_Nm", "id_Nm")}
                          if ev.get("moments_vs_id") else None),
        "peak_rcof": ev["peak_rcof"],
        "dynamic_consistency": ev["dynamic_consistency"],
        "synthetic_trial": "SYNTHETIC" in s.trial.note.upper(),
        "rescue": tracked.rescue if tracked is not None else {"needed": False},
        "gap_closing": tracked.gap if tracked is not None else {"needed": False},
        "weight_tuning": ({"rounds": tracked.tuning,
                           "final_weights": {"rotation": dict(tracked.problem.tracking.rotation_weight),
                                             "grf": dict(tracked.problem.tracking.grf_weight)}}
                          if tracked is not None and tracked.tuning else None),
        "acceptance": prep.problem.acceptance.model_dump(),
        "warnings": warnings_of(prep),
    }
