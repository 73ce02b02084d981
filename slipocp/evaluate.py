"""User-level jobs, each from a subject file to printed facts or a results folder.

The data flow runs one way: subject YAML -> config -> data + model -> plant (dynamics + contact)
-> problem -> solver -> results -> analysis/report.  This module wires those steps; it contains
no physics, no numerics of its own and no plotting code.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from . import analysis, plots
from .config import Problem, Subject, load_run_config, resolved_config
from .conventions import DRY_MU, accept_max_text, FEET, GRF_CHANNELS, SIDE_NAME, TRANSLATIONS
from .data import Window, extract_window, load_trial, rcof, trial_warnings, vertical_impulse
from .model import foot_x_function
from .plant import Plant
from .formats.external_loads import external_loads_xml, grf_columns
from .guess import InitialState, fit_initial_state
from .results import RunFolder
from .solution import DrySolution


def stderr_log(quiet: bool = False) -> Callable[[str], None]:
    if quiet:
        return lambda msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


@dataclass
class Prepared:
    """Everything built from the subject file before any optimisation."""

    subject: Subject
    problem: Problem
    plant: Plant
    window: Window
    init: InitialState
    seconds: float


def prepare(subject_file, overrides=None, log=None) -> Prepared:
    """Config -> model/plant -> trial window (heel contact, belt speed, splines) -> initial state."""
    log = log or (lambda m: None)
    t0 = time.perf_counter()
    subject, problem = load_run_config(subject_file, overrides)
    plant = Plant(subject, problem.controls.joints)
    foot_x = foot_x_function(plant.pm)
    trial = load_trial(subject, foot_x)
    window = extract_window(trial, subject, foot_x)
    log(f"{subject.name}: heel contact of the {SIDE_NAME[subject.leading_leg]} leg at {window.heel_contact_s:.3f} s, "
        f"belt {window.belt_speed_m_s:.3f} m/s, {plant.elements_per_foot()[subject.leading_leg]} elements per foot")
    init = fit_initial_state(plant, window, problem.smoothing, problem.initial_state.fit,
                             problem.initial_state.regularization, problem.initial_state.leading_foot_x_scale_m)
    return Prepared(subject, problem, plant, window, init, time.perf_counter() - t0)


# ------------------------------------------------------------------------------------ inspect
def inspect(subject_file, overrides=None) -> dict:
    """What the data pipeline found, so a trial can be checked before a long solve."""
    prep = prepare(subject_file, overrides)
    s, w, pl = prep.subject, prep.window, prep.plant
    lead = s.leading_leg
    peak, t_peak = w.peak_rcof(lead, s.trial.rcof_threshold_N)
    peak_tr, t_peak_tr = w.peak_rcof(s.trailing_leg, s.trial.rcof_threshold_N)
    total_fy = w.grf["l"].fy + w.grf["r"].fy
    return {
        "subject": s.name,
        "ik_file": str(w.ik_file),
        "grf_file": str(w.grf_file),
        "leading_leg": lead,
        "heel_contacts_s": {side: [round(float(x), 4) for x in w.heel_contacts[side]] for side in FEET},
        "toe_offs_s": {side: [round(float(x), 4) for x in w.toe_offs[side]] for side in FEET},
        "window": {"t0_file_s": w.heel_contact_s, "window_s": w.window_s, "truncate_s": w.truncate_s,
                   "samples": len(w.times), "resample_hz": s.trial.resample_hz},
        "belt_speed_m_s": w.belt_speed_m_s,
        "peak_rcof_experimental": {"leading": peak, "leading_time_s": t_peak,
                                   "trailing": peak_tr, "trailing_time_s": t_peak_tr},
        "elements_per_foot": pl.elements_per_foot(),
        "planar_element_groups_per_foot": {side: int(len(pl.feet[side].joint_ids)) for side in FEET},
        "body_weight_N": pl.total_weight(),
        "mean_vertical_grf_N": float(np.mean(total_fy)),
        "vertical_impulse": vertical_impulse(w, pl.total_weight(), pl.pm.total_mass),
        "mass_kg": pl.pm.total_mass,
        "model_source": pl.pm.skeleton.source,
        "warnings": warnings_of(prep),
        "initial_state_fit": {"offsets": prep.init.offsets,
                              "grf_sim_N": dict(zip(GRF_CHANNELS, prep.init.grf_sim.tolist())),
                              "grf_exp_N": dict(zip(GRF_CHANNELS, prep.init.grf_exp.tolist()))},
        "note": s.trial.note.strip(),
    }


def fit_shoe(subject_file, overrides=None, feet: str = "leading") -> dict:
    """The `fit-shoe` job: :func:`slipocp.shoefit.fit_shoe_offset` on the subject's window, gated at
    the CoP goal's threshold (``tracking.cop_threshold_fraction_bw`` of body weight)."""
    from .shoefit import fit_shoe_offset

    prep = prepare(subject_file, overrides)
    thr = prep.problem.tracking.cop_threshold_fraction_bw * prep.plant.total_weight()
    sides = (prep.subject.leading_leg,) if feet == "leading" else FEET
    return fit_shoe_offset(prep.plant, prep.window, thr, feet=sides)


def warnings_of(prep: Prepared) -> list[str]:
    """The trial's plausibility warnings (slipocp.data.trial_warnings) for this model's weight."""
    pl, s = prep.plant, prep.subject
    return trial_warnings(prep.window, pl.total_weight(), pl.pm.total_mass, s.trial.rcof_threshold_N, DRY_MU)


# ------------------------------------------------------------------------------------ solve
def channel_series(plant: Plant, leg: str, q: np.ndarray, grf: np.ndarray) -> dict:
    """Leading-leg channels of the paper's figures in display units (deg, N)."""
    k = FEET.index(leg) * 2
    return {f"hip_flexion_{leg}": np.degrees(q[plant.idx(f"hip_flexion_{leg}")]),
            f"knee_flexion_{leg}": -np.degrees(q[plant.idx(f"knee_angle_{leg}")]),
            f"shear_{leg}": grf[k], f"normal_{leg}": grf[k + 1]}


def evaluate_dry(prep: Prepared, sol: DrySolution, check: Optional[dict] = None) -> dict:
    """Errors at the data samples, peak RCOF (sim and exp), and dynamic consistency: the forward
    simulation of the solution's moments from its initial state (exact contact, mu = 1) against the
    solver's trajectory (:func:`slipocp.tracking.consistency_check`; pass ``check`` to reuse one)."""
    from .tracking import consistency_check

    s, w, pl, cfg = prep.subject, prep.window, prep.plant, prep.problem
    lead = s.leading_leg
    errors = analysis.tracking_errors(w, cfg.tracking.rotations, pl.pm.idx_q, sol.t, sol.q, sol.grf)
    peak_exp, t_exp = w.peak_rcof(lead, s.trial.rcof_threshold_N)
    t_fine = np.linspace(0, w.window_s, int(round(w.window_s * 1000)) + 1)
    grf_fine = analysis.interpolate(sol.t, sol.grf, t_fine)
    peak_sim, t_sim = analysis.peak_rcof_sim(t_fine, grf_fine, lead, s.trial.rcof_threshold_N)
    braking_N = s.trial.rcof_braking_threshold_fraction_bw * pl.total_weight()
    g_exp, k = w.grf_at(lead, t_fine), FEET.index(lead) * 2
    brake_exp, t_brake_exp = analysis.braking_peak_rcof(t_fine, g_exp.fx, g_exp.fy, braking_N)
    brake_sim, t_brake_sim = analysis.braking_peak_rcof(t_fine, grf_fine[k], grf_fine[k + 1], braking_N)
    check = check if check is not None else consistency_check(pl, cfg, sol)
    return {
        "errors": errors,
        "cop_error": cop_evaluation(prep, sol)["errors"],
        "moments_vs_id": moments_vs_id(prep, sol),
        "peak_rcof": {"experimental": peak_exp, "experimental_time_s": t_exp,
                      "simulated": peak_sim, "simulated_time_s": t_sim,
                      "experimental_braking": analysis.optional(brake_exp),
                      "experimental_braking_time_s": analysis.optional(t_brake_exp),
                      "simulated_braking": analysis.optional(brake_sim),
                      "simulated_braking_time_s": analysis.optional(t_brake_sim),
                      "braking_rule": f"posterior shear and normal > {s.trial.rcof_braking_threshold_fraction_bw:g} BW "
                                      f"({braking_N:.1f} N)"},
        "dynamic_consistency": {k: v for k, v in check.items() if k != "forward"},
        "forward": check["forward"],
    }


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
    cop = _cop(pl, prep.problem.smoothing, sol.q, sol.v)
    run.write_sto("grf.mot", sol.t, grf_columns(sol.grf, cop, s.contact.floor_height_m), in_degrees=False,
                  comments=comments + ["ground reaction forces of the contact model (right: ground_force_*, "
                                       "left: 1_ground_force_*)"])
    run.file("grf.xml").write_text(external_loads_xml("grf.mot"))
    fwd = ev["forward"]
    if fwd.success:
        run.write_sto("forward_dry.mot", fwd.t, {n: fwd.q[pl.idx(n)] for n in names}, in_degrees=True,
                      angle_columns=angles, comments=comments + ["forward simulation, exact contact, mu = 1"])
    data_cols = {n: w.coordinates[n] for n in names if n in w.coordinates}
    run.write_sto("experiment.mot", w.times, data_cols, in_degrees=True,
                  angle_columns=[n for n in data_cols if n not in TRANSLATIONS],
                  comments=["the tracked data: smoothing splines resampled at 100 Hz, overground frame"])
    # figures (paper Figs. 3 and 4)
    lead = s.leading_leg
    exp_grf = np.vstack([x for side in FEET for x in (w.grf[side].fx, w.grf[side].fy)])
    q_exp = np.vstack([w.coordinates.get(n, np.zeros_like(w.times)) for n in names])
    t_fine = np.linspace(0, w.window_s, 191)
    q_fine = analysis.interpolate(sol.t, sol.q, t_fine)
    g_fine = analysis.interpolate(sol.t, sol.grf, t_fine)
    plots.tracking_figure(run.file("figures/fig3_tracking.png"), lead, w.times,
                          channel_series(pl, lead, q_exp, exp_grf), t_fine, channel_series(pl, lead, q_fine, g_fine),
                          title=f"{s.name}: dry tracking ({sol.method}, {pl.elements_per_foot()[lead]} elements/foot)",
                          t_mark=w.times, sim_mark=channel_series(pl, lead, analysis.interpolate(sol.t, sol.q, w.times),
                                                                  analysis.interpolate(sol.t, sol.grf, w.times)))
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
                     title=f"{s.name}: centre of pressure")
    mid = ev.get("moments_vs_id")
    if mid:
        plots.moments_vs_id_figure(run.file("figures/moments_vs_id.png"), np.asarray(mid["t"]), mid["sim_Nm"],
                                   mid["id_Nm"], lead, mid["joints"], title=f"{s.name}: dry moments vs OpenSim ID")


def cop_evaluation(prep: Prepared, sol: DrySolution, t: Optional[np.ndarray] = None) -> dict:
    """The model's CoP (the solver's smoothed contact, on the solution interpolated to the data's
    samples, or to ``t``) against the force plate's, and the error metric of
    :func:`slipocp.analysis.cop_errors` (feet loaded > ``tracking.cop_threshold_fraction_bw`` BW)."""
    w, pl = prep.window, prep.plant
    thr = prep.problem.tracking.cop_threshold_fraction_bw * pl.total_weight()
    ts = w.times if t is None else np.asarray(t, float)
    q, v = analysis.interpolate(sol.t, sol.q, ts), analysis.interpolate(sol.t, sol.v, ts)
    f = pl.contact(prep.problem.smoothing).forces.map(len(ts))
    _, grf, cop = (np.asarray(a) for a in f(q, v, np.ones((2, len(ts)))))
    exp = [w.grf_at(side, ts) for side in FEET]
    cop_exp, normal_exp = np.vstack([g.cop_x for g in exp]), np.vstack([g.fy for g in exp])
    errors = analysis.cop_errors(cop, cop_exp, normal_exp, thr)
    errors["threshold_N"] = thr
    return {"t": ts, "cop_sim": cop, "normal_sim": grf[[1, 3]], "cop_exp": cop_exp, "normal_exp": normal_exp,
            "errors": errors}


def moments_vs_id(prep: Prepared, sol: DrySolution) -> Optional[dict]:
    """Solved moments (linear between the nodes) against the subject's inverse-dynamics file at the
    data's samples (t = 0 at heel contact = ``window.heel_contact_s`` in file time; the treadmill ->
    overground shift leaves forces and moments unchanged); None when the subject names no ID file."""
    from .formats.kinematics import read_inverse_dynamics
    from .transcription import interpolate_moments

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


def _cop(plant: Plant, smoothing, q, v) -> np.ndarray:
    f = plant.contact(smoothing).forces.map(q.shape[1])
    return np.asarray(f(q, v, np.ones((2, q.shape[1])))[2])


def dry_summary(prep: Prepared, sol: DrySolution, ev: dict, run_id: str, tracked=None) -> dict:
    """summary.json of a dry run; ``status`` is :mod:`slipocp.tracking`'s verdict (IPOPT and the
    forward simulation), ``solver_status`` IPOPT's own."""
    from .tracking import status_of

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
        "cop_error": ev["cop_error"],
        "moments_vs_id": ({k: v for k, v in ev["moments_vs_id"].items() if k not in ("t", "sim_Nm", "id_Nm")}
                          if ev.get("moments_vs_id") else None),
        "peak_rcof": ev["peak_rcof"],
        "dynamic_consistency": ev["dynamic_consistency"],
        "synthetic_trial": "SYNTHETIC" in s.trial.note.upper(),
        "rescue": tracked.rescue if tracked is not None else {"needed": False},
        "weight_tuning": ({"rounds": tracked.tuning,
                           "final_weights": {"rotation": dict(tracked.problem.tracking.rotation_weight),
                                             "grf": dict(tracked.problem.tracking.grf_weight)}}
                          if tracked is not None and tracked.tuning else None),
        "acceptance": prep.problem.acceptance.model_dump(),
        "warnings": warnings_of(prep),
    }


def solve(subject_file, overrides=None, quiet=False, verbose=False, results_root=None,
          run_id: Optional[str] = None, prep: Optional[Prepared] = None) -> tuple[Path, dict]:
    """The `solve` job: dry tracking by collocation + IPOPT, evaluated and written to a new run folder."""
    from .tracking import track

    log = stderr_log(quiet)
    prep = prep or prepare(subject_file, overrides, log)
    run = RunFolder(prep.subject.name, "dry", results_root, run_id)
    with run:
        run.write_config(resolved_config(prep.subject, prep.problem))
        tracked = track(prep, progress=not quiet, verbose=verbose, log=log)
        sol = tracked.sol
        ev = evaluate_dry(prep, sol, tracked.check)
        summary = dry_summary(prep, sol, ev, run.run_id, tracked)
        write_dry_results(run, prep, sol, ev)
        save_solution(run, sol)
        run.write_json("summary.json", summary)
        run.finish(summary["status"])  # only now a final name (<id> or <id>-<status>); any exception: .partial
    return run.final, summary


def save_solution(run: RunFolder, sol: DrySolution) -> None:
    """The solution itself (numpy archive) so sweeps and comparisons can reuse it."""
    np.savez(run.file("solution.npz"), method=sol.method, actuated=np.array(sol.actuated), t_nodes=sol.t_nodes,
             u=sol.u, q0=sol.q0, v0=sol.v0, t=sol.t, q=sol.q, v=sol.v, grf=sol.grf)


def load_solution(run_dir: Path) -> dict:
    with np.load(Path(run_dir) / "solution.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def error_table(summary: dict) -> str:
    """The short table printed after a solve."""
    ch = summary["errors"]["channels"]
    lines = [f"{'channel':20s} {'RMSE':>9s} {'max |err|':>10s}"]
    for name, e in ch.items():
        unit = "N" if name.startswith(("shear", "normal")) else "deg"
        lines.append(f"{name:20s} {e['rmse']:8.2f}{unit:>1s} {e['max_abs']:9.2f}{unit}")
    pr = summary["peak_rcof"]
    dc = summary["dynamic_consistency"]
    lines.append(f"peak RCOF (leading): experiment {pr['experimental']:.3f}, simulation {pr['simulated']:.3f}")
    if pr.get("experimental_braking") is not None:
        lines.append(f"braking-phase peak RCOF ({pr['braking_rule']}): experiment {pr['experimental_braking']:.3f} "
                     f"at {pr['experimental_braking_time_s'] * 1e3:.0f} ms")
    if dc.get("max_rms_deg") is not None:
        lines.append(f"forward simulation vs collocation: worst {dc['worst']}")
    ce = summary.get("cop_error") or {}
    lead = ce.get(summary.get("leading_leg"), {})
    if lead.get("rmse_m") is not None:
        lines.append(f"leading-foot CoP error (normal > {ce['threshold_N']:.0f} N): RMS {lead['rmse_m'] * 100:.1f} cm, "
                     f"max {lead['max_abs_m'] * 100:.1f} cm, mean {lead['mean_m'] * 100:+.1f} cm (+ = model anterior)")
    mid = summary.get("moments_vs_id")
    if mid:
        lines.append("moments vs ID, RMSE (N m): " + ", ".join(f"{r} {j['rmse_Nm']:.1f}" for r, j in mid["joints"].items()))
    acc = summary["errors"]["paper_acceptance"]["all"]
    warnings = summary.get("warnings") or []
    lines.append(f"paper acceptance (max errors < {accept_max_text()}): {'yes' if acc else 'no'}"
                 + (f" - but {len(warnings)} warning{'s' if len(warnings) > 1 else ''} about the trial:" if warnings else ""))
    lines.extend(f"  warning: {w}" for w in warnings)
    return "\n".join(lines)
