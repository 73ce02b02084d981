"""Muscle-driven dry tracking (issue 27) judged exactly as the torque-driven one.

A muscle-driven dry run starts from a ``converged`` torque-driven solution of the same subject and
problem (:mod:`slipocp.ocp.muscle_problem` says why), solves eq. 3 with excitations, and is
``converged`` only if IPOPT succeeded *and* the exact-contact forward simulation of its excitations
and joint moments - through activation and contraction dynamics
(:class:`slipocp.muscles.simulate.MuscleSimulator`, the slip trials' integrator) - reproduces the
collocation within the problem file's ``acceptance`` limits (:func:`slipocp.tracking.verdict.compare_forward`,
the same verdict).  :func:`compare_with_torque` sets it beside the torque-driven run: tracking errors
at the data samples, the net moments at the muscle-driven joints (muscles + reserves + the passive
part the fibres replaced, against the torque solution's moments + that passive part), the reserves
(RMS against each joint's peak moment, the issue's 5 % goal) and the lumbar moment.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from slipocp import analysis
from slipocp.config import Problem
from slipocp.conventions import DRY
from slipocp.formats.sto import read_sto
from slipocp.model.controls import interpolate_moments
from slipocp.muscles.plant import MusclePlant
from slipocp.muscles.simulate import MuscleSimulator
from slipocp.ocp.ipopt import solve
from slipocp.ocp.muscle_problem import (
    MuscleGuess,
    MuscleSolution,
    MuscleTrackingProblem,
    anderson_muscle_part,
    muscle_guess,
)
from slipocp.tracking.verdict import compare_forward

#: the issue's goals: reserves RMS <= 5 % of the joint's peak moment; tracking errors within 20 % of torque-driven
RESERVE_RMS_FRACTION = 0.05
TRACKING_RATIO = 1.2


@dataclass
class MuscleTracked:
    """A muscle-driven dry solve with its verdict and its comparison with the torque-driven run."""

    sol: MuscleSolution
    check: dict
    status: str
    problem: Problem
    plant: MusclePlant
    comparison: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)


def torque_states_on(tp: MuscleTrackingProblem, torque: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A torque solution's (q, v, a) on the muscle problem's points (cubic Hermite in q with v and in
    v with the scheme's accelerations; the same points when the meshes agree)."""
    t, q, v = torque["t"], torque["q"], torque["v"]
    acc = tp.scheme.accelerations(t, v)
    a_full = np.hstack([acc[:, :1], acc]) if acc.shape[1] == len(t) - 1 else acc
    tp_t = tp.t_points
    if len(t) == len(tp_t) and np.allclose(t, tp_t):
        return q.copy(), v.copy(), a_full
    return (CubicHermiteSpline(t, q, v, axis=1)(tp_t), CubicHermiteSpline(t, v, a_full, axis=1)(tp_t),
            np.vstack([np.interp(tp_t, t, r) for r in a_full]))


def solve_muscles(plant: MusclePlant, prep, problem: Problem, torque: dict, progress: bool = False,
                  verbose: bool = False, log: Optional[Callable[[str], None]] = None) -> MuscleSolution:
    """One IPOPT solve of the muscle-driven problem on the final mesh from the torque solution
    ``torque`` (t, q, v at its points, u (7, M) its moment nodes)."""
    log = log or (lambda m: None)
    t0 = time.perf_counter()
    tp = MuscleTrackingProblem(plant, prep.window, problem, prep.init)
    q, v, a = torque_states_on(tp, torque)
    g = muscle_guess(plant, tp, tp.t_points, q, v, a, torque["u"], "torque-driven solution")
    t1 = time.perf_counter()
    # stage 1 with per-point reserve moments beside the node reserves (the start satisfies every
    # constraint; cf. the torque problem's pelvis residuals), stage 2 without them from stage 1's answer
    nlp1 = tp.build(problem.smoothing, True, g)
    log(f"muscle-driven solve: {plant.nm} muscles, {tp.N} intervals, {nlp1.info['n_x']} variables")
    stage1 = solve(nlp1, problem.ipopt, label="muscle-driven 1/2 (point reserves)", progress=progress,
                   verbose=verbose)
    stages = [_stage("point reserves", stage1, tp.cost_terms(nlp1, stage1.x))]
    res, nlp = stage1, nlp1
    if stage1.success:
        vals1 = nlp1.unpack(stage1.x)
        g2 = MuscleGuess(tp.t_points, vals1["q"], vals1["v"], _full_a(tp, vals1["a"]), vals1["u"], vals1["e"],
                         vals1["act"], vals1.get("ft"), "stage 1")
        nlp = tp.build(problem.smoothing, False, g2)
        # warm start: the same constraint rows, the variables without the point reserves
        keep = np.setdiff1d(np.arange(nlp1.layout.n_x), nlp1.layout.index("rr").ravel())
        warm = (nlp.x0, stage1.lam_x[keep], stage1.lam_g)
        res = solve(nlp, problem.ipopt, label="muscle-driven 2/2", progress=progress, verbose=verbose, warm=warm)
        stages.append(_stage("node reserves only", res, tp.cost_terms(nlp, res.x)))
    vals = nlp.unpack(res.x)
    mo = tp.muscle_outputs(nlp, res.x)
    grf = tp.grf_at_points(nlp, res.x, problem.smoothing)
    record = {"status": res.return_status, "iterations": sum(s["iterations"] for s in stages),
              "wall_time_s": sum(s["wall_time_s"] for s in stages), "build_s": t1 - t0,
              "max_constraint_violation": res.max_constraint_violation, "stages": stages, "nlp": nlp.info,
              "guess": g.source}
    return MuscleSolution(
        success=res.success and len(stages) == 2, status=res.return_status, t_nodes=tp.t_nodes, e=vals["e"], u=vals["u"],
        q0=vals["q"][:, 0].copy(), v0=vals["v"][:, 0].copy(), t=tp.t_points, q=vals["q"], v=vals["v"], grf=grf,
        act=vals["act"], ft=vals.get("ft"), t_dyn=tp.t_points[tp.dyn_idx], forces=mo["F"], tau_muscles=mo["tau"],
        lt=mo["lt"], vt=mo["vt"], objective=res.objective, terms=tp.cost_terms(nlp, res.x),
        iterations=record["iterations"], wall_time_s=time.perf_counter() - t0, record=record)


def _stage(label: str, res, terms: dict) -> dict:
    return {"stage": label, "status": res.return_status, "success": res.success, "iterations": res.iterations,
            "wall_time_s": res.wall_time_s, "objective": res.objective, "terms": terms,
            "max_constraint_violation": res.max_constraint_violation, "timing": res.timing}


def _full_a(tp: MuscleTrackingProblem, a_dyn: np.ndarray) -> np.ndarray:
    """Accelerations on every point from those at the dynamics points (t = 0 copies the first)."""
    if tp.Pd == tp.P:
        return a_dyn
    return np.hstack([a_dyn[:, :1], a_dyn])


def simulator_for(plant: MusclePlant, problem: Problem, sol: MuscleSolution,
                  threads: Optional[int] = None) -> MuscleSimulator:
    """The exact-contact excitation replay of a solution (the verdict's and the slip trials' integrator)."""
    return MuscleSimulator.exact(plant, sol.t_nodes, sol.muscle_state0, problem.slip, threads=threads)


def muscle_consistency(plant: MusclePlant, problem: Problem, sol: MuscleSolution) -> dict:
    """The forward run of the solution's excitations and joint moments (mu = 1, exact contact)
    against the collocation, by the torque-driven verdict's limits."""
    fwd = simulator_for(plant, problem, sol).run(sol.q0, sol.v0, sol.controls, DRY)
    return compare_forward(plant, problem, sol, fwd)


def track_muscles(prep, problem: Problem, torque: dict, plant: Optional[MusclePlant] = None, progress: bool = False,
                  verbose: bool = False, log: Optional[Callable[[str], None]] = None) -> MuscleTracked:
    """Solve, verify by forward simulation, compare with the torque-driven run."""
    log = log or (lambda m: None)
    t0 = time.perf_counter()
    plant = plant or MusclePlant(prep.subject, problem.muscles, pm=prep.plant.pm)
    t_plant = time.perf_counter() - t0
    sol = solve_muscles(plant, prep, problem, torque, progress, verbose, log)
    t1 = time.perf_counter()
    check = muscle_consistency(plant, problem, sol)
    t2 = time.perf_counter()
    status = "failed" if not sol.success else ("converged" if check["ok"] else "inconsistent")
    out = MuscleTracked(sol, check, status, problem, plant,
                        timing={"plant_s": t_plant, "solve_s": t1 - t0 - t_plant, "verdict_s": t2 - t1})
    out.comparison = compare_with_torque(prep, plant, sol, torque)
    return out


def _worst_by_group(e_m: dict, e_t: dict, rot) -> dict:
    """{group: {muscles, torques, ratio}}: the worst channel's RMSE of each group, muscle- vs torque-driven."""
    groups = {"rotation": list(rot), "shear": ["shear_l", "shear_r"], "normal": ["normal_l", "normal_r"]}
    worst = {}
    for g, chans in groups.items():
        wm, wt = max(e_m[c]["rmse"] for c in chans), max(e_t[c]["rmse"] for c in chans)
        worst[g] = {"muscles": wm, "torques": wt, "ratio": wm / wt if wt > 0 else None}
    return worst


def compare_with_torque(prep, plant: MusclePlant, sol: MuscleSolution, torque: dict) -> dict:
    """The muscle-driven solution beside the torque-driven one: tracking RMSE per channel at the data
    samples (and the worst ratio per group), net moments at the muscle-driven joints, reserves, lumbar."""
    w, rot = prep.window, prep.problem.tracking.rotations
    idx = plant.pm.idx_q
    # against the raw files (as every reported error since issue 28B), the smoothed targets beside them
    e_m = analysis.raw_tracking_errors(w, rot, idx, sol.t, sol.q, sol.grf)["channels"]
    e_t = analysis.raw_tracking_errors(w, rot, idx, torque["t"], torque["q"], torque["grf"])["channels"]
    worst = _worst_by_group(e_m, e_t, rot)
    worst_smoothed = _worst_by_group(analysis.tracking_errors(w, rot, idx, sol.t, sol.q, sol.grf)["channels"],
                                     analysis.tracking_errors(w, rot, idx, torque["t"], torque["q"],
                                                              torque["grf"])["channels"], rot)
    ratios = [v["ratio"] for v in worst.values() if v["ratio"] is not None]
    # net moments at the dynamics points: muscles + joint moments (reserves, lumbar) + the passive part
    # the fibres replaced, against the torque solution's moments + that same passive part on its motion
    td = sol.t_dyn
    q_d = analysis.interpolate(sol.t, sol.q, td)
    U_m = interpolate_moments(sol.t_nodes, sol.u, td)
    U_t = interpolate_moments(np.asarray(torque["t_nodes"]), np.asarray(torque["u"]), td)
    q_t = analysis.interpolate(torque["t"], torque["q"], td)
    joints = {}
    for k, j in enumerate(plant.actuated):
        i = idx[j]
        net_m = sol.tau_muscles[i] + U_m[k] + anderson_muscle_part(plant, q_d)[i]
        net_t = U_t[k] + anderson_muscle_part(plant, q_t)[i]
        peak = float(np.max(np.abs(net_t)))
        rec = {"net_rms_diff_Nm": float(np.sqrt(np.mean((net_m - net_t) ** 2))), "peak_torque_driven_Nm": peak,
               "net_corr": float(np.corrcoef(net_m, net_t)[0, 1]) if np.std(net_m) > 0 and np.std(net_t) > 0 else None}
        if j in plant.reserve_joints:
            r_rms = float(np.sqrt(np.mean(U_m[k] ** 2)))
            rec.update({"reserve_rms_Nm": r_rms, "reserve_max_abs_Nm": float(np.max(np.abs(U_m[k]))),
                        "reserve_rms_fraction_of_peak": r_rms / peak if peak > 0 else None,
                        "muscle_rms_Nm": float(np.sqrt(np.mean(sol.tau_muscles[i] ** 2)))})
        else:
            rec["joint_moment_rms_Nm"] = float(np.sqrt(np.mean(U_m[k] ** 2)))
        joints[j] = rec
    reserves_ok = all(v["reserve_rms_fraction_of_peak"] is not None and v["reserve_rms_fraction_of_peak"]
                      <= RESERVE_RMS_FRACTION for v in joints.values() if "reserve_rms_Nm" in v)
    return {"tracking_rmse": {c: {"muscles": e_m[c]["rmse"], "torques": e_t[c]["rmse"]} for c in e_m},
            "against": analysis.AGAINST_RAW, "worst_by_group": worst,
            "worst_by_group_smoothed_targets": worst_smoothed, "worst_ratio": max(ratios) if ratios else None,
            "tracking_within_20_percent": bool(ratios and max(ratios) <= TRACKING_RATIO),
            "joints": joints, "reserves_within_5_percent": bool(reserves_ok),
            "note": "net = muscles + joint moments (reserves; lumbar actuator) + the Anderson passive part the "
                    "fibres replace; torque-driven: its moments + that part on its own motion"}


# ----------------------------------------------------------------------------- against OpenSim's CMC
#: a muscle counts as "on" while its excitation exceeds this [ours: 0.1, five times the CMC's floor 0.02]
ON_THRESHOLD = 0.1
#: CMC's excitations jump between samples (its 10-ms control steps re-solve a static problem); they are
#: compared after a centred moving average over this window [s] (ours; the figure shows them raw too)
CMC_SMOOTHING_S = 0.02


def cmc_comparison(sol: MuscleSolution, window, names, cmc_file) -> dict:
    """Our excitations against OpenSim's CMC excitations of the same trial (file time = heel contact +
    t) on a 1-ms grid over the window: per muscle the Pearson correlation (CMC smoothed over
    ``CMC_SMOOTHING_S``), the fraction of the window each is "on" (> ``ON_THRESHOLD``), their on/off
    agreement and the first on and off times.  CMC is one estimate among several, not ground truth."""
    table = read_sto(cmc_file)
    t = np.linspace(0.0, float(sol.t_nodes[-1]), int(round(float(sol.t_nodes[-1]) * 1000)) + 1)
    t_file = window.heel_contact_s + t
    e = interpolate_moments(sol.t_nodes, sol.e, t)
    act = analysis.interpolate(sol.t, sol.act, t)
    half = CMC_SMOOTHING_S / 2
    fine = np.arange(t_file[0] - half, t_file[-1] + half + 1e-9, 0.001)
    out, series = {}, {}
    for k, m in enumerate(names):
        if m not in table.columns:
            continue
        raw = np.interp(fine, table.time, table.column(m))
        n_avg = int(round(CMC_SMOOTHING_S / 0.001)) + 1
        smooth = np.convolve(raw, np.ones(n_avg) / n_avg, mode="same")
        keep = slice(int(round(half / 0.001)), int(round(half / 0.001)) + len(t))
        c_raw, c_s = raw[keep], smooth[keep]
        on_m, on_c = e[k] > ON_THRESHOLD, c_s > ON_THRESHOLD
        corr = (float(np.corrcoef(e[k], c_s)[0, 1]) if np.std(e[k]) > 1e-9 and np.std(c_s) > 1e-9 else None)
        out[m] = {"correlation": corr, "on_fraction_ours": float(on_m.mean()), "on_fraction_cmc": float(on_c.mean()),
                  "on_off_agreement": float((on_m == on_c).mean()),
                  "first_on_s_ours": _first(t, on_m), "first_on_s_cmc": _first(t, on_c),
                  "first_off_s_ours": _first(t, ~on_m & np.maximum.accumulate(on_m)),
                  "first_off_s_cmc": _first(t, ~on_c & np.maximum.accumulate(on_c)),
                  "mean_ours": float(e[k].mean()), "mean_cmc": float(c_s.mean())}
        series[m] = {"cmc_raw": c_raw, "cmc_smooth": c_s, "excitation": e[k], "activation": act[k]}
    corrs = [v["correlation"] for v in out.values() if v["correlation"] is not None]
    return {"file": str(cmc_file), "window_file_time_s": [float(t_file[0]), float(t_file[-1])],
            "on_threshold": ON_THRESHOLD, "cmc_smoothing_s": CMC_SMOOTHING_S, "muscles": out,
            "median_correlation": float(np.median(corrs)) if corrs else None,
            "mean_on_off_agreement": float(np.mean([v["on_off_agreement"] for v in out.values()])) if out else None,
            "t": t, "series": series}


def _first(t: np.ndarray, mask: np.ndarray):
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else None
