"""Synthetic dry trials for the paper's subjects (their own trials are not public).

Recipe (``python -m slipocp synthesize subjects/subject1.yaml``): take a real trial (default: the
OpenSim subject01 treadmill trial, via ``subjects/opensim_subject01.yaml``), track it with *this*
subject's model - the paper subject's mass, height, shoe and contact elements - over a window
that starts ``lead_in_s`` before the leading heel contact (so the file contains the contact event),
with the real forces scaled by the body-weight ratio; then integrate the solution forward with
the exact contact model, sample it as the paper's lab did (motion 120 Hz, force plates 1080 Hz),
add seeded measurement noise (IK angles 0.3 deg, translations 1 mm, forces 2 N, CoP 2 mm, all
Gaussian and white) and write OpenSim files marked SYNTHETIC in their headers.

The result is a trial this model can reproduce exactly up to the noise - a known-answer case for
the solvers - while its timing, joint angles and load profile are those of real walking.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional

import numpy as np

from ..config import load_problem, load_subject
from ..data import extract_window, load_trial, scale_grf
from ..errors import InputError
from ..model import foot_x_function
from ..conventions import FEET, TRANSLATIONS
from ..formats.sto import write_sto
from ..plant import Plant
from ..guess import fit_initial_state

MOTION_HZ = 120.0   # paper: Vicon at 120 Hz
FORCE_HZ = 1080.0   # paper: force plates at 1080 Hz
NOISE = {"angle_deg": 0.3, "translation_m": 0.001, "force_N": 2.0, "cop_m": 0.002}
DEFAULT_SOURCE = Path(__file__).resolve().parents[2] / "subjects" / "opensim_subject01.yaml"


def synthesize(subject_file, source_file: Optional[Path] = None, seed: int = 1, lead_in_s: float = 0.10,
               after_s: float = 0.21, hold_s: float = 0.03, overwrite: bool = False, log=print) -> dict:
    """Write the subject's synthetic trial files; returns what was written.

    The window [0, after_s] after heel contact is tracked with the subject's model and integrated
    forward; the ``lead_in_s`` before heel contact (leading foot in swing, no contact to model) is
    the real trial's kinematics with the same pose offsets as the simulation's fitted initial state,
    so the two join continuously at t = 0 and the file holds a detectable heel contact.  The
    simulation runs ``hold_s`` beyond the tracked window with the last moments held, so that at
    least ``truncate_s`` of data follow the simulated 20 N crossing (which comes a few ms after
    t = 0) - the paper's 0-190 ms window stays inside the tracked part."""
    from ..homotopy import solve_tracking
    from ..simulate import Simulator

    subject = load_subject(subject_file, check_files=False)
    source_file = Path(source_file or DEFAULT_SOURCE)
    source = load_subject(source_file)
    out_ik, out_grf = subject.trial.ik_file, subject.trial.grf_file
    for p in (out_ik, out_grf):
        if p.exists() and not overwrite:
            raise InputError("exists; refusing to overwrite (pass --force)", p)
    # the real trial's window, read with its own model (belt speed from its own kinematics)
    src_plant = Plant(source)
    fx = foot_x_function(src_plant.pm)
    trial = load_trial(source, fx)
    gen_trial = source.trial.model_copy(update={"window_s": after_s, "truncate_s": after_s + 0.01})
    window = extract_window(trial, source.model_copy(update={"trial": gen_trial}), fx)
    ratio = subject.mass_kg / src_plant.pm.total_mass
    window = scale_grf(window, ratio)
    problem = load_problem(subject.problem)
    nodes = int(round(after_s / 0.01)) + 1
    # uniform weights: the generated motion only has to be plausible walking that this model can
    # perform; the paper problem's hand-tuned weights (made for the real trial) are not needed here
    problem = problem.model_copy(update={
        "controls": problem.controls.model_copy(update={"nodes": nodes}),
        "tracking": problem.tracking.model_copy(update={"grf_weight": {}, "rotation_weight": {}}),
    })
    gen_subject = subject.model_copy(update={"trial": gen_trial, "leading_leg": source.leading_leg})
    plant = Plant(gen_subject, problem.controls.joints)
    init = fit_initial_state(plant, window, problem.smoothing, problem.initial_state.fit,
                             problem.initial_state.regularization)
    log(f"synthesize {subject.name}: tracking {source.name} ({source_file.name}) for {after_s * 1000:.0f} ms after "
        f"heel contact with the {subject.name} model, forces x{ratio:.3f}")
    sol = solve_tracking(plant, window, problem, init, progress=False)
    if not sol.success:
        raise RuntimeError(f"tracking for the synthetic trial failed: {sol.status}")
    dt = sol.t_nodes[1] - sol.t_nodes[0]
    extra = int(round(hold_s / dt))
    t_nodes = np.concatenate([sol.t_nodes, sol.t_nodes[-1] + dt * np.arange(1, extra + 1)])
    u_nodes = np.hstack([sol.u, np.repeat(sol.u[:, -1:], extra, axis=1)])
    sim = Simulator(plant, t_nodes, None, rtol=1e-8, atol=1e-10, substeps=40)
    tr = sim.run(sol.q0, sol.v0, u_nodes, (1.0, 1.0))
    if not tr.success:
        raise RuntimeError("forward simulation of the synthetic trial failed")
    cop = np.asarray(plant.contact(None).forces.map(len(tr.t))(tr.q, tr.v, np.ones((2, len(tr.t))))[2])
    # the swing before heel contact: real kinematics (overground, with the initial fit's pose offsets)
    raw = window.raw
    pre = raw.time - window.heel_contact_s
    keep = (pre >= -lead_in_s) & (pre < 0)
    t_pre = pre[keep]
    q_pre = np.zeros((plant.nq, keep.sum()))
    for n, vals in raw.coordinates.items():
        if n in plant.pm.idx_q:
            q_pre[plant.idx(n)] = vals[keep] + init.pose_offsets.get(n, 0.0)
    g_pre_t = raw.grf_time - window.heel_contact_s
    gkeep = (g_pre_t >= -lead_in_s) & (g_pre_t < 0)
    trail = "r" if source.leading_leg == "l" else "l"
    t_all = np.concatenate([t_pre, tr.t])
    q_all = np.hstack([q_pre, tr.q])
    grf_all = {}
    for side in FEET:
        k = FEET.index(side)
        f = raw.grf[side]
        if side == trail:
            fx_pre, fy_pre = f.fx[gkeep] * ratio, f.fy[gkeep] * ratio
            c_pre = np.nan_to_num(f.cop_x[gkeep], nan=0.0)
        else:
            fx_pre = fy_pre = c_pre = np.zeros(gkeep.sum())
        grf_all[side] = (np.concatenate([g_pre_t[gkeep], tr.t]), np.concatenate([fx_pre, tr.grf[2 * k]]),
                         np.concatenate([fy_pre, tr.grf[2 * k + 1]]), np.concatenate([c_pre, cop[k]]))
    # sample as the paper's lab did, add noise, start the files at t = 0
    rng = np.random.default_rng(seed)
    t0 = -lead_in_s
    t_mot = np.arange(t0, tr.t[-1] + 1e-9, 1.0 / MOTION_HZ)
    t_grf = np.arange(t0, tr.t[-1] + 1e-9, 1.0 / FORCE_HZ)
    names = plant.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]
    ik = {}
    for n in names:
        y = np.interp(t_mot, t_all, q_all[plant.idx(n)])
        sd = math.radians(NOISE["angle_deg"]) if n in angles else NOISE["translation_m"]
        ik[n] = y + rng.normal(0.0, sd, y.shape)
    grf = {}
    for side, prefix in (("r", "ground_force_"), ("l", "1_ground_force_")):
        tt, fxs, fys, cps = grf_all[side]
        fx_ = np.interp(t_grf, tt, fxs)
        fy_ = np.interp(t_grf, tt, fys)
        px = np.interp(t_grf, tt, cps)
        loaded = fy_ > 1.0
        grf[f"{prefix}vx"] = np.where(loaded, fx_, 0.0) + rng.normal(0, NOISE["force_N"], fx_.shape)
        grf[f"{prefix}vy"] = np.where(loaded, fy_, 0.0) + rng.normal(0, NOISE["force_N"], fy_.shape)
        grf[f"{prefix}vz"] = np.zeros_like(t_grf)
        grf[f"{prefix}px"] = np.where(loaded, px + rng.normal(0, NOISE["cop_m"], px.shape), 0.0)
        grf[f"{prefix}py"] = np.full_like(t_grf, subject.contact.floor_height_m)
        grf[f"{prefix}pz"] = np.zeros_like(t_grf)
    note = (f"SYNTHETIC trial generated by slipocp (python -m slipocp synthesize subjects/{Path(subject_file).name}): "
            f"{source.name} tracked with the {subject.name} model for {after_s * 1000:.0f} ms after heel contact and "
            f"forward-simulated with exact contact (last moments held for {hold_s * 1000:.0f} ms more); the {lead_in_s * 1000:.0f} ms before heel contact are the real "
            f"swing kinematics; seed={seed}; noise angles {NOISE['angle_deg']} deg, translations "
            f"{NOISE['translation_m']} m, forces {NOISE['force_N']} N, CoP {NOISE['cop_m']} m")
    out_ik.parent.mkdir(parents=True, exist_ok=True)
    for p in (out_ik, out_grf):
        if p.exists():
            p.unlink()
    write_sto(out_ik, t_mot - t0, ik, name=f"{subject.name}_dry_IK", in_degrees=True, angle_columns=angles,
              comments=[note, f"seed={seed}"])
    write_sto(out_grf, t_grf - t0, grf, name=f"{subject.name}_dry_grf", in_degrees=False,
              comments=[note, "right foot: ground_force_*, left foot: 1_ground_force_*"])
    log(f"  wrote {out_ik} and {out_grf} ({sol.iterations} IPOPT iterations, {sol.wall_time_s:.1f} s); "
        f"heel contact at {lead_in_s:.3f} s in file time")
    return {"ik_file": str(out_ik), "grf_file": str(out_grf), "iterations": sol.iterations,
            "tracking_objective": sol.objective, "seed": seed, "heel_contact_file_s": lead_in_s}


def main(args) -> int:
    synthesize(args.subject, args.source, seed=args.seed, overwrite=args.force,
               log=lambda m: print(m, file=sys.stderr))
    return 0
