"""OpenSim as the reference for the muscle paths (issue 27 item 1): our muscle-tendon lengths and
moment arms (:class:`slipocp.muscles.geometry.MuscleGeometry`, CasADi, from the ``.osim`` XML)
against OpenSim's own ``GeometryPath`` length and ``Muscle.computeMomentArm`` at the same poses,
in a child process (:mod:`slipocp.checks.opensim_worker`).

Like with like, both ways: the default geometry (knee tibia translation moving with knee_angle, as
OpenSim) against the file itself; the frozen geometry (translation held at 0 deg, as our skeleton)
against a copy of the file whose knee translation splines are frozen the same way
(:func:`slipocp.checks.opensim.freeze_knee_translations`).  Samples where a conditional path point
lies inside its blend band are reported apart (OpenSim's length jumps there; ours is smoothed).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from slipocp.checks.opensim import freeze_knee_translations, run_worker
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.sto import read_sto


def ik_poses(pm, ik_file) -> tuple[np.ndarray, np.ndarray]:
    """(t (n,), Q (nq, n)) of every frame of an IK file, SI, in the planar model's q order
    (coordinates the file lacks, e.g. the MTP joints, held at 0)."""
    table = read_sto(ik_file)
    present = [c for c in pm.coordinate_names if c in table.columns]
    named = kinematics_to_si(table, present)
    Q = np.zeros((pm.model.nq, len(table.time)))
    for c in present:
        Q[pm.idx_q[c]] = named[c]
    return np.asarray(table.time, float), Q


def opensim_paths(osim_file: Path, geometry, Q: np.ndarray) -> dict:
    """OpenSim's lengths (nm, n) and moment arms {muscle: {coordinate: (n,)}} at poses Q."""
    inverse = {}
    for name, i in geometry.coordinate_index.items():
        inverse.setdefault(i, name)
    spanned = geometry.spanned()
    q_named = {inverse[i]: Q[i].tolist() for i in sorted(inverse) if i < Q.shape[0]}
    q_named = {n: v for n, v in q_named.items() if not n.startswith("mtp")}
    req = {"kind": "muscle_paths", "osim": str(osim_file), "q": q_named,
           "moment_arms": {m: [inverse[i] for i in spanned[m]] for m in geometry.names}}
    return run_worker(req)


def compare(geometry, osim_file: Path, Q: np.ndarray) -> dict:
    """Per muscle: max |length difference| [m] and max |moment-arm difference| [m] over the samples
    outside the conditional blend bands, the same inside them, and the sample counts."""
    theirs = opensim_paths(osim_file, geometry, Q)
    L = geometry.lengths_at(Q)
    R = geometry.moment_arms_at(Q)
    band = geometry.in_blend(Q)
    out = {}
    for k, m in enumerate(geometry.names):
        dL = np.abs(np.asarray(theirs["lengths"][m]) - L[k])
        dR = np.zeros_like(dL)
        for coord, vals in theirs["moment_arms"][m].items():
            dR = np.maximum(dR, np.abs(np.asarray(vals) - R[:, k, geometry.coordinate_index[coord]]))
        ok = ~band[k]
        out[m] = {"length_max_m": float(dL[ok].max()) if ok.any() else None,
                  "moment_arm_max_m": float(dR[ok].max()) if ok.any() else None,
                  "in_band_samples": int(band[k].sum()),
                  "length_max_in_band_m": float(dL[~ok].max()) if (~ok).any() else None,
                  "moment_arm_max_in_band_m": float(dR[~ok].max()) if (~ok).any() else None,
                  "coordinates": sorted(theirs["moment_arms"][m])}
    worst_L = max(v["length_max_m"] for v in out.values() if v["length_max_m"] is not None)
    worst_R = max(v["moment_arm_max_m"] for v in out.values() if v["moment_arm_max_m"] is not None)
    return {"osim": str(osim_file), "samples": int(Q.shape[1]), "muscles": out,
            "length_max_m": worst_L, "moment_arm_max_m": worst_R}


def compare_both(geometry_moving, geometry_frozen, osim_file: Path, Q: np.ndarray) -> dict:
    """The moving-knee geometry against the file, the frozen one against the file with its knee
    translations frozen at 0 deg, and how far apart the two geometries are over the poses."""
    moving = compare(geometry_moving, Path(osim_file), Q)
    with tempfile.TemporaryDirectory(prefix="slipocp-musc-") as tmp:
        frozen_file = freeze_knee_translations(Path(osim_file), Path(tmp) / "frozen_knee.osim")
        frozen = compare(geometry_frozen, frozen_file, Q)
    dL = np.abs(geometry_moving.lengths_at(Q) - geometry_frozen.lengths_at(Q))
    dR = np.abs(geometry_moving.moment_arms_at(Q) - geometry_frozen.moment_arms_at(Q))
    return {"moving_vs_opensim": moving, "frozen_vs_frozen_opensim": frozen,
            "moving_minus_frozen": {"length_max_m": float(dL.max()), "moment_arm_max_m": float(dR.max()),
                                    "by_muscle_length_max_m": {m: float(dL[k].max())
                                                               for k, m in enumerate(geometry_moving.names)}}}
