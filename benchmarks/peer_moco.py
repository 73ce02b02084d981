"""Peer benchmark: OpenSim Moco and slipocp on the same tracking problem, timed in one run.

The problem (issue 15): the shared subject01 planar model (gait10dof18musc, the shipped real trial),
the window of slipocp's subject file (left heel contact + 0.19 s), 50 mesh intervals, tracking the
joint rotations and both feet's GRF.  Moco side: a torque-driven ``MocoTrack`` (muscles removed,
one ``CoordinateActuator`` per actuated joint of slipocp - hips, knees, ankles, lumbar - pelvis
unactuated), two ``SmoothSphereHalfSpaceForce`` contact spheres per foot (heel, forefoot; the
parameters of Moco's 2-D walking example), a states reference from slipocp's own (overground)
coordinate splines and a ``MocoContactTrackingGoal`` on the measured GRF.  slipocp side: ``track``
on the same window (N = 89 elements per foot, Radau IIA, staged homotopy, forward-simulation verdict).

    python benchmarks/peer_moco.py [--subject subjects/opensim_subject01.yaml] [--skip-moco]

Prints both wall times, IPOPT iterations and RMS errors (rotations [deg], GRF [N]) against the same
data.  ``opensim`` is optional (``pip install opensim``): without it the script says so and exits 0.
Moco runs in a child process: the opensim wheel bundles its own libcasadi, which cannot share a
process with the casadi package slipocp imports (undefined-symbol error at import).
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's slipocp, not an installed one

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ACTUATED = ("hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l",
            "lumbar_extension")
#: (name, body, location in body [m], radius [m]) - Moco's example2DWalking contact layout
SPHERES = (("heel_r", "calcn_r", (0.031307, 0.010435, 0.0), 0.035),
           ("front_r", "calcn_r", (0.1774, -0.015, -0.005), 0.015),
           ("heel_l", "calcn_l", (0.031307, 0.010435, 0.0), 0.035),
           ("front_l", "calcn_l", (0.1774, -0.015, 0.005), 0.015))


def _states_table(osim, model, t, coords):
    """Coordinate values (slipocp's splines sampled at 500 Hz over [0, T]) as Moco state paths."""
    names = [c.getName() for c in model.getCoordinateSet()]
    paths = {c.getName(): c.getAbsolutePathString() + "/value" for c in model.getCoordinateSet()}
    table = osim.TimeSeriesTable()
    table.setColumnLabels(osim.StdVectorString([paths[n] for n in names if n in coords]))
    table.addTableMetaDataString("inDegrees", "no")
    for k, tk in enumerate(t):
        table.appendRow(float(tk), osim.RowVector([float(coords[n][k]) for n in names if n in coords]))
    return table


def _grf_loads(osim, ref, tmp: Path) -> Path:
    """The measured GRF file shifted to time since heel contact, and an ExternalLoads file for it."""
    grf = osim.TimeSeriesTable(str(ref["grf_file"]))
    t_hc = float(ref["heel_contact_s"])
    for i in range(grf.getNumRows()):
        grf.setIndependentValueAtIndex(i, grf.getIndependentColumn()[i] - t_hc)
    data = tmp / "grf_shifted.sto"
    osim.STOFileAdapter.write(grf, str(data))
    loads = osim.ExternalLoads(str(Path(str(ref["grf_file"])).with_suffix(".xml")), True)
    loads.setDataFileName(str(data))
    out = tmp / "grf_shifted.xml"
    loads.printToXML(str(out))
    return out


def _torque_model(osim, osim_file, states, coords):
    """subject01 without muscles, with coordinate actuators and contact spheres on a floor placed
    under the leading heel at t = 0 (2 mm penetration)."""
    mp = osim.ModelProcessor(str(osim_file))
    mp.append(osim.ModOpRemoveMuscles())
    model = mp.process()
    for name in ACTUATED:
        act = osim.CoordinateActuator(name)
        act.setName("tau_" + name)
        act.setOptimalForce(100.0)
        act.setMinControl(-5.0)
        act.setMaxControl(5.0)
        model.addForce(act)
    state = model.initSystem()
    for c in model.getCoordinateSet():
        if c.getName() in coords:
            c.setValue(state, float(coords[c.getName()][0]), False)
    model.realizePosition(state)
    heel = model.getBodySet().get("calcn_l")
    floor_y = heel.findStationLocationInGround(state, osim.Vec3(*SPHERES[2][2])).get(1) - SPHERES[2][3] + 0.002
    floor = osim.ContactHalfSpace(osim.Vec3(0, floor_y, 0), osim.Vec3(0, 0, -0.5 * math.pi), model.getGround(),
                                  "floor")
    model.addContactGeometry(floor)
    for name, body, loc, radius in SPHERES:
        sphere = osim.ContactSphere(radius, osim.Vec3(*loc), model.getBodySet().get(body), name)
        model.addContactGeometry(sphere)
        force = osim.SmoothSphereHalfSpaceForce("contact_" + name, sphere, floor)
        for setter, value in (("set_stiffness", 3067776.0), ("set_dissipation", 2.0), ("set_static_friction", 0.8),
                              ("set_dynamic_friction", 0.8), ("set_viscous_friction", 0.5),
                              ("set_transition_velocity", 0.2), ("set_hertz_smoothing", 300.0),
                              ("set_hunt_crossley_smoothing", 50.0)):
            getattr(force, setter)(value)
        model.addForce(force)
    model.finalizeConnections()
    return model


def run_moco(ref: dict, intervals: int) -> dict:
    """The Moco side (child process): build, solve, errors against the same data as slipocp."""
    import opensim as osim

    T, t_ref = float(ref["T"]), ref["t"]
    coords = {str(n): ref["coords"][k] for k, n in enumerate(ref["names"])}
    with tempfile.TemporaryDirectory(prefix="peer_moco_") as d:
        tmp = Path(d)
        osim_file = str(ref["osim_file"])
        probe = osim.Model(osim_file)
        probe.initSystem()
        table = _states_table(osim, probe, t_ref, coords)
        model = _torque_model(osim, osim_file, table, coords)
        track = osim.MocoTrack()
        track.setName("peer")
        track.setModel(osim.ModelProcessor(model))
        track.setStatesReference(osim.TableProcessor(table))
        track.set_states_global_tracking_weight(10.0)
        weights = osim.MocoWeightSet()
        for c in ("pelvis_tx", "pelvis_ty"):  # slipocp tracks rotations and GRF only
            weights.cloneAndAppend(osim.MocoWeight(model.getCoordinateSet().get(c).getAbsolutePathString() + "/value",
                                                   0.0))
        track.set_states_weight_set(weights)
        track.set_allow_unused_references(True)
        track.set_track_reference_position_derivatives(False)
        track.set_apply_tracked_states_to_guess(True)
        track.set_initial_time(0.0)
        track.set_final_time(float(T))
        track.set_mesh_interval(float(T) / intervals)
        study = track.initialize()
        problem = study.updProblem()
        goal = osim.MocoContactTrackingGoal("grf", 1e-2)
        goal.setExternalLoadsFile(str(_grf_loads(osim, ref, tmp)))
        for side in ("r", "l"):
            goal.addContactGroup(osim.StdVectorString([f"/forceset/contact_heel_{side}", f"/forceset/contact_front_{side}"]),
                                 "right" if side == "r" else "left")
        problem.addGoal(goal)
        solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
        solver.set_num_mesh_intervals(intervals)
        solver.set_optim_convergence_tolerance(1e-4)
        solver.set_optim_constraint_tolerance(1e-4)
        solver.set_parallel(2)
        t0 = time.perf_counter()
        sol = study.solve()
        wall = time.perf_counter() - t0
        out = {"wall_s": wall, "iterations": int(sol.getNumIterations()), "success": bool(sol.success()),
               "status": sol.getStatus(), "version": osim.__version__}
        sol.unseal()
        ts = np.asarray(sol.getTimeMat()).ravel()
        rms = {}
        for name in ACTUATED + ("pelvis_tilt",):
            q = np.asarray(sol.getStateMat(model.getCoordinateSet().get(name).getAbsolutePathString() + "/value"))
            rms[name] = float(np.degrees(np.sqrt(np.mean((q.ravel() - np.interp(ts, t_ref, coords[name])) ** 2))))
        out["rotation_rmse_deg_max"] = max(rms.values())
        grf = osim.createExternalLoadsTableForGait(
            model, sol, osim.StdVectorString(["/forceset/contact_heel_r", "/forceset/contact_front_r"]),
            osim.StdVectorString(["/forceset/contact_heel_l", "/forceset/contact_front_l"]))
        labels = list(grf.getColumnLabels())
        tt = np.clip(np.asarray(grf.getIndependentColumn()), 0.0, T)
        err = {}
        for side in ("r", "l"):
            for ax, key in (("x", "shear"), ("y", "normal")):
                m = np.interp(tt, t_ref, ref[f"grf_{key}_{side}"])
                col = next((i for i, lab in enumerate(labels) if lab.endswith(f"{side}_v{ax}")), None)
                if col is not None:
                    f = np.asarray(grf.getDependentColumnAtIndex(col).to_numpy())
                    err[f"{key}_{side}"] = float(np.sqrt(np.mean((f - m) ** 2)))
        out["grf_rmse_N"] = err
        return out


def run_slipocp(subject: str, intervals: int) -> dict:
    from slipocp.tracking.evaluate import evaluate_dry
    from slipocp.tracking.prepare import prepare
    from slipocp.tracking.track import track

    prep = prepare(subject, ["contact.elements_per_foot=89", f"mesh.intervals={intervals}"])
    t0 = time.perf_counter()
    res = track(prep, progress=False)
    wall = time.perf_counter() - t0
    ev = evaluate_dry(prep, res.sol, res.check)
    s = ev["errors"]["summary"]
    t = np.linspace(0.0, prep.window.window_s, int(round(prep.window.window_s * 500)) + 1)
    coords = prep.window.coordinates_at(t)
    ref = {"T": prep.window.window_s, "t": t, "names": list(coords), "coords": np.vstack(list(coords.values())),
           "grf_file": str(prep.window.grf_file), "heel_contact_s": prep.window.heel_contact_s,
           "osim_file": str(prep.subject.model.osim_file)}
    for side in ("l", "r"):
        g = prep.window.grf_at(side, t)
        ref[f"grf_shear_{side}"], ref[f"grf_normal_{side}"] = np.nan_to_num(g.fx), np.nan_to_num(g.fy)
    return {"ref": ref, "wall_s": wall, "iterations": res.sol.iterations, "status": res.status,
            "objective": res.sol.objective, "rotation_rmse_deg_max": s["rotation_rmse_deg_max"],
            "grf_rmse_N": {"shear_max": s["shear_rmse_N_max"], "normal_max": s["normal_rmse_N_max"]}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--skip-moco", action="store_true", help="time slipocp only")
    ap.add_argument("--moco-worker", help=argparse.SUPPRESS)   # internal: the child process
    args = ap.parse_args()
    if args.moco_worker:
        ref = dict(np.load(args.moco_worker, allow_pickle=False))
        print("RESULT " + json.dumps(run_moco(ref, args.intervals)), flush=True)
        return
    if importlib.util.find_spec("opensim") is None:
        print("peer_moco: the opensim package is not installed (pip install opensim); skipped")
        return
    s = run_slipocp(args.subject, args.intervals)
    print(f"slipocp : {s['wall_s']:7.1f} s  {s['iterations']:4d} iterations  {s['status']:12s} "
          f"rot RMSE max {s['rotation_rmse_deg_max']:.2f} deg  GRF RMSE max shear {s['grf_rmse_N']['shear_max']:.1f} N "
          f"normal {s['grf_rmse_N']['normal_max']:.1f} N", flush=True)
    if args.skip_moco:
        return
    with tempfile.TemporaryDirectory(prefix="peer_moco_") as d:
        path = os.path.join(d, "reference.npz")
        np.savez(path, **s["ref"])
        # cwd = the temporary folder: Moco writes a "delete_this_to_stop_optimization" file into its cwd
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--moco-worker", path, "--intervals",
                               str(args.intervals)], capture_output=True, text=True, cwd=d)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        print(f"Moco failed (exit {proc.returncode}): {proc.stderr.strip()[-800:]}")
        return
    m = json.loads(lines[-1][7:])
    grf = ", ".join(f"{k} {v:.1f}" for k, v in m.get("grf_rmse_N", {}).items()) or "n/a"
    print(f"Moco {m['version']}: {m['wall_s']:7.1f} s  {m['iterations']:4d} iterations  {m['status']:12s} "
          f"rot RMSE max {m.get('rotation_rmse_deg_max', float('nan')):.2f} deg  GRF RMSE [N] {grf}")
    print(f"ratio Moco / slipocp wall time: {m['wall_s'] / s['wall_s']:.1f} x")


if __name__ == "__main__":
    main()
