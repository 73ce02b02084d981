"""OpenSim as an independent reference for slipocp's model and inverse dynamics (issue 18 item 3).

Two checks, each comparing slipocp (Pinocchio) with OpenSim 4 on the same input:

* :func:`round_trip` - the exported ``.osim`` (:mod:`slipocp.model.to_osim`) loads in OpenSim with the
  model's total mass, coordinate names and ranges, and OpenSim's body origins and contact-element
  markers in ground equal Pinocchio's forward kinematics at random poses (segment lengths);
* :func:`compare_inverse_dynamics` - for a motion (q, v, a) with the contact GRF slipocp's exact
  contact model computes on it, slipocp's net joint moments (``pinocchio.rnea`` with the
  element forces as external forces) against OpenSim's ``InverseDynamicsSolver`` on an ``.osim``
  with the GRF written as a run folder's ``grf.mot`` + ``grf.xml`` (ExternalLoads on calcn_*).

Net moments: neither side includes slipocp's passive joint moments (``passive.py``); the moments
slipocp solves for (moments.sto) are net minus passive.  Expected differences: the MTP moment
(grf.xml puts each foot's whole GRF on calcn, while the toe elements push on the toes: the mtp
moment differs by the toe elements' moment about the MTP joint, nothing else changes); on the shared
subject01.osim, the knee's tibia translation splines, which our model freezes at 0 deg.

OpenSim runs in a child process (:mod:`slipocp.checks.opensim_worker` says why).
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from slipocp.conventions import DRY, NORMAL_ROWS
from slipocp.errors import InputError
from slipocp.formats.external_loads import external_loads_xml, grf_columns
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.osim import function_value
from slipocp.formats.sto import read_sto, write_sto
from slipocp.model.plant import Plant
from slipocp.results.load import load_run

#: the tolerances the tests hold the agreement to [N m] (exact accelerations on both sides)
ID_TOLERANCE_NM = 1e-3


def opensim_available() -> bool:
    return importlib.util.find_spec("opensim") is not None


def run_worker(request: dict, timeout: float = 600.0) -> dict:
    """One request to :mod:`slipocp.checks.opensim_worker` in a fresh interpreter; its answer as a dict."""
    if not opensim_available():
        raise InputError("the OpenSim checks need the optional package 'opensim' (pip install 'slipocp[opensim]')")
    with tempfile.TemporaryDirectory(prefix="slipocp-osim-") as tmp:
        req, resp = Path(tmp) / "request.json", Path(tmp) / "response.json"
        req.write_text(json.dumps(request))
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
        # cwd: the temporary folder, so nothing OpenSim writes (opensim.log, tool outputs) lands in the
        # user's folders; the worker also points OpenSim's log there (slipocp.checks.opensim_worker._log_beside)
        proc = subprocess.run([sys.executable, "-m", "slipocp.checks.opensim_worker", str(req), str(resp)],
                              capture_output=True, text=True, timeout=timeout, env=env, cwd=tmp)
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            raise RuntimeError(f"OpenSim worker failed ({request['kind']}): {last}")
        return json.loads(resp.read_text())


# --------------------------------------------------------------------------- the round trip
def pinocchio_positions(pm, feet, pose: dict) -> dict:
    """Body-frame origins as the .osim export lays them out (talus = ankle frame, calcn at the calcaneus
    origin) and contact elements in ground [m], by Pinocchio forward kinematics."""
    model = pm.model
    data = model.createData()
    pin.forwardKinematics(model, data, pm.q_from(pose))
    origins = {}
    for seg in ("pelvis", "torso") + tuple(f"{b}_{s}" for s in ("r", "l") for b in ("femur", "tibia", "toes")):
        origins[seg] = data.oMi[pm.joint_of[seg]].translation.copy()
    for s in ("r", "l"):
        oM = data.oMi[pm.joint_of[f"calcn_{s}"]]
        origins[f"talus_{s}"] = oM.translation.copy()
        origins[f"calcn_{s}"] = oM.act(np.asarray(pm.calcn_origin[s], float))
    markers = {}
    for s, foot in (feet or {}).items():
        for k, (jid, p) in enumerate(zip(foot.joint_ids, np.asarray(foot.local_points).T)):
            markers[f"contact_{s}_{k:02d}"] = data.oMi[int(jid)].act(p)
    return {"body_origins": origins, "markers": markers}


def random_poses(pm, n: int, seed: int = 0) -> list[dict]:
    """``n`` poses with every coordinate uniform in +-0.6 rad (+-0.3 m for the pelvis translations)."""
    rng = np.random.default_rng(seed)
    return [{c: float(rng.uniform(-0.3, 0.3) if c in ("pelvis_tx", "pelvis_ty") else rng.uniform(-0.6, 0.6))
             for c in pm.coordinate_names} for _ in range(n)]


def round_trip(pm, osim_file: Path, feet=None, n_poses: int = 5, seed: int = 0) -> dict:
    """OpenSim's facts about ``osim_file`` next to the Pinocchio model's: mass difference [kg],
    coordinate names, worst range difference [rad / m], worst body-origin and marker distance [m]."""
    poses = random_poses(pm, n_poses, seed)
    f = run_worker({"kind": "facts", "osim": str(osim_file), "poses": poses})
    lim = {n: (float(pm.model.lowerPositionLimit[pm.idx_q[n]]), float(pm.model.upperPositionLimit[pm.idx_q[n]]))
           for n in pm.coordinate_names}
    common = [n for n in pm.coordinate_names if n in f["coordinates"]]
    range_err = max(max(abs(f["coordinates"][n]["range"][0] - lim[n][0]), abs(f["coordinates"][n]["range"][1] - lim[n][1]))
                    for n in common)
    origin_err, marker_err = 0.0, 0.0
    for pose, theirs in zip(poses, f["poses"]):
        ours = pinocchio_positions(pm, feet, pose)
        for b, p in ours["body_origins"].items():
            origin_err = max(origin_err, float(np.linalg.norm(np.asarray(theirs["body_origins"][b]) - p)))
        for m, p in ours["markers"].items():
            marker_err = max(marker_err, float(np.linalg.norm(np.asarray(theirs["markers"][m]) - p)))
    return {"mass_kg": {"opensim": f["total_mass"], "slipocp": pm.total_mass},
            "coordinates": sorted(f["coordinates"]), "range_max_abs_diff": range_err,
            "body_origin_max_m": origin_err, "marker_max_m": marker_err,
            "markers": len(f["poses"][0]["markers"]) if f["poses"] else 0, "gravity": f["gravity"]}


# ------------------------------------------------------------------------- inverse dynamics
def contact_loads(plant, q: np.ndarray, v: np.ndarray, mu=DRY) -> dict:
    """slipocp's exact contact on a motion: fext (6, njoints-1, n) local-frame forces for RNEA,
    grf (4, n) [shear_l, normal_l, shear_r, normal_r], cop_x (2, n)."""
    n = q.shape[1]
    forces = plant.contact(None).forces
    fext = np.empty((6, plant.pm.model.njoints - 1, n))
    grf, cop = np.empty((4, n)), np.empty((2, n))
    for k in range(n):
        fe, g, c = forces(q[:, k], v[:, k], np.asarray(mu, float))
        fext[:, :, k], grf[:, k], cop[:, k] = np.asarray(fe), np.asarray(g).ravel(), np.asarray(c).ravel()
    return {"fext": fext, "grf": grf, "cop_x": cop}


def pinocchio_id(pm, q: np.ndarray, v: np.ndarray, a: np.ndarray, fext: Optional[np.ndarray] = None) -> np.ndarray:
    """Net generalised forces (nv, n) = ``pinocchio.rnea(model, data, q, v, a, fext)`` per sample."""
    model = pm.model
    data = model.createData()
    out = np.empty_like(q)
    for k in range(q.shape[1]):
        if fext is None:
            out[:, k] = pin.rnea(model, data, q[:, k], v[:, k], a[:, k])
        else:
            f = [pin.Force.Zero()] + [pin.Force(fext[0:3, j, k], fext[3:6, j, k]) for j in range(fext.shape[1])]
            out[:, k] = pin.rnea(model, data, q[:, k], v[:, k], a[:, k], f)
    return out


def write_external_loads(folder: Path, t: np.ndarray, grf: np.ndarray, cop: np.ndarray, floor: float) -> Path:
    """``grf.mot`` + ``grf.xml`` exactly as a run folder holds them; returns the xml."""

    write_sto(folder / "grf.mot", t, grf_columns(grf, cop, floor), name="grf", in_degrees=False,
              comments=["slipocp contact-model GRF (OpenSim check)"])
    xml = folder / "grf.xml"
    xml.write_text(external_loads_xml("grf.mot"))
    return xml


def compare_inverse_dynamics(plant, osim_file: Path, t, q, v, a, mu=DRY,
                             coordinates: Optional[Sequence[str]] = None, loads_from: Optional[tuple] = None) -> dict:
    """slipocp's RNEA vs OpenSim's InverseDynamicsSolver on ``osim_file`` for one motion (t (n,), q, v,
    a (nv, n) SI), GRF from slipocp's exact contact passed to OpenSim as grf.mot + grf.xml.

    ``loads_from=(q_c, v_c)``: compute the contact forces on another motion (e.g. the real one, when q
    holds the MTP joints at 0 for a model that welds them) and apply them, at the same points in ground,
    to the motion q.  Returns per coordinate: max |difference| and RMS difference [N m or N], the peak
    |moment|, and the difference when slipocp too puts the toe elements' forces on calcn (as grf.xml)."""
    pm = plant.pm
    qc, vc = loads_from if loads_from is not None else (q, v)
    loads = contact_loads(plant, qc, vc, mu)
    fext = loads["fext"] if loads_from is None else _fext_on_bodies(plant, q, qc, vc, mu, on_calcn=False)
    ours = pinocchio_id(pm, q, v, a, fext)
    on_calcn = pinocchio_id(pm, q, v, a, _fext_on_bodies(plant, q, qc, vc, mu, on_calcn=True))
    with tempfile.TemporaryDirectory(prefix="slipocp-id-") as tmp:
        xml = write_external_loads(Path(tmp), t, loads["grf"], loads["cop_x"], plant.subject.contact.floor_height_m)
        names = list(coordinates or pm.coordinate_names)
        res = run_worker({"kind": "inverse_dynamics", "osim": str(osim_file), "external_loads": str(xml),
                          "t": [float(x) for x in t],
                          "q": {n: q[pm.idx_q[n]].tolist() for n in names},
                          "u": {n: v[pm.idx_q[n]].tolist() for n in names},
                          "udot": {n: a[pm.idx_q[n]].tolist() for n in names}})
    theirs = res["generalized_forces"]
    joints = {}
    for n in names:
        if n not in theirs:
            continue
        d = np.asarray(theirs[n]) - ours[pm.idx_q[n]]
        joints[n] = {"max_abs_diff": float(np.max(np.abs(d))), "rms_diff": float(np.sqrt(np.mean(d ** 2))),
                     "peak_abs": float(np.max(np.abs(ours[pm.idx_q[n]]))),
                     "max_abs_diff_grf_on_calcn": float(np.max(np.abs(np.asarray(theirs[n]) - on_calcn[pm.idx_q[n]]))),
                     "rms_diff_grf_on_calcn": float(np.sqrt(np.mean((np.asarray(theirs[n]) - on_calcn[pm.idx_q[n]]) ** 2)))}
    return {"osim": str(osim_file), "samples": len(t), "joints": joints,
            "peak_normal_N": float(np.max(loads["grf"][NORMAL_ROWS])),
            "missing_in_opensim": [n for n in names if n not in theirs]}


def _fext_on_bodies(plant, q, qc, vc, mu, on_calcn: bool) -> np.ndarray:
    """Local-frame external forces for RNEA at poses q of the contact element forces computed at
    (qc, vc), each applied at its point in ground; ``on_calcn``: every toe element's force moved, unchanged
    and at the same point, onto the rear-foot body - what grf.xml tells OpenSim (resultant at the CoP on calcn)."""
    pm, c = plant.pm, plant.contact(None)
    n = q.shape[1]
    model, data = pm.model, pm.model.createData()
    out = np.zeros((6, model.njoints - 1, n))
    for k in range(n):
        pos, _, force, _ = (np.asarray(x) for x in c.elements(qc[:, k], vc[:, k], np.asarray(mu, float)))
        pin.forwardKinematics(model, data, q[:, k])
        for e, side in enumerate(c.side_of):
            jid = pm.joint_of[f"calcn_{side}"] if on_calcn else int(c.joint_ids[e])
            oM = data.oMi[jid]
            f_local = oM.rotation.T @ force[:, e]
            p_local = oM.actInv(pos[:, e])
            out[0:3, jid - 1, k] += f_local
            out[3:6, jid - 1, k] += np.cross(p_local, f_local)
    return out


def freeze_knee_translations(src: Path, dst: Path) -> Path:
    """A copy of a gait2392-family ``.osim`` whose knee translation functions are replaced by their
    value at 0 deg - the simplification :func:`slipocp.model.planar.from_osim` makes - to show that it alone
    explains the moment differences on the original model."""


    tree = ET.parse(src)
    for joint in tree.getroot().iter("CustomJoint"):
        child = joint.findtext("socket_child_frame") or ""
        if not child.startswith("tibia"):
            continue
        for ax in joint.iter("TransformAxis"):
            if not (ax.get("name") or "").startswith("translation"):
                continue
            fn = next((e for e in ax if e.get("name") == "function"), None)
            value = function_value(fn, 0.0, f"joint {joint.get('name')}", Path(src))
            for e in list(ax):
                if e.tag == "coordinates":
                    e.text = ""
                elif e is fn:
                    ax.remove(e)
            const = ET.SubElement(ax, "Constant", name="function")
            ET.SubElement(const, "value").text = repr(float(value))
    tree.write(dst, encoding="UTF-8", xml_declaration=True)
    return Path(dst)


def motion_of_window(window, n: int = 39) -> tuple:
    """(t, q, v, a) from a trial window's smoothing splines (the tracked data: a smooth C2 motion
    with exact derivatives), in the Pinocchio model's coordinate order; t on [0, window_s]."""
    t = np.linspace(0.0, window.window_s, n)
    return (t,) + tuple(window.coordinates_at(t, d) for d in (0, 1, 2))


def stack(pm, named: dict, n: int) -> np.ndarray:
    """name -> (n,) as (nv, n) in model order; coordinates the data lacks are 0."""
    out = np.zeros((pm.model.nq, n))
    for name, vals in named.items():
        if name in pm.idx_q:
            out[pm.idx_q[name]] = vals
    return out


def motion_of_run(run_dir: Path) -> tuple:
    """(plant, t, q, v, a) of a dry run folder's solved motion: q, v at the collocation points of
    ``solution.npz``; a = the derivative of a cubic spline through v (any C1 a will do: both sides of
    the comparison get the same one)."""


    subject, _, sol, _ = load_run(Path(run_dir))
    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    t, q = sol["t"], sol["q"]
    v = sol["v"] if "v" in sol else CubicSpline(t, q, axis=1)(t, 1)
    a = CubicSpline(t, v, axis=1)(t, 1)
    return plant, t, q, v, a


def zero_coordinates(pm, arrays: Sequence[np.ndarray], names: Sequence[str]) -> list[np.ndarray]:
    """Copies of (nv, n) arrays with the named coordinates held at 0 (e.g. the MTP joints that the
    shared subject01.osim welds)."""
    out = []
    for x in arrays:
        y = np.array(x, float, copy=True)
        for n in names:
            y[pm.idx_q[n]] = 0.0
        out.append(y)
    return out


def grf_file_fext(pm, q: np.ndarray, t: np.ndarray, grf_mot: Path) -> np.ndarray:
    """Local-frame external forces for RNEA from a GRF .mot as grf.xml applies it: each foot's force
    at its CoP (ground frame) on calcn_*, plus the free torque columns (zero in slipocp's files)."""

    g = read_sto(grf_mot)
    model, data = pm.model, pm.model.createData()
    out = np.zeros((6, model.njoints - 1, q.shape[1]))
    col = {c: np.interp(t, g.time, g.column(c)) for c in g.columns if c != "time"}
    for k in range(q.shape[1]):
        pin.forwardKinematics(model, data, q[:, k])
        for side, prefix in (("r", ""), ("l", "1_")):
            f = np.array([col[f"{prefix}ground_force_v{a}"][k] for a in "xyz"])
            p = np.array([col[f"{prefix}ground_force_p{a}"][k] for a in "xyz"])
            tau = np.array([col[f"{prefix}ground_torque_{a}"][k] for a in "xyz"])
            jid = pm.joint_of[f"calcn_{side}"]
            oM = data.oMi[jid]
            f_local, p_local = oM.rotation.T @ f, oM.actInv(p)
            out[0:3, jid - 1, k] += f_local
            out[3:6, jid - 1, k] += np.cross(p_local, f_local) + oM.rotation.T @ tau
    return out


def compare_motion_files(plant, osim_file: Path, kinematics: Path, grf_mot: Path, edge: int = 10) -> dict:
    """End to end, as in the GUI: OpenSim's InverseDynamicsTool on files - ``osim_file``, a kinematics
    .mot and a GRF .mot (through a grf.xml as a run folder holds it, whose datafile names it) - against
    slipocp's RNEA on the same files: q read back from the .mot, v and a by a cubic spline, the GRF of
    the .mot at its CoP on calcn_*.  The two sides differ only by how they differentiate q (OpenSim: its
    quintic GCV spline), so use a densely sampled smooth motion (a slip trial's 1 kHz .mot); the first
    and last ``edge`` samples (spline end conditions) are reported apart."""


    pm = plant.pm
    table = read_sto(kinematics)
    named = kinematics_to_si(table, list(pm.coordinate_names))
    t = np.asarray(table.time, float)
    q = np.vstack([named[c] for c in pm.coordinate_names])
    spline = CubicSpline(t, q, axis=1)
    v, a = spline(t, 1), spline(t, 2)
    ours = pinocchio_id(pm, q, v, a, grf_file_fext(pm, q, t, grf_mot))
    with tempfile.TemporaryDirectory(prefix="slipocp-idtool-") as tmp:
        xml = Path(tmp) / "grf.xml"
        xml.write_text(external_loads_xml(str(Path(grf_mot).resolve())))
        res = run_worker({"kind": "id_tool", "osim": str(osim_file), "coordinates": str(kinematics),
                          "external_loads": str(xml), "t0": float(t[0]), "t1": float(t[-1]), "results_dir": tmp})
    t_os = np.asarray(res["t"])
    inner = slice(edge, len(t_os) - edge) if len(t_os) > 4 * edge else slice(None)
    joints = {}
    for n in pm.coordinate_names:
        label = next((c for c in res["columns"] if c in (f"{n}_moment", f"{n}_force")), None)
        if label is None:
            continue
        d = np.asarray(res["columns"][label]) - np.interp(t_os, t, ours[pm.idx_q[n]])
        joints[n] = {"max_abs_diff": float(np.max(np.abs(d[inner]))), "rms_diff": float(np.sqrt(np.mean(d[inner] ** 2))),
                     "max_abs_diff_with_ends": float(np.max(np.abs(d))),
                     "peak_abs": float(np.max(np.abs(np.interp(t_os, t, ours[pm.idx_q[n]])[inner])))}
    return {"kinematics": str(kinematics), "osim": str(osim_file), "samples": len(t_os), "joints": joints}
